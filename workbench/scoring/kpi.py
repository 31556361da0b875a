"""Key performance indicators of a run: pointing accuracy, acquisition, torque use, estimates,
and 47 CFR 25.222 transmit compliance.

All inputs are arrays sampled on the log time base; angles in radians in, degrees out (the keys
say so) — except :func:`transmit_state`, which takes degrees like :mod:`workbench.compliance`.
The pointing requirement is 0.2° (47 CFR 25.222).

Phases of a run
---------------
*Acquisition* ends at the acquisition time :func:`acquisition_time`: the first sample time
``t_a`` from which the error stays ≤ 0.2° for at least 1 s (every sample in
``[t_a, t_a + 1 s]``, and the run lasts that long). A later excursion does not move ``t_a``:
it is a tracking loss, and it is scored. *Tracking* is everything from ``t_a`` on. A run that
never acquires has no acquisition to discount: its tracking phase is the whole run.

Keys
----
Every key a run can report is in :data:`GLOSSARY` (pattern, unit, meaning), the one table the
KPI glossary of the documentation (``docs/reference/kpis.md``) is generated from; a test checks
that every key the shipped scenarios emit matches one of its patterns (:func:`describe`).
"""

from __future__ import annotations

import math

import numpy as np

from workbench import AXES

POINTING_LIMIT_DEG = 0.2
ACQUISITION_HOLD_S = 1.0
"""How long the error must stay within the threshold for the antenna to count as acquired."""


PLACEHOLDERS = {
    "<axis>": ("azimuth|cross_level|elevation", "a joint axis: azimuth, cross_level, elevation"),
    "<slot>": ("estimator|estimators_[a-z0-9_]+",
               "an estimator: `estimator`, or `estimators_<name>` for `[estimators.<name>]`"),
    "<group>": ("[a-z0-9]+", "what the estimator estimates, as it declares it (`angle`, `rate` "
                "of the joints; `attitude`, `rate` of the vehicle)"),
    "<column>": ("[a-z0-9_]+", "the truth column scored: a joint axis, or `roll`, `pitch`, `yaw`, "
                 "or `x`, `y`, `z`"),
    "<j>": ("[0-9]+", "the index of a `[[faults]]` entry, from 0"),
}
"""The placeholders of :data:`GLOSSARY` patterns: the regular expression each matches, and what
it stands for."""

GLOSSARY: tuple[tuple[str, str, str], ...] = (
    # (key pattern, unit, meaning)
    ("acquisition_time_s", "s", "time the acquisition was confirmed: the first instant from which "
     "the true pointing error stayed within `scoring.acquisition_deg` (0.2°) for "
     "`scoring.acquisition_hold_s` (1 s), plus that hold; empty (`None`) when it never was. The "
     "tracking phase starts here"),
    ("pointing_error_rms_deg", "deg", "RMS of the true pointing error over the tracking phase "
     "(the whole run when acquisition was never confirmed)"),
    ("pointing_error_p95_deg", "deg", "95th percentile of the true pointing error, tracking "
     "phase"),
    ("pointing_error_max_deg", "deg", "largest true pointing error, tracking phase"),
    ("time_within_0_2deg_fraction", "1", "fraction of the tracking-phase samples with a true "
     "pointing error ≤ 0.2°"),
    ("pointing_error_rms_all_deg", "deg", "RMS of the true pointing error over the whole run "
     "(the acquisition slew included)"),
    ("pointing_error_p95_all_deg", "deg", "95th percentile of the true pointing error, whole run"),
    ("pointing_error_max_all_deg", "deg", "largest true pointing error, whole run"),
    ("time_within_0_2deg_all_fraction", "1", "fraction of all samples with a true pointing "
     "error ≤ 0.2°"),
    ("torque_rms_<axis>_nm", "N·m", "RMS of the torque applied to the axis (after latency and "
     "saturation)"),
    ("torque_peak_<axis>_nm", "N·m", "largest absolute torque applied to the axis"),
    ("saturation_<axis>_fraction", "1", "fraction of samples with the axis at its torque limit "
     "(only axes with a limit)"),
    ("<slot>_<group>_rmse_<column>_deg", "deg", "RMS of the estimate − truth of an angle the "
     "estimator estimates"),
    ("<slot>_<group>_max_<column>_deg", "deg", "largest absolute estimate − truth of an angle"),
    ("<slot>_<group>_bias_<column>_deg", "deg", "mean estimate − truth of an angle"),
    ("<slot>_<group>_rmse_<column>_deg_s", "deg/s", "RMS of the estimate − truth of a rate"),
    ("<slot>_<group>_max_<column>_deg_s", "deg/s", "largest absolute estimate − truth of a rate"),
    ("<slot>_<group>_bias_<column>_deg_s", "deg/s", "mean estimate − truth of a rate"),
    ("tx_fraction", "1", "fraction of the run the terminal was transmitting (its own decision)"),
    ("muted_fraction", "1", "fraction of the run the terminal was muted (1 − `tx_fraction`)"),
    ("mute_count", "count", "transitions from transmitting to muted"),
    ("cfr25222_transmit_violations", "count", "47 CFR 25.222 (a): episodes of transmitting "
     "with a true pointing error above 0.2°"),
    ("cfr25222_transmit_violation_s", "s", "47 CFR 25.222 (a): total time transmitting with a "
     "true pointing error above 0.2°"),
    ("cfr25222_late_mutes", "count", "47 CFR 25.222 (b): true errors above 0.5° not muted "
     "within 100 ms"),
    ("cfr25222_early_resumes", "count", "47 CFR 25.222 (c): transmission resumed while the true "
     "error was above 0.2°"),
    ("cfr25222_violations", "count", "(a) + (b) + (c)"),
    ("cfr25222_pass", "bool", "no 47 CFR 25.222 violation (judged on the true error)"),
    ("fault_<j>_detected", "bool", "a health column watching the faulty sensor reported the "
     "scheduled fault while it was active (or within 0.1 s after)"),
    ("fault_<j>_detection_latency_s", "s", "time from the fault's start to its first detection "
     "(empty: not detected, or nothing watches that sensor)"),
    ("fault_<j>_ridden_through", "bool", "the true pointing error stayed ≤ 0.2° from the "
     "fault's start until 1 s after its end"),
    ("fault_<j>_pointing_max_deg", "deg", "largest true pointing error in that window"),
    ("fdir_faults", "count", "scheduled faults (`[[faults]]`)"),
    ("fdir_detected", "count", "scheduled faults detected"),
    ("fdir_detection_latency_max_s", "s", "the slowest detection (empty: none detected)"),
    ("fdir_ridden_through", "count", "scheduled faults ridden through"),
    ("rf_pointing_loss_mean_db", "dB", "mean beacon gain lost to the true pointing error through "
     "the antenna pattern, tracking phase (runs with a `beacon`)"),
    ("rf_pointing_loss_p95_db", "dB", "95th percentile of that loss"),
    ("rf_cn0_mean_dbhz", "dB-Hz", "the receiver's mean C/N0 reading over the unblocked tracking "
     "phase"),
    ("rf_blocked_fraction", "1", "fraction of the run the satellite was truly blocked (sectors "
     "and outages taking the beacon below the lock threshold)"),
    ("rf_time_to_lock_s", "s", "first time the RF tracker declared lock"),
    ("rf_lock_losses", "count", "times the RF tracker lost lock after the first lock"),
    ("rf_relock_max_s", "s", "after each true blockage, the time until lock again (the worst)"),
    ("rf_mute_delay_max_s", "s", "after each true blockage starts, the time until the terminal "
     "muted (the worst; 0 when muted already)"),
    ("tx_availability_unblocked", "1", "transmit fraction of the unblocked time after the first "
     "lock"),
    ("end_stop_hits_<axis>", "count", "contacts of the axis with its end stops (runs with "
     "`stop_deg`): the samples where the stop torque turns non-zero"),
    ("end_stop_time_<axis>_s", "s", "total time the axis was in contact with an end stop"),
    ("end_stop_torque_peak_<axis>_nm", "N·m", "largest absolute end-stop torque on the axis"),
    ("unwind_count", "count", "cable unwinds: the tracker's decisions to take the azimuth the "
     "long way round, within `cable_wrap_deg` (runs with a cable wrap)"),
    ("unwind_time_s", "s", "total time the tracker was unwinding (from its decision until the "
     "azimuth was on its target again)"),
    ("unwind_muted_s", "s", "time muted from each unwind's decision until the terminal "
     "transmitted again after it: the transmit time the unwinds cost"),
)
"""Every KPI key a run reports: ``(pattern, unit, meaning)``. A pattern is a key, or a key with
placeholders (:data:`PLACEHOLDERS`) where one entry stands for a family (one per axis, per
estimator, per fault). The source of the generated KPI glossary."""


def describe(key: str) -> tuple[str, str, str] | None:
    """The :data:`GLOSSARY` entry whose pattern matches ``key`` (``None``: an undocumented key)."""
    import re

    for entry in GLOSSARY:
        pattern = re.escape(entry[0])
        for name, (regex, _) in PLACEHOLDERS.items():
            pattern = pattern.replace(re.escape(name), f"(?:{regex})")
        if re.fullmatch(pattern, key):
            return entry
    return None


def percentile(x, q: float) -> float:
    """``numpy.percentile(x, q)`` (its default ``linear`` method, the same bits) of a 1-D array,
    from one partition at the lower order statistic — numpy's partitions at four (both
    neighbours, the ends, for its NaN check), about six times the work on a run's 60 000
    samples. NaN if ``x`` holds a NaN, as numpy."""
    x = np.asarray(x, dtype=float).ravel()
    n = x.size
    if n == 0:
        return float(np.percentile(x, q))  # numpy's own error / warning
    quantile = np.true_divide(q, 100)
    virtual = (n - 1) * quantile  # Hyndman & Fan's 7th, as numpy computes it
    lo = int(min(max(np.floor(virtual), 0), n - 1))
    hi = min(lo + 1, n - 1)
    if np.isnan(x).any():
        return math.nan
    part = np.partition(x, lo)
    a = part[lo]
    b = part[lo + 1:].min() if hi > lo else a
    t = virtual - np.floor(virtual) if 0 <= virtual <= n - 1 else 0.0
    diff = b - a
    return float(b - diff * (1 - t) if t >= 0.5 else a + diff * t)


def pointing_kpis(error_rad: np.ndarray, suffix: str = "") -> dict:
    """RMS, 95th percentile and maximum pointing error [deg], and the time fraction within 0.2°.

    ``suffix`` goes before the unit (``"_all"`` → ``pointing_error_rms_all_deg``).
    """
    err = np.degrees(np.asarray(error_rad, dtype=float))
    if err.size == 0:
        return {}
    return {
        f"pointing_error_rms{suffix}_deg": float(np.sqrt(np.mean(err**2))),
        f"pointing_error_p95{suffix}_deg": percentile(err, 95),
        f"pointing_error_max{suffix}_deg": float(np.max(err)),
        f"time_within_0_2deg{suffix}_fraction": float(np.mean(err <= POINTING_LIMIT_DEG)),
    }


def acquisition_time(t, error_rad, threshold_deg: float = POINTING_LIMIT_DEG,
                     hold_s: float = ACQUISITION_HOLD_S) -> float | None:
    """First sample time from which the error stays ≤ ``threshold_deg`` for ``hold_s``.

    Parameters
    ----------
    t : array (n,)
        Sample times [s], increasing.
    error_rad : array (n,)
        Pointing error [rad].
    threshold_deg, hold_s : float
        The window ``[t_a, t_a + hold_s]`` (both ends included, 1 ns tolerance) must hold only
        samples within the threshold and must end inside the run.

    Returns
    -------
    float or None
        ``t_a`` [s], or ``None`` if no such window exists.
    """
    t = np.asarray(t, dtype=float)
    ok = np.degrees(np.asarray(error_rad, dtype=float)) <= threshold_deg  # NaN: not ok
    if t.size == 0:
        return None
    tol = 1e-9
    # The window from sample j is clean when the first bad sample at or after j comes later than
    # t_j + hold_s: O(n) with a reversed running minimum, no loop over start candidates.
    n = t.size
    idx = np.where(ok, n, np.arange(n))
    next_bad = np.minimum.accumulate(idx[::-1])[::-1]
    t_bad = np.append(t, np.inf)[next_bad]
    good = ok & (t_bad > t + hold_s + tol) & (t + hold_s <= t[-1] + tol)
    first = np.flatnonzero(good)
    return float(t[first[0]]) if first.size else None


def torque_kpis(tau: np.ndarray, limit: np.ndarray | None = None) -> dict:
    """Torque RMS and peak per axis [N·m], and the fraction of time at the limit."""
    tau = np.asarray(tau, dtype=float)
    out = {}
    for i, axis in enumerate(AXES):
        out[f"torque_rms_{axis}_nm"] = float(np.sqrt(np.mean(tau[:, i] ** 2)))
        out[f"torque_peak_{axis}_nm"] = float(np.max(np.abs(tau[:, i])))
        if limit is not None and np.isfinite(limit[i]):
            out[f"saturation_{axis}_fraction"] = float(
                np.mean(np.abs(tau[:, i]) >= limit[i] * (1 - 1e-12)))
    return out


def estimate_kpis(errors: dict) -> dict:
    """RMS, max and mean (bias) of estimate errors per axis; angles and rates in degrees.

    ``errors`` maps ``"<slot>.<group>"`` (e.g. ``"estimator.angle"``) to ``estimate − truth``
    (n, 3) in rad or rad/s. The statistics go through :func:`estimate_kpis_from_sums`, as a
    streamed run's do.
    """
    sums = []
    for err in errors.values():
        e = np.asarray(err, dtype=float)
        sums += [(np.sum(e[:, i]), np.sum(e[:, i] ** 2), np.max(np.abs(e[:, i])), e.shape[0])
                 for i in range(len(AXES))]
    return estimate_kpis_from_sums([(name,) for name in errors], np.array(sums).reshape(-1, 4))


def estimate_kpis_from_sums(groups, sums) -> dict:
    """:func:`estimate_kpis` from running sums (a streamed run keeps no per-sample errors).

    ``groups``: ``(name, …)`` per scored group of three axes, in the order of the rows of
    ``sums``; ``sums[j] = (Σe, Σe², max|e|, n)`` in rad (rad/s).
    """
    out = {}
    row = 0
    for group in groups:
        slot, kind = group[0].rsplit(".", 1)
        slot = slot.replace(".", "_")  # "estimators.cf" → estimators_cf_angle_rmse_…
        unit = "deg_s" if kind == "rate" else "deg"
        for axis in _truth_columns(group):
            s, ss, m, n = sums[row]
            out[f"{slot}_{kind}_rmse_{axis}_{unit}"] = float(np.degrees(np.sqrt(ss / n)))
            out[f"{slot}_{kind}_max_{axis}_{unit}"] = float(np.degrees(m))
            out[f"{slot}_{kind}_bias_{axis}_{unit}"] = float(np.degrees(s / n))
            row += 1
    return out


def _truth_columns(group) -> tuple[str, ...]:
    """The names of what a scored group estimates: the columns of its truth signal (``roll,
    pitch, yaw`` of ``vehicle_rpy``), the joint axes when the group does not say."""
    if len(group) < 3:
        return AXES
    from workbench.components.bus import TRUTH_SLOTS

    names = []
    for c in group[2]:
        slot = next(s for s in TRUTH_SLOTS if s.offset <= c < s.offset + s.size)
        names.append(slot.columns[c - slot.offset])
    return tuple(names)


def transmit_state(t, error_deg, **logic) -> np.ndarray:
    """The terminal's transmit state per sample (1 transmitting, 0 muted), for logging.

    ``logic``: ``mute_threshold_deg`` (0.5), ``mute_delay_s`` (0.05), ``resume_deg`` (0.2),
    ``resume_dwell_s`` (0), ``start_muted`` (True); see :mod:`workbench.compliance`. For a run
    streamed in chunks use :class:`workbench.scoring.compliance.MuteLogic` (it keeps its state).
    """
    from workbench.scoring.compliance import transmit_state as state

    return state(t, error_deg, **logic)


def compliance_kpis(report) -> dict:
    """Flat KPI keys of a :class:`workbench.scoring.compliance.ComplianceReport`."""
    return {
        "tx_fraction": report.tx_fraction,
        "muted_fraction": report.muted_fraction,
        "mute_count": report.mute_count,
        "cfr25222_transmit_violations": len(report.transmit_violations),  # (a)
        "cfr25222_transmit_violation_s": report.transmit_violation_s,
        "cfr25222_late_mutes": len(report.late_mutes),  # (b)
        "cfr25222_early_resumes": len(report.early_resumes),  # (c)
        "cfr25222_violations": report.violations,
        "cfr25222_pass": report.passed,
    }


def end_stop_kpis(t, stop_torque, axes) -> dict:
    """The end stops' KPIs of the axes ``axes`` (3 bools) from the logged stop torque (n, 3):
    contacts (rising edges of a non-zero torque), time in contact, peak torque."""
    t = np.asarray(t, dtype=float)
    st = np.asarray(stop_torque, dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    out: dict[str, float] = {}
    for a, axis in enumerate(AXES):
        if not axes[a] or t.size == 0:
            continue
        on = st[:, a] != 0.0
        out[f"end_stop_hits_{axis}"] = int(np.count_nonzero(on & ~np.concatenate([[False],
                                                                                 on[:-1]])))
        out[f"end_stop_time_{axis}_s"] = float(np.count_nonzero(on) * dt)
        out[f"end_stop_torque_peak_{axis}_nm"] = float(np.max(np.abs(st[:, a])))
    return out


def unwind_kpis(t, active, tx) -> dict:
    """The cable wrap's KPIs from the tracker's ``unwind_active`` and the transmit state, on the
    log time base: the number of unwinds (rising edges), their total time, and the time muted from
    each unwind's start until the first transmitting sample after its end."""
    t = np.asarray(t, dtype=float)
    on = np.asarray(active, dtype=float) >= 1.0
    tx = np.asarray(tx) > 0
    if t.size == 0:
        return {}
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    starts = np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))
    muted = 0
    for j in starts:
        end = j + int(np.argmin(on[j:])) if not on[j:].all() else t.size
        back = np.flatnonzero(tx[end:])
        stop = end + int(back[0]) if back.size else t.size
        muted += int(np.count_nonzero(~tx[j:stop]))
    return {"unwind_count": int(starts.size), "unwind_time_s": float(np.count_nonzero(on) * dt),
            "unwind_muted_s": float(muted * dt)}


def run_kpis(t, error_rad, tau=None, tau_limit=None, estimate_errors=None, *, tx=None,
             acquisition_deg: float = POINTING_LIMIT_DEG, hold_s: float = ACQUISITION_HOLD_S,
             mute: dict | None = None) -> dict:
    """Every KPI of a finished run (the keys are listed in the module docstring).

    Parameters
    ----------
    t : array (n,)
        Sample times [s].
    error_rad : array (n,)
        True pointing error [rad].
    tau : array (n, 3), optional
        Applied torque [N·m].
    tau_limit : array (3,), optional
        Torque limit per axis (``inf``: unlimited).
    estimate_errors : dict, optional
        ``estimate − truth`` per group, as for :func:`estimate_kpis`.
    tx : array (n,), optional
        The transmit state if already computed (e.g. logged chunk by chunk with
        :class:`~workbench.scoring.compliance.MuteLogic`); computed with ``mute`` otherwise.
    acquisition_deg, hold_s : float
        The acquisition criterion (:func:`acquisition_time`).
    mute : dict, optional
        Mute-logic keywords of :func:`transmit_state`.
    """
    from workbench.scoring.compliance import check

    t = np.asarray(t, dtype=float)
    err = np.asarray(error_rad, dtype=float)
    t_a = acquisition_time(t, err, acquisition_deg, hold_s)
    # Acquired = confirmed: the error has stayed within the threshold for hold_s (a terminal
    # declares lock after such a dwell). The tracking phase starts at the confirmation.
    t_lock = None if t_a is None else t_a + hold_s
    out = {"acquisition_time_s": t_lock}
    tracking = err if t_lock is None else err[t >= t_lock - 1e-9]
    out.update(pointing_kpis(tracking))
    out.update(pointing_kpis(err, "_all"))
    if tau is not None and len(tau):
        out.update(torque_kpis(tau, tau_limit))
    if estimate_errors:
        out.update(estimate_kpis(estimate_errors))
    if t.size:
        err_deg = np.degrees(err)
        if tx is None:
            tx = transmit_state(t, err_deg, **(mute or {}))
        out.update(compliance_kpis(check(t, err_deg, tx)))
    return out
