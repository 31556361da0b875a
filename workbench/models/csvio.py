"""Reading numeric CSV files recorded elsewhere (torque tables, vehicle motion, IMU logs).

One reader for all of them, with the errors users need: the file, the missing column, the first
row with non-monotonic time or a non-finite value. Plain or gzipped (``.gz``) files.
"""

from __future__ import annotations

import io
import warnings
from pathlib import Path

import numpy as np

from workbench.errors import WorkbenchError, read_user_file


class Table(dict):
    """Column name → float array; ``recovery`` says what ``read_table(…, recover=True)`` dropped.

    ``recovery`` is None when the whole file was read, else a dict with ``rows`` (the rows kept),
    ``line`` (the first line not kept, 1-based) and ``damage`` (why).
    """

    recovery: dict | None = None


def _read_text(path: Path, recover: bool) -> tuple[str, str | None]:
    """The file's text (gunzipped); with ``recover``, the intact start of a damaged file."""
    import zlib

    raw = read_user_file(path, "CSV file")
    damage = None
    if raw[:2] == b"\x1f\x8b":
        parts, rest = [], raw
        while rest:  # members one after the other (a concatenated .gz is still one file)
            dec = zlib.decompressobj(wbits=31)
            try:
                parts.append(dec.decompress(rest))
            except zlib.error as exc:
                if not recover:
                    raise WorkbenchError(f"{path}: corrupt gzip data ({exc})") from None
                parts.append(_gunzip_prefix(rest))
                damage = f"corrupt gzip data ({exc})"
                break
            if not dec.eof:
                if not recover:
                    raise WorkbenchError(f"{path}: truncated gzip file (the compressed data "
                                         f"ends early)")
                damage = "truncated gzip file"
                break
            rest = dec.unused_data
            if rest and rest[:2] != b"\x1f\x8b":
                break  # trailing garbage after the last member: ignored, as gzip does
        raw = b"".join(parts)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        if not recover or exc.start == 0:
            raise WorkbenchError(f"{path}: not a text file (invalid UTF-8 at byte {exc.start})") from None
        text, damage = raw[:exc.start].decode("utf-8"), f"invalid UTF-8 at byte {exc.start}"
    if damage is not None and "\n" in text:
        text = text[:text.rindex("\n") + 1]  # the line the damage cut is not a sample
    elif damage is not None:
        text = ""
    return text, damage


def _gunzip_prefix(raw: bytes) -> bytes:
    """What decompresses of a gzip stream before its damage (small pieces, to get close to it)."""
    import zlib

    dec, out = zlib.decompressobj(wbits=31), []
    for i in range(0, len(raw), 1024):
        try:
            out.append(dec.decompress(raw[i:i + 1024]))
        except zlib.error:
            break
    return b"".join(out)


def read_table(path, required, optional=(), time_column: str | None = "t",
               allow_nan=(), *, recover: bool = False) -> Table:
    """Read the named columns of a CSV file with a header line.

    Parameters
    ----------
    path : str or Path
        The file (``.csv`` or gzipped).
    required, optional : sequence of str
        Columns that must be present / are returned when present.
    time_column : str or None
        A column that must be strictly increasing.
    allow_nan : sequence of str
        Columns where ``nan`` is a legitimate value (e.g. a reference that was lost).
    recover : bool
        Keep the rows before the first bad one (cut line, not a number, not finite, time not
        increasing, truncated gzip) instead of failing; :attr:`Table.recovery` says what was kept.

    Returns
    -------
    Table
        Column name → float array, for the required and the present optional columns.

    Raises
    ------
    WorkbenchError
        One line naming the file and, for a bad cell, its line and column.
    """
    path = Path(path)
    text, damage = _read_text(path, recover)
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if not lines or not lines[0].strip():
        raise WorkbenchError(f"{path}: empty file (expected a header line)")
    names = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in required if c not in names]
    if missing:
        raise WorkbenchError(f"{path}: missing column {missing[0]!r} "
                             f"(header has: {', '.join(names)[:200]})")
    wanted = list(required) + [c for c in optional if c in names and c not in required]
    index = [names.index(c) for c in wanted]
    rows = [(number, line) for number, line in enumerate(lines[1:], start=2) if line.strip()]
    if not rows:
        raise WorkbenchError(f"{path}: no data rows after the header")
    data = _parse_rows(rows, names, index)
    problems = []  # (data row, message) of each kind of bad row, the first of each
    if isinstance(data, tuple):  # a row that does not parse: everything after it is unread
        problems.append(data)
        rows = rows[:data[0]]
        data = _parse_rows(rows, names, index) if rows else np.zeros((0, len(index)))
    for j, col in enumerate(wanted):
        values = data[:, j]
        bad = ~np.isfinite(values) if col not in allow_nan else np.isinf(values)
        if np.any(bad):
            row = int(np.argmax(bad))
            problems.append((row, f"line {rows[row][0]}, column {col!r}: not finite "
                                  f"({float(values[row])!r})"))
    if time_column is not None and time_column in wanted:
        steps = np.diff(data[:, wanted.index(time_column)])
        if np.any(steps <= 0):
            row = int(np.argmax(steps <= 0)) + 1
            problems.append((row, f"line {rows[row][0]}, column {time_column!r}: time does not "
                                  f"increase"))
    cut = len(rows)
    if problems:
        cut, why = min(problems, key=lambda p: p[0])
        if not recover:
            raise WorkbenchError(f"{path}: {why}")
        damage = damage or why
    out = Table((col, data[:cut, j].copy()) for j, col in enumerate(wanted))
    if damage is not None:
        if cut == 0:
            raise WorkbenchError(f"{path}: no intact rows to recover ({damage})")
        first_lost = rows[cut][0] if cut < len(rows) else rows[-1][0] + 1
        out.recovery = {"rows": cut, "line": first_lost, "damage": damage}
    return out


def _parse_rows(rows, names, index):
    """The used cells as floats, (n, len(index)); or (row, message) for the first bad row."""
    width = len(names)
    text = "\n".join(line for _, line in rows)
    try:  # fast path; other columns may hold text
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data = np.loadtxt(io.StringIO(text), delimiter=",", usecols=index, ndmin=2,
                              dtype=float, comments=None)
        if data.shape[0] == len(rows):
            return data
    except (ValueError, IndexError, TypeError):
        pass
    for r, (number, line) in enumerate(rows):  # slow path: find the first bad cell
        cells = line.split(",")
        if len(cells) != width:
            return r, f"line {number} has {len(cells)} fields, the header has {width}"
        for j in index:
            try:
                float(cells[j])
            except ValueError:
                return r, (f"line {number}, column {names[j]!r}: not a number "
                           f"({cells[j].strip()[:40]!r})")
    out = np.empty((len(rows), len(index)))  # every cell parses one by one: do it that way
    for r, (_, line) in enumerate(rows):
        cells = line.split(",")
        out[r] = [float(cells[j]) for j in index]
    return out


def read_columns(path, columns, time_column: str | None = "t") -> list[np.ndarray]:
    """The required ``columns`` of a CSV file, in order (see :func:`read_table`)."""
    table = read_table(path, columns, time_column=time_column)
    return [table[c] for c in columns]
