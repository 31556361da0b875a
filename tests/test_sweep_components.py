"""Sweep and tune workers use the components the parent process loaded.

A controller from a ``--components`` file is loaded again by every worker; one registered
in-process from code no worker can import reaches local workers by forking them from the parent,
and is refused for a Dask cluster with one line saying what to do instead.
"""

import importlib.machinery
import importlib.util
import json
import sys
import types

import pytest
from user_controller import controller_source

from workbench.components.registry import CONTROLLERS, load_module_file, user_code
from workbench.errors import WorkbenchError
from workbench.scenario import load_scenario
from workbench.sim import simulate
from workbench.studies import sweep

GRID = ["controller.torque_nm=0.1,0.5"]


def scenario_file(tmp_path, name):
    """No friction and on target at the start: the torque alone sets the pointing error."""
    path = tmp_path / f"{name}.toml"
    path.write_text('duration_s = 0.5\n[antenna]\nstart_on_target = true\n'
                    'coulomb_nm = [0.0, 0.0, 0.0]\n'
                    f'[controller]\ntype = "{name}"\n')
    return path


def direct_kpis(path, torque):
    """The KPIs of one run in this process."""
    return simulate(load_scenario(path, [f"controller.torque_nm={torque}", "seed=0"]), None,
                    keep=False).kpis


def assert_rows_are_the_direct_runs(res, path):
    assert len(res.rows) == 2 and res.failed == 0
    kpis = {t: direct_kpis(path, t) for t in ("0.1", "0.5")}
    assert kpis["0.1"]["pointing_error_p95_deg"] != kpis["0.5"]["pointing_error_p95_deg"]
    for row in res.rows.values():
        assert row["status"] == "ok", row["error"]
        want = kpis[row["controller.torque_nm"]]
        for key, value in want.items():
            if isinstance(value, float):
                assert float(row[key]) == value, key


@pytest.fixture
def unregister():
    names = []
    yield names.append
    for name in names:
        CONTROLLERS.unregister(name)


@pytest.mark.slow
def test_a_components_file_is_loaded_by_local_workers(tmp_path, unregister):
    name = "sweep-file-torque"
    code = tmp_path / "file_torque.py"
    code.write_text(controller_source(name, torque_nm=0.1))
    unregister(name)
    module = load_module_file(code)
    assert str(code) in user_code()["files"] and not user_code()["in_process"]
    path = scenario_file(tmp_path, name)
    with sweep.open_pool(workers=2) as pool:
        assert pool.user_code["files"] == user_code()["files"]
        res = sweep.run_sweep(path, grids=GRID, out=tmp_path / "out", progress=False, pool=pool)
    # no worker can import it by name: only loading the file by its path gives them the controller
    assert importlib.machinery.PathFinder.find_spec(module) is None
    assert_rows_are_the_direct_runs(res, path)


def in_process_controller(name):
    """The controller's code executed into a module object nobody can import by name."""
    module = types.ModuleType(f"_sweep_test_unimportable_{name.replace('-', '_')}")
    exec(compile(controller_source(name, torque_nm=0.1, register=False), "<notebook cell>", "exec"), module.__dict__)
    assert module.__name__ not in sys.modules
    assert importlib.util.find_spec(module.__name__) is None
    return module


@pytest.mark.slow
def test_in_process_components_reach_local_workers_forked_from_this_process(
        tmp_path, register, monkeypatch):
    name = "sweep-cell-torque"
    cell = in_process_controller(name)
    register(CONTROLLERS, name, cell.Cfg, cell.SPEC, cell.step, cell.build)
    assert user_code()["in_process"] == [f"controller {name}"]
    path = scenario_file(tmp_path, name)
    res = sweep.run_sweep(path, grids=GRID, workers=2, out=tmp_path / "forked", progress=False)
    assert_rows_are_the_direct_runs(res, path)

    # Without the fork (workers from the forkserver) they could not have it: every run fails.
    monkeypatch.setattr(sweep.executor, "user_code",
                        lambda: {"plugins": [], "files": [], "in_process": []})
    res = sweep.run_sweep(path, grids=GRID, workers=2, out=tmp_path / "served", progress=False)
    assert res.failed == 2
    assert all(f"unknown controller {name!r}" in row["error"] for row in res.rows.values())


def test_in_process_components_and_a_dask_scheduler_is_one_error_line(tmp_path, register):
    name = "sweep-cell-dask"
    cell = in_process_controller(name)
    register(CONTROLLERS, name, cell.Cfg, cell.SPEC, cell.step, cell.build)
    path = scenario_file(tmp_path, name)
    # nothing listens there: the error comes before any connection is tried
    with pytest.raises(WorkbenchError) as exc:
        sweep.run_sweep(path, grids=GRID, scheduler="tcp://127.0.0.1:9", out=tmp_path / "x",
                        progress=False, connect_timeout=0.5)
    msg = str(exc.value)
    assert "\n" not in msg and f"controller {name}" in msg
    assert "--components FILE.py" in msg and "load_module_file" in msg
    assert not (tmp_path / "x" / "results.csv").exists()


@pytest.mark.slow
def test_a_worker_that_cannot_load_the_components_fails_its_runs_in_one_line(
        tmp_path, monkeypatch):
    missing = tmp_path / "gone.py"
    monkeypatch.setattr(sweep.executor, "user_code",
                        lambda: {"plugins": [], "files": [str(missing)], "in_process": []})
    res = sweep.run_sweep(scenario_file(tmp_path, "pid"), grids=["duration_s=0.1,0.2"],
                          workers=1, out=tmp_path / "out", progress=False)
    assert res.failed == 2
    for row in res.rows.values():
        assert row["error"] == ("a worker could not load the components the sweep was started "
                                f"with: --components {missing}: no such file")


def test_the_forkserver_preloads_modules_that_exist():
    for name in sweep.PRELOAD:
        assert importlib.util.find_spec(name) is not None, name
    json.dumps(user_code())  # what the workers are given is plain data
