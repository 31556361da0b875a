"""The command line: help, version, one-line errors, exit status, lazy imports."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from workbench import __version__
from workbench.commands.main import build_parser, main

SHIP = str(Path(__file__).resolve().parents[1] / "scenarios" / "ship_tracking.toml")


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True,
                          text=True, timeout=600)


def test_help_does_not_import_heavy_libraries():
    code = ("import sys, contextlib, io\n"
            "from workbench.commands.main import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n        main(['--help'])\n    except SystemExit:\n        pass\n"
            "heavy = [m for m in ('numba', 'numpy', 'mujoco', 'matplotlib', 'scipy') "
            "if m in sys.modules]\n"
            "print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_version():
    out = run_cli("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"workbench {__version__}"


def test_every_command_has_help():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # argparse keeps them here
    assert {"validate", "bench", "run", "info", "view"} <= set(commands)
    for name in commands:
        out = run_cli(name, "--help")
        assert out.returncode == 0, name
        assert "usage: workbench" in out.stdout


def test_each_command_is_a_module_of_its_name_in_help_order():
    """``workbench.commands.<name>`` declares the parser of ``<name>`` and the function it calls."""
    import importlib

    names = ["validate", "run", "info", "view", "replay", "compare-estimators", "matrix",
             "compare", "design", "check", "reproduce", "sweep", "tune", "bench"]
    commands = build_parser()._subparsers._group_actions[0].choices
    assert list(commands) == names
    for name in names:
        module = importlib.import_module(f"workbench.commands.{name.replace('-', '_')}")
        assert commands[name].get_default("func") is module.command, name


def test_the_library_never_imports_the_command_line():
    """Only the command line (and ``python -m workbench``) depends on ``workbench.commands``; and
    the documentation generator, which writes the command-line reference from its parser."""
    root = Path(__file__).resolve().parents[1]
    offenders = []
    for package in ("workbench", "estimators", "controllers"):
        for path in (root / package).rglob("*.py"):
            rel = path.relative_to(root).as_posix()
            if rel.startswith("workbench/commands/") or rel in ("workbench/__main__.py",
                                                                "workbench/docs.py"):
                continue
            text = path.read_text()
            if "workbench.commands" in text or "from workbench import commands" in text:
                offenders.append(rel)
    assert offenders == []


@pytest.mark.parametrize("args, fragment", [
    (["nonsense"], "invalid choice"),
    (["validate", "--duration", "-3"], "--duration"),
    (["validate", "--friction", "coulomb", "--no-plots"], "friction"),
    (["bench", "--only", "nope"], "nope"),
    (["validate", "--bogus"], "--bogus"),
])
def test_bad_input_is_one_error_line_and_exit_2(args, fragment, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], err


def test_validate_json_reports_documented_keys(tmp_path, capsys):
    assert main(["validate", "--duration", "2", "--repeats", "2", "--json",
                 "--out", str(tmp_path)]) == 0
    fig = json.loads(capsys.readouterr().out)
    for key in ("siso_seconds", "multibody_seconds", "speed_ratio", "position_rms_diff_rad",
                "position_max_diff_rad", "velocity_rms_diff_rad_s", "velocity_max_diff_rad_s"):
        assert key in fig
    for key in ("position_rms_diff_rad", "velocity_max_diff_rad_s"):
        assert len(fig[key]) == 3
    assert fig["speed_ratio"] == pytest.approx(fig["multibody_seconds"] / fig["siso_seconds"])
    assert len(fig["plots"]) == 2 and all((tmp_path / p.split("/")[-1]).exists()
                                          for p in fig["plots"])


def test_run_writes_a_log_and_info_reads_it(tmp_path, capsys):
    log = tmp_path / "ship.mcap"
    assert main(["run", SHIP, "--duration", "2", "--json",
                 "--out", str(log)]) == 0
    kpis = json.loads(capsys.readouterr().out)
    for key in ("pointing_error_rms_deg", "pointing_error_p95_deg", "pointing_error_max_deg",
                "time_within_0_2deg_fraction", "log"):
        assert key in kpis
    assert kpis["log"] == str(log) and log.exists()
    assert not (tmp_path / "ship.mcap.part").exists()
    assert main(["info", str(log), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["scenario"] == "ship_tracking" and str(info["seed"]) == "2"
    assert info["kpis"]["pointing_error_max_deg"] == pytest.approx(kpis["pointing_error_max_deg"])
    # an existing log is not overwritten without --force
    assert main(["run", SHIP, "--duration", "1", "--out", str(log)]) == 2
    assert "exists" in capsys.readouterr().err


def test_the_view_command_run_prints_works_when_pasted(tmp_path):
    """``run`` ends with "view it: <command>": the command as the user called the tool (here the
    venv's script, as ``make demo`` runs it), which runs as printed (with ``--save``: no display)."""
    import shlex

    root = Path(__file__).resolve().parents[1]
    script = Path(sys.executable).with_name("workbench")
    log = tmp_path / "s.mcap"
    out = subprocess.run([str(script), "run", "scenarios/static_station.toml", "--duration", "1",
                          "--out", str(log)], cwd=root, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    line = next(x for x in out.stdout.splitlines() if x.startswith("view it: "))
    command = shlex.split(line.removeprefix("view it: "))
    assert command[:2] != ["workbench", "view"] or shutil.which("workbench")
    done = subprocess.run(command + ["--save", str(tmp_path / "s.rrd")], cwd=root,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, (line, done.stderr)
    assert (tmp_path / "s.rrd").stat().st_size > 0
