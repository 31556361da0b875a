"""What README.md and docs/ show is true: every command they show runs, pasted as it is, in a fresh
directory, and prints what they show; the generated reference pages are current; the site builds
with no broken link; the figures the guides quote hold (against closed forms).

How a page shows a command (the conventions of this test, also in docs/index.md):

- A command is a line ``$ COMMAND`` in a fenced ``console`` block; the lines after it, up to the
  next ``$`` line or the end of the block, are its output as the page shows it. The commands of one
  page run in order, in one fresh temporary directory holding what a fresh clone has that they
  read (``scenarios/``, ``docs/examples/``, the recording under ``tests/data/``, an empty
  ``logs/``) and ``.venv`` (the environment under test): so a page can only use a log it made
  itself with an earlier command.
- The shown output must be the output, compared with runs of white space (line breaks included)
  taken as one space; ``…`` stands for anything (elided lines, a wall time, a rate: whatever is not
  deterministic). A command shown without output is only required to succeed.
- A command is expected to exit 0, or N when its line ends with the comment ``# exit N``.
- A fenced ``python`` block runs as a script (with the environment's Python) in the same directory.
- Nothing else may look like a command: a ``$`` line outside a ``console`` block, a bare
  ``workbench`` (it fails when pasted on a fresh clone: the command is ``.venv/bin/workbench``) or a
  ``.venv/bin/`` line in another block (a ``text`` block, e.g. a ``--help``, may name
  ``workbench``) fails this test, unless the block is preceded by a line
  ``<!-- docs-test: skip (REASON) -->`` (a window that opens, a cluster to start, ``make``).
"""

import math
import os
import re
import shutil
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))
RECORDING = Path("tests") / "data" / "imu-slow-rotation-with-breaks.csv.gz"
SKIP = re.compile(r"^<!-- docs-test: skip \((.+)\) -->$")
EXIT = re.compile(r"#\s*exit\s+(\d+)\s*$")


@dataclass
class Step:
    kind: str  # "command" or "python"
    text: str
    line: int
    shown: list = field(default_factory=list)


def parse(path: Path) -> tuple[list[Step], list[str]]:
    """The steps of a page, and what on it breaks the conventions above."""
    steps, problems = [], []
    lines = path.read_text().splitlines()
    name = path.relative_to(ROOT)
    i, skip = 0, None
    while i < len(lines):
        line = lines[i]
        fence = re.match(r"^(\s*)(```+|~~~+)\s*([\w-]*)", line)
        if not fence:
            if line.startswith("$ "):
                problems.append(f"{name}:{i + 1}: a command outside a console block: {line}")
            found = SKIP.match(line.strip())
            skip = found.group(1) if found else (skip if not line.strip() else None)
            i += 1
            continue
        lang, start = fence.group(3), i + 1
        body = []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence.group(2)):
            body.append(lines[i])
            i += 1
        i += 1
        if skip is not None:
            skip = None
            continue
        if lang == "console":
            for k, text in enumerate(body):
                if text.startswith("$ "):
                    steps.append(Step("command", text[2:], start + k + 1))
                elif steps and steps[-1].kind == "command":
                    steps[-1].shown.append(text)
                else:
                    problems.append(f"{name}:{start + k + 1}: output before any command")
        elif lang == "python":
            steps.append(Step("python", "\n".join(body) + "\n", start))
        else:
            for k, text in enumerate(body):
                starts = ("$ ", ".venv/bin/") + (() if lang == "text" else ("workbench ",))
                if text.lstrip().startswith(starts):
                    problems.append(f"{name}:{start + k + 1}: a command in a ```{lang} block "
                                    f"(use ```console, or mark the block skipped): {text}")
    for step in steps:
        if step.kind == "command" and re.match(r"^workbench\b", step.text):
            problems.append(f"{name}:{step.line}: bare `workbench` (not on PATH on a fresh "
                            f"clone): use .venv/bin/workbench")
    return steps, problems


PARSED = {page: parse(page) for page in PAGES}
RUN = [page for page, (steps, _) in PARSED.items() if steps]


def test_every_command_on_a_page_is_run_by_this_test():
    problems = [p for _, found in PARSED.values() for p in found]
    assert not problems, "\n".join(problems)
    assert sum(len(s) for s, _ in PARSED.values()) >= 20


def shown_matches(shown: list[str], output: str) -> bool:
    """Whether ``output`` is what ``shown`` shows (white space collapsed, ``…`` anything)."""
    expected = " ".join(" ".join(shown).split())
    actual = " ".join(output.split())
    pattern = ".*?".join(re.escape(part.strip()) for part in expected.split("…"))
    return re.fullmatch(pattern, actual, re.S) is not None


@pytest.mark.parametrize("shown, output, ok", [
    (["a  b", "c"], "a b\nc\n", True),
    (["a …", "…", "z"], "a 1.2 s\nb\nc\nz", True),
    (["a", "z"], "a\nb\nz", False),  # a line the page does not show must be elided
    (["x 0.0272"], "x 0.0273", False),  # a stale figure
])
def test_the_comparison(shown, output, ok):
    assert shown_matches(shown, output) is ok


def fresh_directory(tmp: Path) -> Path:
    """What a fresh clone has that the pages' commands read, and the environment under test."""
    shutil.copytree(ROOT / "scenarios", tmp / "scenarios")
    shutil.copytree(ROOT / "docs" / "examples", tmp / "docs" / "examples")
    (tmp / RECORDING).parent.mkdir(parents=True)
    (tmp / RECORDING).symlink_to(ROOT / RECORDING)
    (tmp / RECORDING).parent.joinpath("broad-dev").symlink_to(ROOT / RECORDING.parent / "broad-dev")
    (tmp / "logs").mkdir()
    (tmp / ".venv").symlink_to(Path(sys.prefix))
    return tmp


@pytest.mark.slow
@pytest.mark.parametrize("page", RUN, ids=[str(p.relative_to(ROOT)) for p in RUN])
def test_the_commands_of_a_page_run_and_print_what_it_shows(page, tmp_path, record_property):
    steps, _ = PARSED[page]
    cwd = fresh_directory(tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(PYTHONUNBUFFERED="1", COLUMNS="100", MPLBACKEND="Agg")
    start = time.perf_counter()
    for step in steps:
        if step.kind == "python":
            argv, expected = [str(Path(sys.prefix) / "bin" / "python"), "-c", step.text], 0
        else:
            found = EXIT.search(step.text)
            argv, expected = ["bash", "-c", step.text], int(found.group(1)) if found else 0
        out = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True, timeout=900)
        where = f"{page.relative_to(ROOT)}:{step.line}: {step.text.strip()[:200]}"
        assert out.returncode == expected, \
            f"{where}\nexit status {out.returncode}, expected {expected}\n{out.stdout[-3000:]}"
        if step.shown and not shown_matches(step.shown, out.stdout):
            pytest.fail(f"{where}\nthe page shows:\n" + "\n".join(step.shown) +
                        f"\n\nthe command printed:\n{out.stdout[-6000:]}")
    record_property("commands", len(steps))
    record_property("seconds", round(time.perf_counter() - start, 1))


def test_the_generated_reference_pages_are_current():
    from workbench.docs import PAGES as GENERATED, REFERENCE

    stale = [name for name, page in GENERATED.items()
             if (REFERENCE / name).read_text() != page()]
    assert not stale, f"out of date: {stale}; run `.venv/bin/python -m workbench.docs`"


def test_every_kpi_a_shipped_scenario_reports_is_in_the_glossary():
    import workbench as wb
    from workbench.scoring.kpi import describe

    missing = {}
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            kpis = wb.simulate(wb.load(path, duration=3), keep=False).kpis
        missing.update({k: path.name for k in kpis if describe(k) is None})
    assert not missing, missing


def _slug(heading: str) -> str:
    """The anchor of a Markdown heading (as GitHub and mkdocs' toc make it, for plain text)."""
    text = re.sub(r"[^\w\s-]", "", heading.strip().lower())
    return re.sub(r"\s+", "-", text)


def test_the_readme_links_exist():
    """mkdocs checks the links inside docs/; the README is outside it: its files and anchors."""
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#([^)\s]*))?\)", text)
    assert links
    broken = []
    for target, anchor in links:
        path = ROOT / target
        if "://" in target:
            continue
        if not path.exists():
            broken.append(target)
        elif anchor and anchor not in {_slug(h) for h in re.findall(r"^#+ (.*)$",
                                                                    path.read_text(), re.M)}:
            broken.append(f"{target}#{anchor}")
    assert not broken


@pytest.mark.slow
def test_the_site_builds_with_no_broken_link(tmp_path):
    """mkdocs --strict fails on a link to a missing page or anchor, and on a page outside docs/."""
    mkdocs = Path(sys.prefix) / "bin" / "mkdocs"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1")  # the theme's banner about its successor
    out = subprocess.run([str(mkdocs), "build", "--strict", "--site-dir", str(tmp_path / "site")],
                         cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "site" / "reference" / "kpis" / "index.html").exists()


def test_the_component_guide_shows_the_example_file_as_it_is():
    text = (ROOT / "docs" / "components.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert block == (ROOT / "docs" / "examples" / "midpoint.py").read_text()


def test_the_midpoint_estimator_is_the_quantisation_alone():
    """RMS error of the count midpoint = one count/√12, its largest error half a count."""
    import workbench as wb
    from workbench.components import ESTIMATORS, load_module_file

    load_module_file(ROOT / "docs" / "examples" / "midpoint.py")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = wb.simulate(ROOT / "scenarios" / "estimator_bench.toml",
                            sets=["estimator.type=midpoint"], keep=False)
    finally:
        ESTIMATORS.unregister("midpoint")
    count = 360.0 / 65536
    for axis in wb.AXES:
        assert r.kpis[f"estimator_angle_rmse_{axis}_deg"] == pytest.approx(count / math.sqrt(12),
                                                                          rel=0.03)
        assert r.kpis[f"estimator_angle_max_{axis}_deg"] <= count / 2 * (1 + 1e-9)
