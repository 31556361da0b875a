"""Design-time results kept on disk: the companion of numba's cache for the Python half of a build.

A controller's design (python-control: state-space models, loop shaping, Riccati equations) is
the same for the same inputs, and the import of python-control alone (it brings scipy.signal and
matplotlib) costs more than a 20 s closed-loop run. :func:`cached` memoises a design function in
memory (as ``functools.lru_cache``) and on disk, keyed by

- the function (module and name),
- its arguments (pickled: frozen dataclasses of floats, tuples, strings — exact, no rounding),
- the project's sources (:func:`workbench._numba_cache.source_stamp`, every ``.py`` file of the
  project: an edit anywhere re-designs) and the versions of python-control, numpy and scipy,

so a repeated run of a scenario loads its gains without importing python-control, and any change
of the inputs or of the code designs afresh. A design that raises is not kept. Entries are
written atomically (concurrent sweep workers may write the same one); an unreadable entry is
designed again. The folder is ``$WORKBENCH_CACHE_DIR`` or ``$XDG_CACHE_HOME/satcom-workbench``
(default ``~/.cache/satcom-workbench``); ``WORKBENCH_CACHE_DIR=off`` keeps designs in memory only.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import os
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

FORMAT = 1
"""Bumped when the entry format changes."""


def folder() -> Path | None:
    """Where the entries live (``None``: disk cache off)."""
    env = os.environ.get("WORKBENCH_CACHE_DIR")
    if env == "off":
        return None
    if env:
        return Path(env) / "designs"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "satcom-workbench" / "designs"


@functools.lru_cache(maxsize=1)
def _context() -> bytes:
    """What every key shares: the project's sources and the versions the designs depend on."""
    from importlib.metadata import PackageNotFoundError, version

    from workbench._numba_cache import source_stamp

    parts = [source_stamp(), str(FORMAT).encode()]
    for pkg in ("control", "numpy", "scipy"):
        try:
            parts.append(f"{pkg}={version(pkg)}".encode())
        except PackageNotFoundError:
            parts.append(f"{pkg}=none".encode())
    return b"|".join(parts)


def key(fn: Callable, args: tuple, kwargs: dict) -> str | None:
    """The entry's name, or ``None`` for arguments that do not pickle (then no disk cache)."""
    try:
        payload = pickle.dumps((fn.__module__, fn.__qualname__, args, sorted(kwargs.items())),
                               protocol=4)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None
    return hashlib.sha256(_context() + payload).hexdigest()


def _load(path: Path):
    try:
        with open(path, "rb") as f:
            return True, pickle.load(f)
    except FileNotFoundError:
        return False, None
    except Exception:  # noqa: BLE001 - a damaged or foreign entry: design again (and rewrite it)
        return False, None


def _store(path: Path, value) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            pickle.dump(value, f, protocol=4)
        os.replace(tmp, path)  # atomic: a reader sees the whole entry or none
    except (OSError, pickle.PicklingError, TypeError):
        pass  # a read-only home or a result that does not pickle: the memory cache still holds


def cached(fn: F) -> F:
    """Memoise a pure design function in memory and on disk (see the module docs). Each call
    returns its own copy (a caller may change what it gets without changing the next call's)."""

    def disk(*args, **kwargs):
        where = folder()
        name = key(fn, args, kwargs) if where is not None else None
        path = None if name is None or where is None else where / name[:2] / name
        if path is not None:
            hit, value = _load(path)
            if hit:
                return value
        value = fn(*args, **kwargs)
        if path is not None:
            _store(path, value)
        return value

    memory = functools.lru_cache(maxsize=512)(disk)

    @functools.wraps(fn)
    def call(*args, **kwargs):
        try:
            hash((args, tuple(sorted(kwargs.items()))))
        except TypeError:  # an array argument: the disk cache alone (its key pickles the values)
            return disk(*args, **kwargs)
        return copy.deepcopy(memory(*args, **kwargs))

    call.uncached = fn  # type: ignore[attr-defined]
    call.cache_clear = memory.cache_clear  # type: ignore[attr-defined]
    return call  # type: ignore[return-value]
