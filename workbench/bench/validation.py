"""The paper's Results (Figs. 7–8, Tab. 3) reproduced: the 3×SISO model against the multibody one.

The harmonic test of Tab. 1 — τ = 11·sin(0.4πt) N·m on every axis, T = 10 N·m, b = 0.2 N·m·s,
RK4 at 1 ms — is run on the 3×SISO model and on the MuJoCo multibody reference built from the same
parameter set (:func:`~workbench.models.plant.mechanism.paper_tab1`):

- accuracy: both models with the same friction law (MuJoCo through its passive-force callback), so
  the difference is the cross-coupling that the SISO model drops;
- speed: the SISO model against MuJoCo running natively (its own joint ``damping`` and
  ``frictionloss``, no Python callback), which is the fair figure for MuJoCo.

:func:`run` does the work and returns the figures, :func:`plot` and :func:`write_log` write the
artefacts; ``workbench validate`` prints them, and ``workbench bench`` times the same case
(:mod:`workbench.bench.plant`), so that the figure the paper's claim rests on is measured one
way.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.errors import WorkbenchError

TORQUE_AMPLITUDE = 11.0  # N·m (Tab. 1)
TORQUE_FREQUENCY = 0.2  # Hz: 11·sin(0.4πt)
DT = 1e-3
STRIBECK_STATIC_RATIO = 1.05  # T_s / T_c for --friction stribeck (below the 11 N·m peak)
STRIBECK_VELOCITY = 0.01  # rad/s


@dataclass
class Validation:
    """Result of one validation run: time base, both models' trajectories and the figures."""

    t: np.ndarray
    tau: np.ndarray
    siso: tuple
    multibody: tuple
    figures: dict = field(default_factory=dict)


def harmonic_torque(duration: float, dt: float = DT) -> np.ndarray:
    """Tab. 1's input on all three axes, sampled at the step start and held (ZOH): (steps, 3)."""
    steps = int(round(duration / dt))
    t = np.arange(steps) * dt
    tau = TORQUE_AMPLITUDE * np.sin(2 * np.pi * TORQUE_FREQUENCY * t)
    return np.repeat(tau[:, None], 3, axis=1)


def friction_kwargs(law: str, coulomb) -> dict:
    """Extra friction parameters the validation uses for ``law`` (same on both models)."""
    if law == "stribeck":
        return {"T_static": STRIBECK_STATIC_RATIO * np.asarray(coulomb),
                "width": STRIBECK_VELOCITY}
    return {}


def run(friction: str = "sign", duration: float = 20.0, repeats: int = 20) -> Validation:
    """Run both models on the Tab. 1 harmonic test and measure accuracy and speed.

    Parameters
    ----------
    friction : str
        Friction law on both models (:data:`workbench.models.plant.friction.LAWS`).
    duration : float
        Simulated seconds (at least ten steps).
    repeats : int
        Timed repetitions per model after a warm-up; the median is reported.

    Returns
    -------
    Validation
        ``figures`` holds the JSON-ready numbers ``workbench validate --json`` prints.

    Raises
    ------
    WorkbenchError
        An unknown friction law or a too short duration, before any work.
    """
    from workbench.bench.harness import median_time  # warm-up, then the median of repeated runs
    from workbench.models.plant import multibody, simulate_siso
    from workbench.models.plant.friction import law_code
    from workbench.models.plant.mechanism import paper_tab1, siso_inertias

    law_code(friction)  # a clear error before any work
    if not (np.isfinite(duration) and duration >= 10 * DT):
        raise WorkbenchError(f"--duration: must be at least {10 * DT} s, got {duration}")
    mech = paper_tab1()
    J = siso_inertias(mech)  # derived from the rigid bodies, not typed in
    b, T = mech.damping, mech.coulomb
    extra = friction_kwargs(friction, T)
    tau = harmonic_torque(duration)
    t = (np.arange(tau.shape[0]) + 1) * DT  # state after each step

    def siso():
        return simulate_siso(tau, DT, J, b, T, friction=friction, **extra)

    q_s, v_s = siso()
    q_m, v_m = multibody.simulate_multibody(mech, tau, DT, friction=friction, **extra)

    native = multibody.build_model(mech, DT, native_friction=True)
    siso_seconds = median_time(siso, repeats)
    native_seconds = median_time(lambda: multibody.simulate_native(native, tau), repeats)
    t0 = time.perf_counter()
    multibody.simulate_multibody(mech, tau, DT, friction=friction, **extra)
    callback_seconds = time.perf_counter() - t0

    dq, dv = q_s - q_m, v_s - v_m
    figures = {
        "friction": friction,
        "duration_s": float(duration),
        "dt_s": DT,
        "steps": int(tau.shape[0]),
        "siso_inertia_kg_m2": J.tolist(),
        "siso_seconds": siso_seconds,
        "multibody_seconds": native_seconds,
        "multibody_callback_seconds": callback_seconds,
        "speed_ratio": native_seconds / siso_seconds,
        "position_rms_diff_rad": np.sqrt(np.mean(dq**2, axis=0)).tolist(),
        "position_max_diff_rad": np.max(np.abs(dq), axis=0).tolist(),
        "velocity_rms_diff_rad_s": np.sqrt(np.mean(dv**2, axis=0)).tolist(),
        "velocity_max_diff_rad_s": np.max(np.abs(dv), axis=0).tolist(),
        "position_peak_rad": np.max(np.abs(q_m), axis=0).tolist(),
        "velocity_peak_rad_s": np.max(np.abs(v_m), axis=0).tolist(),
    }
    return Validation(t=t, tau=tau, siso=(q_s, v_s), multibody=(q_m, v_m), figures=figures)


_FIGURES = (("velocity", "rad/s", "fig7-velocity"), ("position", "rad", "fig8-position"))


def plot_paths(out_dir: Path, law: str) -> list[Path]:
    """Where :func:`plot` writes its figures."""
    return [out_dir / f"validate-{name}-{law}.png" for _, _, name in _FIGURES]


def plot(result: Validation, out_dir: Path) -> list[Path]:
    """Figures in the manner of the paper's Figs. 7 (velocity) and 8 (position)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench.io.plots import save_figure

    law = result.figures["friction"]
    paths = []
    for index, ((quantity, unit, _), path) in enumerate(zip(_FIGURES, plot_paths(out_dir, law), strict=True)):
        which = 1 if quantity == "velocity" else 0
        fig, axes = plt.subplots(3, 1, figsize=(9, 7.5), sharex=True, constrained_layout=True)
        for ax_i, ax in enumerate(axes):
            ax.plot(result.t, result.multibody[which][:, ax_i], color="tab:blue", lw=2.2,
                    label="multibody reference (MuJoCo)")
            ax.plot(result.t, result.siso[which][:, ax_i], color="tab:orange", lw=1.0, ls="--",
                    label="3×SISO model")
            ax.set_ylabel(f"{AXES[ax_i].replace('_', '-')}\n[{unit}]")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("time [s]")
        fig.suptitle(f"Fig. {7 + index} (reproduced): {quantity} of both models, "
                     f"τ = 11·sin(0.4πt) N·m, friction law '{law}'")
        paths.append(save_figure(fig, path))
    return paths


def write_log(result: Validation, path: Path) -> Path:
    """Both models' trajectories in one MCAP log (topics ``/validate/siso``, ``/validate/multibody``,
    ``/validate/difference``) so the comparison can be viewed in rerun or Foxglove."""
    import json

    from workbench.io.log import Recorder

    path.parent.mkdir(parents=True, exist_ok=True)
    t_ns = np.round(result.t * 1e9).astype(np.int64)
    columns = {"q": list(AXES), "qd": list(AXES), "tau": list(AXES)}
    meta = {"scenario": {"name": f"validate-{result.figures['friction']}", "path": "",
                         "toml": ""},
            "run": {"seed": "0", "validation": json.dumps(result.figures)}}
    # The command refused an existing one without --force before the run.
    with Recorder(path, meta, overwrite=True) as rec:
        for name, (q, qd) in (("siso", result.siso), ("multibody", result.multibody)):
            rec.write_signals(f"/validate/{name}", t_ns, {"q": q, "qd": qd, "tau": result.tau},
                              columns)
        rec.write_signals("/validate/difference", t_ns,
                          {"q": result.siso[0] - result.multibody[0],
                           "qd": result.siso[1] - result.multibody[1]},
                          {"q": list(AXES), "qd": list(AXES)})
        rec.set_kpis({k: v for k, v in result.figures.items() if k.endswith(("_rad", "_rad_s"))
                      or k in ("speed_ratio", "siso_seconds", "multibody_seconds")})
    return path
