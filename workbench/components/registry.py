"""Registries of components by kind and name; discovery of the built-in ones; user code.

A component registers itself with its registry's decorator on its ``build`` function::

    @ESTIMATORS.register("kalman", KalmanConfig, SPEC, kalman_step, "per-axis Kalman filter")
    def build(cfg, ctx) -> Model: ...

The scenario schema turns each registry into a discriminated union on ``type``, so ``[controller]
type = "pid"`` is validated against the PID section and a name nobody registered is an error
naming the known ones.

Where components come from:

- **built in**: every module of the component packages (:data:`PACKAGES`) is imported the first
  time a registry is asked (modules whose name starts with ``_`` are helpers and are left to the
  modules that use them). A new built-in component is a new file; no ``__init__.py`` lists it.
- **installed plugins**: entry points of :data:`PLUGIN_GROUP`, loaded only when named
  (``workbench --plugin NAME``);
- **user modules**: a Python file named on the command line (``workbench --components FILE.py``)
  or registered in-process from Python (a notebook): :func:`load_module_file`,
  :meth:`Registry.register`.

Nothing in a scenario or a log ever selects code to import. :func:`user_code` lists what was
loaded, so that sweep and tune workers load the same (:func:`load_user_code`).
"""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import sys
from collections.abc import Callable
from pathlib import Path

from workbench.components.contract import KINDS, Component, Spec
from workbench.errors import WorkbenchError

PACKAGES = ("workbench.sensors", "workbench.trackers", "workbench.monitors", "estimators",
            "controllers")
"""The packages of the built-in components (discovered: every module in them is imported)."""

PLUGIN_GROUP = "satcom_workbench.components"
"""Entry-point group of installed third-party components (``[project.entry-points]`` of a
package): each entry point names a module that registers components when imported."""

_DISCOVERED = False
_LOADED: dict[str, list[str]] = {"plugins": [], "files": []}
_LOADING: list[str] = []  # set while a plugin or a user file is imported (workers load it too)
_IN_PROCESS: list[str] = []  # components registered from modules that workers cannot import


def discover() -> None:
    """Import every built-in component module (once per process)."""
    global _DISCOVERED
    if _DISCOVERED:
        return
    _DISCOVERED = True
    for name in PACKAGES:
        package = importlib.import_module(name)
        for info in pkgutil.walk_packages(package.__path__, prefix=f"{name}."):
            if not info.name.rsplit(".", 1)[-1].startswith("_"):
                importlib.import_module(info.name)


class Registry:
    """Components of one kind, by name."""

    def __init__(self, kind: str, default: str | None = None):
        if kind not in KINDS:
            raise ValueError(f"unknown component kind {kind!r}")
        self.kind = kind
        self.default = default  # the type of a section that names none
        self._items: dict[str, Component] = {}
        self.version = 0  # bumped on every change (the scenario schema is rebuilt)

    def register(self, name: str, config: type, spec: Spec, step, summary: str = "",
                 *, replace: bool = False) -> Callable:
        """Decorator registering ``build(cfg, ctx) -> Model`` as the component ``name``.

        ``config`` is its section (a :class:`~workbench.components.schema.Section` whose ``type``
        literal is ``name``), ``spec`` its declared layout, ``step`` its compiled step
        (:data:`~workbench.components.contract.STEP_SIGNATURE`). Registering a name twice is an
        error unless ``replace`` (re-running a notebook cell).
        """

        def decorate(build):
            if name in self._items and not replace and self._items[name].build is not build:
                raise WorkbenchError(f"{self.kind} {name!r} is registered already (by "
                                     f"{self._items[name].module}); pass replace=True to "
                                     f"replace it")
            module = getattr(build, "__module__", "") or ""
            comp = Component(self.kind, name, config, spec, step, build, summary, module)
            self._items[name] = comp
            self.version += 1
            if not _LOADING and not module.startswith(tuple(p + "." for p in PACKAGES)):
                _IN_PROCESS.append(f"{self.kind} {name}")  # a worker must be forked to see it
            return build

        return decorate

    def unregister(self, name: str) -> None:
        """Remove ``name`` (tests, notebooks)."""
        if self._items.pop(name, None) is not None:
            self.version += 1
            entry = f"{self.kind} {name}"
            if entry in _IN_PROCESS:
                _IN_PROCESS.remove(entry)

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        discover()
        return list(self._items)

    def components(self) -> list[Component]:
        discover()
        return list(self._items.values())

    def configs(self) -> list[type]:
        """The config sections of every registered component."""
        return [c.config for c in self.components()]

    def get(self, name: str) -> Component:
        """The component called ``name``; a clear error naming the known ones otherwise."""
        discover()
        try:
            return self._items[name]
        except KeyError:
            known = ", ".join(self._items) or "none registered yet"
            raise WorkbenchError(f"unknown {self.kind} {name!r} (known: {known})") from None


_LOADED_FILES: dict[str, str] = {}  # module name → file, for the files loaded by path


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
            _LOADING.append(name)
            ep.load()
        except Exception as exc:  # noqa: BLE001 - a broken plugin is the user's to fix: say which and why
            raise WorkbenchError(f"--plugin {name}: importing {ep.value} failed: "
                                 f"{type(exc).__name__}: {exc}") from None
        finally:
            _LOADING.pop()
        if name not in _LOADED["plugins"]:
            _LOADED["plugins"].append(name)
        loaded.append(ep.value)
    return loaded


def load_module_file(path) -> str:
    """Import the Python file ``path`` (``workbench --components FILE.py``): the components it
    registers become available. Returns the module name it was imported under."""
    path = Path(path).resolve()
    if not path.is_file():
        raise WorkbenchError(f"--components {path}: no such file")
    if path.suffix != ".py":
        raise WorkbenchError(f"--components {path}: not a Python file (.py)")
    for name, file in _LOADED_FILES.items():
        if file == str(path):
            return name
    name = f"_workbench_user_{len(_LOADED_FILES)}_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None  # a .py file always has a source loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    _LOADED_FILES[name] = str(path)
    _LOADING.append(str(path))
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name], _LOADED_FILES[name]
        if isinstance(exc, WorkbenchError):
            raise
        raise WorkbenchError(f"--components {path}: importing it failed: "
                             f"{type(exc).__name__}: {exc}") from None
    finally:
        _LOADING.pop()
    if str(path) not in _LOADED["files"]:
        _LOADED["files"].append(str(path))
    return name


def user_code() -> dict:
    """What this process loaded beyond the built-in components: ``{"plugins": [...], "files":
    [...], "in_process": [...]}`` (the last: registered from code a worker cannot import, such as a
    notebook cell; local workers are then forked from this process)."""
    return {"plugins": list(_LOADED["plugins"]), "files": list(_LOADED["files"]),
            "in_process": list(_IN_PROCESS)}


def load_user_code(spec: dict | None) -> None:
    """Load in a worker what :func:`user_code` reported in the parent."""
    if not spec:
        return
    if spec.get("plugins"):
        load_plugins(spec["plugins"])
    for path in spec.get("files", ()):
        load_module_file(path)


SENSORS = Registry("sensor")
FAULTS = Registry("fault")
ESTIMATORS = Registry("estimator")
TRACKERS = Registry("tracker", default="ik")
CONTROLLERS = Registry("controller")
MONITORS = Registry("monitor", default="mute")
REGISTRIES = {r.kind: r for r in (SENSORS, FAULTS, ESTIMATORS, TRACKERS, CONTROLLERS, MONITORS)}
