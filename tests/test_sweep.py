"""``workbench sweep`` on local processes and on a real Dask cluster bound to 127.0.0.1.

The cluster is a ``dask scheduler`` and two ``dask worker`` processes started here (loopback
only, no nanny: a killed worker stays dead), stopped at the end of the module.
"""

import csv
import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workbench.commands.main import main

SHIP = str(Path(__file__).resolve().parents[1] / "scenarios" / "ship_tracking.toml")
GRID = ["--grid", "controller.design.rate_crossover_hz=30,45",
        "--grid", "controller.design.position_crossover_hz=4,8"]
SHORT = ["--set", "duration_s=3"]
LONG_SWEEP = ["--random", "controller.design.rate_crossover_hz=30:50", "--set", "duration_s=20",
              "--no-progress"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args, log):
    return subprocess.Popen([sys.executable, "-m", *args], stdout=log, stderr=subprocess.STDOUT,
                            cwd=log.name.rsplit("/", 1)[0])


def start_worker(address, tmp, name):
    log = open(Path(tmp) / f"{name}.log", "w")
    return _dask("distributed.cli.dask_worker", address, "--host", "127.0.0.1", "--nthreads", "1",
                 "--no-nanny", "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                 "--local-directory", str(tmp), "--name", name, log=log)


def wait_for_workers(address, n, timeout=60):
    from distributed import Client

    with Client(address, timeout=timeout, set_as_default=False) as client:
        deadline = time.monotonic() + timeout
        while len(client.scheduler_info(n_workers=-1)["workers"]) != n:
            assert time.monotonic() < deadline, f"not {n} workers"
            time.sleep(0.1)


def stop(procs):
    """Workers first (they would wait for a scheduler that is gone), then the scheduler."""
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


class Cluster:
    def __init__(self, address, tmp):
        self.address, self.tmp, self.procs = address, tmp, []


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("dask")
    port = free_port()
    c = Cluster(f"tcp://127.0.0.1:{port}", tmp)
    log = open(tmp / "scheduler.log", "w")
    c.procs.append(_dask("distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port",
                         str(port), "--no-dashboard", "--dashboard-address", "127.0.0.1:0",
                         log=log))
    try:
        c.procs += [start_worker(c.address, tmp, f"w{i}") for i in range(2)]
        wait_for_workers(c.address, 2)
        yield c
    finally:
        stop(c.procs)


def sweep_json(capsys, *args):
    assert main(["sweep", SHIP, *args, "--json", "--no-progress"]) == 0
    return json.loads(capsys.readouterr().out)


def read_rows(path) -> dict:
    with open(path, newline="") as fh:
        return {(int(r["point"]), int(r["seed"])): r for r in csv.DictReader(fh)}


def count_rows(path) -> int:
    try:
        with open(path, newline="") as fh:
            return max(0, sum(1 for _ in csv.reader(fh)) - 1)
    except FileNotFoundError:
        return 0


def cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "workbench", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def wait_rows(path, n, proc, timeout=120):
    deadline = time.monotonic() + timeout
    while count_rows(path) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no rows written"
        time.sleep(0.05)


@pytest.mark.slow
def test_dask_sweep_gives_the_local_table_and_the_direct_runs(cluster, tmp_path, capsys):
    from workbench.scenario import load_scenario
    from workbench.sim import simulate

    local = sweep_json(capsys, *GRID, *SHORT, "--seeds", "2", "--workers", "2", "--out",
                       str(tmp_path / "local"))
    dask = sweep_json(capsys, *GRID, *SHORT, "--seeds", "2", "--scheduler", cluster.address,
                      "--out", str(tmp_path / "dask"))
    assert local["evaluated"] == dask["evaluated"] == 8 and local["failed"] == dask["failed"] == 0
    a, b = read_rows(tmp_path / "local" / "results.csv"), read_rows(tmp_path / "dask" / "results.csv")
    assert a == b and len(a) == 8
    # Independent of the sweep machinery: point 3 is (45 Hz, 8 Hz), seed 3 the second seed.
    row = a[(3, 3)]
    assert (row["controller.design.rate_crossover_hz"],
            row["controller.design.position_crossover_hz"]) == ("45", "8")
    kpis = simulate(load_scenario(SHIP, ["duration_s=3", "controller.design.rate_crossover_hz=45",
                                         "controller.design.position_crossover_hz=8", "seed=3"]),
                    None, keep=False).kpis
    assert row["status"] == "ok"
    for k, v in kpis.items():
        if isinstance(v, float):
            assert float(row[k]) == pytest.approx(v, rel=1e-12, abs=1e-15), k
    # The ranking is by the mean of the sort KPI over the seeds that acquired; points none of
    # whose seeds acquired (in 3 s the ship may not) come last, in point order, unranked.
    acquired = {p: [s for s in (2, 3) if a[(p, s)]["acquisition_time_s"] != ""] for p in range(4)}
    means = {p: sum(float(a[(p, s)]["pointing_error_p95_deg"]) for s in acquired[p])
             / len(acquired[p]) for p in range(4) if acquired[p]}
    assert [e["point"] for e in local["best"]] == sorted(means, key=means.get) + [
        p for p in range(4) if not acquired[p]]
    assert [e["never_acquired"] for e in local["best"]] == [
        2 - len(acquired[e["point"]]) for e in local["best"]]


@pytest.mark.slow
def test_a_point_that_raises_is_failed_and_the_rest_completes(cluster, tmp_path, capsys):
    # 400 Hz: no rate PI with positive gains exists (the design raises when the run is built).
    out = sweep_json(capsys, "--grid", "controller.design.rate_crossover_hz=30,400,45", *SHORT,
                     "--scheduler", cluster.address, "--out", str(tmp_path), "--batch", "3")
    rows = read_rows(tmp_path / "results.csv")
    assert out["failed"] == 1 and len(rows) == 3
    assert rows[(1, 2)]["status"] == "failed" and "400 Hz" in rows[(1, 2)]["error"]
    assert rows[(1, 2)]["pointing_error_p95_deg"] == ""
    assert rows[(0, 2)]["status"] == rows[(2, 2)]["status"] == "ok"
    assert float(rows[(2, 2)]["pointing_error_p95_deg"]) > 0


@pytest.mark.slow
def test_unknown_sort_kpi_stops_after_the_first_task(cluster, tmp_path, capsys):
    assert main(["sweep", SHIP, *GRID, *SHORT, "--scheduler", cluster.address, "--batch", "1",
                 "--out", str(tmp_path), "--sort", "pointing_error_p59_deg",
                 "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pointing_error_p95_deg" in err


@pytest.mark.slow
def test_tune_on_the_cluster(cluster, tmp_path, capsys):
    import optuna

    assert main(["tune", SHIP, "--param", "controller.design.position_crossover_hz=3:10",
                 "--trials", "4", "--seed", "1", "--scheduler", cluster.address, "--out",
                 str(tmp_path), *SHORT, "--json", "--no-progress"]) == 0
    report = json.loads(capsys.readouterr().out)
    study = optuna.load_study(study_name=report["study"], storage=report["storage"])
    assert len(study.trials) == 4 and report["complete"] == 4


@pytest.mark.slow
def test_dask_workers_load_the_components_file_of_the_sweep(cluster, tmp_path):
    from test_sweep_components import GRID, assert_rows_are_the_direct_runs, scenario_file
    from user_controller import controller_source

    from workbench.components.registry import CONTROLLERS, load_module_file
    from workbench.studies.sweep import run_sweep

    name = "sweep-dask-file-torque"
    code = tmp_path / "dask_file_torque.py"
    code.write_text(controller_source(name, torque_nm=0.1))
    try:
        load_module_file(code)
        path = scenario_file(tmp_path, name)
        res = run_sweep(path, grids=GRID, scheduler=cluster.address, out=tmp_path / "out",
                        progress=False)
        assert_rows_are_the_direct_runs(res, path)  # the workers are processes of their own
    finally:
        CONTROLLERS.unregister(name)


@pytest.mark.slow
def test_a_killed_dask_worker_costs_a_retry_not_the_sweep(cluster, tmp_path):
    victim = start_worker(cluster.address, cluster.tmp, "victim")
    try:
        wait_for_workers(cluster.address, 3)
        results = tmp_path / "results.csv"
        proc = cli("sweep", SHIP, *LONG_SWEEP, "--samples", "60", "--batch", "2",
                   "--scheduler", cluster.address, "--out", str(tmp_path))
        wait_rows(results, 2, proc)
        victim.kill()  # SIGKILL, mid-task: the scheduler reschedules its tasks
        victim.wait(10)
        _out, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err
        rows = read_rows(results)
        assert len(rows) == 60
        assert [r["error"] for r in rows.values() if r["status"] != "ok"] == []
        wait_for_workers(cluster.address, 2)  # the victim is gone for good
    finally:
        stop([victim])


@pytest.mark.slow
def test_a_killed_local_worker_costs_a_retry_not_the_sweep(tmp_path):
    import psutil

    results = tmp_path / "results.csv"
    proc = cli("sweep", SHIP, *LONG_SWEEP, "--samples", "40", "--batch", "2", "--workers", "2",
               "--out", str(tmp_path))
    wait_rows(results, 2, proc)
    # The pool's processes are forked by its forkserver (a child of the sweep process).
    server = [c for c in psutil.Process(proc.pid).children()
              if "forkserver" in " ".join(c.cmdline())]
    assert len(server) == 1
    workers = server[0].children()
    assert len(workers) == 2
    workers[0].kill()
    _out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "worker process died" in err
    rows = read_rows(results)
    assert len(rows) == 40
    assert [r["error"] for r in rows.values() if r["status"] != "ok"] == []


@pytest.mark.slow
@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_sweep_keeps_its_rows(tmp_path, sig, status):
    results = tmp_path / "results.csv"
    proc = cli("sweep", SHIP, *LONG_SWEEP, "--samples", "300", "--batch", "1", "--workers", "2",
               "--out", str(tmp_path))
    wait_rows(results, 2, proc)
    t0 = time.monotonic()
    proc.send_signal(sig)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    assert time.monotonic() - t0 < 15
    assert "interrupted" in err and "--resume" in err
    rows = read_rows(results)
    assert 2 <= len(rows) < 300
    assert all(r["status"] == "ok" and float(r["pointing_error_p95_deg"]) > 0
               for r in rows.values())


@pytest.mark.slow
def test_resume_skips_finished_rows(cluster, tmp_path, capsys):
    args = [*GRID, *SHORT, "--scheduler", cluster.address, "--out", str(tmp_path)]
    first = sweep_json(capsys, *args)
    assert first["evaluated"] == 4
    results = tmp_path / "results.csv"
    full = read_rows(results)
    lines = results.read_text().splitlines(keepends=True)
    kept = lines[1].split(",", 2)[:2]
    results.write_text(lines[0] + lines[1] + "3,2,45,")  # as if killed mid-write
    assert main(["sweep", SHIP, *args, "--no-progress"]) == 2  # exists: needs --resume/--force
    assert "--resume" in capsys.readouterr().err
    again = sweep_json(capsys, *args, "--resume")
    assert (again["evaluated"], again["skipped"], again["rows"]) == (3, 1, 4)
    assert read_rows(results) == full
    assert (int(kept[0]), int(kept[1])) in full
    # A different sweep in the same folder is refused.
    assert main(["sweep", SHIP, "--grid", "controller.design.rate_crossover_hz=30", *SHORT,
                 "--out", str(tmp_path), "--resume", "--no-progress"]) == 2
    assert "different sweep" in capsys.readouterr().err


@pytest.mark.parametrize("args, fragments", [
    (["--grid", "controller.design.rate_crosover_hz=30,40"], ["rate_crosover_hz",
                                                              "rate_crossover_hz"]),
    (["--grid", "duration_s=2,-1"], ["duration_s", "-1"]),
    (["--random", "controller.design.rate_crossover_hz=50:10", "--samples", "3"], ["lo < hi"]),
    (["--random", "controller.design.rate_crossover_hz=10:50"], ["--samples"]),
    (["--grid", "controller.design.rate_crossover_hz"], ["key.path=value"]),
    (["--workers", "0"], ["--workers"]),
])
def test_bad_points_fail_before_anything_runs(tmp_path, capsys, args, fragments):
    t0 = time.monotonic()
    assert main(["sweep", SHIP, *args, "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ")
    for f in fragments:
        assert f in err
    assert not (tmp_path / "x" / "results.csv").exists()
    assert time.monotonic() - t0 < 10


@pytest.mark.slow
def test_unreachable_scheduler_is_one_error_line_within_seconds(tmp_path):
    from workbench.errors import WorkbenchError
    from workbench.studies.sweep import Pool

    address = f"tcp://127.0.0.1:{free_port()}"  # nothing listens there
    t0 = time.monotonic()
    with pytest.raises(WorkbenchError, match="cannot reach the Dask scheduler within 2 s"):
        Pool.dask(address, timeout=2)
    assert time.monotonic() - t0 < 6
    proc = cli("sweep", SHIP, *SHORT, "--scheduler", address, "--out", str(tmp_path),
               "--connect-timeout", "2")
    _out, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(f"error: --scheduler {address}: cannot reach the Dask scheduler "
                               "within 2 s (")
    assert count_rows(tmp_path / "results.csv") == 0


def test_points_and_tasks():
    from workbench.studies.sweep import Run, make_points, make_tasks, split_values

    assert split_values("1,[2,3],'a,b',x") == ["1", "[2,3]", "'a,b'", "x"]
    keys, points = make_points(["a=1,2", "b=x,y,z"])
    assert keys == ["a", "b"] and len(points) == 6 and points[1] == ["1", "y"]
    keys, points = make_points(["a=1,2"], ["c=1:10:log"], samples=3, sample_seed=5)
    assert len(points) == 6 and points[0][1] == points[3][1]  # the same draws per grid point
    assert all(1 <= float(p[1]) <= 10 for p in points)
    runs = [Run(p, s, []) for s in (0, 1) for p in range(5)]
    tasks = make_tasks(runs, 3)
    assert all(len({r.seed for r in t}) == 1 for t in tasks)  # a task never mixes seeds
    assert sorted(len(t) for t in tasks) == [2, 2, 3, 3]
    assert sum(len(t) for t in tasks) == 10


def test_sweep_bench_helpers_are_importable():
    from workbench.bench import sweep as sweep_bench

    for name in ("sweep_throughput", "dask_scaling", "task_overhead", "run_all"):
        assert callable(getattr(sweep_bench, name))
