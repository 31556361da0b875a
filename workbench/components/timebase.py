"""The time base: one integer step counter at the plant rate; every other rate is a whole fraction
of it, every latency a whole number of the periods it is counted in.

The one place these rules are written: the scenario checks every rate when it is loaded (so the
error names the file) and the components convert their rates and latencies with the same
functions when they are built.
"""

from __future__ import annotations

from workbench.errors import WorkbenchError

_TOL = 1e-9
"""Relative tolerance of "whole" (floating-point rates such as 1000/3 Hz)."""


def whole_fraction(rate_hz: float, plant_hz: float) -> bool:
    """Whether ``rate_hz`` is ``plant_hz`` divided by a whole number ≥ 1."""
    ratio = plant_hz / rate_hz
    n = int(round(ratio))
    return n >= 1 and abs(ratio - n) <= _TOL * ratio


def every(rate_hz: float, plant_hz: float, what: str) -> int:
    """Plant steps per update at ``rate_hz``; a :class:`WorkbenchError` naming ``what`` (a config
    key) when the rate is not a whole fraction of the plant rate."""
    if not whole_fraction(rate_hz, plant_hz):
        raise WorkbenchError(f"{what}: {rate_hz:g} Hz is not a whole fraction of the plant rate "
                             f"{plant_hz:g} Hz")
    return int(round(plant_hz / rate_hz))


def whole_periods(seconds: float, period_s: float, what: str, unit: str = "samples") -> int:
    """``seconds`` as a whole number of periods of ``period_s`` (a latency in sensor samples or in
    plant steps); a :class:`WorkbenchError` naming ``what`` otherwise."""
    n = seconds / period_s
    if abs(n - round(n)) > _TOL * max(1.0, n):
        raise WorkbenchError(f"{what}: {seconds:g} s is not a whole number of {unit} "
                             f"({period_s:g} s each)")
    return int(round(n))
