"""The multirate simulation runner: one compiled loop over plant steps, components in slots.

Time base: an integer step counter at the plant rate; a component runs when ``k % every == 0``
(its rate is a whole fraction of the plant rate) and its outputs are held on the bus until its next
update (zero-order hold). The controller's output reaches the plant ``latency`` steps later.

Per step ``k`` (time ``t_k = k·dt``, state ``x_k``) the loop

1. writes the truth block of the bus (:mod:`workbench.bus`): ``x_k`` and the vehicle motion at ``t_k``,
2. runs the due sensors, estimator and controller (each a compiled ``step(f, i, s, bus, k)``),
3. applies the delayed, saturated torque (plus the scenario's open-loop input) for one RK4 step,
4. copies the bus into the record on log ticks — so row ``j`` is the whole signal state at ``t_k``.

No Python runs per step: vehicle motion and open-loop inputs are sampled in bulk per chunk, the loop
is one numba function taking the components' step functions as arguments (compiled once per
combination and cached), and kinematics / pointing error are computed in bulk per chunk. Chunks
(a few seconds of simulated time) let the log stream to disk.
"""

from __future__ import annotations

import math
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numba as nb
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.sim import bus as B

# A literal copy of the bus truth layout this file's compiled kernels were built with (see
# workbench.sim.bus.check_layout): editing it is what makes numba recompile them.
B.check_layout("workbench.sim.runner", (0, 1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 32, 41, 50))
from workbench.errors import Diverged, Terminated, WorkbenchError
from workbench.models.inputs import open_loop_torque, read_torque_table
from workbench.models.kinematics_nb import chain_frames, pack_dh, rpy_rotation, wrap
from workbench.models.plant.siso import net_torque, pack_params, step_axis

CHUNK_SECONDS = 10.0

from workbench.models.plant.friction import LAWS as _LAWS  # noqa: E402

_LAW_NAMES = {code: name for name, code in _LAWS.items()}


@nb.njit(B.STEP_SIGNATURE, cache=True)
def noop_step(f, i, s, bus, k):
    """The empty slot: a component that does nothing."""
    return


@dataclass
class Built:
    """A component ready for the loop (MuJoCo-style model/data split).

    ``f``/``i`` are its immutable float/int parameters (bus offsets live in ``i``), ``s`` its state,
    ``every`` its period in plant steps, ``slots`` the bus slots it writes (logged as topics).
    ``prepare(k0, n)``, if given, runs in Python before each chunk of ``n`` plant steps from step
    ``k0`` (once per chunk, never per step): e.g. a sensor drawing that chunk's noise from its own
    random stream into its state array.
    """

    name: str
    step: Callable = noop_step
    f: np.ndarray = field(default_factory=lambda: np.zeros(1))
    i: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    s: np.ndarray = field(default_factory=lambda: np.zeros(1))
    every: int = 1
    slots: list = field(default_factory=list)
    latency: int = 0
    prepare: Callable | None = None
    truth: dict = field(default_factory=dict)
    """Estimates to score: ``{column prefix in slots[0]: truth slot}``, e.g. ``{"angle": "q"}``;
    the runner logs and summarises ``estimate − truth`` (the component never sees the truth)."""


EMPTY = Built("none")
_NEVER = 1 << 50  # the period of an empty slot: due at step 0 only


class _StepAddress(nb.core.types.WrapperAddressProtocol):
    """A compiled step passed to the loop by its machine address.

    Handing the loop a dispatcher makes numba look its compiled wrapper up on every call (about
    40 µs per function argument); this resolves it once per process.
    """

    def __init__(self, dispatcher):
        from numba.experimental.function_type import _get_wrapper_address

        self.dispatcher = dispatcher  # keeps the code alive
        self.address = _get_wrapper_address(dispatcher, B.STEP_SIGNATURE)

    def __wrapper_address__(self):
        return self.address

    def signature(self):
        return B.STEP_SIGNATURE


_RESOLVED: dict = {}


def _resolved(step):
    """The loop argument for a component's step function (:class:`_StepAddress`, cached)."""
    key = id(step)
    hit = _RESOLVED.get(key)
    if hit is None or hit.dispatcher is not step:
        try:
            hit = _RESOLVED[key] = _StepAddress(step)
        except Exception:  # not a compiled dispatcher of the step type: let numba type it
            return step
    return hit

MAX_SENSORS = 4
"""Sensor slots of the loop (e.g. dish IMU, base gyro, encoders, heading aid)."""


def rng_for(seed: int, component: str) -> np.random.Generator:
    """The random stream of one component: independent of which other components exist."""
    key = zlib.crc32(component.encode())
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(key,)))


def every_from_rate(rate_hz: float, plant_hz: float, what: str) -> int:
    """Plant steps per update; the rate must be a whole fraction of the plant rate."""
    ratio = plant_hz / rate_hz
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise WorkbenchError(f"{what}: {rate_hz:g} Hz is not a whole fraction of the plant rate "
                             f"{plant_hz:g} Hz")
    return n


@nb.njit(cache=True, inline="always")
def _score_pointing(bus, R, pointing):
    """True boresight (world) and its angle to the line of sight, into the bus truth block.

    ``R`` is ``R_vehicle_dish`` (9-tuple) at the step's joint angles."""
    Rv = rpy_rotation(bus[B.VEH_RPY], bus[B.VEH_RPY + 1], bus[B.VEH_RPY + 2])
    b0 = R[0] * pointing[3] + R[1] * pointing[4] + R[2] * pointing[5]
    b1 = R[3] * pointing[3] + R[4] * pointing[4] + R[5] * pointing[5]
    b2 = R[6] * pointing[3] + R[7] * pointing[4] + R[8] * pointing[5]
    w0 = Rv[0] * b0 + Rv[1] * b1 + Rv[2] * b2
    w1 = Rv[3] * b0 + Rv[4] * b1 + Rv[5] * b2
    w2 = Rv[6] * b0 + Rv[7] * b1 + Rv[8] * b2
    bus[B.BORESIGHT], bus[B.BORESIGHT + 1], bus[B.BORESIGHT + 2] = w0, w1, w2
    l0, l1, l2 = pointing[0], pointing[1], pointing[2]
    c0, c1, c2 = w1 * l2 - w2 * l1, w2 * l0 - w0 * l2, w0 * l1 - w1 * l0
    bus[B.POINTING_ERROR] = math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2),
                                       w0 * l0 + w1 * l1 + w2 * l2)


@nb.njit(cache=True, inline="always")
def chain_truth(dh, q0, q1, q2, out):
    """``R_vehicle_dish`` and the joint axes at the true angles into the truth block ``out`` (the
    bus, or a truth row), at :data:`~workbench.sim.bus.R_VD` and :data:`~workbench.sim.bus.JOINT_AXES`;
    returned too, as tuples."""
    R, z0, z1, z2 = chain_frames(dh, 0, q0, q1, q2)
    for c in range(9):
        out[B.R_VD + c] = R[c]
    for c in range(3):
        out[B.JOINT_AXES + c] = z0[c]
        out[B.JOINT_AXES + 3 + c] = z1[c]
        out[B.JOINT_AXES + 6 + c] = z2[c]
    return R, z0, z1, z2


@nb.njit(cache=True)
def fill_chain_truth(dh, rows):
    """:func:`chain_truth` for every truth row (offline driving of sensors)."""
    for r in range(rows.shape[0]):
        chain_truth(dh, rows[r, B.Q], rows[r, B.Q + 1], rows[r, B.Q + 2], rows[r])


@nb.njit(cache=True, inline="always")
def _due(k0, every):
    """The first step ``k ≥ k0`` with ``k % every == 0``."""
    return (k0 + every - 1) // every * every


_F1, _F2, _I1 = nb.types.float64[::1], nb.types.float64[:, ::1], nb.types.int64[::1]
_SLOT = (B.STEP_FUNCTION, _F1, _I1, _F1, nb.types.int64)
_CHUNK_SIGNATURE = nb.types.int64(
    nb.types.int64, nb.types.int64, nb.types.float64, nb.types.int64, _F2, _F1, nb.types.boolean,
    _F1, _F2, *(_SLOT * (MAX_SENSORS + 4)), _F2, nb.types.int64, _F1, nb.types.int64, _F2, _F1,
    _F1, _I1, _I1, _I1, _I1, _F2, _I1)


@nb.njit(_CHUNK_SIGNATURE, cache=True)
def run_chunk(k0, n, dt, law, pp, x, coupling, dh, exo,
              s0_step, s0_f, s0_i, s0_s, s0_every, s1_step, s1_f, s1_i, s1_s, s1_every,
              s2_step, s2_f, s2_i, s2_s, s2_every, s3_step, s3_f, s3_i, s3_s, s3_every,
              flt_step, flt_f, flt_i, flt_s, flt_every,
              est_step, est_f, est_i, est_s, est_every,
              trk_step, trk_f, trk_i, trk_s, trk_every,
              ctrl_step, ctrl_f, ctrl_i, ctrl_s, ctrl_every,
              ring, latency, bus, rec_every, rec, pointing, rate_limit, status,
              est_cols, truth_cols, angle, sums, rec_cols):
    """Advance ``n`` plant steps from global step ``k0``; returns the number of record rows.

    Divergence: when a step leaves an axis with a non-finite state or a rate beyond
    ``rate_limit[axis]``, the loop stops after recording that step (if it is a log tick) and sets
    ``status = [k, axis]`` (``status[0] = -1`` otherwise).

    Scored estimates: on log ticks, ``sums[j] += (e, e², —, 1)`` and ``sums[j, 2] = max |e|`` for
    ``e = bus[est_cols[j]] − bus[truth_cols[j]]`` (angles, ``angle[j] == 1``, the shorter way
    round) — the estimate KPIs without keeping per-sample errors.

    ``rec_cols``: the bus entries copied into a record row (``rec`` has that many columns); empty:
    the whole bus. A run that is neither logged nor kept records only what its KPIs read.

    ``x = [q(3), qd(3)]`` and ``ring`` (controller-output delay line) are updated in place.
    ``pointing = [line of sight (world, 3), boresight (dish frame, 3)]``: on log ticks the true
    boresight and pointing error are computed here (no per-chunk numpy kinematics).
    ``exo[i] = [vehicle rpy(3), omega(3), alpha(3), open-loop torque(3), linear accel(3),
    mean alpha over the step(3)]`` at step ``k0 + i``. Sensor slots run in order 0..3 (the sensors of a scenario, then empty ones), then
    the fault slot (:mod:`workbench.sensors.faults`) on what they wrote.
    """
    nring = ring.shape[0]
    row = 0
    # The next step each slot is due at (k % every == 0): one comparison per slot and step, where a
    # modulo would cost an integer division (tens of cycles) per slot and step.
    n0, n1, n2, n3 = _due(k0, s0_every), _due(k0, s1_every), _due(k0, s2_every), _due(k0, s3_every)
    ne, nt, nc, nr = _due(k0, est_every), _due(k0, trk_every), _due(k0, ctrl_every), \
        _due(k0, rec_every)
    nf = _due(k0, flt_every)
    slot = k0 % nring  # the ring entry written at step k; the one read is `latency` behind
    for i in range(n):
        k = k0 + i
        bus[B.TIME] = k * dt
        for a in range(3):
            bus[B.Q + a] = x[a]
            bus[B.QD + a] = x[3 + a]
            bus[B.VEH_RPY + a] = exo[i, a]
            bus[B.VEH_OMEGA + a] = exo[i, 3 + a]
            bus[B.VEH_ALPHA + a] = exo[i, 6 + a]
            bus[B.VEH_ACCEL + a] = exo[i, 12 + a]
        # The chain at the step's true angles, once for everyone: the sensors read it from the
        # truth block, the coupling and the scoring use it here.
        R, z0, z1, z2 = chain_truth(dh, x[0], x[1], x[2], bus)
        if k == n0:
            s0_step(s0_f, s0_i, s0_s, bus, k)
            n0 += s0_every
        if k == n1:
            s1_step(s1_f, s1_i, s1_s, bus, k)
            n1 += s1_every
        if k == n2:
            s2_step(s2_f, s2_i, s2_s, bus, k)
            n2 += s2_every
        if k == n3:
            s3_step(s3_f, s3_i, s3_s, bus, k)
            n3 += s3_every
        if k == nf:  # sensor faults, on what the sensors have just written
            flt_step(flt_f, flt_i, flt_s, bus, k)
            nf += flt_every
        if k == ne:
            est_step(est_f, est_i, est_s, bus, k)
            ne += est_every
        if k == nt:
            trk_step(trk_f, trk_i, trk_s, bus, k)
            nt += trk_every
        if k == nc:
            ctrl_step(ctrl_f, ctrl_i, ctrl_s, bus, k)
            nc += ctrl_every
        for a in range(3):
            ring[slot, a] = bus[B.TAU_CMD + a]
        delayed = slot - latency
        if delayed < 0:
            delayed += nring
        slot += 1
        if slot == nring:
            slot = 0
        scoring = k == nr
        if scoring:  # score before the step changes x (the record row is the state at t_k)
            nr += rec_every
            _score_pointing(bus, R, pointing)
        for a in range(3):
            J = pp[a, 0]
            alpha = 0.0
            if coupling:  # the base's angular acceleration about the joint axis
                z = z0 if a == 0 else (z1 if a == 1 else z2)
                alpha = z[0] * exo[i, 15] + z[1] * exo[i, 16] + z[2] * exo[i, 17]
            cmd = ring[delayed, a] if k >= latency else 0.0
            u_raw = cmd + exo[i, 9 + a]
            tmax = pp[a, 5]
            bus[B.TAU + a] = min(max(u_raw, -tmax), tmax)
            u = net_torque(u_raw, tmax, J, alpha)
            x[a], x[3 + a] = step_axis(law, x[a], x[3 + a], u, J, pp[a, 1], pp[a, 2], pp[a, 3],
                                       pp[a, 4], dt)
        if scoring:
            if rec_cols.size == 0:
                for j in range(bus.shape[0]):
                    rec[row, j] = bus[j]
            else:
                for m in range(rec_cols.size):
                    rec[row, m] = bus[rec_cols[m]]
            row += 1
            for j in range(est_cols.size):
                e = bus[est_cols[j]] - bus[truth_cols[j]]
                if angle[j] == 1 and not -math.pi < e <= math.pi:
                    e = wrap(e)
                sums[j, 0] += e
                sums[j, 1] += e * e
                if not abs(e) <= sums[j, 2]:  # a NaN error makes the max NaN too
                    sums[j, 2] = abs(e)
                sums[j, 3] += 1.0
        for a in range(3):  # NaN fails both comparisons
            if not (abs(x[3 + a]) <= rate_limit[a] and abs(x[a]) < math.inf):
                status[0], status[1] = k, a
                return row
    return row


# --------------------------------------------------------------------------------------------
# The Python side: build everything once, then drive the compiled loop chunk by chunk.

@dataclass
class BuildContext:
    """What a component's ``build(config, ctx)`` may use."""

    scenario: object
    dt: float
    plant_hz: float
    layout: B.BusLayout
    seed: int
    base_dir: object
    plant: "Plant"
    name: str = ""  # the component being built: "sensors.<name>", "estimator", "controller"

    def rng(self, component: str) -> np.random.Generator:
        """The component's own random stream."""
        return rng_for(self.seed, component)

    def every(self, rate_hz: float, what: str) -> int:
        """Plant steps per update at ``rate_hz``."""
        return every_from_rate(rate_hz, self.plant_hz, what)


@dataclass
class Result:
    """A finished run: named arrays on the log time base (row ``j`` at ``t[j]``) and the KPIs.

    Angles in rad, rates in rad/s, torques in N·m; vectors in the world frame unless named.
    ``signals`` holds every bus slot by name (components' outputs included).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_ref: np.ndarray
    vehicle_rpy: np.ndarray
    dish_quat: np.ndarray  # world ← dish, scalar first [w, x, y, z]
    boresight: np.ndarray
    line_of_sight: np.ndarray
    pointing_error: np.ndarray
    signals: dict
    kpis: dict
    log: str | None = None
    wall_seconds: float = 0.0
    transmit: np.ndarray | None = None  # the terminal's transmit state (1 on, 0 muted)


@dataclass
class Plant:
    """The built antenna: packed axis parameters and everything kinematic."""

    params: np.ndarray  # (3, N_PARAMS), see workbench.models.plant.siso
    law: int
    dh: object
    dh_array: np.ndarray  # packed for the compiled kinematics (workbench.models.kinematics_nb.pack_dh)
    boresight: np.ndarray
    coupling: bool
    q0: np.ndarray


def build_plant(cfg) -> Plant:
    """Antenna section → plant parameters (SISO inertias derived from the mechanism)."""
    from workbench.models.kinematics import DHParams
    from workbench.models.plant.mechanism import paper_tab1, siso_inertias

    a = cfg.antenna
    J = np.asarray(a.inertia_kg_m2) if a.inertia_kg_m2 is not None else \
        siso_inertias(paper_tab1())
    params, law = pack_params(J, a.damping_nms, a.coulomb_nm, T_static=a.static_friction_nm,
                              width=a.friction_width_rad_s,
                              tau_max=np.inf if a.torque_limit_nm is None else a.torque_limit_nm,
                              law=a.friction)
    _check_step(params[0], law, 1.0 / cfg.rates.plant_hz, cfg.rates.plant_hz)
    dh = DHParams.paper(d1=a.d1_m)
    dh_array = pack_dh(dh)
    bs = np.asarray(a.boresight, dtype=float)
    return Plant(params[0], law, dh, dh_array, bs / np.linalg.norm(bs),
                 a.base_coupling, np.radians(a.initial_deg))


def _check_step(params, law, dt, plant_hz) -> None:
    """Warn (before the run) when the plant step exceeds RK4's stability bound on an axis."""
    import warnings

    from workbench import AXES
    from workbench.errors import StabilityWarning
    from workbench.models.plant.siso import stable_step, stiffness

    bound = stable_step(params, law)
    worst = int(np.argmin(bound))
    if dt > bound[worst]:
        lam = stiffness(params, law)[worst]
        warnings.warn(StabilityWarning(
            f"rates.plant_hz = {plant_hz:g}: the step {dt:g} s exceeds the RK4 stability bound "
            f"{bound[worst]:.3g} s of the {AXES[worst]} axis (stiffness (b + friction slope)/J = "
            f"{lam:.4g} 1/s with antenna.friction = {_LAW_NAMES[law]!r}); use plant_hz >= "
            f"{math.ceil(1.0 / bound[worst]):d} or a wider friction_width_rad_s"), stacklevel=3)


def _build_slot(cfg_section, registry, ctx, name) -> Built:
    import dataclasses

    if cfg_section is None:
        return EMPTY
    comp = registry.get(cfg_section.type)
    return comp.build(cfg_section, dataclasses.replace(ctx, name=name))


def build_components(scenario):
    """Plant, bus layout, build context and the loop's components, in slot order.

    Returns ``(plant, layout, ctx, [sensor 0..3, faults, estimator, tracker, controller])``; empty
    slots are :data:`EMPTY`. The bus layout depends only on the scenario, so a log's bus is rebuilt exactly.
    """
    from workbench.components.registry import CONTROLLERS, ESTIMATORS, SENSORS

    cfg = scenario.config
    plant = build_plant(cfg)
    layout = B.BusLayout()
    ctx = BuildContext(scenario, 1.0 / cfg.rates.plant_hz, cfg.rates.plant_hz, layout, cfg.seed,
                       scenario.base_dir, plant)
    sensors = [_build_slot(s, SENSORS, ctx, f"sensors.{n}") for n, s in (cfg.sensors or {}).items()]
    if len(sensors) > MAX_SENSORS:
        raise WorkbenchError(f"sensors: at most {MAX_SENSORS} sensors, got {len(sensors)}")
    sensors += [EMPTY] * (MAX_SENSORS - len(sensors))
    from workbench.sensors.faults import build_faults

    faults = build_faults(cfg.faults, ctx, cfg.sensors) or EMPTY
    est = _build_slot(cfg.estimator, ESTIMATORS, ctx, "estimator")
    trk = EMPTY
    if cfg.tracking is not None:
        from workbench.trackers.ik import build_tracker

        installed = None
        if cfg.vehicle.profile == "static":  # a surveyed installation: its attitude is known
            import workbench.models.vehicle as veh

            installed = veh.build(cfg.vehicle, ctx.rng("vehicle")).sample(np.zeros(1)).rpy[0]
        trk = build_tracker(cfg.tracking, ctx, line_of_sight(cfg), installed)
    ctrl = _build_slot(cfg.controller, CONTROLLERS, ctx, "controller")
    return plant, layout, ctx, sensors + [faults, est, trk, ctrl]


def line_of_sight(cfg) -> np.ndarray:
    """Unit vector from the site to the satellite, world (ENU) frame."""
    from workbench.models import kinematics as kin

    return kin.line_of_sight_world(np.radians(cfg.site.latitude_deg),
                                   np.radians(cfg.site.longitude_deg), cfg.site.altitude_m,
                                   np.radians(cfg.satellite.longitude_deg))


def simulate(scenario, log_path=None, *, keep: bool = True, overwrite: bool = False) -> Result:
    """Run a scenario; optionally stream it to an MCAP log at ``log_path``.

    Parameters
    ----------
    scenario : workbench.scenario.config.Scenario
        From :func:`workbench.load_scenario`.
    log_path : str or Path, optional
        Where to write the MCAP log (nothing is written without it).
    keep : bool
        Keep the whole-run arrays in the result (``False``: KPIs only, constant memory).
    overwrite : bool
        Replace an existing log file.
    """
    return _run_batch([scenario], [log_path], keep=keep, overwrite=overwrite)[0]


def simulate_many(scenarios) -> list:
    """The KPIs of several scenarios (no logs), in order: the batch kernel of sweeps.

    Each entry is the run's KPI dict, or the :class:`~workbench.errors.Diverged` exception of a
    run that diverged (the others go on).

    Scenarios that differ only in what the signal flow does with its inputs — controller,
    estimator, tracking, antenna (plant) parameters — but share the seed, duration, rates,
    vehicle, sensors, site and open-loop input see the same disturbance and noise realisation: it is
    sampled once per chunk and shared, and the points advance chunk by chunk side by side. Each
    result equals :func:`simulate` of that scenario alone, bit for bit.
    """
    groups: dict[str, list[int]] = {}
    for n, sc in enumerate(scenarios):
        groups.setdefault(_shared_key(sc), []).append(n)
    out: list = [None] * len(scenarios)
    for members in groups.values():
        results = _run_batch([scenarios[n] for n in members], [None] * len(members), keep=False,
                             chunk_seconds=BATCH_CHUNK_SECONDS)
        for n, r in zip(members, results):
            out[n] = r if isinstance(r, Diverged) else r.kpis
    return out


_SHARED_SECTIONS = ("seed", "duration_s", "rates", "vehicle", "sensors", "site", "input")
"""What fixes a run's disturbance and noise realisation (see :func:`simulate_many`)."""


def _shared_key(scenario) -> str:
    import json

    data = scenario.resolved()
    return json.dumps({k: data.get(k) for k in _SHARED_SECTIONS}, sort_keys=True, default=str) \
        + str(scenario.base_dir)


BATCH_CHUNK_SECONDS = 60.0
"""Chunk length of :func:`simulate_many` (no logs to stream: fewer, longer chunks; each run's
noise rows grow to the chunk, the record buffer is shared)."""


def _run_batch(scenarios, log_paths, *, keep: bool, overwrite: bool = False,
               chunk_seconds: float = CHUNK_SECONDS) -> list[Result]:
    """Run scenarios sharing one disturbance and noise realisation (:func:`simulate_many`), chunk by
    chunk side by side: the first run samples the vehicle and draws the sensor noise, the others
    copy it."""
    from workbench.models import vehicle as veh

    wall0 = time.perf_counter()
    lead = scenarios[0]
    cfg = lead.config
    plant_hz = cfg.rates.plant_hz
    dt = 1.0 / plant_hz
    steps = int(round(cfg.duration_s * plant_hz))
    motion = veh.build(cfg.vehicle, rng_for(cfg.seed, "vehicle"), base_dir=lead.base_dir)
    table = read_torque_table(Path(lead.base_dir) / cfg.input.file) \
        if cfg.input.kind == "recorded" else None
    runs: list[_Run] = []
    failure = None
    try:
        for sc, log in zip(scenarios, log_paths):
            runs.append(_Run(sc, motion, log, keep=keep, overwrite=overwrite,
                             record=runs[0].rec if runs else None, chunk_seconds=chunk_seconds))
        chunk = runs[0].chunk
        for k0 in range(0, steps, chunk):
            n = min(chunk, steps - k0)
            t = (k0 + np.arange(n + 1)) * dt  # one more sample: the end of the last step
            vs = motion.sample(t)
            exo = np.empty((n, 18))
            exo[:, 0:3], exo[:, 3:6], exo[:, 6:9] = vs.rpy[:n], vs.omega_body[:n], vs.alpha_body[:n]
            exo[:, 9:12] = open_loop_torque(cfg.input, t[:n], cfg.duration_s, table)
            exo[:, 12:15] = vs.accel_world[:n]
            # The plant holds the base acceleration over a step: its mean over the step,
            # (ω(t_k+1) − ω(t_k))/dt, keeps the coupling second-order accurate (α(t_k) would lag
            # half a step and bias the axis drift by O(dt)).
            exo[:, 15:18] = np.diff(vs.omega_body, axis=0) / dt
            for run in runs:  # the first run draws the noise (even once it has stopped)
                run.prepare(k0, n, runs[0] if run is not runs[0] else None)
            for run in runs:
                if run.failure is None:
                    try:
                        run.advance(k0, n, dt, exo)
                    except Diverged as exc:
                        if len(runs) == 1:
                            raise
                        run.failure = exc  # a batch goes on without it
        results = [run.failure or run.finish(time.perf_counter() - wall0) for run in runs]
    except BaseException as exc:
        failure = exc
        raise
    finally:
        for run in runs:
            run.close(failure or run.failure)
    return results


class _Run:
    """One run's state between chunks: its components, plant state, record and KPI inputs."""

    def __init__(self, scenario, motion, log_path, *, keep: bool, overwrite: bool,
                 record: np.ndarray | None = None, chunk_seconds: float = CHUNK_SECONDS):
        """``record``: a record buffer to share with the other runs of a batch (each run
        consumes its rows within :meth:`advance`, before the next run writes them)."""
        from workbench.models import kinematics as kin
        from workbench.scoring.compliance import MuteLogic

        cfg = scenario.config
        self.cfg, self.keep, self.log_path = cfg, keep, log_path
        plant_hz = cfg.rates.plant_hz
        plant, layout, ctx, components = build_components(scenario)
        self.plant, self.layout, self.components = plant, layout, components
        self.ctrl = components[-1]
        log_hz = cfg.log.rate_hz or min(plant_hz, 1000.0)
        self.rec_every = rec_every = every_from_rate(log_hz, plant_hz, "log.rate_hz")
        self.frames_every = max(1, every_from_rate(min(cfg.log.frames_rate_hz, log_hz), plant_hz,
                                                   "log.frames_rate_hz") // rec_every)
        self.los = los = line_of_sight(cfg)
        self.pointing = np.concatenate([los, plant.boresight])
        q0 = plant.q0
        if cfg.antenna.start_on_target:
            q0 = kin.ikine(los, motion.sample(np.zeros(1)).rpy[0], plant.dh,
                           keyhole_elevation=np.radians(cfg.antenna.keyhole_elevation_deg))
        self.x = np.concatenate([q0, np.zeros(3)])
        self.bus = np.zeros(layout.size)
        self.ring = np.zeros((self.ctrl.latency + 1, 3))
        self.chunk = max(rec_every, int(chunk_seconds * plant_hz) // rec_every * rec_every)
        # Neither logged nor kept: a narrow record of what the KPIs read (time, torque, pointing
        # error) — a whole bus row per step would be ~20 times the memory traffic.
        full = keep or log_path is not None
        self.rec_cols = np.zeros(0, dtype=np.int64) if full else \
            np.array([B.TIME, B.TAU, B.TAU + 1, B.TAU + 2, B.POINTING_ERROR], dtype=np.int64)
        self.col = {c: c for c in (B.TIME, B.TAU, B.POINTING_ERROR)} if full else \
            {B.TIME: 0, B.TAU: 1, B.POINTING_ERROR: 4}
        shape = (self.chunk // rec_every + 1, layout.size if full else self.rec_cols.size)
        self.rec = record if record is not None and record.shape == shape else np.empty(shape)
        self.recorder = None
        if log_path is not None:
            from workbench.io.log import Recorder
            from workbench.io.log.runlog import run_metadata

            self.recorder = Recorder(log_path, run_metadata(scenario), overwrite=overwrite)
            self.recorder.write_static_geometry(plant.dh)
        self.parts, self.errors, self.taus, self.times, self.txs = [], [], [], [], []
        self.scored = scored_columns(components, layout)
        # estimate columns, truth columns, angle flags: all groups end to end, for the loop
        self.scored_arrays = tuple(np.array([c for g in self.scored for c in g[k]], dtype=np.int64)
                                   for k in (1, 2, 3))
        self.est_sums = np.zeros((self.scored_arrays[0].size, 4))
        self.mute = MuteLogic(**cfg.compliance.model_dump())
        self.rate_limit = np.full(3, np.radians(cfg.antenna.max_rate_deg_s))
        self.status = np.full(2, -1, dtype=np.int64)
        self.t_done = 0.0
        self.failure: Diverged | None = None

    def prepare(self, k0: int, n: int, like=None) -> None:
        """The components' per-chunk preparation (sensor noise) for ``n`` steps from ``k0``;
        ``like``: a run of the same realisation that has just prepared this chunk (its sensor
        noise is copied, not drawn again)."""
        for j, c in enumerate(self.components):
            if c.prepare is not None:
                if like is not None and j < MAX_SENSORS:
                    c.prepare(k0, n, like.components[j])
                else:
                    c.prepare(k0, n)

    def advance(self, k0: int, n: int, dt: float, exo: np.ndarray) -> None:
        """Run ``n`` plant steps from ``k0`` (after :meth:`prepare`)."""
        comps, plant = self.components, self.plant
        # An empty slot is never due (after step 0): no indirect call per step for nothing.
        slots = [a for c in comps for a in (_resolved(c.step), c.f, c.i, c.s,
                                            c.every if c is not EMPTY else _NEVER)]
        status = self.status
        status[0] = -1
        rows = run_chunk(k0, n, dt, plant.law, plant.params, self.x, plant.coupling,
                         plant.dh_array, exo, *slots, self.ring, self.ctrl.latency, self.bus,
                         self.rec_every, self.rec, self.pointing, self.rate_limit, status,
                         *self.scored_arrays, self.est_sums, self.rec_cols)
        self.t_done = (k0 + n) * dt  # simulated so far (the log follows once this part is written)
        # A view of the reused record buffer: only what is kept past this chunk is copied.
        rows_ = self.rec[:rows].copy() if self.keep else self.rec[:rows]
        c = self.col
        part = {"bus": rows_, "pointing_error": rows_[:, c[B.POINTING_ERROR]]}
        if self.recorder is not None or self.keep:  # full rows: per-sample errors, boresight
            part["boresight"] = rows_[:, B.BORESIGHT:B.BORESIGHT + 3]
            part["estimate_errors"] = estimate_errors(rows_, comps, self.layout)
        part["tx"] = self.mute.update(rows_[:, c[B.TIME]], np.degrees(part["pointing_error"]))
        self.errors.append(part["pointing_error"].copy())
        self.taus.append(rows_[:, c[B.TAU]:c[B.TAU] + 3].copy())
        self.times.append(rows_[:, c[B.TIME]].copy())
        self.txs.append(part["tx"])
        if self.recorder is not None:
            from workbench.io.log.runlog import write_part

            write_part(self.recorder, part, self.layout, plant, self.frames_every, self.los)
        if self.keep:
            self.parts.append(part)
        if status[0] >= 0:
            from workbench import AXES

            a, t = int(status[1]), float(status[0] * dt)
            why = ("a non-finite state" if not np.all(np.isfinite(self.x[[a, 3 + a]])) else
                   f"|rate| {np.degrees(abs(self.x[3 + a])):.4g} deg/s > antenna.max_rate_deg_s "
                   f"= {np.degrees(self.rate_limit[a]):g}")
            self.t_done = t
            raise Diverged(t, AXES[a], why, str(self.log_path) if self.log_path else None)

    def finish(self, wall: float) -> Result:
        from workbench.scoring.kpi import run_kpis

        cfg = self.cfg
        kpis = {}
        if self.errors:
            kpis = run_kpis(np.concatenate(self.times), np.concatenate(self.errors),
                            np.concatenate(self.taus), self.plant.params[:, 5],
                            None,
                            tx=np.concatenate(self.txs), acquisition_deg=cfg.scoring.acquisition_deg,
                            hold_s=cfg.scoring.acquisition_hold_s)
        if self.scored and self.est_sums[0, 3] > 0:
            from workbench.scoring.kpi import estimate_kpis_from_sums

            kpis.update(estimate_kpis_from_sums(self.scored, self.est_sums))
        if self.recorder is not None:
            self.recorder.set_kpis(kpis)
            self.recorder.set_status("complete")
        return _result(self.parts, self.layout, kpis,
                       str(self.log_path) if self.log_path else None, wall, self.keep, self.los,
                       self.plant.dh)

    def close(self, failure: BaseException | None = None) -> None:
        """Finalise the log; after a ``failure`` it is marked incomplete, with why and when."""
        if self.recorder is not None:
            if failure is not None:
                from workbench.io.log.recorder import STATUS_INCOMPLETE

                if isinstance(failure, Diverged):
                    reason = str(failure)
                else:
                    what = {KeyboardInterrupt: "interrupted (SIGINT)",
                            Terminated: "terminated (SIGTERM)"}.get(type(failure),
                                                                   f"{type(failure).__name__}: "
                                                                   f"{failure}")
                    reason = f"{what} at t={self.t_done:g} s"
                self.recorder.set_status(STATUS_INCOMPLETE, reason)
                self.recorder.set_metadata("stop", {"t_s": repr(float(self.t_done)), "reason": reason})
            self.recorder.close()


def scored_columns(components, layout) -> list[tuple[str, list, list, list]]:
    """The scored estimate groups: ``(name, estimate columns, truth columns, angle flags)``, e.g.
    ``("estimator.angle", [40, 41, 42], [1, 2, 3], [1, 1, 1])`` (an angle's error is taken the
    shorter way round)."""
    out = []
    for comp in components:
        if not comp.truth or not comp.slots:
            continue
        slot = comp.slots[0]
        for prefix, truth_name in comp.truth.items():
            est = [slot.offset + j for j, c in enumerate(slot.columns)
                   if c.startswith(prefix + "_")]
            truth = list(range(layout.get(truth_name).offset,
                               layout.get(truth_name).offset + len(est)))
            out.append((f"{slot.name}.{prefix}", est, truth, [int(truth_name == "q")] * len(est)))
    return out


def estimate_errors(rows, components, layout, truth_rows=None) -> dict:
    """``estimate − truth`` per scored estimate group, e.g. ``{"estimator.angle": (n, 3)}``.

    ``rows`` are bus records holding the estimates; the truth comes from ``truth_rows`` (default:
    the same rows), e.g. the logged truth when replaying.
    """
    truth_rows = rows if truth_rows is None else truth_rows
    out = {}
    for name, est, truth, angle in scored_columns(components, layout):
        # contiguous columns (the usual case) as slices: views, not fancy-index copies
        e = rows[:, est[0]:est[-1] + 1] if est == list(range(est[0], est[-1] + 1)) else rows[:, est]
        err = e - truth_rows[:, truth[0]:truth[-1] + 1]
        if angle[0]:  # angles: the shorter way round, into [−π, π) (a floor, not a slow %)
            err -= 2 * np.pi * np.floor((err + np.pi) / (2 * np.pi))
        out[name] = err
    return out


def _result(parts, layout, kpis, log, wall, keep, los, dh) -> Result:
    if keep and parts:
        from scipy.spatial.transform import Rotation

        from workbench.models import kinematics as kin

        rows = np.concatenate([p["bus"] for p in parts])
        cat = {k: np.concatenate([p[k] for p in parts])
               for k in ("boresight", "pointing_error", "tx")}
        R = kin.total_transform(rows[:, B.Q:B.Q + 3], rows[:, B.VEH_RPY:B.VEH_RPY + 3], dh)
        cat["dish_quat"] = Rotation.from_matrix(R[..., :3, :3]).as_quat(scalar_first=True)
    else:
        rows = np.empty((0, layout.size))
        cat = {"boresight": np.empty((0, 3)), "pointing_error": np.empty(0),
               "dish_quat": np.empty((0, 4)), "tx": np.empty(0)}
    sig = {s.name: rows[:, s.slice] for s in layout.slots}
    return Result(t=rows[:, B.TIME], q=sig["q"], qd=sig["qd"], tau=sig["tau"], q_ref=sig["q_ref"],
                  vehicle_rpy=sig["vehicle_rpy"], dish_quat=cat["dish_quat"],
                  boresight=cat["boresight"],
                  line_of_sight=np.broadcast_to(los, cat["boresight"].shape),
                  pointing_error=cat["pointing_error"],
                  signals=sig, kpis=kpis, log=log, wall_seconds=wall, transmit=cat["tx"])
