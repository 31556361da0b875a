"""What docs/ shows is true: its example file is the one in docs/examples/, every command it
shows runs, and the figures it quotes hold (against closed forms)."""

import math
import re
import shlex
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))
COMMANDS = [(doc.name, line[2:]) for doc in DOCS for line in doc.read_text().splitlines()
            if line.startswith("$ workbench ")]


def test_the_component_guide_shows_the_example_file_as_it_is():
    text = (ROOT / "docs" / "components.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert block == (ROOT / "docs" / "examples" / "midpoint.py").read_text()


@pytest.mark.parametrize("doc, command", COMMANDS, ids=[c for _, c in COMMANDS])
def test_every_command_in_docs_runs(doc, command):
    args = shlex.split(command)
    out = subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, f"{doc}: {command}\n{out.stderr}"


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
