"""numba's disk cache, made safe for kernels that call kernels in other files — the one mechanism.

numba decides that a cached function is stale only when *its own* source file changes. Our
kernels call and inline each other across modules (the loop inlines the plant step, sensors and
estimators use the shared kinematics, the bus offsets and every component's declared field offsets
are compiled in as constants), so an edit to one file could leave another file's cached machine
code silently out of date. Here the cache stamp of every kernel includes the hash of *all* of the
project's Python files that compile kernels, so any such edit recompiles everything (a fresh clone,
as in CI, has no cache anyway).

The same holds for kernels outside the project — an installed plugin, a file loaded with
``workbench --components``, a notebook cell — whose code inlines project kernels or reads project
constants: their stamp is the project's together with their own source's (numba's usual one).

Imported by :mod:`workbench.components.contract` (so by every component file) and by every other
module that defines numba kernels, before it defines them.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba.core import caching

_ROOT = Path(__file__).resolve().parents[1]
_PACKAGES = ("workbench", "estimators", "controllers")


def _in_project(py_file: str) -> bool:
    try:
        rel = Path(py_file).resolve().relative_to(_ROOT)
    except (ValueError, OSError):
        return False
    return bool(rel.parts[:1]) and rel.parts[0] in _PACKAGES


@functools.lru_cache(maxsize=1)
def project_stamp() -> bytes:
    """Hash of every project source file that mentions numba (computed once per process)."""
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((_ROOT / package).rglob("*.py")):
            data = path.read_bytes()
            if b"numba" in data:
                digest.update(str(path.relative_to(_ROOT)).encode())
                digest.update(hashlib.sha256(data).digest())
    return digest.digest()


@functools.lru_cache(maxsize=1)
def source_stamp() -> bytes:
    """Hash of every project source file (computed once per process): the stamp of design-time
    results (:mod:`workbench.components.design_cache`), which any Python file may shape."""
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((_ROOT / package).rglob("*.py")):
            digest.update(str(path.relative_to(_ROOT)).encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.digest()


class _ProjectStamp:
    """Mixin: the project-wide stamp, with the function's own source stamp for code outside it."""

    def get_source_stamp(self):
        if _in_project(getattr(self, "_py_file", "")):
            return project_stamp()
        return (project_stamp(), super().get_source_stamp())


class ProjectUserProvidedLocator(_ProjectStamp, caching.UserProvidedCacheLocator):
    """``NUMBA_CACHE_DIR`` set: cache there."""


class ProjectInTreeLocator(_ProjectStamp, caching.InTreeCacheLocator):
    """The usual ``__pycache__`` next to the source."""


class ProjectUserWideLocator(_ProjectStamp, caching.UserWideCacheLocator):
    """A source folder that is not writable (an installed plugin): the user-wide cache."""


class ProjectIPythonLocator(_ProjectStamp, caching.IPythonCacheLocator):
    """A function defined in a notebook cell."""


_LOCATORS = (ProjectUserProvidedLocator, ProjectInTreeLocator, ProjectUserWideLocator,
             ProjectIPythonLocator)


def install() -> None:
    """Put the project locators first, in numba's own order (idempotent)."""
    classes = caching.CacheImpl._locator_classes
    for cls in reversed(_LOCATORS):
        if cls not in classes:
            classes.insert(0, cls)


install()
