"""Loading a scenario: the TOML file, its overrides, validation, and the files it refers to.

A scenario (``scenarios/*.toml``) describes a whole run. :func:`load_scenario` reads the file
(:func:`read_toml`: errors name the file, line and column), applies ``--set`` overrides,
validates the result (:func:`workbench.scenario.model.validate`: one line
``error: scenarios/x.toml: vehicle.roll_amp_deg: …`` and exit status 2) and checks that every file
it refers to is there (:func:`check_files`). :class:`Scenario` is the result.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import BaseModel

from workbench.scenario.messages import ConfigError, dotted
from workbench.scenario.model import validate
from workbench.scenario.overrides import apply_overrides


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


def check_files(scenario: Scenario) -> None:
    """Every file the scenario refers to exists (relative names: against the scenario's folder).

    Raises
    ------
    ConfigError
        ``<scenario file>: <key>: <resolved path>: no such file`` (or: is a directory).
    """
    source = str(scenario.path or f"<{scenario.name}>")
    for path, value in _file_fields(scenario.config):
        target = Path(scenario.base_dir) / value
        key, shown = dotted(path), dotted([str(target)])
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

    def with_overrides(self, overrides) -> Scenario:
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
