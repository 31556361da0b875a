"""``workbench replay``: re-run estimators on logged sensor data and score them.

Inputs (``--format`` forces one; by default the file is sniffed):

``csv``
    an IMU recording made elsewhere, ``t,gx,gy,gz,ax,ay,az[,qw,qx,qy,qz][,valid]``, plain or gzipped
    (:mod:`workbench.imu`);
``ros2``
    a ROS 2 MCAP bag with ``sensor_msgs/msg/Imu`` messages (gyro, accelerometer and, when its
    covariance does not mark it unknown, the orientation as reference);
``workbench``
    one of our own run logs: the estimator configured in it (or another) is re-run on the logged
    sensor samples and scored against the logged truth.

Attitude estimators are scored with the orientation error metrics of public IMU benchmarks
(:func:`workbench.scoring.orientation.orientation_errors`): inclination, heading and total RMSE in degrees
over the marked samples with a finite reference.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.components import bus as B
from workbench.errors import UnusedSignalWarning, WorkbenchError, read_user_file

FORMATS = ("csv", "ros2", "workbench")


def sniff_format(path: Path, recover: bool = False) -> str:
    """``csv``, ``ros2`` or ``workbench`` from the file's first bytes and, for MCAP, its schemas.

    A damaged MCAP file is a :class:`~workbench.io.log.scan.DamagedLog` error, unless ``recover``
    (then the schemas come from the records before the damage)."""
    from workbench.io.log.scan import MAGIC

    head = read_user_file(path, "log", len(MAGIC))
    if head[:1] == MAGIC[:1] and MAGIC.startswith(head):
        from workbench.io.log.reader import schema_names

        if "sensor_msgs/msg/Imu" in schema_names(path, recover=recover):
            return "ros2"
        return "workbench"
    if Path(path).suffix.lower() == ".mcap":  # named like a log but not one: say that
        from workbench.io.log.scan import check

        check(path)
    return "csv"


def _ros2_messages(path: Path, recover: bool):
    """``(schema name, topic, log time, decoded message)`` of a ROS 2 bag, and the recovery
    (None unless ``recover`` read a damaged bag up to its damage)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from workbench.io.log.reader import _recovery
    from workbench.io.log.scan import DamagedLog, check, scan

    try:
        check(path)
    except DamagedLog as exc:
        if not recover:
            raise
        found = scan(path)
        factory, out = DecoderFactory(), []
        for cid, (times, datas) in found.messages.items():
            channel = found.channels[cid]
            schema = found.schemas.get(channel.schema_id)
            if schema is None or schema.name != "sensor_msgs/msg/Imu":
                continue
            decode = factory.decoder_for(channel.message_encoding, schema)
            if decode is None:
                continue
            out += [(schema.name, channel.topic, t, decode(d)) for t, d in zip(times, datas, strict=True)]
        return out, _recovery(found, exc)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        return [(schema.name, channel.topic, message.log_time, msg)
                for schema, channel, message, msg in reader.iter_decoded_messages()
                if schema is not None and schema.name == "sensor_msgs/msg/Imu"], None


def read_ros2_imu(path: Path, topic: str | None = None, *, recover: bool = False):
    """The ``sensor_msgs/msg/Imu`` messages of a ROS 2 bag as an :class:`~workbench.io.imu.ImuRecord`.

    ``recover``: from a damaged bag, the messages before the damage (the record's ``recovery``
    says how many and where)."""
    from workbench.io.imu import ImuRecord
    from workbench.io.log.scan import DamagedLog

    rows = []
    try:
        messages, recovery = _ros2_messages(path, recover)
        for _, channel_topic, log_time, msg in messages:
            if topic and channel_topic != topic:
                continue
            stamp = msg.header.stamp
            t = stamp.sec + stamp.nanosec * 1e-9 if (stamp.sec or stamp.nanosec) \
                else log_time * 1e-9
            o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
            known = len(msg.orientation_covariance) == 0 or msg.orientation_covariance[0] >= 0
            q = (o.w, o.x, o.y, o.z) if known else (np.nan,) * 4
            rows.append((t, w.x, w.y, w.z, a.x, a.y, a.z, *q))
    except (WorkbenchError, DamagedLog):
        raise
    except Exception as exc:  # noqa: BLE001 - a damaged bag
        raise WorkbenchError(f"{path}: cannot decode the ROS 2 bag ({type(exc).__name__}: "
                             f"{exc})") from None
    if not rows:
        raise WorkbenchError(f"{path}: no sensor_msgs/msg/Imu messages"
                             + (f" on topic {topic!r}" if topic else ""))
    data = np.array(rows, dtype=float)
    data = data[np.argsort(data[:, 0], kind="stable")]
    if np.any(np.diff(data[:, 0]) <= 0):
        raise WorkbenchError(f"{path}: IMU timestamps are not strictly increasing")
    if not np.all(np.isfinite(data[:, :7])):
        raise WorkbenchError(f"{path}: non-finite gyro or accelerometer samples")
    q_ref = data[:, 7:11]
    has_ref = np.any(np.isfinite(q_ref[:, 0]))
    return ImuRecord(data[:, 0], data[:, 1:4], data[:, 4:7], q_ref if has_ref else None, None,
                     recovery)


def load_imu(path, fmt: str | None = None, *, recover: bool = False):
    """An IMU recording from a CSV file or a ROS 2 bag (``recover``: the intact part of a
    damaged one, see :func:`read_ros2_imu` and :func:`workbench.io.imu.read_imu_csv`)."""
    from workbench.io.imu import read_imu_csv

    path = Path(path)
    fmt = fmt or sniff_format(path, recover)
    if fmt == "csv":
        return read_imu_csv(path, recover=recover)
    if fmt == "ros2":
        return read_ros2_imu(path, recover=recover)
    raise WorkbenchError(f"{path}: {fmt!r} is not an IMU recording (use csv or ros2)")


def replay_attitude(record, names, params=None, estimates: dict | None = None) -> dict:
    """Run each attitude estimator in ``names`` on ``record``; figures per estimator.
    ``estimates``: a dict that receives each estimator's attitudes ``q`` (n, 4)."""
    from estimators.attitude.reference import is_reference, run_named
    from workbench.scoring.orientation import orientation_errors

    out = {}
    for name in names:  # a third-party reference runs outside the loop, at its own defaults
        q, seconds = run_named(name, record.t, record.gyro, record.accel,
                               None if is_reference(name) else params)
        figures = {"samples": int(len(record)), "seconds": seconds}
        if record.q_ref is not None:
            figures.update(orientation_errors(q, record.q_ref, record.valid))
        figures["recorded_samples"] = int(len(record))  # `samples`: those the metrics count
        out[name] = figures
        if estimates is not None:
            estimates[name] = q
    return out


_F1, _I1 = nb.types.float64[::1], nb.types.int64[::1]


@nb.njit(nb.types.void(B.STEP_FUNCTION, _F1, _I1, _F1, nb.types.int64, nb.types.float64[:, ::1],
                       _I1, _I1, _I1, nb.types.float64[:, ::1]), cache=True)
def replay_loop(step, f, i, s, every, rows, ks, copy_from, copy_size, out):
    """Drive one component over logged bus rows: on its ticks (``k % every == 0``) the logged
    regions (``copy_from``/``copy_size``: truth, sensor slots) are put on the bus and the step
    runs; ``out`` receives the whole bus after every row (outputs held between updates)."""
    bus = np.zeros(rows.shape[1])
    for j in range(rows.shape[0]):
        for r in range(copy_from.shape[0]):
            for c in range(copy_from[r], copy_from[r] + copy_size[r]):
                bus[c] = rows[j, c]
        if ks[j] % every == 0:
            step(f, i, s, bus, ks[j])
        for c in range(bus.shape[0]):
            out[j, c] = bus[c]


def _common_rows(path, log, topics) -> int:
    """Rows every one of ``topics`` has, with the same times (a recovered log's topics end at
    different rows: they were written topic after topic)."""
    n = min(len(log.topics[t]["time_ns"]) for t in topics)
    ref = log.topics[topics[0]]["time_ns"][:n]
    for t in topics[1:]:
        if not np.array_equal(log.topics[t]["time_ns"][:n], ref):
            raise WorkbenchError(f"{path}: {t} and {topics[0]} are not logged at the same times")
    return n


def replay_run_log(path, names, sets=(), *, recover: bool = False, log=None) -> dict:
    """Re-run joint-level estimators on the sensor samples of one of our run logs.

    ``recover``: from a damaged log, the samples before the damage (see :func:`read_log`);
    ``log``: an already read :class:`~workbench.io.log.Log` of ``path``."""
    import tomllib

    from workbench.io.log import read_log
    from workbench.scenario import scenario_from_dict, switch_component
    from workbench.scoring.estimates import estimate_errors
    from workbench.scoring.kpi import estimate_kpis
    from workbench.sim.build import build_stages

    log = log if log is not None else read_log(path, recover=recover)
    toml_text = log.metadata.get("scenario", {}).get("toml", "")
    if not toml_text and log.recovery is not None:
        raise WorkbenchError(f"{path}: nothing to replay recovered: no scenario record before the "
                             f"damage at byte {log.recovery['offset']} "
                             f"({log.recovery['messages']} messages recovered)")
    if not toml_text:
        raise WorkbenchError(f"{path}: the log carries no scenario (not a workbench run log?)")
    try:
        data = tomllib.loads(toml_text)
    except tomllib.TOMLDecodeError as exc:
        raise WorkbenchError(f"{path}: the log's scenario record is not valid TOML ({exc})") from None
    sensor_topics = [t for t in log.topics if t.startswith("/sensors/")]
    if not sensor_topics or "/joints" not in log.topics:
        raise WorkbenchError(f"{path}: no sensor samples in this log (run a scenario with "
                             f"[sensors.*] to replay estimators on it)")
    rows_kept = _common_rows(path, log, ["/joints"] + sensor_topics)
    if rows_kept == 0:
        raise WorkbenchError(f"{path}: no sensor samples {'recovered' if log.recovery else 'logged'}")
    log.topics.update({t: {k: v[:rows_kept] for k, v in log.topics[t].items()}
                       for t in ["/joints"] + sensor_topics})
    joints = log.topics["/joints"]
    t = joints["time_ns"].astype(np.int64)
    plant_hz = float(data.get("rates", {}).get("plant_hz", 1000.0))
    ks = np.round(t * 1e-9 * plant_hz).astype(np.int64)
    report = {}
    for name in names:
        d = dict(data)
        d["estimator"] = switch_component(data.get("estimator"), ["estimator"], name)
        scenario = scenario_from_dict(d, data.get("name", "log"), [f"estimator.{x}" for x in sets or ()])
        with warnings.catch_warnings():  # every estimator gets every sensor: some read none
            warnings.simplefilter("ignore", UnusedSignalWarning)
            _, layout, _, stages = build_stages(scenario)
        est = next(st for st in stages if st.name == "estimator")
        rows = np.zeros((len(t), layout.size))
        rows[:, B.TIME] = t * 1e-9
        regions = []
        for slot in layout.slots:
            if slot.name in ("q", "qd"):
                rows[:, slot.slice] = np.column_stack([joints[f"{slot.name}_{c}"]
                                                       for c in slot.columns])
            elif slot.name.startswith("sensors."):
                leaf = slot.name.split(".", 1)[1]
                topic = log.topics.get(f"/sensors/{leaf}")
                if topic is None:
                    raise WorkbenchError(f"{path}: no /sensors/{leaf} topic for sensor {leaf!r}")
                rows[:, slot.slice] = np.column_stack([topic[f"{leaf}_{c}"] for c in slot.columns])
                regions.append((slot.offset, slot.size))
        if np.any(np.diff(ks) <= 0) or (len(ks) > 1 and est.every % int(ks[1] - ks[0])):
            raise WorkbenchError(f"{path}: logged at {1e9 / np.median(np.diff(t)):g} Hz, which "
                                 f"does not contain every update of {name!r}; log at its rate")
        out = np.empty_like(rows)
        copy_from = np.array([r[0] for r in regions], dtype=np.int64)
        copy_size = np.array([r[1] for r in regions], dtype=np.int64)
        replay_loop(est.step, est.f, est.i, est.s.copy(), est.every, rows[:50].copy(), ks[:50],
                    copy_from, copy_size, out[:50])  # warm-up: compile / load from the cache
        t0 = time.perf_counter()
        replay_loop(est.step, est.f, est.i, est.s, est.every, rows, ks, copy_from, copy_size, out)
        seconds = time.perf_counter() - t0
        slot = layout.get("estimator")
        errors = estimate_errors(out, est.scored(), truth_rows=rows)
        figures = {k.replace("estimator_", "", 1): v for k, v in estimate_kpis(errors).items()}
        figures.update(samples=int(len(t)), seconds=seconds)
        figures["estimates"] = out[:, slot.slice]
        report[name] = figures
    return report


def format_csv_recovery(path, rec: dict) -> str:
    """One line: the samples kept from a damaged CSV file and where its damage starts."""
    return (f"{path}: recovered {rec['rows']} samples before line {rec['line']}; damage: "
            f"{rec['damage']}")


def attitude_table(t, estimates: dict, q_ref=None) -> dict:
    """Columns of an attitude export: ``t`` [s], then per estimator (and ``reference`` when the
    recording has one) its quaternion ``<name>_qw … _qz`` (sensor-to-world, scalar first) and
    ZYX angles ``<name>_roll_deg``, ``_pitch_deg``, ``_yaw_deg`` (R = Rz(yaw)·Ry(pitch)·Rx(roll)).
    """
    from scipy.spatial.transform import Rotation

    cols = {"t": np.asarray(t, float)}
    series = dict(estimates)
    if q_ref is not None:
        series["reference"] = q_ref
    for name, q in series.items():
        q = np.asarray(q, float)
        for c, part in enumerate(("qw", "qx", "qy", "qz")):
            cols[f"{name}_{part}"] = q[:, c]
        ok = np.all(np.isfinite(q), axis=1)  # a lost reference stays nan
        ypr = np.full((len(q), 3), np.nan)
        if ok.any():
            ypr[ok] = np.degrees(Rotation.from_quat(q[ok], scalar_first=True).as_euler("ZYX"))
        for c, angle in ((2, "roll"), (1, "pitch"), (0, "yaw")):
            cols[f"{name}_{angle}_deg"] = ypr[:, c]
    return cols


def plot_attitudes(cols: dict, path: Path, title: str) -> Path:
    """Roll, pitch and yaw of each estimator (and the reference, dashed black) over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [k[:-len("_roll_deg")] for k in cols if k.endswith("_roll_deg")]
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True, constrained_layout=True)
    for ax, angle in zip(axes, ("roll", "pitch", "yaw"), strict=True):
        for name in names:
            ref = name == "reference"
            ax.plot(cols["t"], cols[f"{name}_{angle}_deg"], lw=1.2 if ref else 0.8,
                    color="black" if ref else None, ls="--" if ref else "-", label=name)
        ax.set_ylabel(f"{angle} [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, ncol=len(names))
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


def main(path, estimators, fmt=None, as_json=False, sets=(), recover=False, export=None,
         plot=None, force=False) -> int:
    """CLI body of ``workbench replay``; ``export``: write the estimated attitudes (CSV or
    Parquet), ``plot``: draw them (PNG) — with or without a reference in the recording."""
    import json

    from estimators.attitude import PARAMS

    if fmt is not None and fmt not in FORMATS:
        raise WorkbenchError(f"--format: choose one of {', '.join(FORMATS)}, got {fmt!r}")
    path = Path(path)
    kind = fmt or sniff_format(path, recover)
    recovery, note = None, None
    if kind != "workbench":
        record = load_imu(path, kind, recover=recover)  # a broken file is reported before a bad estimator name
        recovery = record.recovery
        if recovery is not None:
            from workbench.io.log.reader import format_recovery

            note = format_csv_recovery(path, recovery) if kind == "csv" else \
                format_recovery(path, recovery)
    if kind == "workbench":
        from workbench.io.log import read_log
        from workbench.io.log.reader import format_recovery

        if export or plot:
            raise WorkbenchError(f"{path}: --export / --plot are for IMU recordings; a run's "
                                 "signals are exported by `workbench run --export FILE.csv`")

        log = read_log(path, recover=recover)
        recovery = log.recovery
        report: dict[str, Any] = {"estimators": replay_run_log(path, estimators, sets, log=log)}
        if recovery is not None:
            report["recovered"] = recovery
            if not as_json:
                print(format_recovery(path, recovery))
        for fig in report["estimators"].values():
            fig.pop("estimates")
        if as_json:
            print(json.dumps(report, indent=2))
        else:
            print(f"{path}: workbench run log, estimates against the logged truth")
            for name, fig in report["estimators"].items():
                print(f"  {name}:")
                for key, value in fig.items():
                    print(f"    {key:<36} {value:.6g}")
        return 0
    from estimators.attitude.reference import REFERENCES

    unknown = [e for e in estimators if e not in PARAMS and e not in REFERENCES]
    if unknown:
        raise WorkbenchError(f"--estimator: {unknown[0]!r} is not an attitude estimator "
                             f"(known: {', '.join([*PARAMS, *REFERENCES])})")
    params = _parse_sets(sets)
    from workbench.io.outputs import refuse_overwrite, table_path, write_frame

    export = table_path(export, force) if export else None
    plot = refuse_overwrite(plot, force) if plot else None
    estimates: dict = {}
    report = {"estimators": replay_attitude(record, estimators, params, estimates)}
    if export is not None or plot is not None:
        cols = attitude_table(record.t, estimates, record.q_ref)
        if export is not None:
            import pandas as pd

            report["export"] = str(write_frame(pd.DataFrame(cols), export, index=False))
        if plot is not None:
            report["plot"] = str(plot_attitudes(cols, plot, f"{path.name}: estimated attitude"
                                                + (" and the reference" if record.q_ref is not None
                                                   else "")))
    if recovery is not None:
        report["recovered"] = recovery
    if as_json:
        print(json.dumps(report, indent=2))
        return 0
    if note:
        print(note)
    first = next(iter(report["estimators"].values()))
    print(f"{path}: {kind}, {first['recorded_samples']} samples ({first['samples']} scored)")
    print(f"{'estimator':<16}{'inclination':>13}{'heading':>10}{'total':>10}{'samples/s':>12}")
    for name, fig in report["estimators"].items():
        rate = fig["recorded_samples"] / fig["seconds"] if fig["seconds"] > 0 else float("inf")
        if "inclination_rmse_deg" in fig:
            print(f"{name:<16}{fig['inclination_rmse_deg']:>12.3f}°{fig['heading_rmse_deg']:>9.3f}°"
                  f"{fig['total_rmse_deg']:>9.3f}°{rate:>12.3g}")
        else:
            print(f"{name:<16}{'(no reference orientation in the recording)':>33}{rate:>12.3g}")
    for name in report["estimators"]:
        if name in REFERENCES:
            print(f"{name}: third-party reference, outside the compiled loop: {REFERENCES[name]}")
    for what in ("export", "plot"):
        if what in report:
            print(f"wrote {report[what]}")
    if record.q_ref is None and export is None and plot is None:
        print("(no reference to score against: --export FILE.csv or --plot FILE.png shows the "
              "estimates)")
    return 0


def _parse_sets(sets):
    """``--set name=value`` → estimator parameter overrides (floats)."""
    from workbench.scenario import parse_override

    params = {}
    for text in sets or ():
        key, value = parse_override(text)
        if len(key) != 1 or not isinstance(value, (int, float)) or isinstance(value, bool):
            raise WorkbenchError(f"--set {text!r}: expected parameter=number")
        params[key[0]] = float(value)
    return params or None
