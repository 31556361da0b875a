"""``workbench replay`` over several recordings or a folder, with the third-party references.

Short slices of the shipped BROAD trial 05 (CC BY 4.0, tests/data/README.md), so it stays quick;
the figures are checked against the metric computed independently here (scipy rotations on the
recording's reference), and the references against their packages called directly.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from workbench.commands.main import main
from workbench.io.imu import read_imu_csv

REAL = Path(__file__).parent / "data" / "imu-slow-rotation-with-breaks.csv.gz"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Two slices of trial 05 (rest, then motion), as CSV files in a folder."""
    rec = read_imu_csv(REAL)
    root = tmp_path_factory.mktemp("bench")
    cols = ["t", "gx", "gy", "gz", "ax", "ay", "az", "qw", "qx", "qy", "qz", "valid"]
    for name, (a, b) in {"a_first": (0, 9000), "b_second": (9000, 16000)}.items():
        data = np.column_stack([rec.t[a:b], rec.gyro[a:b], rec.accel[a:b], rec.q_ref[a:b],
                                rec.valid[a:b].astype(float) if a else
                                np.r_[np.zeros(3000), np.ones(b - 3000)]])
        header = ",".join(cols)
        np.savetxt(root / f"{name}.csv", data, delimiter=",", header=header, comments="",
                   fmt="%.10g")
    (root / "notes.txt").write_text("not a recording")
    return root


def _inclination_rmse(q, rec):
    ok = np.all(np.isfinite(rec.q_ref), axis=1) & rec.valid
    e = Rotation.from_quat(q[ok], scalar_first=True) * \
        Rotation.from_quat(rec.q_ref[ok], scalar_first=True).inv()
    qe = e.as_quat(scalar_first=True)
    inc = 2 * np.arccos(np.clip(np.sqrt(qe[:, 0] ** 2 + qe[:, 3] ** 2), 0, 1))
    return float(np.degrees(np.sqrt(np.mean(inc ** 2))))


def test_folder_benchmark_json_table_and_plot(folder, tmp_path, capsys):
    from vqf import VQF

    plot = tmp_path / "bench.png"
    assert main(["replay", str(folder), "--estimator", "attitude-ekf", "--estimator", "vqf",
                 "--json", "--plot", str(plot)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert list(report["trials"]) == ["a_first", "b_second"]  # sorted, notes.txt ignored
    assert plot.stat().st_size > 10_000
    assert "vqf" in report["references"] and "attitude-ekf" not in report["references"]
    for trial, tr in report["trials"].items():
        rec = read_imu_csv(folder / f"{trial}.csv")
        # VQF through the tool = VQF called directly, scored by the independent metric here
        q = VQF(float(np.median(np.diff(rec.t)))).updateBatch(
            np.ascontiguousarray(rec.gyro), np.ascontiguousarray(rec.accel))["quat6D"]
        assert tr["estimators"]["vqf"]["inclination_rmse_deg"] == pytest.approx(
            _inclination_rmse(q, rec), rel=1e-9)
        figs = {e: f["inclination_rmse_deg"] for e, f in tr["estimators"].items()}
        assert tr["winner"] == min(figs, key=figs.get)
        assert tr["estimators"]["attitude-ekf"]["heading_drift_rmse_deg"] <= \
            tr["estimators"]["attitude-ekf"]["heading_rmse_deg"] + 1e-9
    for e in ("attitude-ekf", "vqf"):
        assert report["mean"][e]["inclination_rmse_deg"] == pytest.approx(np.mean(
            [tr["estimators"][e]["inclination_rmse_deg"] for tr in report["trials"].values()]))
    assert sum(report["wins"].values()) == 2
    # the table: one row per trial, the means, the reference marked and explained
    assert main(["replay", str(folder / "a_first.csv"), str(folder / "b_second.csv"),
                 "--estimator", "mahony", "--estimator", "vqf", "--plot", str(plot),
                 "--force"]) == 0
    out = capsys.readouterr().out
    assert "a_first" in out and "b_second" in out and "mean" in out and "vqf†" in out
    assert "third-party reference, outside the compiled loop" in out


def test_benchmark_refuses_to_overwrite_and_bad_inputs(folder, tmp_path, capsys):
    plot = tmp_path / "exists.png"
    plot.write_bytes(b"x")
    cases = [
        (["replay", str(folder), "--estimator", "vqf", "--plot", str(plot)], "already exists"),
        (["replay", str(tmp_path), "--estimator", "vqf"], "no IMU recordings"),
        (["replay", str(folder), str(tmp_path / "nope.csv"), "--estimator", "vqf"],
         "no such file"),
        (["replay", str(folder), "--estimator", "kalmann"], "'kalmann'"),
        (["replay", str(folder), "--estimator", "vqf", "--export", str(tmp_path / "x.csv")],
         "--export"),
    ]
    for argv, what in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error:") and what in err[0], err
    assert plot.read_bytes() == b"x"


def test_single_file_replay_runs_the_references(capsys):
    from ahrs.filters import Madgwick

    assert main(["replay", str(REAL), "--estimator", "madgwick", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)["estimators"]["madgwick"]
    rec = read_imu_csv(REAL)
    q = Madgwick(gyr=rec.gyro, acc=rec.accel, frequency=1 / float(np.median(np.diff(rec.t))),
                 gain=0.033).Q
    assert fig["inclination_rmse_deg"] == pytest.approx(_inclination_rmse(q, rec), rel=1e-9)
    assert fig["inclination_rmse_deg"] == pytest.approx(0.549, abs=0.0015)  # published


def test_compare_estimators_runs_a_reference_beside_the_loop(tmp_path, capsys):
    """``--reference vqf`` on a scenario's base IMU: the same samples as the loop's estimators
    (the IMU at the reference point, so no lever-arm acceleration), VQF called on them directly
    gives the same attitudes, scored the same way."""
    root = Path(__file__).resolve().parents[1]
    assert main(["compare-estimators", str(root / "scenarios" / "mast_imu.toml"),
                 "--set", "duration_s=8", "--set", "sensors.imu_accel.lever_arm_m=[0.0,0.0,0.0]",
                 "--estimator", "ekf", "--reference", "vqf", "--json",
                 "--plot", str(tmp_path / "c.png")]) == 0
    figs = json.loads(capsys.readouterr().out)["estimators"]
    assert set(figs) == {"ekf", "vqf"}
    assert figs["vqf"]["inclination_rmse_deg"]["mean"] < 1.0  # a ship's roll, IMU at the pivot
    assert figs["vqf"]["samples"]["mean"] > 0
    assert main(["compare-estimators", str(root / "scenarios" / "mast_imu.toml"),
                 "--reference", "vqff"]) == 2
    assert "'vqff'" in capsys.readouterr().err
