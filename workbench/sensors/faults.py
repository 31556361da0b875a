"""Sensor fault injection: scheduled corruptions of sensor outputs (``[[faults]]`` in a scenario).

One stage right after the sensors (the component ``schedule`` of kind ``fault``) applies every fault of the
scenario to the output slots the sensors have just written, each time the faulted sensor takes a
sample (between samples the bus holds the faulted sample, as it holds a clean one). The sensors
themselves stay unaware of faults, so any sensor type gets every kind of fault.

Kinds (``magnitude`` / ``limit`` / ``value`` in the sensor's display units: deg/s for a gyro, deg
for an encoder or an AHRS, m/s² for an accelerometer):

``dropout``     the output reads zero (a dead sensor, zeroed registers)
``stuck``       the output freezes: at ``value`` when given, else at its last sample before
``gap``         no new data: the last sample before the gap is held (stale data)
``spike``       ``magnitude`` added to every sample in the window (a window of one sample period
                is a single spike)
``saturation``  the output clipped to ``±limit``
``glitch``      ``magnitude`` added (an encoder's count jump; any sensor's offset glitch)

Each fault has ``start_s`` and ``duration_s`` (active on ``[start, start + duration)``) and
optional ``axes`` (indices 0, 1, 2 of the sensor's outputs; default all).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from workbench.components import FAULTS, Fields, Model, Spec, step_kernel
from workbench.components.schema import NonNegative, Positive, Section
from workbench.errors import WorkbenchError

KINDS = {"dropout": 0, "stuck": 1, "gap": 2, "spike": 3, "saturation": 4, "glitch": 5}
DROPOUT, STUCK, GAP, SPIKE, SATURATION, GLITCH = range(6)

_UNIT = {"gyro": (math.pi / 180.0, "deg/s"), "encoder": (math.pi / 180.0, "deg"),
         "ahrs": (math.pi / 180.0, "deg"), "accelerometer": (1.0, "m/s²")}
"""Sensor types that take faults: display unit → bus (SI) factor."""


class Fault(Section):
    """One scheduled fault of one sensor (see :mod:`workbench.sensors.faults`)."""

    sensor: str
    kind: Literal["dropout", "stuck", "gap", "spike", "saturation", "glitch"]
    start_s: NonNegative
    duration_s: Positive
    axes: list[Annotated[int, Field(ge=0, le=2)]] | None = None
    magnitude: float | None = None
    limit: Positive | None = None
    value: float | None = None

RECORD = Fields(start=1, end=1, magnitude=1, limit=1, value=1, mask=3)
"""Float parameters per fault: first and end plant step, magnitude (SI), limit (SI), value (SI or
nan), axis mask (3)."""
INT_RECORD = Fields(out=1, width=1, every=1, kind=1)
"""Int parameters per fault: bus offset of the output, its width, the sensor period in plant steps,
the kind."""
STATE_RECORD = Fields(last=3)
"""State per fault: the last clean sample."""
SPEC = Spec(ints=Fields(count=1))
"""The records follow the declared fields: ``count`` records of each layout."""
I = SPEC.I
FR, IR, SR = RECORD.at, INT_RECORD.at, STATE_RECORD.at
NFF, NIF, NSF = RECORD.size, INT_RECORD.size, STATE_RECORD.size
I0 = SPEC.wiring.size


@step_kernel
def faults_step(f, i, s, bus, k):
    """Apply the active faults to the outputs of the sensors that sampled at step ``k``."""
    n = i[I.count]
    for j in range(n):
        p, q, r = I0 + j * NIF, j * NFF, j * NSF
        every = i[p + IR.every]
        if k % every != 0:
            continue  # that sensor did not sample now: the bus holds its (faulted) last sample
        o, kind = i[p + IR.out], i[p + IR.kind]
        active = f[q + FR.start] <= k < f[q + FR.end]
        for c in range(i[p + IR.width]):
            if f[q + FR.mask + c] == 0.0:
                continue
            v = bus[o + c]
            if not active:
                s[r + SR.last + c] = v  # the last clean sample, held by stuck / gap
                continue
            if kind == DROPOUT:
                v = 0.0
            elif kind == STUCK:
                v = s[r + SR.last + c] if math.isnan(f[q + FR.value]) else f[q + FR.value]
            elif kind == GAP:
                v = s[r + SR.last + c]
            elif kind == SPIKE or kind == GLITCH:
                v += f[q + FR.magnitude]
            elif kind == SATURATION:
                v = min(max(v, -f[q + FR.limit]), f[q + FR.limit])
            bus[o + c] = v


@FAULTS.register("schedule", Fault, SPEC, faults_step, "scheduled sensor faults ([[faults]])")
def build_faults(faults: list, ctx) -> Model:
    """The fault stage of a scenario's ``[[faults]]`` list."""
    f = np.zeros(len(faults) * NFF)
    i = np.zeros(len(faults) * NIF, dtype=np.int64)
    sensors_cfg = ctx.scenario.config.sensors or {}
    for j, flt in enumerate(faults):
        at = f"{ctx.where}[{j}]"
        cfg = sensors_cfg.get(flt.sensor)
        if cfg is None:
            known = ", ".join(sensors_cfg) or "none"
            raise WorkbenchError(f"{at}.sensor: no sensor named {flt.sensor!r} in this scenario "
                                 f"(sensors: {known})")
        if cfg.type not in _UNIT:
            raise WorkbenchError(f"{at}.sensor: {flt.sensor!r} is a {cfg.type!r}; faults apply "
                                 f"to {', '.join(_UNIT)} sensors")
        scale, unit = _UNIT[cfg.type]
        if flt.kind in ("spike", "glitch") and flt.magnitude is None:
            raise WorkbenchError(f"{at}.magnitude: a {flt.kind} needs a magnitude [{unit}]")
        if flt.kind == "saturation" and flt.limit is None:
            raise WorkbenchError(f"{at}.limit: a saturation needs a limit [{unit}]")
        slot = ctx.signal(f"sensors.{flt.sensor}", key=f"{at}.sensor").slot
        axes = list(range(3)) if flt.axes is None else flt.axes
        bad = [a for a in axes if not 0 <= a < slot.size]
        if bad:
            raise WorkbenchError(f"{at}.axes: {bad[0]} is not an output index of "
                                 f"{flt.sensor!r} (0 … {slot.size - 1})")
        mask = np.zeros(3)
        mask[axes] = 1.0
        # the window in plant steps (exact integers: no rounding of k·dt at its edges)
        f[j * NFF:(j + 1) * NFF] = RECORD.pack({
            "start": round(flt.start_s / ctx.dt), "end": round((flt.start_s + flt.duration_s) / ctx.dt),
            "magnitude": (flt.magnitude or 0.0) * scale, "limit": (flt.limit or 0.0) * scale,
            "value": math.nan if flt.value is None else flt.value * scale, "mask": mask})
        rate = getattr(cfg, "rate_hz", None)
        i[j * NIF:(j + 1) * NIF] = INT_RECORD.pack({
            "out": slot.offset, "width": slot.size, "kind": KINDS[flt.kind],
            "every": ctx.every(rate, f"sensors.{flt.sensor}.rate_hz")}, dtype=np.int64)
    return Model(params_tail=f, ints={"count": len(faults)}, ints_tail=i,
                 state_tail=np.zeros(len(faults) * NSF))
