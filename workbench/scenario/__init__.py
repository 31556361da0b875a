"""Scenarios: the strict schema of a scenario file, loading, ``--set`` overrides, the resolved config.

The first stage of the data flow (scenario → validated config → built components → compiled loop →
record → KPIs / log → viewer). One module per concept:

- :mod:`~workbench.components.schema` — the building blocks every section is made of;
- :mod:`~workbench.scenario.sections` — the fixed sections (``[antenna]``, ``[site]`` …) and where
  the component sections are;
- :mod:`~workbench.scenario.model` — the whole scenario's schema, assembled from the registries,
  and :func:`validate` (with the load-time timing checks of :mod:`~workbench.components.timebase`);
- :mod:`~workbench.scenario.overrides` — ``--set key.path=value`` and switching a component's type;
- :mod:`~workbench.scenario.messages` — a validation error as one line (:class:`ConfigError`);
- :mod:`~workbench.scenario.load` — :func:`load_scenario`, :class:`Scenario` and the files a
  scenario refers to.

The names below are imported from those modules when first asked for: the component modules
import :mod:`workbench.components.schema` while the schema is being assembled from them.
"""

from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
"""The folder of the shipped scenarios (``scenarios/`` of the source tree)."""

_EXPORTS = {
    "ConfigError": "messages",
    "Scenario": "load",
    "apply_overrides": "overrides",
    "check_files": "load",
    "load_scenario": "load",
    "parse_override": "overrides",
    "read_toml": "load",
    "scenario_from_dict": "load",
    "scenario_model": "model",
    "switch_component": "overrides",
    "validate": "model",
}

__all__ = ["SCENARIOS", "shipped", *_EXPORTS]


def shipped(name: str) -> Path:
    """The path of the shipped scenario ``name`` (``"ship_tracking"`` → ``scenarios/ship_tracking.toml``)."""
    return SCENARIOS / f"{name}.toml"


def __getattr__(name):
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
        globals()[name] = value  # asked once
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
