"""The Python API gives what the command line gives: the same KPIs, the same matrix and
compare-estimators figures, the signals as a DataFrame with units, python-control objects from
the design report, and in-process components in a run and a matrix."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import workbench as wb
from workbench.commands.main import main
from workbench.errors import WorkbenchError

ROOT = Path(__file__).resolve().parents[1]
SHIP = ROOT / "scenarios" / "ship_tracking.toml"
BENCH = ROOT / "scenarios" / "estimator_bench.toml"


def _cli_json(capsys, *args):
    capsys.readouterr()
    assert main(list(args)) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_gives_the_kpis_of_workbench_run(capsys):
    r = wb.simulate(wb.load(SHIP, ["vehicle.roll_amp_deg=10"], duration=3, seed=4), keep=False)
    cli = _cli_json(capsys, "run", str(SHIP), "--set", "vehicle.roll_amp_deg=10", "--duration",
                    "3", "--seed", "4", "--no-log", "--json")
    cli.pop("log")
    from workbench.scoring.verdict import verdict

    cfg = wb.load(SHIP, ["vehicle.roll_amp_deg=10"], duration=3, seed=4).config
    assert cli.pop("verdict") == verdict(cfg, r.kpis).to_json()
    assert r.kpis == cli


def test_the_frame_holds_every_signal_with_units():
    r = wb.simulate(SHIP, sets=["duration_s=1"])
    df = r.to_frame()
    assert len(df) == len(r.t) and df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), r.t)
    np.testing.assert_array_equal(df["q.elevation"].to_numpy(), r.q[:, 2])
    np.testing.assert_array_equal(df["sensors.gyro.y"].to_numpy(), r.signals["sensors.gyro"][:, 1])
    np.testing.assert_array_equal(df["pointing_error"].to_numpy(), r.pointing_error)
    units = df.attrs["units"]
    assert units["q.elevation"] == "rad" and units["sensors.gyro.y"] == "rad/s"
    assert units["tau.azimuth"] == "N·m" and units["vehicle_accel.z"] == "m/s²"
    assert "transmit" in df and set(np.unique(df["transmit"])) <= {0.0, 1.0}
    with pytest.raises(ValueError, match="keep=True"):
        wb.simulate(SHIP, sets=["duration_s=0.1"], keep=False).to_frame()


def test_the_plot_is_written(tmp_path):
    r = wb.simulate(SHIP, sets=["duration_s=6"])
    r.plot(tmp_path / "run.png")
    assert (tmp_path / "run.png").stat().st_size > 20_000


def test_matrix_and_compare_estimators_give_the_cli_figures(capsys, tmp_path):
    rows = wb.matrix(BENCH, ["kalman", "complementary"], seeds=2, sets=["duration_s=2"])
    cli = _cli_json(capsys, "matrix", str(BENCH), "--estimator", "kalman,complementary",
                    "--seeds", "2", "--set", "duration_s=2", "--json", "--plot",
                    str(tmp_path / "m.png"))
    assert json.loads(json.dumps(rows)) == cli["combinations"]
    figs = wb.compare_estimators(BENCH, ["kalman", "complementary"], sets=["duration_s=2"])
    cli = _cli_json(capsys, "compare-estimators", str(BENCH), "--estimator", "kalman",
                    "--estimator", "complementary", "--set", "duration_s=2", "--json", "--plot",
                    str(tmp_path / "c.png"))
    for name in ("kalman", "complementary"):
        for key in ("angle_rmse_azimuth_deg", "rate_bias_elevation_deg_s", "samples"):
            assert figs[name][key] == cli["estimators"][name][key]


def test_a_component_registered_in_process_runs_in_a_run_and_a_matrix():
    """The midpoint estimator of docs/components.md, registered from Python (no file loaded):
    its error is the encoder's quantisation, one count/√12 RMS (kalman, which fuses the gyro, does
    better)."""
    from workbench.components import ESTIMATORS

    source = (ROOT / "docs" / "examples" / "midpoint.py").read_text()
    namespace = {"__name__": "a_notebook_cell"}
    cell = source.replace("@ESTIMATORS.register(", "@wb.register(\"estimator\", ").replace(
        "cache=True", "cache=False")  # a cell has no file to cache next to
    exec(compile(cell, "<cell>", "exec"), {**namespace, "wb": wb})
    try:
        assert "midpoint" in ESTIMATORS.names()
        r = wb.simulate(BENCH, sets=["estimator.type=midpoint", "duration_s=3"], keep=False)
        count = 2 * math.pi / 65536
        assert math.radians(r.kpis["estimator_angle_rmse_azimuth_deg"]) == pytest.approx(
            count / math.sqrt(12), rel=0.05)
        rows = wb.matrix(BENCH, ["kalman", "midpoint"], sets=["duration_s=3"])
        rmse = {row["estimator"]: row["kpis"]["estimator_angle_rmse_azimuth_deg"]["mean"]
                for row in rows}
        assert rmse["kalman"] < 0.7 * rmse["midpoint"]  # it reads the middle too, with the gyro
    finally:
        ESTIMATORS.unregister("midpoint")
    with pytest.raises(WorkbenchError, match="unknown estimator 'midpoint'"):
        wb.simulate(BENCH, sets=["estimator.type=midpoint", "duration_s=0.1"])


def test_design_returns_python_control_objects():
    """The loops of the report are python-control systems: margins computed on them by
    python-control equal the report's own figures."""
    import control as ct

    report = wb.design(SHIP)
    assert report["controller"] == "cascade" and set(report["axes"]) == set(wb.AXES)
    rate, position = report["axes"]["azimuth"]["reports"]
    for loop in (rate, position):
        assert isinstance(loop.loop, (ct.TransferFunction, ct.StateSpace))
        assert loop.loop.dt == pytest.approx(1e-3)
        gm, pm, wcg, wcp = ct.margin(loop.loop)
        assert pm == pytest.approx(loop.phase_margin_deg, abs=0.5)
        assert wcp / (2 * math.pi) == pytest.approx(loop.crossover_hz, rel=0.02)
    step = ct.step_response(position.closed, T=np.arange(0, 0.5, 1e-3))
    assert step.outputs[-1] == pytest.approx(1.0, abs=0.02)  # the position loop settles on r


@pytest.mark.slow
def test_a_sweep_from_python_is_the_cli_sweep(tmp_path, capsys):
    """The same grid through wb.sweep and `workbench sweep`: the same table, run for run."""
    import csv

    grid = ["controller.design.position_crossover_hz=6,8"]
    res = wb.sweep(SHIP, grid=grid, seeds=2, sets=["duration_s=1"], workers=1,
                   out=tmp_path / "api")
    assert res.evaluated == 4 and res.failed == 0
    capsys.readouterr()
    assert main(["sweep", str(SHIP), "--grid", grid[0], "--seeds", "2", "--set", "duration_s=1",
                 "--workers", "1", "--out", str(tmp_path / "cli"), "--no-progress"]) == 0

    def table(folder):
        with open(folder / "results.csv") as fh:
            return sorted(tuple(sorted(r.items())) for r in csv.DictReader(fh))

    assert table(tmp_path / "api") == table(tmp_path / "cli")
    assert len(res.rows) == 4
