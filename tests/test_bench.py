"""``workbench bench --compare``: machine-normalised figures and the regression gate."""

import json

import numpy as np
import pytest

from workbench.bench import harness as bench
from workbench.commands.main import main


def _report(value, unit="x", calib=0.04, name="closed_loop_realtime_factor"):
    r = bench.Result(name, value, unit)
    bench.normalise(r, {"compiled_s": calib, "python_s": calib})
    return {"results": [bench.asdict(r)]}


def test_normalised_figures_cancel_the_machine_speed():
    """A machine twice as fast runs the calibration in half the time and the benchmark at twice
    the rate (or in half the time): the normalised figures agree."""
    slow, fast = _report(500.0, calib=0.04), _report(1000.0, calib=0.02)
    assert slow["results"][0]["normalised"] == pytest.approx(fast["results"][0]["normalised"])
    slow_t, fast_t = _report(0.8, "s", 0.04), _report(0.4, "s", 0.02)
    assert slow_t["results"][0]["normalised"] == pytest.approx(fast_t["results"][0]["normalised"])
    size = _report(15.0, "MB/min")
    assert size["results"][0]["normalised"] is None  # a size is not a speed


@pytest.mark.parametrize("new,unit,regressed", [
    (700.0, "x", True),  # 30 % fewer real-time factors: slower
    (800.0, "x", False),  # 20 %: within the 25 % allowance
    (1.30, "s", False),  # a time 30 % longer is a speed 23 % lower: within the allowance
    (1.50, "s", True),  # a speed 33 % lower
    (0.5, "s", False),  # faster
])
def test_compare_flags_only_slow_downs_beyond_the_allowance(new, unit, regressed):
    old = _report(1000.0 if unit == "x" else 1.0, unit)
    rows, failed = bench.compare(_report(new, unit), old, 25.0)
    speed = new / 1000.0 if unit == "x" else 1.0 / new
    assert rows[0]["change_pct"] == pytest.approx((speed - 1) * 100)
    assert failed is regressed


def test_cli_compare_exits_1_on_a_regression_and_0_otherwise(tmp_path, monkeypatch, capsys):
    """The real CLI path, with one registered entry of known figures."""
    figures = {"value": 1000.0}

    @bench.entry("_test_entry", "test")
    def _fake(ctx):
        return [bench.Result("fake_rate", figures["value"], "x")]

    monkeypatch.setattr(bench, "calibrate", lambda repeats=7: {"compiled_s": 0.04,
                                                                "python_s": 0.04})
    try:
        old = tmp_path / "old.json"
        assert main(["bench", "--only", "_test_entry", "--json", str(old)]) == 0
        assert json.loads(old.read_text())["results"][0]["normalised"] == pytest.approx(40.0)
        figures["value"] = 500.0  # half as fast on the same machine
        assert main(["bench", "--only", "_test_entry", "--compare", str(old)]) == 1
        out = capsys.readouterr().out
        assert "REGRESSED" in out and "-50.0%" in out
        assert main(["bench", "--only", "_test_entry", "--compare", str(old),
                     "--max-regression", "60"]) == 0
        figures["value"] = 1100.0
        assert main(["bench", "--only", "_test_entry", "--compare", str(old)]) == 0
    finally:
        bench._ENTRIES.pop("_test_entry")


def test_every_entry_registers_in_the_report_order_from_its_area_module():
    entries = bench.entries()
    assert [(name, e.fn.__module__.rsplit(".", 1)[-1]) for name, e in entries.items()] == [
        ("siso_vs_multibody", "plant"), ("batch_axis_steps_per_s", "plant"),
        ("first_call", "plant"), ("startup", "plant"), ("logging_realtime_factor", "logging"),
        ("estimators", "estimators"), ("closed_loop_realtime_factor", "loop"),
        ("closed_loop_cost", "loop"),
        ("memory_1h_logged", "memory"), ("sweep", "sweep")]


def test_compare_with_a_file_that_is_not_a_report_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["bench", "--only", "first_call", "--compare", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "bad.json" in err[0]


def test_the_phase_timings_account_for_the_whole_run_and_change_nothing():
    """The cost breakdown's phases: together they are the run's wall time (measured outside),
    the loop is one of them, and timing a run leaves its results bit for bit unchanged."""
    import time

    from workbench.scenario import load_scenario, shipped
    from workbench.sim import simulate
    from workbench.sim.run import _run_batch

    sc = load_scenario(shipped("ship_tracking"), ["duration_s=4"])
    plain = simulate(sc, None, keep=False).kpis
    timings: dict = {}
    t0 = time.perf_counter()
    timed = _run_batch([sc], [None], keep=False, timings=timings)[0].kpis
    wall = time.perf_counter() - t0
    assert timed == plain
    assert set(timings) == {"build", "vehicle", "prepare", "loop", "record", "kpis"}
    assert all(v >= 0 for v in timings.values())
    assert abs(sum(timings.values()) - wall) <= 0.05 * wall


def test_stage_costs_name_every_stage_of_the_run():
    from workbench.bench.loop import stage_costs
    from workbench.scenario import load_scenario, shipped
    from workbench.sim.build import build_stages

    sc = load_scenario(shipped("ship_tracking"), ["duration_s=12"])
    costs = stage_costs(sc, repeats=1)
    assert list(costs) == [st.name for st in build_stages(sc)[3]]
    assert all(np.isfinite(v) and v >= 0 for v in costs.values())


def test_bench_list_names_every_entry_without_running_any(capsys):
    assert main(["bench", "--list"]) == 0
    out = capsys.readouterr().out
    for name in bench.entries():
        assert name in out
    assert "closed_loop_cost" in out and "benchmark" not in out  # no report table
