"""The schema of a whole scenario, assembled from the registries, and validation against it.

:func:`scenario_model` builds the pydantic model from the fixed sections
(:mod:`workbench.scenario.sections`), the vehicle profiles and the components registered now
(rebuilt when a registry changes). :func:`validate` checks raw data against it and then, while the
error can still name the file, what needs the whole scenario: every update rate a whole fraction
of the plant rate (the rule of :mod:`workbench.components.timebase`) and at least one plant step.
"""

from __future__ import annotations

import functools
from typing import Annotated, Any, Union

from pydantic import BaseModel, Field, ValidationError, create_model, model_validator

from workbench.components.registry import CONTROLLERS, ESTIMATORS, MONITORS, SENSORS, TRACKERS
from workbench.components.schema import Positive, Section
from workbench.components.timebase import whole_fraction
from workbench.errors import WorkbenchError
from workbench.models.vehicle import StaticVehicle, VehicleConfig
from workbench.scenario.messages import ConfigError, dotted, format_error
from workbench.scenario.sections import (
    SECTIONS,
    Antenna,
    Disturbances,
    Input,
    Log,
    Rates,
    Requirements,
    Satellite,
    Scoring,
    Site,
)
from workbench.sensors.faults import Fault


def _component_union(registry):
    configs = registry.configs()
    if not configs:
        return dict[str, Any] | None  # checked in _check_components with a clear message
    # a union of a tuple built at run time: `Union[...]` is the only spelling
    union = configs[0] if len(configs) == 1 else Annotated[Union[tuple(configs)],  # noqa: UP007
                                                           Field(discriminator="type")]
    return union | None


def scenario_model() -> type[Section]:
    """The pydantic model of a whole scenario file, for the components registered now."""
    for reg in (SENSORS, ESTIMATORS, TRACKERS, CONTROLLERS, MONITORS):
        reg.names()  # import the packages that register components
    return _scenario_model(SENSORS.version, ESTIMATORS.version, TRACKERS.version,
                           CONTROLLERS.version, MONITORS.version)


@functools.cache
def _scenario_model(*_versions) -> type[Section]:

    class _Base(Section):
        @model_validator(mode="after")
        def _check_components(self):
            found = [(field, getattr(self, field), reg) for field, reg in
                     (("estimator", ESTIMATORS), ("tracking", TRACKERS),
                      ("controller", CONTROLLERS), ("compliance", MONITORS))]
            found += [(dotted(["sensors", n]), v, SENSORS) for n, v in (self.sensors or {}).items()]
            found += [(dotted(["estimators", n]), v, ESTIMATORS)
                      for n, v in (self.estimators or {}).items()]
            for where, value, reg in found:
                if isinstance(value, dict):  # nothing registered yet: the name is unknown
                    try:
                        reg.get(str(value.get("type")))
                    except WorkbenchError as exc:
                        raise WorkbenchError(f"{where}.type: {exc}") from None
            return self

    return create_model(
        "Scenario",
        __base__=_Base,
        name=(str | None, None),
        description=(str, ""),
        duration_s=(Positive, 20.0),
        seed=(Annotated[int, Field(ge=0)], 0),
        rates=(Rates, Rates()),
        antenna=(Antenna, Antenna()),
        site=(Site, Site()),
        satellite=(Satellite, Satellite()),
        vehicle=(VehicleConfig, StaticVehicle()),
        input=(Input, Input()),
        # (mypy takes these for type expressions; they are types made at run time)
        sensors=(dict[str, _component_union(SENSORS)] | None, None),  # type: ignore[arg-type, misc]
        estimator=(_component_union(ESTIMATORS), None),
        estimators=(dict[str, _component_union(ESTIMATORS)] | None, None),  # type: ignore[arg-type, misc]
        tracking=(_component_union(TRACKERS), None),
        controller=(_component_union(CONTROLLERS), None),
        requirements=(Requirements, Requirements()),
        # every run has its transmit decision: the default monitor unless the file names one
        compliance=(_component_union(MONITORS), MONITORS.get(MONITORS.default or "mute").config()),
        scoring=(Scoring, Scoring()),
        log=(Log, Log()),
        faults=(list[Fault], []),
        disturbances=(Disturbances | None, None),
    )


def validate(data: dict, source: str = "<scenario>"):
    """Validate raw scenario ``data``; errors are one :class:`ConfigError` line."""
    model = scenario_model()
    data = with_default_types(data)
    try:
        scenario = model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        raise ConfigError(f"{source}: {format_error(first, data, model)}") from None
    except WorkbenchError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except (TypeError, ValueError, KeyError, AttributeError, RecursionError) as exc:
        # a shape the schema's own validators did not expect (e.g. a table where a list belongs)
        raise ConfigError(f"{source}: not a valid scenario ({type(exc).__name__}: {exc})") from None
    _check_timing(scenario, data, source)
    return scenario


def with_default_types(data: dict) -> dict:
    """``data`` with the default ``type`` filled into a single component section that names none
    (``[tracking]`` is ``"ik"``, ``[compliance]`` ``"mute"``; the resolved config says so)."""
    if not isinstance(data, dict):
        return data
    out = dict(data)
    for key, registry in SECTIONS.items():
        section = out.get(key)
        if registry.default and isinstance(section, dict) and "type" not in section:
            out[key] = {"type": registry.default, **section}
    return out


MAX_STEPS = 1e10
"""The longest run a scenario may ask for, in plant steps (116 days at 1 kHz): a bound on a typo."""


def _rate_fields(scenario):
    """``(key path, value)`` of the update rate (``rate_hz``) of every section that runs in the
    loop: ``sensors.<name>``, ``estimator``, ``tracking``, ``controller`` (the log's own below).

    Only a section's own ``rate_hz`` is an update rate; a nested one (a fault's event rate, say)
    may mean something else and is left to its component."""
    named = ("sensors", "estimators")
    sections = [((group, str(n)), v) for group in named
                for n, v in (getattr(scenario, group, None) or {}).items()]
    sections += [((name,), getattr(scenario, name, None))
                 for name in type(scenario).model_fields if name not in named + ("log",)]
    for path, section in sections:
        value = getattr(section, "rate_hz", None) if isinstance(section, BaseModel) else None
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            yield path + ("rate_hz",), float(value)


def _given(data, path) -> bool:
    for part in path:
        if not isinstance(data, dict) or part not in data:
            return False
        data = data[part]
    return True


def _check_timing(scenario, data: dict, source: str) -> None:
    """Rates and the duration against the plant step, at load time so the error names the file.

    Every update rate (a sensor's, the estimator's, the tracker's, the controller's, the log's)
    must be a whole fraction of ``rates.plant_hz``, exactly as the components check when they are
    built; the log's defaults are resolved the way the runner resolves them.
    """
    plant_hz = float(scenario.rates.plant_hz)

    def fail(path, rate, what=""):
        default = "" if _given(data, path) else " (the default)"
        raise ConfigError(f"{source}: {dotted(path)}: {rate:g} Hz{default} is not a whole "
                          f"fraction of the plant rate {plant_hz:g} Hz (rates.plant_hz){what}")

    if int(round(scenario.duration_s * plant_hz)) < 1:
        raise ConfigError(f"{source}: duration_s: {scenario.duration_s:g} s is shorter than one "
                          f"plant step ({1 / plant_hz:g} s at rates.plant_hz = {plant_hz:g} Hz)")
    if scenario.duration_s * plant_hz > MAX_STEPS:
        raise ConfigError(f"{source}: duration_s: {scenario.duration_s:g} s is "
                          f"{scenario.duration_s * plant_hz:.3g} plant steps at {plant_hz:g} Hz "
                          f"(at most {MAX_STEPS:.0e})")
    for path, rate in _rate_fields(scenario):
        if not whole_fraction(rate, plant_hz):
            fail(path, rate)
    log_hz = scenario.log.rate_hz or min(plant_hz, 1000.0)
    if not whole_fraction(log_hz, plant_hz):
        fail(("log", "rate_hz"), log_hz)
    frames_hz = min(scenario.log.frames_rate_hz, log_hz)
    if not whole_fraction(frames_hz, plant_hz):
        fail(("log", "frames_rate_hz"), frames_hz,
             "" if frames_hz == scenario.log.frames_rate_hz else " (capped at log.rate_hz)")
