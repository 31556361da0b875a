"""Driving one sensor offline on a recorded truth: the same compiled step and noise preparation as
in a run, without the plant (tests, noise studies, feeding estimators from a recorded truth)."""

from __future__ import annotations

import functools

import numba as nb
import numpy as np

from workbench.components import STEP_FUNCTION, bus as B

_F1, _F2, _I1 = nb.types.float64[::1], nb.types.float64[:, ::1], nb.types.int64[::1]


_DRIVE_SIGNATURE = nb.types.int64(STEP_FUNCTION, _F1, _I1, _F1, nb.types.int64, _F2, _F1,
                                  nb.types.int64, nb.types.int64, nb.types.float64, nb.types.int64,
                                  nb.types.int64, _F2)


def drive_loop(step, f, i, s, every, truth, bus, k0, n, dt, out_offset, row0, out):
    """Plant steps ``k0 … k0+n-1`` offline: loop block from ``truth`` (one row per step, or one
    row held), ``bus[TIME] = k·dt``, the step on ``k % every == 0``, its slot into ``out``."""
    return _drive_kernel()(step, f, i, s, every, truth, bus, k0, n, dt, out_offset, row0, out)


@functools.cache
def _drive_kernel():
    """:func:`_drive_loop` compiled at its signature on the first call, not when the module is
    imported: the component discovery imports this module in every run, which never drives a
    sensor offline."""
    return nb.njit(_DRIVE_SIGNATURE, cache=True)(_drive_loop)


def _drive_loop(step, f, i, s, every, truth, bus, k0, n, dt, out_offset, row0, out):
    width = out.shape[1]
    row = row0
    for r in range(n):
        k = k0 + r
        src = 0 if truth.shape[0] == 1 else r
        for c in range(truth.shape[1]):
            bus[c] = truth[src, c]
        bus[B.TIME] = k * dt
        if k % every == 0:
            step(f, i, s, bus, k)
            for c in range(width):
                out[row, c] = bus[out_offset + c]
            row += 1
    return row


def with_chain_truth(truth: np.ndarray, dh=None) -> np.ndarray:
    """Truth rows extended by ``R_vehicle_dish`` and the joint axes at their joint angles
    (:data:`workbench.components.bus.R_VD`, :data:`~workbench.components.bus.JOINT_AXES`); ``dh``: a packed DH
    vector (default the paper's chain)."""
    from workbench.models.kinematics import DHParams
    from workbench.models.kinematics_nb import fill_chain_truth, pack_dh

    dh = pack_dh(DHParams.paper()) if dh is None else np.asarray(dh, dtype=float)
    out = np.zeros((truth.shape[0], max(B.TRUTH_SIZE, truth.shape[1])))
    out[:, :truth.shape[1]] = truth
    fill_chain_truth(dh, out)
    return out


def drive(stage, truth, n: int, *, dt: float, k0: int = 0, chunk: int | None = None,
          dh=None) -> np.ndarray:
    """Run one sensor stage offline for ``n`` plant steps; its output at each of its samples.

    Parameters
    ----------
    stage : workbench.sim.build.Stage
        A freshly built sensor (e.g. from :func:`workbench.sim.build.build_stages`); its noise
        streams start at sample 0 and advance as it is driven.
    truth : array_like, shape (n, m) or (m,)
        Loop-block rows (:mod:`workbench.components.bus` offsets, ``m <= TRUTH_SIZE``), one per plant
        step, or one row held throughout; ``bus[TIME]`` is overwritten with ``k·dt``, and the
        chain columns are computed from the joint angles (:func:`with_chain_truth`, with ``dh``).
    n : int
        Plant steps.
    dt : float
        Plant step [s].
    k0 : int
        First plant step (0 for a sensor with noise: its streams start at sample 0).
    chunk : int, optional
        Plant steps per ``prepare`` call (default: all at once), like the runner's chunks.

    Returns
    -------
    ndarray, shape (samples, slot width)
    """
    truth = np.ascontiguousarray(np.atleast_2d(truth), dtype=float)
    if truth.shape[0] not in (1, n):
        raise ValueError(f"truth: expected 1 or {n} rows, got {truth.shape[0]}")
    truth = with_chain_truth(truth, dh)  # the chain's columns, as the loop writes them
    slot = stage.slots[0]
    bus = np.zeros(max(s.offset + s.size for s in stage.slots))  # every slot it writes
    every = stage.every
    out = np.empty((-(-(k0 + n) // every) - -(-k0 // every), slot.size))
    chunk = n if chunk is None else chunk
    s = stage.component.init(stage.model, -(-chunk // every) + 1)  # sized for these chunks
    row = 0
    for a in range(0, n, chunk):
        m = min(chunk, n - a)
        if stage.model.prepare is not None:
            stage.model.prepare(s, k0 + a, m)
        part = truth if truth.shape[0] == 1 else np.ascontiguousarray(truth[a:a + m])
        row = drive_loop(stage.step, stage.f, stage.i, s, every, part, bus, k0 + a, m, dt,
                         slot.offset, row, out)
    stage.s = s
    return out[:row]
