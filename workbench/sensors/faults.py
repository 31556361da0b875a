"""Sensor fault injection: scheduled corruptions of sensor outputs (``[[faults]]`` in a scenario).

One component in the runner's fault slot, right after the sensors, applies every fault of the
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
from typing import Annotated, Literal, Optional

import numba as nb
import numpy as np
from pydantic import Field

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.sim import bus as B
from workbench.errors import WorkbenchError
from workbench.scenario.schema import NonNegative, Positive, Section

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
    axes: Optional[list[Annotated[int, Field(ge=0, le=2)]]] = None
    magnitude: Optional[float] = None
    limit: Optional[Positive] = None
    value: Optional[float] = None

# f per fault: first and end plant step, magnitude (SI), limit (SI), value (SI or nan), mask (3)
FF_START, FF_END, FF_MAG, FF_LIM, FF_VAL, FF_MASK = range(6)
NFF = FF_MASK + 3
# i per fault: bus offset of the output, width, sensor period in plant steps, kind
IF_OUT, IF_WIDTH, IF_EVERY, IF_KIND = range(4)
NIF = 4
# s per fault: the last clean sample (3)
NSF = 3


@nb.njit(B.STEP_SIGNATURE, cache=True)
def faults_step(f, i, s, bus, k):
    """Apply the active faults to the outputs of the sensors that sampled at step ``k``."""
    n = i[0]
    for j in range(n):
        p, q, r = 1 + j * NIF, j * NFF, j * NSF
        every = i[p + IF_EVERY]
        if k % every != 0:
            continue  # that sensor did not sample now: the bus holds its (faulted) last sample
        o, kind = i[p + IF_OUT], i[p + IF_KIND]
        active = f[q + FF_START] <= k < f[q + FF_END]
        for c in range(i[p + IF_WIDTH]):
            if f[q + FF_MASK + c] == 0.0:
                continue
            v = bus[o + c]
            if not active:
                s[r + c] = v  # the last clean sample, held by stuck / gap
                continue
            if kind == DROPOUT:
                v = 0.0
            elif kind == STUCK:
                v = s[r + c] if math.isnan(f[q + FF_VAL]) else f[q + FF_VAL]
            elif kind == GAP:
                v = s[r + c]
            elif kind == SPIKE or kind == GLITCH:
                v += f[q + FF_MAG]
            elif kind == SATURATION:
                v = min(max(v, -f[q + FF_LIM]), f[q + FF_LIM])
            bus[o + c] = v


def build_faults(faults: list, ctx, sensors_cfg: dict, where: str = "faults"):
    """The fault component of a scenario (``None`` without faults)."""
    from workbench.sim.runner import Built

    if not faults:
        return None
    f = np.zeros(len(faults) * NFF)
    i = np.zeros(1 + len(faults) * NIF, dtype=np.int64)
    i[0] = len(faults)
    for j, flt in enumerate(faults):
        at = f"{where}[{j}]"
        cfg = (sensors_cfg or {}).get(flt.sensor)
        if cfg is None:
            known = ", ".join(sensors_cfg or {}) or "none"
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
        slot = ctx.layout.get(f"sensors.{flt.sensor}")
        axes = list(range(3)) if flt.axes is None else flt.axes
        bad = [a for a in axes if not 0 <= a < slot.size]
        if bad:
            raise WorkbenchError(f"{at}.axes: {bad[0]} is not an output index of "
                                 f"{flt.sensor!r} (0 … {slot.size - 1})")
        q, p = j * NFF, 1 + j * NIF
        # the window in plant steps (exact integers: no rounding of k·dt at its edges)
        f[q + FF_START] = round(flt.start_s / ctx.dt)
        f[q + FF_END] = round((flt.start_s + flt.duration_s) / ctx.dt)
        f[q + FF_MAG] = (flt.magnitude or 0.0) * scale
        f[q + FF_LIM] = (flt.limit or 0.0) * scale
        f[q + FF_VAL] = math.nan if flt.value is None else flt.value * scale
        for a in axes:
            f[q + FF_MASK + a] = 1.0
        rate = getattr(cfg, "rate_hz", None)
        i[p + IF_OUT], i[p + IF_WIDTH] = slot.offset, slot.size
        i[p + IF_EVERY] = 1 if rate is None else ctx.every(rate, f"sensors.{flt.sensor}.rate_hz")
        i[p + IF_KIND] = KINDS[flt.kind]
    return Built("faults", faults_step, f, i, np.zeros(len(faults) * NSF), 1, [])
