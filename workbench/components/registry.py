"""Registries of components by name: sensors, estimators, controllers.

A component registers its configuration :class:`~workbench.scenario.schema.Section` (with a ``type``
literal naming it) and its ``build`` function. The scenario schema turns each registry into a
discriminated union on ``type``, so ``[controller] type = "pid"`` is validated against the PID
section and a name nobody registered is an error naming the known ones. The runner only ever sees
built components, so adding one never touches the runner.

Components are looked up in the packages that define them (``estimators``, ``controllers``,
``workbench.sensors``), imported on first use; third-party components come from installed
entry points named on the command line (:func:`load_plugins`), never from a file's contents.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from typing import Any, Callable

from workbench.errors import WorkbenchError


@dataclass(frozen=True)
class Component:
    """A registered component: its name, config section and ``build(config, ctx)`` function."""

    name: str
    config: type
    build: Callable[..., Any]
    summary: str = ""


class Registry:
    """Components of one kind, by name."""

    def __init__(self, kind: str, modules: tuple[str, ...] = ()):
        self.kind = kind
        self._modules = modules
        self._items: dict[str, Component] = {}
        self._loaded = False
        self.version = 0  # bumped on every registration (the scenario schema is rebuilt)

    def register(self, name: str, config: type, summary: str = ""):
        """Decorator registering ``build`` under ``name`` with its config section."""

        def decorate(build):
            self._items[name] = Component(name, config, build, summary)
            self.version += 1
            return build

        return decorate

    def _load(self) -> None:
        if not self._loaded:
            self._loaded = True
            for module in self._modules:
                if importlib.util.find_spec(module) is not None:  # later issues add them
                    importlib.import_module(module)

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        self._load()
        return list(self._items)

    def configs(self) -> list[type]:
        """The config sections of every registered component."""
        self._load()
        return [c.config for c in self._items.values()]

    def get(self, name: str) -> Component:
        """The component called ``name``; a clear error naming the known ones otherwise."""
        self._load()
        try:
            return self._items[name]
        except KeyError:
            known = ", ".join(self._items) or "none registered yet"
            raise WorkbenchError(f"unknown {self.kind} {name!r} (known: {known})") from None


PLUGIN_GROUP = "satcom_workbench.components"
"""Entry-point group of installed third-party components (``[project.entry-points]`` of a
package): each entry point names a module that registers components when imported."""


def load_plugins(names) -> list[str]:
    """Import the installed component plugins called ``names`` (``workbench --plugin NAME``).

    Only entry points of :data:`PLUGIN_GROUP` that are named here are loaded: nothing in a scenario
    or a log ever selects code to import. Returns the modules loaded.
    """
    from importlib.metadata import entry_points

    found = {ep.name: ep for ep in entry_points(group=PLUGIN_GROUP)}
    loaded = []
    for name in names:
        ep = found.get(name)
        if ep is None:
            known = ", ".join(sorted(found)) or "none installed"
            raise WorkbenchError(f"--plugin {name}: no installed component plugin of that name "
                                 f"(entry-point group {PLUGIN_GROUP!r}; installed: {known})")
        try:
            ep.load()
        except Exception as exc:  # a broken plugin is the user's to fix: say which and why
            raise WorkbenchError(f"--plugin {name}: importing {ep.value} failed: "
                                 f"{type(exc).__name__}: {exc}") from None
        loaded.append(ep.value)
    return loaded


SENSORS = Registry("sensor", ("workbench.sensors",))
ESTIMATORS = Registry("estimator", ("estimators",))
CONTROLLERS = Registry("controller", ("controllers",))
