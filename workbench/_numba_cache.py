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
def _stamps() -> tuple[bytes, bytes]:
    """``(project_stamp, source_stamp)``: one pass over the project's source files."""
    kernels, sources = hashlib.sha256(), hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((_ROOT / package).rglob("*.py")):
            data = path.read_bytes()
            name, digest = str(path.relative_to(_ROOT)).encode(), hashlib.sha256(data).digest()
            sources.update(name)
            sources.update(digest)
            if b"numba" in data:
                kernels.update(name)
                kernels.update(digest)
    return kernels.digest(), sources.digest()


def project_stamp() -> bytes:
    """Hash of every project source file that mentions numba (computed once per process)."""
    return _stamps()[0]


def source_stamp() -> bytes:
    """Hash of every project source file (computed once per process): the stamp of design-time
    results (:mod:`workbench.components.design_cache`), which any Python file may shape."""
    return _stamps()[1]


_WRITABLE: set[str] = set()
"""Cache folders already found writable in this process."""


class _ProjectStamp:
    """Mixin: the project-wide stamp, with the function's own source stamp for code outside it;
    a cache folder checked once per process (numba checks it for every cached function, with a
    temporary file: ~20 ms for the ~225 kernels a run's imports declare)."""

    def get_source_stamp(self):
        if _in_project(getattr(self, "_py_file", "")):
            return project_stamp()
        return (project_stamp(), super().get_source_stamp())

    def ensure_cache_path(self):
        path = self.get_cache_path()
        if path not in _WRITABLE:
            super().ensure_cache_path()
            _WRITABLE.add(path)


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
