"""The verdict of a run: does this terminal, in this scenario, do its job?

A run's KPIs say how well it pointed; the verdict says whether that is good enough and whether
the figures mean what they seem to:

- **acquisition**: for a closed loop (a scenario with ``[tracking]``), when the antenna was
  confirmed on target (:func:`workbench.scoring.kpi.acquisition_time`). A run that never acquires
  has no tracking phase: its "tracking" KPIs then cover the whole run (the acquisition slew
  included) and are not meaningful, and the verdict fails.
- **requirements**: each limit of the scenario's ``[requirements]`` against its KPI
  (:func:`requirement_checks`, the same checks as ``workbench check``).
- **47 CFR 25.222**: judged on the true pointing error against the terminal's own transmit
  decisions; a terminal that never transmits passes it trivially, and the verdict says so.
- **warnings** that do not fail the verdict: an axis at its torque limit for more than
  :data:`SATURATION_WARNING` of the run (a controller asking for more than the drive has).

:data:`HEADLINE` names the KPIs a run prints by default (``workbench run --all``: every KPI).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from workbench import AXES

HEADLINE = ("acquisition_time_s", "pointing_error_rms_deg", "pointing_error_p95_deg",
            "pointing_error_max_deg", "time_within_0_2deg_fraction", "tx_fraction", "mute_count",
            "cfr25222_violations", "cfr25222_pass",
            *(f"torque_rms_{a}_nm" for a in AXES))
"""The KPIs ``workbench run`` prints by default, in this order (those a run has), before the ones
its requirements name."""

TRACKING_KPIS = ("pointing_error_rms_deg", "pointing_error_p95_deg", "pointing_error_max_deg",
                 "time_within_0_2deg_fraction")
"""The tracking-phase KPIs: not meaningful for a closed-loop run that never acquired (they then
cover the whole run); sweeps and matrices leave such runs out of them and count them."""


def never_acquired(kpis: dict) -> bool:
    """A closed-loop run's KPIs that have tracking figures but no acquisition (open-loop runs
    never acquire either: ask only of closed loops)."""
    return kpis.get("acquisition_time_s") in (None, "") and any(
        kpis.get(k) not in (None, "") for k in TRACKING_KPIS)


HIGHER_IS_BETTER = ("time_within_0_2deg_fraction", "tx_fraction", "cfr25222_pass")
"""KPIs where more is better: a requirement on them is a least value."""

SATURATION_WARNING = 0.05
"""Fraction of the run an axis may spend at its torque limit before the verdict warns."""


@dataclass(frozen=True)
class Requirement:
    """One limit of ``[requirements]`` against the run's KPI."""

    key: str
    value: float | None
    limit: float
    passed: bool

    @property
    def op(self) -> str:
        return ">=" if self.key in HIGHER_IS_BETTER else "<="


@dataclass(frozen=True)
class Verdict:
    """What :func:`verdict` found (see the module doc)."""

    closed_loop: bool
    acquisition_s: float | None
    requirements: list[Requirement]
    cfr25222_pass: bool | None
    transmitted: bool
    warnings: list[str] = field(default_factory=list)

    @property
    def acquired(self) -> bool:
        return not self.closed_loop or self.acquisition_s is not None

    @property
    def passed(self) -> bool:
        return (self.acquired and all(r.passed for r in self.requirements)
                and (self.cfr25222_pass is not False or not self.closed_loop))

    def to_json(self) -> dict:
        return {"passed": self.passed, "acquired": self.acquired,
                "acquisition_time_s": self.acquisition_s,
                "requirements": [{"key": r.key, "value": r.value, "op": r.op, "limit": r.limit,
                                  "passed": r.passed} for r in self.requirements],
                "cfr25222_pass": self.cfr25222_pass, "transmitted": self.transmitted,
                "warnings": list(self.warnings)}


def passes(key: str, value, limit) -> bool:
    """``value`` within ``limit`` for the KPI ``key`` (a missing or NaN value does not)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return False
    return value >= limit if key in HIGHER_IS_BETTER else value <= limit


def requirement_checks(requirements, kpis: dict) -> list[Requirement]:
    """Each limit given in ``requirements`` (the scenario's ``[requirements]`` section) against
    ``kpis``; a KPI the run lacks fails."""
    out = []
    for key, limit in requirements.model_dump().items():
        if limit is not None:
            value = kpis.get(key)
            out.append(Requirement(key, value, float(limit), passes(key, value, limit)))
    return out


def verdict(config, kpis: dict) -> Verdict:
    """The verdict of a run of the scenario ``config`` (a validated config) from its KPIs."""
    closed = config.tracking is not None
    warnings = []
    for axis in AXES:
        fraction = kpis.get(f"saturation_{axis}_fraction")
        if fraction is not None and fraction > SATURATION_WARNING:
            warnings.append(f"{axis} at its torque limit {100 * fraction:.3g} % of the run")
    tx = kpis.get("tx_fraction")
    return Verdict(closed, kpis.get("acquisition_time_s") if closed else None,
                   requirement_checks(config.requirements, kpis), kpis.get("cfr25222_pass"),
                   bool(tx) if tx is not None else True, warnings)


def headline(kpis: dict, config) -> dict:
    """The KPIs a run prints by default: :data:`HEADLINE` (of an open loop, which points at
    nothing, only its torques), then those its requirements name."""
    keys = [k for k in HEADLINE if k in kpis and (config.tracking is not None or "torque" in k)]
    keys += [k for k, v in config.requirements.model_dump().items()
             if v is not None and k in kpis and k not in keys]
    return {k: kpis[k] for k in keys}
