"""Where commands write their files, and the one rule for it: nothing is overwritten without
``--force``.

- A path the user names (``--plot FILE``, ``--save FILE``, ``--out FILE``) that exists is refused
  (:func:`refuse_overwrite`) before any work, with one line naming it and the flag.
- A default path (:func:`default_output`) is new every time: ``logs/<stem>-<UTC time><suffix>``,
  like the run logs, so repeating a command never replaces what an earlier one wrote.
"""

from __future__ import annotations

from pathlib import Path

from workbench.errors import WorkbenchError

OUTPUT_DIR = Path("logs")
"""Where default outputs go (relative to the working directory)."""


def refuse_overwrite(path, force: bool) -> Path:
    """``path`` as a ``Path``; a one-line error naming it and ``--force`` when it exists and
    ``force`` is not set."""
    path = Path(path)
    if path.exists() and not force:
        raise WorkbenchError(f"{path}: already exists (--force replaces it)")
    return path


def default_output(stem: str, suffix: str) -> Path:
    """A new path ``logs/<stem>-<UTC time><suffix>`` (``-2``, ``-3`` … after the time when that
    second already has one)."""
    from datetime import UTC, datetime

    base = f"{stem}-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}"
    path, n = OUTPUT_DIR / f"{base}{suffix}", 1
    while path.exists():
        n += 1
        path = OUTPUT_DIR / f"{base}-{n}{suffix}"
    return path
