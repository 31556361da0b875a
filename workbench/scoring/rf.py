"""KPIs of RF tracking, from the truth of the run: what the terminal's pointing cost the link, how
it acquired, lost and re-acquired the signal, and whether it muted when it lost it.

A run with a ``beacon`` sensor records, besides the pointing error and the transmit state, the true
line of sight and vehicle attitude (to know when the satellite was really behind a blockage
sector), the slant range, the receiver's reading, and the RF tracker's ``locked`` flag when there
is one. The satellite counts as *blocked* while the obstructions on its path — the sectors the
true line of sight is in and the scheduled ``outages``, their losses added as the receiver adds
them — take the beacon's noise-free peak C/N0 (the link budget at the true range) below the
receiver's own ``lock_threshold_dbhz``: a partial obstruction the receiver still detects through
(a few dB of foliage) is not a blockage. Then:

- ``rf_pointing_loss_mean_db`` / ``_p95_db``: the gain lost to the *true* pointing error through the
  beacon's antenna pattern (tracking phase; a conical scan pays its nutation here);
- ``rf_cn0_mean_dbhz``: the receiver's mean reading over the unblocked tracking phase;
- ``rf_blocked_fraction``: the time the satellite was blocked (truth);
- ``rf_time_to_lock_s``: the first time the tracker declared lock; ``rf_lock_losses``: how often it
  lost it after that;
- ``rf_relock_max_s``: after each true blockage ends, the time to lock again (the worst);
- ``rf_mute_delay_max_s``: after each true blockage starts, the time until the terminal muted
  (the worst; 0 when it was muted already);
- ``tx_availability_unblocked``: the transmit fraction of the unblocked time after the first lock.

Keys that do not apply (no tracker, no blockage) are left out.
"""

from __future__ import annotations

import numpy as np

from workbench.components import bus as B
from workbench.scoring.kpi import percentile


def recorded_columns(stages) -> dict[str, int]:
    """The bus columns the RF KPIs need (empty without a beacon), by name."""
    beacons = [st for st in stages if st.kind == "sensor" and st.component.name == "beacon"]
    if not beacons:
        return {}
    cols = {f"los_{j}": B.LOS + j for j in range(3)}
    cols.update({f"rpy_{j}": B.VEH_RPY + j for j in range(3)})
    cols["range"] = B.SLANT_RANGE
    slot = beacons[0].slots[0]
    cols["cn0"] = slot.offset + slot.columns.index("cn0_dbhz")
    for st in stages:
        for s in st.slots:
            if "locked" in s.columns and st.kind == "estimator":
                cols["locked"] = s.offset + s.columns.index("locked")
                return cols
    return cols


def _vehicle_directions(los, rpy) -> np.ndarray:
    """The line of sight in vehicle axes: ``R_world_vehicleᵀ · los`` per row."""
    cr, sr = np.cos(rpy[:, 0]), np.sin(rpy[:, 0])
    cp, sp = np.cos(rpy[:, 1]), np.sin(rpy[:, 1])
    cy, sy = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    R = np.empty((len(rpy), 3, 3))  # Rz(yaw)·Ry(pitch)·Rx(roll)
    R[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1)
    R[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1)
    R[:, 2] = np.stack([-sp, cp * sr, cp * cr], -1)
    return np.einsum("nji,nj->ni", R, los)


def blocked(los, rpy, sectors) -> np.ndarray:
    """Whether the true line of sight is inside one of the beacon's blockage sectors (its
    config's ``blockage`` tables), per row."""
    from workbench.models.rf import vehicle_az_el

    out = np.zeros(len(los), dtype=bool)
    if not sectors:
        return out
    az, el = vehicle_az_el(_vehicle_directions(los, rpy))
    for s in sectors:
        a0, a1 = np.radians(s.az_min_deg), np.radians(s.az_max_deg)
        width = (a1 - a0) % (2 * np.pi) or 2 * np.pi
        inside = ((az - a0) % (2 * np.pi) <= width) & (np.radians(s.el_min_deg) <= el) & (
            el <= np.radians(s.el_max_deg))
        out |= inside
    return out


def obstruction_loss_db(t, los, rpy, beacon_cfg) -> np.ndarray:
    """The beacon's loss [dB] on its path per row: the ``loss_db`` of every blockage sector the
    true line of sight is in and of every scheduled outage at ``t``, added (``inf``: a full
    block)."""
    t = np.asarray(t, dtype=float)
    loss = np.zeros(t.size)
    for sector in beacon_cfg.blockage:
        loss[blocked(los, rpy, [sector])] += sector.loss_db
    for o in beacon_cfg.outages:  # [start, start + duration), as the receiver applies it
        loss[(t >= o.start_s - 1e-9) & (t < o.start_s + o.duration_s - 1e-9)] += o.loss_db
    return loss


def _starts(mask) -> np.ndarray:
    """Indices where ``mask`` turns on."""
    m = mask.astype(np.int8)
    return np.flatnonzero(np.diff(np.r_[0, m]) == 1)


def rf_kpis(t, error_rad, tx, values: dict[str, np.ndarray], beacon_cfg, t_lock=None) -> dict:
    """The RF KPIs (module doc) of a run: ``values`` the :func:`recorded_columns` per sample,
    ``beacon_cfg`` the beacon's config section, ``t_lock`` the start of the tracking phase (the
    pointing-loss statistics are over it; the whole run when ``None``)."""
    t = np.asarray(t, dtype=float)
    from workbench.models.rf import aperture_of

    ant = aperture_of(beacon_cfg)
    track = np.ones(t.size, dtype=bool) if t_lock is None else t >= t_lock - 1e-9
    out: dict = {}
    if not t.size:
        return out
    err = np.asarray(error_rad, dtype=float)[track]
    # the exact pattern on a uniform grid of 1025 angles up to the largest error, interpolated
    # linearly (by the grid's index, no search): the pattern is smooth at that spacing — near the
    # boresight the loss is ≈ 12·(θ/θ_3dB)² dB, whose interpolation error is below
    # 12/θ_3dB²·Δθ²/4, ~10⁻⁷ dB for errors within the main lobe — and evaluating it at every
    # sample costs ~0.5 µs each
    top = max(float(np.max(err, initial=0.0)), 1e-9)
    grid = np.linspace(0.0, top, 1025)
    table = ant.peak_gain_dbi - np.asarray(ant.gain_dbi(grid))
    step = grid[1] - grid[0]
    j = np.minimum((err / step).astype(np.intp), grid.size - 2)
    loss = table[j] + (err - grid[j]) / step * (table[j + 1] - table[j])
    if loss.size:
        out["rf_pointing_loss_mean_db"] = float(np.mean(loss))
        out["rf_pointing_loss_p95_db"] = percentile(loss, 95)
    los = rpy = None  # the true geometry per sample: only a blockage map needs it
    if beacon_cfg.blockage:
        los = np.stack([values[f"los_{j}"] for j in range(3)], -1)
        rpy = np.stack([values[f"rpy_{j}"] for j in range(3)], -1)
    from workbench.models.rf import link_of

    loss_db = obstruction_loss_db(t, los, rpy, beacon_cfg)
    with np.errstate(invalid="ignore"):  # inf − inf of a full block at an infinite margin
        peak = link_of(beacon_cfg, ant).cn0_dbhz(values["range"])
        hidden = ~(peak - loss_db >= beacon_cfg.lock_threshold_dbhz)
    if beacon_cfg.blockage or beacon_cfg.outages:
        out["rf_blocked_fraction"] = float(np.mean(hidden))
    clear = track & ~hidden
    if np.any(clear):
        out["rf_cn0_mean_dbhz"] = float(np.mean(values["cn0"][clear]))
    tx = np.asarray(tx)
    if "locked" in values:
        locked = values["locked"] > 0.5
        first = np.flatnonzero(locked)
        out["rf_time_to_lock_s"] = float(t[first[0]]) if first.size else None
        if first.size:
            after = locked[first[0]:]
            out["rf_lock_losses"] = int(np.sum(np.diff(after.astype(np.int8)) == -1))
            unblocked = ~hidden[first[0]:]
            if np.any(unblocked):
                out["tx_availability_unblocked"] = float(np.mean(tx[first[0]:][unblocked] > 0))
        relocks = []
        for j in _starts(~hidden)[1:] if hidden[0] else _starts(~hidden):
            if j == 0:
                continue
            again = np.flatnonzero(locked[j:])
            relocks.append(float(t[j + again[0]] - t[j]) if again.size else np.inf)
        if relocks:
            out["rf_relock_max_s"] = float(max(relocks))
    delays = []
    for j in _starts(hidden):
        muted = np.flatnonzero(tx[j:] == 0)
        delays.append(float(t[j + muted[0]] - t[j]) if muted.size else np.inf)
    if delays:
        out["rf_mute_delay_max_s"] = float(max(delays))
    return out
