"""What every sensor builder shares: its name, its rate, pre-drawn noise per chunk, offline driving.

Random numbers never come from numba's global state. Each sensor owns the generator
``ctx.rng("sensors.<name>")`` and spawns one child stream per noise term from it; ``prepare(k0, n)``
draws the noise of the sensor samples that fall in plant steps ``[k0, k0 + n)`` from those streams,
sequentially, into rows of the state array. So a realisation depends only on the seed and the
sensor's name: not on the chunk length, not on the other sensors, and switching one noise term on
or off leaves the others' realisations as they were.
"""

from __future__ import annotations

import math

import numpy as np

from workbench.sim import bus as B
from workbench.errors import WorkbenchError
from workbench.sensors import _kernels as K


def sensor_name(cfg, ctx, name: str | None) -> str:
    """The scenario's name for this sensor section (``[sensors.<name>]``): given, or the build
    context's component name (``"sensors.<name>"``)."""
    if name:
        return name
    full = getattr(ctx, "name", "")
    if full.startswith("sensors."):
        return full[len("sensors."):]
    raise WorkbenchError("sensor name unknown: build it through the runner or pass name=...")


def period(ctx, rate_hz: float | None, where: str) -> tuple[int, float]:
    """(plant steps per sample, sample period [s]); ``None`` is the plant rate."""
    every = 1 if rate_hz is None else ctx.every(rate_hz, f"{where}.rate_hz")
    return every, every * ctx.dt


def latency_samples(latency_s: float, sample_dt: float, where: str) -> int:
    """A latency as a whole number of sensor samples (an error otherwise)."""
    n = latency_s / sample_dt
    if abs(n - round(n)) > 1e-9 * max(1.0, n):
        raise WorkbenchError(f"{where}.latency_s: {latency_s:g} s is not a whole number of "
                             f"sensor samples ({sample_dt:g} s each)")
    return int(round(n))


def chunk_capacity(ctx, every: int) -> int:
    """Noise rows the runner's chunks need (``prepare`` grows the state if a caller needs more)."""
    from workbench.sim import runner

    return int(math.ceil(runner.CHUNK_SECONDS * ctx.plant_hz / every)) + 1


def make_prepare(built, noise_offset: int, width: int, fill):
    """``prepare(k0, n)`` for ``built``: size the chunk's noise rows, let ``fill`` draw them.

    ``fill(first_sample, rows, s)`` writes ``rows`` (m, width), one per sensor sample in the chunk,
    global sample indices ``first_sample …``; ``s`` is the state (for carried noise states).
    """

    def prepare(k0: int, n: int, like=None) -> None:
        """``like``: the same sensor (same configuration and seed) of another run that has just
        prepared this chunk; its rows are copied instead of drawn again (batched runs)."""
        every = built.every
        j_a, j_b = -(-k0 // every), -(-(k0 + n) // every)
        s = built.s
        if int(s[K.S_NEXT]) != j_a:
            raise RuntimeError(f"{built.name}: chunk starts at sample {j_a}, expected "
                               f"{int(s[K.S_NEXT])} (chunks must run in order, once each)")
        need = noise_offset + width * (j_b - j_a)
        if s.size < need:  # a caller with longer chunks than the runner's: grow, keep the state
            grown = np.zeros(need)
            grown[:noise_offset] = s[:noise_offset]
            built.s = s = grown
        s[K.S_J0] = j_a
        if like is not None:
            s[noise_offset:need] = like.s[noise_offset:need]
        else:
            fill(j_a, s[noise_offset:need].reshape(j_b - j_a, width), s)
        s[K.S_NEXT] = j_b

    return prepare


def with_chain_truth(truth: np.ndarray, dh=None) -> np.ndarray:
    """Truth rows extended by ``R_vehicle_dish`` and the joint axes at their joint angles
    (:data:`workbench.sim.bus.R_VD`, :data:`~workbench.sim.bus.JOINT_AXES`); ``dh``: a packed DH vector
    (default the paper's chain)."""
    from workbench.models.kinematics import DHParams
    from workbench.models.kinematics_nb import pack_dh
    from workbench.sim.runner import fill_chain_truth

    dh = pack_dh(DHParams.paper()) if dh is None else np.asarray(dh, dtype=float)
    out = np.zeros((truth.shape[0], max(B.TRUTH_SIZE, truth.shape[1])))
    out[:, :truth.shape[1]] = truth
    fill_chain_truth(dh, out)
    return out


def drive(built, truth, n: int, *, dt: float, k0: int = 0, chunk: int | None = None,
          dh=None) -> np.ndarray:
    """Run one built sensor offline for ``n`` plant steps; its output at each of its samples.

    The same compiled step and ``prepare`` as in :func:`workbench.sim.runner.simulate`, without the
    plant: for tests, noise studies and feeding estimators from a recorded truth.

    Parameters
    ----------
    built : workbench.sim.runner.Built
        From a sensor's ``build``.
    truth : array_like, shape (n, m) or (m,)
        Truth block rows (:mod:`workbench.bus` offsets, ``m <= TRUTH_SIZE``), one per plant step,
        or one row held throughout; ``bus[TIME]`` is overwritten with ``k·dt``, and the chain
        columns are computed from the joint angles (:func:`with_chain_truth`, with ``dh``).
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
    truth = with_chain_truth(truth, dh)  # the chain's columns, as the runner's loop writes them
    slot = built.slots[0]
    bus = np.zeros(max(s.offset + s.size for s in built.slots))
    every = built.every
    out = np.empty((-(-(k0 + n) // every) - -(-k0 // every), slot.size))
    chunk = n if chunk is None else chunk
    row = 0
    for a in range(0, n, chunk):
        m = min(chunk, n - a)
        if built.prepare is not None:
            built.prepare(k0 + a, m)
        part = truth if truth.shape[0] == 1 else np.ascontiguousarray(truth[a:a + m])
        row = K.drive_loop(built.step, built.f, built.i, built.s, every, part, bus, k0 + a, m,
                           dt, slot.offset, row, out)
    return out[:row]
