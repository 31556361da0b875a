"""Scenario files: the strict schema, loading, ``--set`` overrides and the resolved config.

A scenario (``scenarios/*.toml``) describes a whole run. Its schema is assembled here from the
sections each component declares next to its code (:mod:`workbench.models.vehicle`, the
component registries of :mod:`workbench.components.registry`), plus the sections below. Everything is validated
strictly: an unknown key, a wrong type or an out-of-range value is one line
``error: scenarios/x.toml: vehicle.roll_amp_deg: …`` and exit status 2. So, at load time, are the
checks that need the whole scenario: every update rate a whole fraction of the plant rate, at
least one plant step (:func:`validate`), and every referenced file present
(:func:`check_files`).
"""

from __future__ import annotations

import difflib
import functools
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import BaseModel, Field, ValidationError, create_model, model_validator

from workbench.errors import WorkbenchError
from workbench.components.registry import CONTROLLERS, ESTIMATORS, SENSORS, TRACKERS
from workbench.models.vehicle import StaticVehicle, VehicleConfig
from workbench.scenario.schema import NonNegative, Positive, Section
from workbench.scenario.timebase import whole_fraction
from workbench.sensors.faults import Fault

PerAxis = tuple[float, float, float]
"""Three values: azimuth, cross-level, elevation."""


class ConfigError(WorkbenchError):
    """A scenario file (or an override) that does not fit the schema."""


class Antenna(Section):
    """The 3-axis antenna: axis dynamics (paper eq. 2), friction law, limits and kinematics.

    ``mechanism = "paper_tab1"`` derives the SISO inertias from the rigid bodies of the paper's
    Tab. 1; ``inertia_kg_m2`` given explicitly overrides them (e.g. a measured antenna).
    """

    mechanism: Literal["paper_tab1"] = "paper_tab1"
    inertia_kg_m2: Optional[tuple[Positive, Positive, Positive]] = None
    damping_nms: tuple[NonNegative, NonNegative, NonNegative] = (0.2, 0.2, 0.2)
    coulomb_nm: tuple[NonNegative, NonNegative, NonNegative] = (10.0, 10.0, 10.0)
    static_friction_nm: Optional[tuple[NonNegative, NonNegative, NonNegative]] = None
    friction: Literal["stick-slip", "sign", "tanh", "stribeck"] = "stick-slip"
    friction_width_rad_s: Positive = 1e-3
    torque_limit_nm: Optional[tuple[Positive, Positive, Positive]] = None  # None: unlimited
    base_coupling: bool = True
    d1_m: float = 0.4
    boresight: tuple[float, float, float] = (0.0, 0.0, 1.0)
    initial_deg: PerAxis = (0.0, 0.0, 0.0)
    start_on_target: bool = False  # start pointed at the satellite (inverse kinematics at t=0)
    keyhole_elevation_deg: Annotated[float, Field(gt=45, le=90)] = 80.0
    max_rate_deg_s: Positive = 3600.0  # an axis faster than this has diverged: the run stops

    @model_validator(mode="after")
    def _friction_levels(self):
        if self.static_friction_nm is not None and any(
                s < c for s, c in zip(self.static_friction_nm, self.coulomb_nm)):
            raise ValueError("static_friction_nm must be >= coulomb_nm on every axis")
        if self.friction == "stribeck" and self.static_friction_nm is None:
            raise ValueError("friction 'stribeck' needs static_friction_nm")
        if not np.linalg.norm(self.boresight) > 0:
            raise ValueError("boresight must be a non-zero vector")
        return self


class Site(Section):
    """Where the vehicle is (geodetic, WGS-84)."""

    latitude_deg: Annotated[float, Field(ge=-90, le=90)] = 0.0
    longitude_deg: Annotated[float, Field(ge=-180, le=360)] = 0.0
    altitude_m: float = 0.0


class Satellite(Section):
    """The geostationary satellite tracked."""

    longitude_deg: Annotated[float, Field(ge=-180, le=360)] = 0.0


class Rates(Section):
    """The time base: the plant step; every other rate is a whole fraction of it."""

    plant_hz: Annotated[float, Field(gt=0, le=1e6)] = 1000.0


class Input(Section):
    """Open-loop torque added to the controller output (alone, it drives the plant).

    ``harmonic``: ``amplitude_nm·sin(2π·frequency_hz·t + phase)``; ``step``: ``amplitude_nm`` from
    ``start_s``; ``chirp``: linear sweep ``frequency_hz`` → ``end_frequency_hz`` over the run;
    ``recorded``: CSV ``t,tau_azimuth,tau_cross_level,tau_elevation`` (s, N·m), held between samples.
    """

    kind: Literal["none", "harmonic", "step", "chirp", "recorded"] = "none"
    amplitude_nm: PerAxis = (0.0, 0.0, 0.0)
    frequency_hz: NonNegative = 0.0
    end_frequency_hz: NonNegative = 0.0
    phase_deg: PerAxis = (0.0, 0.0, 0.0)
    start_s: NonNegative = 0.0
    file: Optional[str] = None

    @model_validator(mode="after")
    def _needs_file(self):
        if self.kind == "recorded" and not self.file:
            raise ValueError("kind 'recorded' needs file")
        return self


class Log(Section):
    """What is written to the MCAP log (``workbench run --no-log`` skips it)."""

    rate_hz: Optional[Positive] = None  # signals; default: the plant rate up to 1 kHz, else 1 kHz
    frames_rate_hz: Positive = 100.0  # the 3D frame tree (/tf) for viewers; at most rate_hz


class Scoring(Section):
    """How the KPIs split a run: acquisition ends once the error has stayed within
    ``acquisition_deg`` for ``acquisition_hold_s``; tracking-phase KPIs start there."""

    acquisition_deg: Positive = 0.2
    acquisition_hold_s: Positive = 1.0


class Compliance(Section):
    """The terminal's transmit-mute logic (47 CFR 25.222: mute within 100 ms above 0.5°)."""

    mute_threshold_deg: Positive = 0.5
    mute_delay_s: NonNegative = 0.05
    resume_deg: Positive = 0.2
    resume_dwell_s: NonNegative = 0.0


class Requirements(Section):
    """KPI limits that ``workbench check`` enforces (a missing key is not checked)."""

    pointing_error_rms_deg: Optional[Positive] = None
    pointing_error_p95_deg: Optional[Positive] = None
    pointing_error_max_deg: Optional[Positive] = None
    time_within_0_2deg_fraction: Optional[Annotated[float, Field(ge=0, le=1)]] = None


def _component_union(registry):
    configs = registry.configs()
    if not configs:
        return Optional[dict[str, Any]]  # checked in _check_components with a clear message
    union = configs[0] if len(configs) == 1 else Annotated[Union[tuple(configs)],
                                                           Field(discriminator="type")]
    return Optional[union]


def scenario_model() -> type[Section]:
    """The pydantic model of a whole scenario file, for the components registered now."""
    for reg in (SENSORS, ESTIMATORS, TRACKERS, CONTROLLERS):
        reg.names()  # import the packages that register components
    return _scenario_model(SENSORS.version, ESTIMATORS.version, TRACKERS.version,
                           CONTROLLERS.version)


@functools.cache
def _scenario_model(*_versions) -> type[Section]:

    class _Base(Section):
        @model_validator(mode="after")
        def _check_components(self):
            found = [(field, getattr(self, field), reg) for field, reg in
                     (("estimator", ESTIMATORS), ("tracking", TRACKERS),
                      ("controller", CONTROLLERS))]
            found += [(_dotted(["sensors", n]), v, SENSORS) for n, v in (self.sensors or {}).items()]
            found += [(_dotted(["estimators", n]), v, ESTIMATORS)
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
        name=(Optional[str], None),
        description=(str, ""),
        duration_s=(Positive, 20.0),
        seed=(Annotated[int, Field(ge=0)], 0),
        rates=(Rates, Rates()),
        antenna=(Antenna, Antenna()),
        site=(Site, Site()),
        satellite=(Satellite, Satellite()),
        vehicle=(VehicleConfig, StaticVehicle()),
        input=(Input, Input()),
        sensors=(Optional[dict[str, _component_union(SENSORS)]], None),
        estimator=(_component_union(ESTIMATORS), None),
        estimators=(Optional[dict[str, _component_union(ESTIMATORS)]], None),
        tracking=(_component_union(TRACKERS), None),
        controller=(_component_union(CONTROLLERS), None),
        requirements=(Requirements, Requirements()),
        compliance=(Compliance, Compliance()),
        scoring=(Scoring, Scoring()),
        log=(Log, Log()),
        faults=(list[Fault], []),
    )


def parse_override(text: str) -> tuple[list[str], Any]:
    """``key.path=value`` → (path, value); the value is read as TOML (a bare word is a string)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set {text!r}: expected key.path=value")
    path = [p.strip() for p in key.split(".")]
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return path, value


def apply_overrides(data: dict, overrides) -> dict:
    """Set each ``key.path=value`` in a copy of the raw TOML ``data``."""
    import copy

    data = copy.deepcopy(data)
    for text in overrides or ():
        path, value = parse_override(text)
        node = data
        for part in path[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(f"--set {text!r}: {part!r} is not a section")
        if path[-1] == "type" and isinstance(node.get("type"), str) and node["type"] != value:
            _retype(node, path[:-1], value)
        node[path[-1]] = value
    return data


def _retype(section: dict, where: list[str], name) -> None:
    """In place: ``section`` switched to type ``name`` (see :func:`switch_component`)."""
    if _component_registry(where) is None or not isinstance(name, str):
        return
    try:
        new = switch_component(section, where, name)
    except WorkbenchError:
        return  # an unknown name: validation reports it
    section.clear()
    section.update(new)


def switch_component(section: dict | None, where, name: str) -> dict:
    """A component section switched to type ``name``: the one general rule for swapping types.

    The same type keeps the whole section (tuned values and all). Another type keeps only the keys
    both types declare with the same meaning (sensor wiring, rate, latency …): ``--set
    controller.type=pid`` on a section written for ``cascade`` must not carry the cascade's own
    keys over, which would be unknown keys or mean something else. ``where`` is the section's path,
    e.g. ``["controller"]`` or ``["sensors", "imu"]``; an unknown name is a :class:`WorkbenchError`.
    """
    where = list(where)
    registry = _component_registry(where)
    if registry is None:
        raise WorkbenchError(f"{'.'.join(where)}: not a component section")
    old = section if isinstance(section, dict) else {}
    if old.get("type") == name:
        return dict(old)
    fields = registry.get(name).config.model_fields
    try:
        before = registry.get(str(old.get("type"))).config.model_fields if old else {}
    except WorkbenchError:
        before = {}
    kept = {k: v for k, v in old.items() if k != "type" and k in fields and k in before
            and fields[k].annotation == before[k].annotation}
    return {"type": name, **kept}


def _known_keys(ann, data, path) -> list[str]:
    """Field names valid at ``path`` below a value of type ``ann`` holding ``data``."""
    given = data if isinstance(data, dict) else {}
    model = _pick_member(ann, given)
    if not path:
        return list(model.model_fields) if model is not None else []
    below = given.get(path[0], {})
    if model is not None:
        field = model.model_fields.get(path[0])
        return _known_keys(field.annotation, below, path[1:]) if field else []
    maps = [a for a in _flatten_union(ann) if getattr(a, "__origin__", None) is dict]
    return _known_keys(maps[0].__args__[1], below, path[1:]) if maps else []


def _pick_member(ann, given: dict):
    """The model in ``ann`` (a model or a union) the user meant: its tag (a Literal field)
    matches, else it shares the most keys with the data."""
    members = [a for a in _flatten_union(ann) if hasattr(a, "model_fields")]
    if not members:
        return None

    def score(m):
        tag = sum(given.get(k) in getattr(f.annotation, "__args__", ())
                  for k, f in m.model_fields.items()
                  if getattr(f.annotation, "__origin__", None) is Literal and k in given)
        return 1000 * tag + len(set(given) & set(m.model_fields))

    return max(members, key=score)


def _flatten_union(ann):
    """The alternatives of a Union / Optional / Annotated type (anything else: itself)."""
    import types
    import typing

    origin = typing.get_origin(ann)
    if origin is typing.Annotated:
        return _flatten_union(typing.get_args(ann)[0])
    if origin is typing.Union or origin is types.UnionType:
        return [m for a in typing.get_args(ann) for m in _flatten_union(a)]
    return [ann]


def _format_error(err: dict, data: dict, model) -> str:
    """One pydantic error → ``key.path: message``, without union tags in the path."""
    path, node = [], data
    for part in err["loc"]:
        if isinstance(node, dict) and part in node:
            path.append(str(part))
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            path.append(str(part))
            node = node[part]
        elif err["type"] == "missing" and part == err["loc"][-1]:
            path.append(str(part))
    where = _dotted(path) or "(top level)"
    registry = _component_registry(path)
    tag_error = err["type"] == "union_tag_invalid" or (
        err["type"] == "literal_error" and path and path[-1] == "type")
    if registry is not None and tag_error:
        named = path[0] in ("sensors", "estimators")
        section = _get(data, path[:2] if named else path[:1])
        name = section.get("type") if isinstance(section, dict) else None
        known = ", ".join(registry.names()) or "none registered yet"
        key = _dotted(path[:2] if named else path[:1])
        return f"{key}.type: unknown {registry.kind} {name!r} (known: {known})"
    if err["type"] == "extra_forbidden":
        guess = _closest_key(model, data, path)
        hint = f" (did you mean {guess!r}?)" if guess else ""
        return f"{where}: unknown key{hint}"
    if err["type"] == "union_tag_not_found":  # a component or vehicle section without its tag
        tag = str(err.get("ctx", {}).get("discriminator", "type")).strip("'\"")
        choices = _tag_values(model, data, path)
        known = f" (one of: {', '.join(choices)})" if choices else ""
        return f"{where}.{tag}: required{known}"
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    if err["type"] not in ("missing", "model_type", "union_tag_invalid") and \
            not isinstance(err.get("input"), dict):
        msg = f"{msg} (got {err.get('input')!r})"
    return f"{where}: {msg}"


def _closest_key(model, data, path) -> str | None:
    """The valid key closest to the unknown ``path[-1]``: a sibling, else one a level down
    (``design.rate_crossover_hz`` for ``rate_crosover_hz`` in a controller section)."""
    known = _known_keys(model, data, path[:-1])
    candidates = {k: k for k in known}
    for key in known:
        for sub in _known_keys(model, data, path[:-1] + [key]):
            candidates.setdefault(sub, f"{key}.{sub}")  # a sibling of the same name wins
    scored = [(difflib.SequenceMatcher(None, path[-1], leaf).ratio(), leaf in known, leaf)
              for leaf in candidates]
    best = max(scored, default=None)
    return candidates[best[2]] if best and best[0] >= 0.6 else None


def _tag_values(model, data, path) -> list[str]:
    """The tag values a union section at ``path`` accepts (sensor types, vehicle profiles …)."""
    registry = _component_registry(path)
    if registry is not None:
        return list(registry.names())
    ann = model
    for part in path:
        members = [a for a in _flatten_union(ann) if hasattr(a, "model_fields")]
        field = members[0].model_fields.get(part) if members else None
        if field is None:
            return []
        ann = field.annotation
    values = []
    for member in _flatten_union(ann):
        for f in getattr(member, "model_fields", {}).values():
            if getattr(f.annotation, "__origin__", None) is Literal and len(f.annotation.__args__) == 1:
                values += [str(v) for v in f.annotation.__args__]
                break
    return values


def _dotted(parts, sep: str = ".") -> str:
    """Key names joined for a message; a name that is not plain printable text is quoted, so
    that an error stays one line whatever the file's keys hold."""
    return sep.join(p if p.isprintable() and p.strip() == p and p else repr(p)
                    for p in map(str, parts))


def _component_registry(path):
    """The registry whose component section ``path`` points into, if any."""
    if not path:
        return None
    if path[0] in ("sensors", "estimators"):
        return (SENSORS if path[0] == "sensors" else ESTIMATORS) if len(path) >= 2 else None
    return {"estimator": ESTIMATORS, "tracking": TRACKERS, "controller": CONTROLLERS}.get(path[0])


def _get(data, path):
    for part in path:
        data = data.get(part, {}) if isinstance(data, dict) else {}
    return data


def validate(data: dict, source: str = "<scenario>"):
    """Validate raw scenario ``data``; errors are one :class:`ConfigError` line."""
    model = scenario_model()
    try:
        scenario = model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        raise ConfigError(f"{source}: {_format_error(first, data, model)}") from None
    except WorkbenchError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except (TypeError, ValueError, KeyError, AttributeError, RecursionError) as exc:
        # a shape the schema's own validators did not expect (e.g. a table where a list belongs)
        raise ConfigError(f"{source}: not a valid scenario ({type(exc).__name__}: {exc})") from None
    _check_timing(scenario, data, source)
    return scenario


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
        raise ConfigError(f"{source}: {_dotted(path)}: {rate:g} Hz{default} is not a whole "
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


def _file_fields(node, path=()):
    """``(key path, value)`` of every file a config refers to (keys named ``file`` / ``*_file``)."""
    if isinstance(node, BaseModel):
        if path == ("input",) and getattr(node, "kind", None) != "recorded":
            return  # the file of an input that is not 'recorded' is never read
        for name in type(node).model_fields:
            value = getattr(node, name)
            if (name == "file" or name.endswith("_file")) and isinstance(value, str):
                yield path + (name,), value
            else:
                yield from _file_fields(value, path + (name,))
    elif isinstance(node, dict):
        for name, value in node.items():
            yield from _file_fields(value, path + (str(name),))


def check_files(scenario: "Scenario") -> None:
    """Every file the scenario refers to exists (relative names: against the scenario's folder).

    Raises
    ------
    ConfigError
        ``<scenario file>: <key>: <resolved path>: no such file`` (or: is a directory).
    """
    source = str(scenario.path or f"<{scenario.name}>")
    for path, value in _file_fields(scenario.config):
        target = Path(scenario.base_dir) / value
        key, shown = _dotted(path), _dotted([str(target)])
        try:
            exists, is_file = target.exists(), target.is_file()
        except (OSError, ValueError):  # a name the OS cannot take (NUL, too long)
            raise ConfigError(f"{source}: {key}: {value!r}: not a usable file name") from None
        if not exists:
            raise ConfigError(f"{source}: {key}: {shown}: no such file")
        if not is_file:
            raise ConfigError(f"{source}: {key}: {shown}: not a file")


def read_toml(path: Path) -> dict:
    """Parse a TOML file; errors name the file, line and column."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such scenario file") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text file (invalid UTF-8 at byte {exc.start})") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a scenario file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:  # absurdly deep nesting ([[[[…)
        raise ConfigError(f"{path}: not valid TOML: nested too deeply") from None
    if not data:
        raise ConfigError(f"{path}: empty scenario file (no keys; see scenarios/ for examples)")
    return data


class Scenario:
    """A loaded scenario: the validated config, where it came from, and its raw data."""

    def __init__(self, config, path: Path | None, data: dict):
        self.config = config
        self.path = path
        self.data = data
        self.name = config.name or (path.stem if path else "scenario")

    @property
    def base_dir(self) -> Path:
        """Folder that relative file references in the scenario are resolved against."""
        return self.path.parent if self.path else Path.cwd()

    def resolved(self) -> dict:
        """The fully resolved config (every default filled in) as plain TOML-able data."""
        data = self.config.model_dump(mode="json", exclude_none=True)
        data["name"] = self.name
        return data

    def resolved_toml(self) -> str:
        """:meth:`resolved` as TOML text (what ``--print-config`` shows and logs carry)."""
        import tomli_w

        return tomli_w.dumps(self.resolved())

    def with_overrides(self, overrides) -> "Scenario":
        """A new scenario with ``key.path=value`` overrides applied and re-validated."""
        data = apply_overrides(self.data, overrides)
        scenario = Scenario(validate(data, str(self.path or "<scenario>")), self.path, data)
        if self.path is not None:
            check_files(scenario)
        return scenario


def load_scenario(path, overrides=()) -> Scenario:
    """Read, override and validate a scenario file.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    overrides : iterable of str
        ``key.path=value`` strings (``--set``), applied before validation.
    """
    path = Path(path)
    data = apply_overrides(read_toml(path), overrides)
    scenario = Scenario(validate(data, str(path)), path, data)
    check_files(scenario)
    return scenario


def scenario_from_dict(data: dict, name: str = "scenario", overrides=()) -> Scenario:
    """A scenario from in-memory data (tests, sweeps, logs)."""
    data = apply_overrides(data, overrides)
    scenario = Scenario(validate(data, f"<{name}>"), None, data)
    scenario.name = scenario.config.name or name
    return scenario
