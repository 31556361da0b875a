"""``workbench compare-estimators``: several estimators on one and the same sensor realisation.

Two kinds of estimator, two ways of feeding them the same data:

- **joint-angle estimators** (``--estimator kalman …``, the scenario's ``[estimator]`` switched to
  each): the scenario is simulated once per seed (its sensors, vehicle motion and noise fixed by
  the seed); its sensor samples are then replayed through every estimator
  (:func:`replay_run_log`), so the estimators see exactly the same data and differ only in what
  they do with it;
- **attitude estimators** (the scenario's ``[estimators.<name>]`` of type ``attitude-ekf``,
  ``mahony``, ``tilt-complementary``): they run side by side in the loop, every one of them on
  the same samples of the same sensors, so one simulation per seed is the whole comparison
  (:func:`compare_attitude`). Their figures are those of ``workbench replay`` for attitude
  (BROAD's: inclination, heading and total RMSE of the world-frame error quaternion against the
  true vehicle attitude) over the samples each one declares ``valid`` (after its start window);
  ``seconds`` is the time it takes to re-run it on the recorded samples (the replay mechanism,
  which reproduces its loop estimates).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.errors import WorkbenchError
from workbench.models.angles import wrap_angle

ATTITUDE_KEYS = ("inclination_rmse_deg", "heading_rmse_deg", "total_rmse_deg", "samples",
                 "recorded_samples", "seconds")
"""The figures of an attitude estimator: the keys of ``workbench replay --json``."""


def compare_estimators(scenario, names, seeds=1):
    """Figures per estimator, per seed: ``{name: [figures of seed 0, …]}`` plus the error traces
    of the first seed (for the overlay plot)."""
    from workbench.io.log import read_log
    from workbench.sim import simulate
    from workbench.studies.replay import replay_run_log

    if not scenario.config.sensors:
        raise WorkbenchError(f"{scenario.path or scenario.name}: the scenario has no [sensors.*]"
                             " to feed the estimators")
    per_seed = {name: [] for name in names}
    traces = {}
    with tempfile.TemporaryDirectory(prefix="wb-compare-") as tmp:
        for n in range(seeds):
            seed = scenario.config.seed + n
            log = Path(tmp) / f"seed{seed}.mcap"
            simulate(scenario.with_overrides([f"seed={seed}"]), log, keep=False)
            report = replay_run_log(log, names)
            if n == 0:
                joints = read_log(log, topics=["/joints"]).topics["/joints"]
                t = joints["time_ns"] * 1e-9
                q = np.column_stack([joints[f"q_{a}"] for a in AXES])
                for name in names:
                    err = report[name]["estimates"][:, :3] - q
                    traces[name] = (t, wrap_angle(err))
            for name in names:
                fig = dict(report[name])
                fig.pop("estimates")
                per_seed[name].append(fig)
    return per_seed, traces


def summarise(per_seed: dict) -> dict:
    """Mean (and std over seeds) of every figure."""
    out = {}
    for name, runs in per_seed.items():
        keys = runs[0].keys()
        out[name] = {k: {"mean": float(np.mean([r[k] for r in runs])),
                         "std": float(np.std([r[k] for r in runs]))} for k in keys}
    return out


def format_table(summary: dict, seeds: int) -> str:
    """Angle RMSE / max / bias per axis and the compute cost per sample."""
    head = f"{'estimator':<15}{'axis':<13}{'RMSE [deg]':>20}{'max [deg]':>12}{'bias [deg]':>12}"
    lines = [head]
    for name, fig in summary.items():
        for i, axis in enumerate(AXES):
            rmse = fig[f"angle_rmse_{axis}_deg"]
            pm = f" ± {rmse['std']:.1e}" if seeds > 1 else ""
            lines.append(f"{name if i == 0 else '':<15}{axis:<13}{rmse['mean']:>11.2e}{pm:>9}"
                         f"{fig[f'angle_max_{axis}_deg']['mean']:>12.2e}"
                         f"{fig[f'angle_bias_{axis}_deg']['mean']:>12.2e}")
        cost = fig["seconds"]["mean"] / fig["samples"]["mean"]
        lines.append(f"{'':<15}{'cost':<13}{cost * 1e9:>11.0f} ns per sample "
                     f"({fig['samples']['mean']:.0f} samples)")
    lines.append(f"(over {seeds} seed{'s' if seeds > 1 else ''}; the same sensor realisation for "
                 f"every estimator)")
    return "\n".join(lines)


def plot(traces: dict, path: Path) -> Path:
    """Overlay of each estimator's angle error per axis (first seed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for name, (t, err) in traces.items():
        for i, ax in enumerate(axes):
            ax.plot(t, np.degrees(err[:, i]), lw=0.8, label=name)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"{AXES[i]}\nerror [deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("estimated − true joint angle, same sensor data for every estimator")
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


# ----------------------------------------------------------------------------------------------
# attitude estimators: side by side in the loop


def attitude_estimators(scenario) -> dict:
    """The scenario's ``[estimators.<name>]`` sections that are attitude estimators, by name."""
    from estimators.attitude import PARAMS

    return {name: sec for name, sec in (scenario.config.estimators or {}).items()
            if getattr(sec, "type", None) in PARAMS}


def _quaternions(rpy) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("ZYX", np.asarray(rpy)[:, ::-1]).as_quat(scalar_first=True)


def _record_every(scenario, names) -> int:
    """Plant steps between records: every update of every compared estimator is recorded."""
    from workbench.sim.build import build_stages

    _, _, _, stages = build_stages(scenario)
    everies = [st.every for st in stages if st.name in {f"estimators.{n}" for n in names}]
    return math.gcd(*everies)


def _time_replay(scenario, result, name) -> tuple[float, np.ndarray]:
    """Seconds to re-run estimator ``name`` on the recorded sensor samples of ``result``, and its
    estimates from that re-run (they equal the loop's: the replay mechanism of
    :func:`workbench.studies.replay.replay_loop`)."""
    import warnings

    from workbench.errors import UnusedSignalWarning
    from workbench.sim.build import build_stages
    from workbench.studies.replay import replay_loop

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UnusedSignalWarning)
        _, layout, _, stages = build_stages(scenario)
    est = next(st for st in stages if st.name == f"estimators.{name}")
    n = result.t.size
    rows = np.zeros((n, layout.size))
    for slot in layout.slots:
        rows[:, slot.slice] = result.signals[slot.name]
    regions = [(sl.offset, sl.size) for sl in layout.slots if sl.name.startswith("sensors.")]
    copy_from = np.array([r[0] for r in regions], dtype=np.int64)
    copy_size = np.array([r[1] for r in regions], dtype=np.int64)
    ks = np.round(result.t * scenario.config.rates.plant_hz).astype(np.int64)
    out = np.empty_like(rows)
    m = min(n, 50)  # warm-up: load from the cache
    replay_loop(est.step, est.f, est.i, est.s.copy(), est.every, rows[:m].copy(), ks[:m],
                copy_from, copy_size, out[:m])
    t0 = time.perf_counter()
    replay_loop(est.step, est.f, est.i, est.s, est.every, rows, ks, copy_from, copy_size, out)
    seconds = time.perf_counter() - t0
    return seconds, out[:, layout.get(f"estimators.{name}").slice]


def _reference_figures(scenario, result, names, references, q_ref_all, every) -> dict:
    """The third-party references (:mod:`estimators.attitude.reference`) on the base IMU of the
    first compared estimator, its samples at the gyro's rate taken from the run's record, scored
    over the samples that estimator counts: ``{name: (figures, q, rows)}``. They run outside the
    loop on what its sensors delivered, without the lever-arm compensation ours apply."""
    from estimators.attitude.reference import run_reference
    from workbench.scoring.orientation import orientation_errors

    sec = attitude_estimators(scenario)[names[0]]
    gyro_cfg = scenario.config.sensors[sec.gyro]
    record_hz = scenario.config.rates.plant_hz / every
    step = max(1, int(round(record_hz / float(gyro_cfg.rate_hz))))
    rows = np.arange(0, result.t.size, step)
    t = result.t[rows]
    gyro = np.ascontiguousarray(result.signals[f"sensors.{sec.gyro}"][rows, :3], dtype=float)
    accel = np.ascontiguousarray(result.signals[f"sensors.{sec.accel}"][rows, :3], dtype=float)
    est = result.signals[f"estimators.{names[0]}"]
    valid = est[rows, result.columns[f"estimators.{names[0]}"].index("valid")] == 1.0
    out = {}
    for ref in references:
        t0 = time.perf_counter()
        q = run_reference(ref, t, gyro, accel)
        seconds = time.perf_counter() - t0
        fig = orientation_errors(q, q_ref_all[rows], valid)
        fig["recorded_samples"] = int(len(q))
        fig["seconds"] = seconds
        out[ref] = (fig, q, rows, valid)
    return out


def compare_attitude(scenario, names=None, seeds: int = 1, references=()) -> tuple[dict, dict]:
    """The scenario's attitude estimators (``names``: some of its ``[estimators.*]``; default all)
    on the same samples, one simulation per seed: ``({name: [figures of seed 0, …]}, traces)``,
    the figures those of ``workbench replay --json`` (:data:`ATTITUDE_KEYS`), the traces of the
    first seed ``{name: (t, inclination error, heading error, valid)}`` [s, rad, rad, bool]."""
    from workbench.scoring.orientation import error_angles, error_quaternion, orientation_errors
    from workbench.sim import simulate

    found = attitude_estimators(scenario)
    where = scenario.path or scenario.name
    if not found:
        raise WorkbenchError(f"{where}: no attitude estimators ([estimators.<name>] type = "
                             f"\"attitude-ekf\", \"mahony\" or \"tilt-complementary\")")
    names = list(dict.fromkeys(names or found))
    for name in names:
        if name not in found:
            raise WorkbenchError(f"--estimator: {name!r} is not an attitude estimator of "
                                 f"{where} (it has: {', '.join(found)})")
    plant_hz = scenario.config.rates.plant_hz
    every = _record_every(scenario, names)
    from estimators.attitude.reference import REFERENCES

    references = list(dict.fromkeys(references or ()))
    for ref in references:
        if ref not in REFERENCES:
            raise WorkbenchError(f"--reference: {ref!r} is not a reference estimator (known: "
                                 f"{', '.join(REFERENCES)})")
    per_seed: dict[str, list] = {name: [] for name in names + references}
    traces = {}
    for n in range(seeds):
        sc = scenario.with_overrides([f"seed={scenario.config.seed + n}",
                                      f"log.rate_hz={plant_hz / every!r}"])
        result = simulate(sc, keep=True)
        q_ref = _quaternions(result.vehicle_rpy)
        for name in names:
            est = result.signals[f"estimators.{name}"]
            valid = est[:, result.columns[f"estimators.{name}"].index("valid")] == 1.0
            q = _quaternions(est[:, :3])
            fig = orientation_errors(q, q_ref, valid)
            fig["recorded_samples"] = int(len(q))
            fig["seconds"], _ = _time_replay(sc, result, name)
            per_seed[name].append({k: fig[k] for k in ATTITUDE_KEYS})
            if n == 0:
                ang = error_angles(error_quaternion(q, q_ref))
                traces[name] = (result.t, ang["inclination"], ang["heading"], valid)
        if references:
            refs = _reference_figures(scenario, result, names, references, q_ref, every)
            for ref, (fig, q, rows, valid) in refs.items():
                per_seed[ref].append({k: fig[k] for k in ATTITUDE_KEYS})
                if n == 0:
                    ang = error_angles(error_quaternion(q, q_ref[rows]))
                    traces[ref] = (result.t[rows], ang["inclination"], ang["heading"], valid)
    return per_seed, traces


def format_attitude_table(summary: dict, seeds: int, scenario_name: str) -> str:
    """Inclination, heading and total RMSE per estimator (± std over seeds) and samples/s."""
    def cell(fig, key):
        v = fig[key]
        return f"{v['mean']:.3f}" + (f" ± {v['std']:.3f}" if seeds > 1 else "") + "°"

    width = 18 if seeds > 1 else 12
    lines = [f"{scenario_name}: attitude estimators on the same base-IMU samples "
             f"({seeds} seed{'s' if seeds > 1 else ''}; BROAD's figures over the valid samples)",
             f"{'estimator':<16}{'inclination':>{width}}{'heading':>{width}}{'total':>{width}}"
             f"{'samples/s':>12}"]
    from estimators.attitude.reference import REFERENCES

    for name, fig in summary.items():
        sec = fig["seconds"]["mean"]
        rate = fig["recorded_samples"]["mean"] / sec if sec > 0 else float("inf")
        shown = name + "†" if name in REFERENCES else name
        lines.append(f"{shown:<16}{cell(fig, 'inclination_rmse_deg'):>{width}}"
                     f"{cell(fig, 'heading_rmse_deg'):>{width}}{cell(fig, 'total_rmse_deg'):>{width}}"
                     f"{rate:>12.3g}")
    for name in summary:
        if name in REFERENCES:
            lines.append(f"{name}† third-party reference, outside the compiled loop, on the "
                         f"base IMU's samples without lever-arm compensation: {REFERENCES[name]}")
    return "\n".join(lines)


def _moving_rms(t, e, window_s: float = 1.0) -> np.ndarray:
    """The RMS of ``e`` over a centred window of ``window_s`` (nan where ``e`` is)."""
    if t.size < 2:
        return np.abs(e)
    n = max(1, int(round(window_s / np.median(np.diff(t)))))
    e2 = np.where(np.isfinite(e), e * e, 0.0)
    ok = np.isfinite(e).astype(float)
    kernel = np.ones(n)
    num = np.convolve(e2, kernel, mode="same")
    den = np.convolve(ok, kernel, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.isfinite(e), np.sqrt(num / den), np.nan)


def plot_attitude(traces: dict, path: Path, title: str) -> Path:
    """Inclination and heading error of each estimator against time (first seed): their RMS over
    1 s, log scale, from the end of each one's start window."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    for name, (t, inc, head, valid) in traces.items():
        for ax, err in zip(axes, (inc, head), strict=True):
            e = np.where(valid, np.degrees(np.abs(err)), np.nan)
            rms = float(np.sqrt(np.nanmean(e ** 2))) if np.any(valid) else float("nan")
            ax.semilogy(t, _moving_rms(t, e), lw=1.2, label=f"{name}: RMSE {rms:.3g}°")
    for ax, what in zip(axes, ("inclination", "heading"), strict=True):
        ax.set_ylabel(f"{what} error [deg]\n(RMS over 1 s)")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    from workbench.io.plots import save_figure

    return save_figure(fig, path)


def main(scenario_path, names, seeds=1, sets=(), plot_path=None, as_json=False,
         force=False, references=()) -> int:
    """CLI body of ``workbench compare-estimators``."""
    import json

    from workbench.scenario import load_scenario

    if seeds < 1:
        raise WorkbenchError(f"--seeds: must be >= 1, got {seeds}")
    scenario = load_scenario(scenario_path, sets)
    from workbench.io.outputs import default_output, refuse_overwrite

    path = refuse_overwrite(plot_path, force) if plot_path else \
        default_output(f"compare-{scenario.name}", ".png")
    if attitude_estimators(scenario):
        per_seed_a, traces_a = compare_attitude(scenario, names, seeds, references)
        summary = summarise(per_seed_a)
        plot_attitude(traces_a, path, f"{scenario.name}: attitude error against the truth, the "
                      f"same IMU samples for every estimator (seed {scenario.config.seed})")
        if as_json:
            print(json.dumps({"estimators": summary, "seeds": seeds, "plot": str(path)},
                             indent=2))
        else:
            print(format_attitude_table(summary, seeds, scenario.name))
            print(f"wrote {path}")
        return 0
    if references:
        raise WorkbenchError("--reference: the reference estimators are attitude estimators; "
                             f"{scenario.path or scenario.name} has none ([estimators.<name>] "
                             "type = \"attitude-ekf\", …) to compare them with")
    if not names:
        raise WorkbenchError("--estimator: required (the scenario has no attitude estimators "
                             "[estimators.<name>] to compare; name joint-angle estimators, e.g. "
                             "--estimator kalman --estimator complementary)")
    per_seed, traces = compare_estimators(scenario, names, seeds)
    summary = summarise(per_seed)
    plot(traces, path)
    if as_json:
        print(json.dumps({"estimators": summary, "seeds": seeds, "plot": str(path)}, indent=2))
    else:
        print(format_table(summary, seeds))
        print(f"wrote {path}")
    return 0
