"""The usual figures of a run (:meth:`workbench.sim.Result.plot`): what an antenna engineer looks at
first — the pointing error against the requirement, the joints against their reference, the
torque, and how far the estimates are from the truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.models.angles import wrap_angle
from workbench.scoring.kpi import POINTING_LIMIT_DEG

MUTE_DEG = 0.5
"""The transmit-mute threshold of 47 CFR 25.222 drawn beside the 0.2° pointing requirement."""


def run_figure(result, path=None):
    """One figure, four panels sharing the time axis; saved to ``path`` (PNG) when given.

    Panels: the pointing error against the 0.2° requirement and the 0.5° mute limit, with the
    acquisition shaded and the terminal's transmit decision as a band; the joints against their
    references; the torques; the estimate errors (or, without estimators, the vehicle attitude).

    The pointing panel is scaled to the tracking phase (the acquisition slew, often tens of
    degrees, is shaded and clipped), so the limits and a tracking error of a few hundredths of a
    degree stay readable."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t
    if t.size == 0:
        raise ValueError("no signals kept: simulate(..., keep=True) keeps them")
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    acquired = result.kpis.get("acquisition_time_s")
    err = np.degrees(result.pointing_error)
    tracking = err[t >= acquired] if acquired is not None else err
    top = max(2 * MUTE_DEG, 1.3 * float(np.percentile(tracking, 99.5))) if tracking.size else 1.0
    ax = axes[0]
    ax.plot(t, err, lw=0.8, color="tab:blue", label="pointing error")
    ax.axhline(POINTING_LIMIT_DEG, color="tab:green", lw=1, ls="--",
               label=f"{POINTING_LIMIT_DEG:g}° requirement")
    ax.axhline(MUTE_DEG, color="tab:red", lw=1, ls=":", label=f"{MUTE_DEG:g}° mute (25.222)")
    if acquired is not None:
        ax.axvspan(t[0], acquired, color="0.9", label="acquisition")
    tx = getattr(result, "transmit", None)
    if tx is not None and tx.size == t.size and np.any(tx):
        # the terminal's own transmit decision: a band along the top while it transmits
        ax.fill_between(t, 0.9 * top, top, where=tx.astype(bool), step="post",
                        color="tab:purple", alpha=0.35, lw=0, label="transmitting")
    ax.set_ylim(0, top)
    ax.set_ylabel("pointing error [deg]")
    ax.legend(loc="upper right", fontsize=8, ncol=5, bbox_to_anchor=(1.0, 0.88))
    colors = ("tab:blue", "tab:orange", "tab:green")
    ax = axes[1]
    for a, name in enumerate(AXES):
        ax.plot(t, np.degrees(result.q[:, a]), lw=0.9, color=colors[a], label=name)
        ax.plot(t, np.degrees(result.q_ref[:, a]), lw=0.8, color=colors[a], ls="--")
    ax.set_ylabel("joint angle [deg]\n(dashed: reference)")
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    ax = axes[2]
    for a, name in enumerate(AXES):
        ax.plot(t, result.tau[:, a], lw=0.7, color=colors[a], label=name)
    ax.set_ylabel("torque [N·m]")
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    ax = axes[3]
    estimates = _angle_estimates(result)
    if estimates:
        styles = ("-", "--", ":", "-.")
        for n, (name, est) in enumerate(estimates.items()):
            e = np.degrees(wrap_angle(est - result.q))
            for a, axis in enumerate(AXES):
                ax.plot(t, e[:, a], lw=0.7, color=colors[a], ls=styles[n % 4],
                        label=f"{name} {axis}")
        ax.set_ylabel("estimated − true\njoint angle [deg]")
        ax.legend(loc="upper right", fontsize=7, ncol=3)
    else:
        for a, name in enumerate(("roll", "pitch", "yaw")):
            ax.plot(t, np.degrees(result.vehicle_rpy[:, a]), lw=0.8, color=colors[a], label=name)
        ax.set_ylabel("vehicle attitude [deg]")
        ax.legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    p95 = result.kpis.get("pointing_error_p95_deg")
    fig.suptitle("pointing error p95 (tracking) " + (f"{p95:.3g}°" if p95 is not None else "—"))
    if path is not None:
        save_figure(fig, path)
    return fig


def save_figure(fig, path) -> Path:
    """``fig`` as a PNG at ``path`` (its folder made), closed: every figure the tool writes."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _angle_estimates(result) -> dict:
    """Every signal with per-axis ``angle_<axis>`` columns (estimators, an LQG's observer)."""
    out = {}
    for name, cols in result.columns.items():
        want = [f"angle_{a}" for a in AXES]
        if all(c in cols for c in want) and name in result.signals:
            idx = [cols.index(c) for c in want]
            out[name] = result.signals[name][:, idx]
    return out
