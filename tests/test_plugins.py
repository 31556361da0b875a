"""Custom components come only from installed entry points named on the command line; a scenario
or a log never selects code to import or run."""

import subprocess
import sys
from pathlib import Path

import pytest
from user_controller import controller_source

ROOT = Path(__file__).resolve().parents[1]

def site(tmp_path, marker):
    """A directory that looks like an installed distribution with one entry point; importing the
    plugin module writes ``marker`` (so the test sees whether it was ever imported)."""
    (tmp_path / "extplug.py").write_text(controller_source("ext-hold", marker=marker))
    info = tmp_path / "extplug-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: extplug\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[satcom_workbench.components]\nextplug = extplug\n")
    return tmp_path


def workbench(args, path):
    env = {"PYTHONPATH": str(path), "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True,
                          text=True, env=env, cwd=str(ROOT))


@pytest.mark.slow
def test_a_plugin_named_on_the_command_line_registers_its_components(tmp_path):
    marker = tmp_path / "imported"
    path = site(tmp_path, marker)
    scenario = tmp_path / "s.toml"
    scenario.write_text('duration_s = 0.1\n[controller]\ntype = "ext-hold"\n')
    out = workbench(["--plugin", "extplug", "run", str(scenario), "--no-log"], path)
    assert out.returncode == 0, out.stderr
    assert marker.read_text() == "imported"


@pytest.mark.slow
def test_nothing_is_imported_unless_named(tmp_path):
    marker = tmp_path / "imported"
    path = site(tmp_path, marker)
    scenario = tmp_path / "s.toml"
    # a scenario naming the plugin's component, or a module, as a type selects nothing to import
    for kind in ("ext-hold", "extplug", "os.system"):
        scenario.write_text(f'duration_s = 0.1\n[controller]\ntype = "{kind}"\n')
        out = workbench(["run", str(scenario), "--no-log"], path)
        assert out.returncode == 2
        err = out.stderr.strip().splitlines()
        assert len(err) == 1 and "controller.type" in err[0] and repr(kind) in err[0]
    assert not marker.exists()
    out = workbench(["--plugin", "nope", "run", str(scenario)], path)
    assert out.returncode == 2 and "no installed component plugin" in out.stderr
    assert not marker.exists()


def test_log_metadata_is_data(tmp_path):
    """A log whose metadata carries code and a pickle is read and shown as text, never run."""
    from mcap.writer import Writer

    marker = tmp_path / "ran"
    log = tmp_path / "x.mcap"
    with open(log, "wb") as fh:
        w = Writer(fh)
        w.start()
        w.add_metadata("scenario", {"toml": f"__import__('os').system('touch {marker}')",
                                    "pickle": "cos\nsystem\n(S'touch " + str(marker) + "'\ntR."})
        w.finish()
    out = workbench(["info", str(log)], tmp_path)
    assert not marker.exists()
    assert out.returncode in (0, 2) and "Traceback" not in out.stderr
