"""Running a scenario: build once, then drive the compiled loop chunk by chunk.

No Python runs per step: vehicle motion and open-loop inputs are sampled in bulk per chunk, the
stages' per-chunk work (sensor noise) is done before it, and the loop (:mod:`workbench.sim.loop`)
advances the chunk. Chunks (a few seconds of simulated time) let the log stream to disk.

:func:`simulate` runs one scenario; :func:`simulate_many` runs several that share a disturbance and
noise realisation side by side (the batch kernel of sweeps), each bit for bit as if alone.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.components import bus as B
from workbench.components.timebase import every
from workbench.errors import Diverged, Terminated
from workbench.scoring import rf as rf_scoring
from workbench.sim import allocator, build, exo as exogenous
from workbench.sim.build import build_stages, rng_for
from workbench.sim.result import Result, make_result

BATCH_CHUNK_SECONDS = 60.0
"""Chunk length of :func:`simulate_many` (no logs to stream: fewer, longer chunks; the record
buffer is shared)."""

_SHARED_SECTIONS = ("seed", "duration_s", "rates", "vehicle", "sensors", "site", "input",
                    "disturbances")
"""What fixes a run's disturbance and noise realisation (see :func:`simulate_many`)."""


def simulate(scenario, log_path=None, *, keep: bool = True, overwrite: bool = False) -> Result:
    """Run a scenario; optionally stream it to an MCAP log at ``log_path``.

    Parameters
    ----------
    scenario : workbench.scenario.Scenario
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
        for n, r in zip(members, results, strict=True):
            out[n] = r if isinstance(r, Diverged) else r.kpis
    return out


def _shared_key(scenario) -> str:
    data = scenario.resolved()
    return json.dumps({k: data.get(k) for k in _SHARED_SECTIONS}, sort_keys=True, default=str) \
        + str(scenario.base_dir)


def _column(stage, name: str) -> int:
    """The bus offset of the column ``name`` of one of the stage's own slots."""
    for slot in stage.slots:
        if name in slot.columns:
            return slot.offset + slot.columns.index(name)
    raise KeyError(f"{stage.where}: no column {name!r} for its health")


def _unwind_column(cfg, stages) -> int | None:
    """The bus offset of the tracker's ``unwind_active`` with a cable wrap (else ``None``)."""
    lim = cfg.antenna.limits
    if lim is None or lim.azimuth is None or lim.azimuth.cable_wrap_deg is None:
        return None
    for st in stages:
        if st.kind == "tracker":
            for slot in st.slots:
                if "unwind_active" in slot.columns:
                    return slot.offset + slot.columns.index("unwind_active")
    return None


def _run_batch(scenarios, log_paths, *, keep: bool, overwrite: bool = False,
               chunk_seconds: float | None = None, timings: dict | None = None) -> list:
    """Run scenarios sharing one disturbance and noise realisation (:func:`simulate_many`), chunk by
    chunk side by side: the first run samples the vehicle and draws the sensor noise, the others
    copy it.

    ``timings``: a dict that receives the wall seconds of each phase (``build``, ``vehicle``
    — the exogenous rows —, ``prepare`` — the sensor noise —, ``loop`` — the compiled chunks —,
    ``record`` — the Python work on each chunk's record —, ``kpis``), added to what it holds: the
    cost breakdown of ``workbench bench``."""
    allocator.tune()
    wall0 = time.perf_counter()
    clock = _Clock(timings)
    chunk_seconds = build.CHUNK_SECONDS if chunk_seconds is None else chunk_seconds
    motion, geometry, torque, dt = _run_context(scenarios[0])
    cfg = scenarios[0].config
    steps = int(round(cfg.duration_s * cfg.rates.plant_hz))
    disturbances = None
    if cfg.disturbances is not None:  # wind and vibration, realised on the run's step grid
        from workbench.models.plant.disturbances import Realised

        disturbances = Realised(cfg, steps, dt, rng_for)
    runs: list[_Run] = []
    failure = None
    try:
        for sc, log in zip(scenarios, log_paths, strict=True):
            runs.append(_Run(sc, motion, geometry, log, keep=keep, overwrite=overwrite,
                             record=runs[0].rec if runs else None, chunk_seconds=chunk_seconds))
        chunk = runs[0].chunk
        rows = np.empty((min(chunk, steps), exogenous.WIDTH))  # reused: no fresh pages a chunk
        clock.lap("build")
        for k0 in range(0, steps, chunk):
            n = min(chunk, steps - k0)
            exo = exogenous.fill(motion, geometry, k0, n, dt, torque, rows)
            if disturbances is not None:  # the wind's torque, the base's vibration
                exo[:, exogenous.EXT_TORQUE:exogenous.EXT_TORQUE + 3] = disturbances.torque(k0, n)
                disturbances.add_acceleration(k0, exo, exogenous.RPY, exogenous.ACCEL)
            clock.lap("vehicle")
            for run in runs:  # the first run draws the noise (even once it has stopped)
                run.prepare(k0, n, runs[0] if run is not runs[0] else None)
            clock.lap("prepare")
            for run in runs:
                if run.failure is None:
                    try:
                        run.advance(k0, n, dt, exo, clock)
                    except Diverged as exc:
                        if len(runs) == 1:
                            raise
                        run.failure = exc  # a batch goes on without it
                clock.lap("record")
        results = [run.failure or run.finish(time.perf_counter() - wall0) for run in runs]
        clock.lap("kpis")
    except BaseException as exc:
        failure = exc
        raise
    finally:
        for run in runs:
            run.close(failure or run.failure)
    return results


def _run_context(scenario):
    """What drives a run from outside the terminal: ``(motion, geometry, torque, dt)`` — the
    vehicle motion, the line-of-sight geometry, the open-loop torque ``torque(t)`` and the plant
    step."""
    from workbench.models import vehicle as veh
    from workbench.models.inputs import open_loop_torque, read_torque_table

    cfg = scenario.config
    motion = veh.build(cfg.vehicle, rng_for(cfg.seed, "vehicle"), base_dir=scenario.base_dir)
    geometry = exogenous.Geometry(cfg, motion, rng_for(cfg.seed, "satellite"))
    table = read_torque_table(Path(scenario.base_dir) / cfg.input.file) \
        if cfg.input.kind == "recorded" else None

    def torque(t):
        return open_loop_torque(cfg.input, t, cfg.duration_s, table)

    return motion, geometry, torque, 1.0 / cfg.rates.plant_hz


class _Clock:
    """Wall time per phase into ``timings`` (nothing when it is ``None``): :meth:`lap` books the
    time since the previous lap, less what :meth:`add` booked meanwhile."""

    def __init__(self, timings: dict | None):
        self.timings, self.last, self.inner = timings, time.perf_counter(), 0.0

    def lap(self, phase: str) -> None:
        if self.timings is not None:
            now = time.perf_counter()
            self.add(phase, now - self.last - self.inner)
            self.last, self.inner = now, 0.0

    def add(self, phase: str, seconds: float) -> None:
        if self.timings is not None:
            self.timings[phase] = self.timings.get(phase, 0.0) + seconds
            self.inner += seconds


class _Run:
    """One run's state between chunks: its stages, plant state, record and KPI inputs."""

    def __init__(self, scenario, motion, geometry, log_path, *, keep: bool, overwrite: bool,
                 record: np.ndarray | None = None, chunk_seconds: float):
        """``record``: a record buffer to share with the other runs of a batch (each run
        consumes its rows within :meth:`advance`, before the next run writes them)."""
        from workbench.models import kinematics as kin
        from workbench.scoring.estimates import scored_groups
        from workbench.sim.dispatch import step_table, view_table

        cfg = scenario.config
        self.cfg, self.keep, self.log_path = cfg, keep, log_path
        plant_hz = cfg.rates.plant_hz
        log_hz = cfg.log.rate_hz or min(plant_hz, 1000.0)
        self.rec_every = rec_every = every(log_hz, plant_hz, "log.rate_hz")
        self.frames_every = max(1, every(min(cfg.log.frames_rate_hz, log_hz), plant_hz,
                                         "log.frames_rate_hz") // rec_every)
        self.chunk = max(rec_every, int(chunk_seconds * plant_hz) // rec_every * rec_every)
        plant, layout, ctx, stages = build_stages(scenario, self.chunk)
        self.plant, self.layout, self.stages = plant, layout, stages
        self.latency = max((st.model.latency for st in stages
                            if any(o.signal == "tau_cmd" for o in st.component.spec.outputs)),
                           default=0)
        # the true line of sight at t = 0 (it moves: the record rows carry it per step)
        self.los = los = geometry.at(np.zeros(1))[0, :3]
        self.pointing = np.ascontiguousarray(plant.boresight, dtype=float)
        q0 = plant.q0
        if cfg.antenna.start_on_target:
            q0 = kin.ikine(los, motion.sample(np.zeros(1)).rpy[0], plant.dh,
                           keyhole_elevation=np.radians(cfg.antenna.keyhole_elevation_deg))
        self.x = np.concatenate([q0, np.zeros(3)])
        # the drive's state between chunks: motor currents, the previous step's rates
        self.drive_state = np.concatenate([np.zeros(3), self.x[3:]])
        # the transmission's state between chunks: motor side, modes, contact
        from workbench.models.plant.transmission import init_state

        self.trans_state = init_state(plant.transmission_table, self.x)
        # the end stops' contact states between chunks
        from workbench.models.plant.limits import init_contact

        self.stop_state = init_contact(plant.limits_table, self.x[:3])
        # the wind's torque on the axes (exo's external torque columns)
        dist = cfg.disturbances
        self.disturbed = dist is not None and dist.wind is not None
        self.bus = np.zeros(layout.size)
        self.ring = np.zeros((self.latency + 1, 3))
        self.steps = step_table([st.step for st in stages])
        # the stages' arrays are the same objects for the whole run: their addresses once
        self.views = view_table([(st.f, st.i, st.s) for st in stages])
        self.every = np.array([st.every for st in stages], dtype=np.int64)
        # Neither logged nor kept: a narrow record of what the KPIs read (time, torque, pointing
        # error) — a whole bus row per step would be ~20 times the memory traffic.
        full = keep or log_path is not None
        # the components' own fault detection (health columns), scored against the schedule
        self.health = [(f"{st.name}.{name}", _column(st, name), watched)
                       for st in stages for name, watched in st.model.health.items()]
        # RF tracking's KPIs: the true geometry, the receiver's reading, the tracker's lock
        self.rf = rf_scoring.recorded_columns(stages)
        # the cable wrap's unwinds: the tracker's own decision (its unwind_active column)
        self.unwind = _unwind_column(cfg, stages)
        stops = [B.STOP_TORQUE + a for a in range(3)] if plant.has_stops else []
        narrow = [B.TIME, B.TAU, B.TAU + 1, B.TAU + 2, B.POINTING_ERROR, B.TRANSMIT] + [
            h[1] for h in self.health] + list(self.rf.values()) + (
            [] if self.unwind is None else [self.unwind]) + stops
        self.rec_cols = np.zeros(0, dtype=np.int64) if full else np.array(narrow, dtype=np.int64)
        self.col = {c: c for c in narrow} if full else {c: j for j, c in enumerate(narrow)}
        shape = (self.chunk // rec_every + 1, layout.size if full else self.rec_cols.size)
        self.rec = record if record is not None and record.shape == shape else np.empty(shape)
        self.recorder = None
        if log_path is not None:
            from workbench.io.log import Recorder
            from workbench.io.log.runlog import run_metadata

            self.recorder = Recorder(log_path, run_metadata(scenario, stages), overwrite=overwrite)
            self.recorder.write_static_geometry(plant.dh)
        self.parts: list[dict[str, Any]] = []  # the chunks' records (kept runs)
        self.errors: list[np.ndarray] = []
        self.taus: list[np.ndarray] = []
        self.times: list[np.ndarray] = []
        self.txs: list[np.ndarray] = []
        self.healths: list[np.ndarray] = []
        self.rf_values: list[np.ndarray] = []
        self.unwinds: list[np.ndarray] = []
        self.stop_torques: list[np.ndarray] = []
        self.scored = scored_groups(stages)
        # estimate columns, truth columns, angle flags: all groups end to end, for the loop
        self.scored_arrays = tuple(np.array([c for g in self.scored for c in g[k]], dtype=np.int64)
                                   for k in (1, 2, 3))
        self.est_sums = np.zeros((self.scored_arrays[0].size, 4))
        self.rate_limit = np.full(3, np.radians(cfg.antenna.max_rate_deg_s))
        self.status = np.full(2, -1, dtype=np.int64)
        self.t_done = 0.0
        self.failure: Diverged | None = None

    def prepare(self, k0: int, n: int, like=None) -> None:
        """The stages' per-chunk preparation (sensor noise) for ``n`` steps from ``k0``;
        ``like``: a run of the same realisation that has just prepared this chunk (its sensors'
        noise is copied, not drawn again)."""
        others = {st.name: st for st in like.stages} if like is not None else {}
        for st in self.stages:
            other = others.get(st.name) if st.kind == "sensor" else None
            st.prepare(k0, n, other)

    def advance(self, k0: int, n: int, dt: float, exo: np.ndarray, clock: _Clock | None = None
                ) -> None:
        """Run ``n`` plant steps from ``k0`` (after :meth:`prepare`); ``clock`` times the
        compiled chunk apart from the Python work around it."""
        from workbench.sim.loop import run_chunk

        plant = self.plant
        views = self.views
        status = self.status
        status[0] = -1
        # (mypy does not see the call signature of numba's compiled dispatcher)
        t_loop = time.perf_counter()
        rows = run_chunk(k0, n, dt, plant.law, plant.params, self.x, plant.coupling,  # type: ignore[call-arg]
                         plant.dh_array, exo, self.steps, views, self.every, self.ring,
                         self.latency, self.bus, self.rec_every, self.rec, self.pointing,
                         self.rate_limit, status, *self.scored_arrays, self.est_sums,
                         self.rec_cols, plant.has_imbalance, plant.imbalance, plant.mount,
                         plant.has_drive, plant.drive, self.drive_state,
                         plant.has_transmission, plant.transmission_table, self.trans_state,
                         plant.has_stops, plant.limits_table, self.stop_state,
                         self.disturbed)
        if clock is not None:
            clock.add("loop", time.perf_counter() - t_loop)
        self.t_done = (k0 + n) * dt  # simulated so far (the log follows once this part is written)
        # A view of the reused record buffer: only what is kept past this chunk is copied.
        rows_ = self.rec[:rows].copy() if self.keep else self.rec[:rows]
        c = self.col
        part: dict[str, Any] = {"bus": rows_, "pointing_error": rows_[:, c[B.POINTING_ERROR]]}
        if self.recorder is not None or self.keep:  # full rows: per-sample errors, boresight
            from workbench.scoring.estimates import estimate_errors

            part["boresight"] = rows_[:, B.BORESIGHT:B.BORESIGHT + 3]
            part["estimate_errors"] = estimate_errors(rows_, self.scored)
        # the terminal's own transmit decision, as its monitor took it in the loop
        part["tx"] = rows_[:, c[B.TRANSMIT]].astype(np.int8)
        self.errors.append(part["pointing_error"].copy())
        self.taus.append(rows_[:, c[B.TAU]:c[B.TAU] + 3].copy())
        self.times.append(rows_[:, c[B.TIME]].copy())
        self.txs.append(part["tx"])
        if self.health:
            self.healths.append(rows_[:, [c[h[1]] for h in self.health]])  # a gather: already a copy
        if self.rf:
            self.rf_values.append(rows_[:, [c[col] for col in self.rf.values()]])
        if self.unwind is not None:
            self.unwinds.append(rows_[:, c[self.unwind]].copy())
        if plant.has_stops:
            self.stop_torques.append(rows_[:, c[B.STOP_TORQUE]:c[B.STOP_TORQUE] + 3].copy())
        if self.recorder is not None:
            from workbench.io.log.runlog import write_part

            write_part(self.recorder, part, self.layout, plant, self.frames_every)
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
        from workbench.scoring.kpi import estimate_kpis_from_sums, run_kpis

        cfg = self.cfg
        kpis = {}
        if self.errors:
            kpis = run_kpis(np.concatenate(self.times), np.concatenate(self.errors),
                            np.concatenate(self.taus), self.plant.params[:, 5],
                            None,
                            tx=np.concatenate(self.txs), acquisition_deg=cfg.scoring.acquisition_deg,
                            hold_s=cfg.scoring.acquisition_hold_s)
        if self.errors and self.plant.has_stops:
            from workbench.models.plant.limits import L_STOP
            from workbench.scoring.kpi import end_stop_kpis

            kpis.update(end_stop_kpis(np.concatenate(self.times),
                                      np.concatenate(self.stop_torques),
                                      self.plant.limits_table[:, L_STOP] > 0))
        if self.errors and self.unwind is not None:
            from workbench.scoring.kpi import unwind_kpis

            kpis.update(unwind_kpis(np.concatenate(self.times), np.concatenate(self.unwinds),
                                    np.concatenate(self.txs)))
        if self.scored and self.est_sums[0, 3] > 0:
            kpis.update(estimate_kpis_from_sums(self.scored, self.est_sums))
        if self.errors and self.health and cfg.faults:
            from workbench.scoring.fdir import fdir_kpis

            values = np.concatenate(self.healths)
            kpis.update(fdir_kpis(np.concatenate(self.times),
                                  np.degrees(np.concatenate(self.errors)), cfg.faults,
                                  {h[0]: (values[:, j], h[2]) for j, h in enumerate(self.health)}))
        if self.errors and self.rf:
            values = np.concatenate(self.rf_values)
            beacon = next(st for st in self.stages if st.kind == "sensor"
                          and st.component.name == "beacon")
            kpis.update(rf_scoring.rf_kpis(
                np.concatenate(self.times), np.concatenate(self.errors), np.concatenate(self.txs),
                {name: values[:, j] for j, name in enumerate(self.rf)},
                cfg.sensors[beacon.name.split(".", 1)[1]], kpis.get("acquisition_time_s")))
        if self.recorder is not None:
            self.recorder.set_kpis(kpis)
            self.recorder.set_status("complete")
        return make_result(self.parts, self.layout, kpis,
                           str(self.log_path) if self.log_path else None, wall, self.keep,
                           self.plant.dh, self.stages)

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
