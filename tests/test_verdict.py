"""The verdict of a run (#15): acquisition, requirements, 47 CFR 25.222, warnings; `run`'s
headline table, `--all`, `--strict`; sweeps and matrices leave out seeds that never acquired."""

import json
from pathlib import Path

import pytest

from workbench.commands.main import main
from workbench.io.tables import format_verdict
from workbench.scenario import load_scenario, shipped
from workbench.scoring.verdict import headline, never_acquired, verdict
from workbench.studies import matrix
from workbench.studies.sweep.run import SweepResult
from workbench.studies.sweep.summary import format_summary, summarise

SHIP = str(shipped("ship_tracking"))
GOOD = {"acquisition_time_s": 4.7, "pointing_error_rms_deg": 0.02, "pointing_error_p95_deg": 0.03,
        "pointing_error_max_deg": 0.04, "time_within_0_2deg_fraction": 1.0, "tx_fraction": 0.8,
        "cfr25222_pass": True, "saturation_azimuth_fraction": 0.01}


def _cfg(*sets):
    return load_scenario(SHIP, list(sets)).config


def test_a_run_within_every_requirement_passes():
    v = verdict(_cfg(), GOOD)
    assert v.passed and v.acquired and not v.warnings
    # ship_tracking asks rms <= 0.1, p95 <= 0.2 and 25.222
    assert {r.key: (r.limit, r.passed) for r in v.requirements} == {
        "pointing_error_rms_deg": (0.1, True), "pointing_error_p95_deg": (0.2, True),
        "cfr25222_pass": (1.0, True)}


@pytest.mark.parametrize("change,why", [
    ({"acquisition_time_s": None}, "never confirmed"),
    ({"pointing_error_p95_deg": 0.21}, "pointing_error_p95_deg"),
    ({"cfr25222_pass": False}, "violated"),
    ({"pointing_error_rms_deg": float("nan")}, "pointing_error_rms_deg"),
])
def test_each_failure_fails_the_verdict_and_is_named(change, why):
    v = verdict(_cfg(), {**GOOD, **change})
    assert not v.passed
    failed = [line for line in format_verdict(v)[1:] if line.endswith("FAIL")]
    assert len(failed) == 1 and why in failed[0]


def test_saturation_warns_without_failing_and_silence_is_said():
    v = verdict(_cfg(), {**GOOD, "saturation_azimuth_fraction": 0.5, "tx_fraction": 0.0})
    assert v.passed
    assert v.warnings == ["azimuth at its torque limit 50 % of the run"]
    assert any("never transmitted" in line for line in format_verdict(v))


def test_an_open_loop_is_judged_on_its_requirements_only():
    cfg = load_scenario(str(shipped("paper_validation"))).config
    v = verdict(cfg, {"acquisition_time_s": None, "pointing_error_rms_deg": 80.0,
                      "cfr25222_pass": True, "torque_rms_azimuth_nm": 7.8})
    assert v.passed and v.acquired
    assert list(headline({"pointing_error_rms_deg": 80.0, "torque_rms_azimuth_nm": 7.8}, cfg)) \
        == ["torque_rms_azimuth_nm"]


def test_run_prints_the_headline_and_the_verdict_and_strict_fails_a_unit_mistake(capsys):
    # inertia typed in g·m² as kg·m²: the antenna never points (issue #15)
    assert main(["run", SHIP, "--duration", "8", "--no-log", "--strict",
                 "--set", "antenna.inertia_kg_m2=[900,450,250]"]) == 1
    out = capsys.readouterr().out
    assert "verdict: FAIL" in out and "never confirmed" in out
    assert "warning: azimuth at its torque limit" in out
    assert "estimator_angle_rmse_azimuth_deg" not in out  # not a headline KPI
    assert main(["run", SHIP, "--duration", "8", "--no-log", "--all"]) == 0
    out = capsys.readouterr().out
    assert "verdict: PASS" in out and "estimator_angle_rmse_azimuth_deg" in out
    assert main(["run", SHIP, "--duration", "8", "--no-log", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["verdict"]["passed"] is True
    assert data["verdict"]["acquisition_time_s"] == data["acquisition_time_s"]


def test_never_acquired_needs_tracking_figures():
    assert never_acquired({"acquisition_time_s": None, "pointing_error_rms_deg": 21.9})
    assert never_acquired({"acquisition_time_s": "", "pointing_error_rms_deg": "21.9"})  # CSV
    assert not never_acquired({"acquisition_time_s": 3.0, "pointing_error_rms_deg": 0.5})
    assert not never_acquired({"acquisition_time_s": None})


def test_a_sweep_ranks_points_on_the_seeds_that_acquired():
    rows = {(0, 0): {"status": "ok", "a": "1", "acquisition_time_s": "3",
                     "pointing_error_rms_deg": "0.4"},
            (0, 1): {"status": "ok", "a": "1", "acquisition_time_s": "",
                     "pointing_error_rms_deg": "51.0"},
            (0, 2): {"status": "ok", "a": "1", "acquisition_time_s": "4",
                     "pointing_error_rms_deg": "0.6"},
            (1, 0): {"status": "ok", "a": "2", "acquisition_time_s": "",
                     "pointing_error_rms_deg": "80"},
            (2, 0): {"status": "ok", "a": "3", "acquisition_time_s": "5",
                     "pointing_error_rms_deg": "0.45"}}
    res = SweepResult(Path("x.csv"), ["a"], rows, closed_loop=True)
    best = summarise(res, "pointing_error_rms_deg")
    assert [e["point"] for e in best] == [2, 0, 1]  # 0.45, mean(0.4, 0.6) = 0.5, never
    assert best[1]["pointing_error_rms_deg"] == pytest.approx(0.5)
    assert best[1]["never_acquired"] == 1 and best[2]["pointing_error_rms_deg"] is None
    text = format_summary(best, ["a"], "pointing_error_rms_deg")
    assert "(1/3 seeds never acquired)" in text and "never acquired" in text.splitlines()[-1]
    # an open-loop sweep has nothing to acquire: every seed counts
    res.closed_loop = False
    assert summarise(res, "pointing_error_rms_deg")[0]["point"] == 2
    assert [e["point"] for e in summarise(res, "pointing_error_rms_deg")][-1] == 1


def test_a_matrix_leaves_seeds_that_never_acquired_out_of_the_tracking_kpis():
    runs = [{"acquisition_time_s": 3.0, "pointing_error_rms_deg": 0.4, "tx_fraction": 0.9},
            {"acquisition_time_s": None, "pointing_error_rms_deg": 51.0, "tx_fraction": 0.0}]
    (entry,) = matrix.summarise({("kalman", "cascade"): runs}, {(None, "kalman", "cascade")})
    assert entry["never_acquired"] == 1
    assert entry["kpis"]["pointing_error_rms_deg"] == {"mean": 0.4, "std": 0.0, "n": 1}
    assert entry["kpis"]["tx_fraction"]["mean"] == pytest.approx(0.45)  # not a tracking KPI
    assert "never acquired" in matrix.format_table([entry], 2)
    # a combination that does not point (no tracker or no controller) acquires nothing
    (entry,) = matrix.summarise({("kalman", "none"): runs})
    assert entry["never_acquired"] == 0 and entry["kpis"]["pointing_error_rms_deg"]["n"] == 2
    combos = matrix.scenarios(SHIP, ["kalman"], ["cascade", "none"])
    assert matrix.closed_loop_keys(combos) == {(None, "kalman", "cascade")}


def test_run_plot_writes_the_figure_and_never_overwrites_without_force(tmp_path, capsys):
    png = tmp_path / "run.png"
    assert main(["run", SHIP, "--duration", "6", "--no-log", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"wrote {png}" in capsys.readouterr().out
    png.write_bytes(b"keep me")
    assert main(["run", SHIP, "--duration", "6", "--no-log", "--plot", str(png)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {png}: already exists (--force replaces it)\n"
    assert png.read_bytes() == b"keep me"
    assert main(["run", SHIP, "--duration", "6", "--no-log", "--plot", str(png), "--force"]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"
