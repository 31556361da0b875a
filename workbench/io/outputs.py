"""Where commands write their files, and the one rule for it: nothing is overwritten without
``--force``.

- A path the user names (``--plot FILE``, ``--save FILE``, ``--out FILE``) that exists is refused
  (:func:`refuse_overwrite`) before any work, with one line naming it and the flag.
- A default path (:func:`default_output`) is new every time: ``logs/<stem>-<UTC time><suffix>``,
  like the run logs, so repeating a command never replaces what an earlier one wrote.

Tables of signals (``run --export``, ``replay --export``) are written by :func:`write_frame`.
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


TABLE_SUFFIXES = (".csv", ".csv.gz", ".parquet")
"""What :func:`write_frame` writes, by the file's name."""


def table_path(path, force: bool) -> Path:
    """:func:`refuse_overwrite`, and a one-line error for a name :func:`write_frame` cannot
    write — both before the command's work."""
    path = refuse_overwrite(path, force)
    if not path.name.endswith(TABLE_SUFFIXES):
        raise WorkbenchError(f"{path}: write {', '.join(TABLE_SUFFIXES)} (by the file's name)")
    return path


def write_frame(frame, path, *, index: bool = True) -> Path:
    """A :class:`pandas.DataFrame` as CSV (``.csv``, ``.csv.gz``) or Parquet (``.parquet``); with
    ``index`` its index (e.g. ``t``) becomes the first column, in either format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if index:
        frame = frame.reset_index()
    if path.suffix == ".parquet":
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False, float_format="%.10g")
    return path
