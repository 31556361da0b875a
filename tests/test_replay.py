"""Replay: our own logs bit for bit, CSV and ROS 2 IMU imports round trip, one-line errors."""

import gzip
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from ros2_imu import IMU_MSGDEF

from workbench.commands.main import main
from workbench.errors import WorkbenchError
from workbench.io.log import read_log
from workbench.scenario import scenario_from_dict
from workbench.sim import simulate
from workbench.studies.replay import load_imu, replay_run_log

SENSORS = {"gyro": {"type": "gyro", "mount": "dish", "rate_hz": 500, "arw_deg_per_sqrt_h": 0.1,
                    "bias_deg_per_h": [30, -20, 10], "bias_instability_deg_per_h": 5},
           "base": {"type": "gyro", "mount": "base", "rate_hz": 500, "arw_deg_per_sqrt_h": 0.1},
           "encoder": {"type": "encoder", "rate_hz": 500}}


def run_with(estimator, tmp_path):
    data = {"duration_s": 3.0, "seed": 5,
            "antenna": {"inertia_kg_m2": [0.9, 0.45, 0.25], "damping_nms": [0.05] * 3,
                        "coulomb_nm": [0.4, 0.3, 0.25]},
            "input": {"kind": "harmonic", "amplitude_nm": [1.0, 0.6, 0.5], "frequency_hz": 0.5},
            "vehicle": {"profile": "ship", "roll_amp_deg": 5, "pitch_amp_deg": 3},
            "sensors": SENSORS,
            "estimator": {"type": estimator, "rate_hz": 250, "base_gyro": "base"}}
    log = tmp_path / f"{estimator}.mcap"
    simulate(scenario_from_dict(data, "replay-test"), log)
    return log


@pytest.mark.parametrize("estimator", ["kalman", "complementary"])
def test_replay_of_our_log_reproduces_the_live_estimates_bit_for_bit(tmp_path, estimator):
    log = run_with(estimator, tmp_path)
    live = read_log(log).topics["/estimator"]
    names = [k for k in live if k.startswith("estimator_")]
    report = replay_run_log(log, [estimator])
    assert np.array_equal(report[estimator]["estimates"],
                          np.column_stack([live[k] for k in names]))
    assert report[estimator]["samples"] == len(live["time_ns"])


def test_replay_another_estimator_on_the_same_samples(tmp_path, capsys):
    log = run_with("kalman", tmp_path)
    assert main(["replay", str(log), "--estimator", "complementary", "--estimator", "kalman",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)["estimators"]
    for name in ("complementary", "kalman"):
        assert report[name]["angle_rmse_azimuth_deg"] < 0.05  # encoder LSB is 0.0055°
        assert report[name]["samples"] == 3000


def synthetic_imu(n=400, rate=200.0):
    rng = np.random.default_rng(3)
    t = np.arange(n) / rate
    gyro = rng.normal(0, 0.1, (n, 3))
    accel = rng.normal(0, 0.1, (n, 3)) + [0, 0, 9.81]
    ang = 0.3 * np.sin(t)
    q = np.column_stack([np.cos(ang / 2), np.sin(ang / 2), np.zeros(n), np.zeros(n)])
    q[:20] = np.nan  # reference lost at the start
    return t, gyro, accel, q


def test_csv_import_round_trips(tmp_path):
    t, gyro, accel, q = synthetic_imu()
    path = tmp_path / "imu.csv.gz"
    header = "t,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,valid\n"
    rows = "".join(",".join(repr(float(v)) for v in row) + "\n"
                   for row in np.column_stack([t, gyro, accel, q, np.ones(len(t))]))
    with gzip.open(path, "wt") as fh:
        fh.write(header + rows)
    rec = load_imu(path)
    np.testing.assert_array_equal(rec.t, t)
    np.testing.assert_array_equal(rec.gyro, gyro)
    np.testing.assert_array_equal(rec.accel, accel)
    np.testing.assert_array_equal(rec.q_ref, q)
    assert rec.valid.all()


def test_ros2_bag_import_round_trips(tmp_path):
    from mcap_ros2.writer import Writer

    t, gyro, accel, q = synthetic_imu()
    t = t + 1000.0  # a wall-clock-like stamp
    path = tmp_path / "imu.mcap"
    with open(path, "wb") as fh:
        writer = Writer(fh)
        schema = writer.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        for k in range(len(t)):
            sec = int(t[k])
            msg = {"header": {"stamp": {"sec": sec, "nanosec": int(round((t[k] - sec) * 1e9))},
                              "frame_id": "imu"},
                   "orientation": {"w": q[k, 0], "x": q[k, 1], "y": q[k, 2], "z": q[k, 3]},
                   "orientation_covariance": [0.0] * 9,
                   "angular_velocity": dict(zip("xyz", gyro[k], strict=True)),
                   "angular_velocity_covariance": [0.0] * 9,
                   "linear_acceleration": dict(zip("xyz", accel[k], strict=True)),
                   "linear_acceleration_covariance": [0.0] * 9}
            writer.write_message("/imu", schema, msg, log_time=int(t[k] * 1e9))
        writer.finish()
    rec = load_imu(path)
    np.testing.assert_allclose(rec.t, t, atol=1e-9)
    np.testing.assert_array_equal(rec.gyro, gyro)
    np.testing.assert_array_equal(rec.accel, accel)
    np.testing.assert_array_equal(rec.q_ref, q)


@pytest.mark.parametrize("body, fragment", [
    ("t,gx,gy,gz,ax,ay\n0,0,0,0,0,0\n", "missing column 'az'"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.02,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n",
     "line 4, column 't'"),
    ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,nan,0,0,0,0,9.8\n", "line 3, column 'gx'"),
    ("", "empty file"),
])
def test_malformed_csv_is_one_error_line(tmp_path, capsys, body, fragment):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    assert main(["replay", str(path), "--estimator", "mahony"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and fragment in err[0], err


def test_a_log_without_sensors_is_refused(tmp_path):
    log = tmp_path / "bare.mcap"
    simulate(scenario_from_dict({"duration_s": 0.5}), log)
    with pytest.raises(WorkbenchError, match="no sensor samples"):
        replay_run_log(log, ["kalman"])


def test_the_real_recording_replays(capsys):
    data = Path(__file__).resolve().parent / "data" / "imu-slow-rotation-with-breaks.csv.gz"
    assert main(["replay", str(data), "--estimator", "attitude-ekf", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)["estimators"]["attitude-ekf"]
    assert fig["inclination_rmse_deg"] < 0.55  # better than Madgwick's published figure
    assert fig["recorded_samples"] == 59212 and 20000 < fig["samples"] < 59212  # `valid` ones


def test_compare_estimators_feeds_every_estimator_the_same_samples(tmp_path, capsys):
    root = Path(__file__).resolve().parents[1]
    png = tmp_path / "cmp.png"
    assert main(["compare-estimators", str(root / "scenarios" / "estimator_bench.toml"),
                 "--estimator", "kalman", "--estimator", "complementary", "--estimator", "kalman",
                 "--seeds", "2", "--set", "duration_s=2", "--plot", str(png), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    est = out["estimators"]
    assert set(est) == {"kalman", "complementary"} and out["seeds"] == 2 and png.exists()
    assert est["kalman"]["samples"]["mean"] == 2000
    assert est["kalman"]["angle_rmse_azimuth_deg"]["std"] > 0  # seeds differ


def _turning_imu(path, rate=200.0, n=2000, w=0.2, reference=True):
    """A level sensor turning about the vertical at ``w`` rad/s: yaw = w·t, roll = pitch = 0."""
    t = np.arange(n) / rate
    cols = {"t": t, "gx": 0 * t, "gy": 0 * t, "gz": w + 0 * t, "ax": 0 * t, "ay": 0 * t,
            "az": 9.81 + 0 * t}
    if reference:
        cols.update(qw=np.cos(w * t / 2), qx=0 * t, qy=0 * t, qz=np.sin(w * t / 2))
    pd.DataFrame(cols).to_csv(path, index=False)
    return t, w


def test_replay_exports_and_plots_the_estimated_attitude(tmp_path, capsys):
    from workbench.models.angles import wrap_angle

    rec = tmp_path / "turn.csv"
    t, w = _turning_imu(rec)
    out, png = tmp_path / "att.csv", tmp_path / "att.png"
    assert main(["replay", str(rec), "--estimator", "mahony", "--estimator", "tilt-complementary",
                 "--export", str(out), "--plot", str(png)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    df = pd.read_csv(out)
    np.testing.assert_allclose(df["t"], t)
    yaw = np.degrees(wrap_angle(w * t))  # the closed form
    np.testing.assert_allclose(df["reference_yaw_deg"], yaw, atol=1e-6)
    np.testing.assert_allclose(df["reference_roll_deg"], 0, atol=1e-6)
    for name in ("mahony", "tilt-complementary"):  # the yaw integrated, level all along
        dyaw = np.degrees(wrap_angle(np.radians(df[f"{name}_yaw_deg"] - yaw)))
        assert np.max(np.abs(dyaw)) < 0.5, name
        assert np.max(np.abs(df[f"{name}_roll_deg"])) < 0.1
        q = df[[f"{name}_q{c}" for c in "wxyz"]].to_numpy()
        np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    assert png.read_bytes()[:4] == b"\x89PNG"
    # without a reference there is nothing to score, but the estimates are still shown
    bare = tmp_path / "bare.csv"
    _turning_imu(bare, reference=False)
    out2 = tmp_path / "bare.parquet"
    assert main(["replay", str(bare), "--estimator", "mahony", "--export", str(out2)]) == 0
    assert "no reference orientation" in capsys.readouterr().out
    assert list(pd.read_parquet(out2).columns) == ["t", "mahony_qw", "mahony_qx", "mahony_qy",
                                                   "mahony_qz", "mahony_roll_deg",
                                                   "mahony_pitch_deg", "mahony_yaw_deg"]
    assert main(["replay", str(bare), "--estimator", "mahony", "--export", str(out2)]) == 2
    assert main(["replay", str(bare), "--estimator", "mahony", "--export",
                 str(tmp_path / "x.txt")]) == 2
    assert "write .csv, .csv.gz, .parquet" in capsys.readouterr().err


def test_run_exports_every_signal(tmp_path, capsys):
    from workbench.scenario import load_scenario, shipped
    from workbench.sim import simulate

    out = tmp_path / "run.parquet"
    assert main(["run", str(shipped("ship_tracking")), "--duration", "2", "--no-log",
                 "--export", str(out)]) == 0
    df = pd.read_parquet(out)
    ref = simulate(load_scenario(shipped("ship_tracking"), ["duration_s=2"]), None)
    assert len(df) == ref.t.size == 2000  # 1 kHz, the state at each step's start
    np.testing.assert_array_equal(df["q.azimuth"], ref.q[:, 0])
    np.testing.assert_array_equal(df["transmit"], ref.transmit)
    assert np.all(np.diff(df["t"]) == pytest.approx(1e-3))
