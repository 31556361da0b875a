"""``workbench --components FILE.py``: a user's component file is imported only when named.

Run as ``python -m workbench`` in a child process, as a user would: the component registered by
the file must not leak into other tests' registries.
"""

import subprocess
import sys
from pathlib import Path

import pytest
from user_controller import controller_source

ROOT = Path(__file__).resolve().parents[1]


def workbench(*args):
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True,
                          text=True, cwd=str(ROOT), timeout=600)


def _files(tmp_path):
    marker = tmp_path / "imported"
    component = tmp_path / "my_controller.py"
    component.write_text(controller_source("user-hold", marker=marker))
    scenario = tmp_path / "s.toml"
    scenario.write_text('duration_s = 0.1\n[controller]\ntype = "user-hold"\n')
    return component, scenario, marker


@pytest.mark.slow
def test_a_component_file_named_on_the_command_line_provides_the_controller(tmp_path):
    component, scenario, marker = _files(tmp_path)
    out = workbench("--components", str(component), "run", str(scenario), "--no-log", "--json")
    assert out.returncode == 0, out.stderr
    assert marker.read_text() == "imported"
    assert '"pointing_error_max_deg"' in out.stdout  # the run finished and scored


@pytest.mark.slow
def test_without_the_flag_the_controller_is_unknown_and_the_file_is_not_imported(tmp_path):
    component, scenario, marker = _files(tmp_path)
    out = workbench("run", str(scenario), "--no-log")
    assert out.returncode == 2
    err = out.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), out.stderr
    assert "controller.type" in err[0] and "'user-hold'" in err[0]
    assert not marker.exists()


@pytest.mark.slow
def test_a_bad_components_path_is_one_error_line_and_exit_2(tmp_path):
    _, scenario, _ = _files(tmp_path)
    broken = tmp_path / "broken.py"
    broken.write_text("def oops(:\n")
    cases = [(tmp_path / "missing.py", "no such file"), (scenario, "not a Python file"),
             (broken, "importing it failed")]
    for path, fragment in cases:
        out = workbench("--components", str(path), "run", str(scenario), "--no-log")
        assert out.returncode == 2, (path, out.stderr)
        err = out.stderr.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: --components "), out.stderr
        assert path.name in err[0] and fragment in err[0], err[0]
