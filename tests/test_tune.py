"""``workbench tune``: a seeded study is reproducible, a second invocation continues it, and the
best parameters it reports are what a direct run of them gives."""

import json
import tomllib
from pathlib import Path

import pytest

from workbench.commands.main import main

SHIP = str(Path(__file__).resolve().parents[1] / "scenarios" / "ship_tracking.toml")
PARAMS = ["--param", "controller.design.rate_crossover_hz=20:60:log",
          "--param", "controller.design.position_crossover_hz=2:10"]
SHORT = ["--set", "duration_s=3"]
# Crossovers every draw can be designed at (above ~55 Hz the rate PI cannot give its 60° of phase
# margin: that trial is told FAIL), with a fixed sampler seed: for the tests of signals, whose
# trial counts must not depend on the draws.
FEASIBLE = ["--param", "controller.design.rate_crossover_hz=20:40:log",
            "--param", "controller.design.position_crossover_hz=2:8", "--seed", "1"]


def tune(capsys, out, *args):
    assert main(["tune", SHIP, *PARAMS, *SHORT, "--seed", "7", "--workers", "2", "--batch", "3",
                 "--out", str(out), "--json", "--no-progress", *args]) == 0
    return json.loads(capsys.readouterr().out)


def trials(report):
    import optuna

    study = optuna.load_study(study_name=report["study"], storage=report["storage"])
    return [(t.number, t.state.name, t.params, t.value) for t in study.trials]


@pytest.mark.slow
def test_seeded_tune_is_reproducible_and_continues(tmp_path, capsys):
    from workbench.scenario import load_scenario
    from workbench.sim import simulate

    a = tune(capsys, tmp_path / "a", "--trials", "6")
    b = tune(capsys, tmp_path / "b", "--trials", "6")
    ta, tb = trials(a), trials(b)
    assert len(ta) == 6 and ta == tb  # same seed: the same trials, values and all
    assert a["best"] == b["best"] and a["best_params"] == b["best_params"]

    again = tune(capsys, tmp_path / "a", "--trials", "3")
    t2 = trials(again)
    assert (again["new_trials"], again["trials"]) == (3, 9)
    assert t2[:6] == ta  # continued, not restarted
    assert again["best"] <= a["best"]

    # The best value is what a plain run of the best parameters gives.
    best = again["best_params"]
    sets = [f"{k}={v!r}" for k, v in best.items()]
    kpis = simulate(load_scenario(SHIP, ["duration_s=3", *sets]), None, keep=False).kpis
    assert kpis["pointing_error_p95_deg"] == pytest.approx(again["best"], rel=1e-12)
    # ... and the untuned reference is the scenario as it is.
    plain = simulate(load_scenario(SHIP, ["duration_s=3"]), None, keep=False).kpis
    assert again["default"] == pytest.approx(plain["pointing_error_p95_deg"], rel=1e-12)

    # The written files carry the same values.
    files = again["files"]
    toml = tomllib.loads(Path(files["overrides"]).read_text())
    assert toml["controller"]["design"] == {k.rsplit(".", 1)[1]: v for k, v in best.items()}
    line = Path(files["set"]).read_text().split()
    assert line[::2] == ["--set"] * len(best)
    assert sorted(line[1::2]) == sorted(f"{k}={v!r}" for k, v in best.items())
    png = Path(files["plot"]).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


@pytest.mark.parametrize("args, fragment", [
    (["--param", "controller.design.rate_crosover_hz=20:60"], "rate_crosover_hz"),
    (["--param", "controller.design.rate_crossover_hz=60:20"], "lo < hi"),
    (["--param", "controller.design.rate_crossover_hz=0:20:log"], "lo > 0"),
    (["--param", "duration_s=-5:20"], "duration_s"),
    (["--param", "controller.design.rate_crossover_hz=20:60", "--trials", "0"], "--trials"),
])
def test_bad_parameters_fail_before_anything_runs(tmp_path, capsys, args, fragment):
    assert main(["tune", SHIP, *args, "--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and fragment in err


def test_a_study_keeps_its_direction(tmp_path, capsys):
    import optuna

    storage = f"sqlite:///{tmp_path / 'study.db'}"
    optuna.create_study(storage=storage, study_name="s", direction="maximize")
    assert main(["tune", SHIP, *PARAMS, "--storage", storage, "--study", "s", "--out",
                 str(tmp_path), "--no-progress"]) == 2
    assert "maximize" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_keeps_the_study_and_exits_143(tmp_path):
    import signal
    import sqlite3
    import subprocess
    import sys
    import time

    db = tmp_path / "study.db"
    proc = subprocess.Popen([sys.executable, "-m", "workbench", "tune", SHIP, *FEASIBLE,
                             "--set", "duration_s=10", "--trials", "500", "--batch", "2",
                             "--workers", "2", "--out", str(tmp_path), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def count(state):
        try:
            with sqlite3.connect(db) as con:
                return con.execute("select count(*) from trials where state = ?",
                                   (state,)).fetchone()[0]
        except sqlite3.Error:
            return 0

    deadline = time.monotonic() + 600  # a cold numba cache compiles for minutes
    while count("COMPLETE") < 4:
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "interrupted (SIGTERM)" in err
    assert count("COMPLETE") >= 4 and count("RUNNING") == 0  # nothing left half-done


@pytest.mark.slow
def test_tune_workers_load_the_components_file(tmp_path, capsys):
    from test_sweep_components import direct_kpis, scenario_file
    from user_controller import controller_source

    from workbench.components.registry import CONTROLLERS, load_module_file

    name = "tune-file-torque"
    code = tmp_path / "tune_file_torque.py"
    code.write_text(controller_source(name, torque_nm=0.1))
    try:
        load_module_file(code)
        path = scenario_file(tmp_path, name)
        assert main(["tune", str(path), "--param", "controller.torque_nm=0.05:0.5", "--trials",
                     "3", "--seed", "1", "--workers", "2", "--out", str(tmp_path / "out"),
                     "--json", "--no-progress"]) == 0
        report = json.loads(capsys.readouterr().out)
        assert report["complete"] == 3 and report["failed"] == 0
        best = report["best_params"]["controller.torque_nm"]
        assert report["best"] == direct_kpis(path, repr(best))["pointing_error_p95_deg"]
    finally:
        CONTROLLERS.unregister(name)


def test_a_sigterm_inside_a_storage_write_leaves_no_trial_running(tmp_path, capsys):
    """The signal lands inside the database transaction that creates a trial (an SQLAlchemy
    ``after_flush`` hook sends it to this process, before the commit). Raised there, in the
    middle of SQLAlchemy's commit or close, it can leave a connection holding SQLite's write
    lock, so the clean-up's writes fail and the asked trials stay RUNNING (a CI failure of the
    test above). It must be raised only when the write has ended: the hook's own code after the
    signal still runs, the trial is stored, and the study is closed cleanly."""
    import os
    import signal

    import optuna
    from optuna.storages._rdb import models
    from sqlalchemy import event
    from sqlalchemy.orm import Session

    created, sent, went_on = [], [], []

    def kill_in_transaction(session, _context):
        created.extend(o for o in session.new if isinstance(o, models.TrialModel))
        if len(created) == 3 and not sent:  # the first trial of the second batch
            sent.append(True)
            os.kill(os.getpid(), signal.SIGTERM)  # the handler runs here, before the next line
            went_on.append(True)

    event.listen(Session, "after_flush", kill_in_transaction)
    try:
        code = main(["tune", SHIP, *FEASIBLE, "--set", "duration_s=1", "--trials", "6",
                     "--batch", "2", "--workers", "1", "--out", str(tmp_path), "--no-progress"])
    finally:
        event.remove(Session, "after_flush", kill_in_transaction)
    assert sent and code == 143
    assert went_on, "the signal was raised inside the storage write"
    assert "interrupted (SIGTERM)" in capsys.readouterr().err
    study = optuna.load_study(study_name="ship_tracking-pointing_error_p95_deg",
                              storage=f"sqlite:///{tmp_path / 'study.db'}")
    states = [t.state.name for t in study.trials]
    # why a trial failed (a run's error, or the interruption), so a failure here explains itself
    errors = [t.user_attrs.get("error") for t in study.trials]
    assert states.count("COMPLETE") == 2 and "RUNNING" not in states, (states, errors)
