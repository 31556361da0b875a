"""The points of a sweep: ``--grid`` lists, ``--random`` ranges, as ``--set`` overrides.

A *point* is a list of ``--set``-style overrides (``key.path=value``). :func:`make_points` builds
them from the options (the grid's Cartesian product, each combined with the same random draws);
:func:`validate_points` checks the scenario with every one of them before anything runs, so a
typo fails in a second. :class:`Range` (``key.path=lo:hi[:log]``) is also ``tune --param``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path

from workbench.errors import WorkbenchError


def split_values(text: str) -> list[str]:
    """``"1,2,[3,4],'a,b'"`` → ``["1", "2", "[3,4]", "'a,b'"]``: commas outside brackets and
    quotes separate values (each is then read as TOML, like ``--set``)."""
    out: list[str] = []
    cur: list[str] = []
    depth, quote = 0, None
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    out.append("".join(cur).strip())
    return out


def _key_value(text: str, option: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise WorkbenchError(f"{option} {text!r}: expected key.path=value")
    return key.strip(), value.strip()


def parse_grid(text: str) -> tuple[str, list[str]]:
    """``key.path=v1,v2,…`` → (key, [value texts])."""
    key, raw = _key_value(text, "--grid")
    values = split_values(raw)
    if any(not v for v in values):
        raise WorkbenchError(f"--grid {text!r}: empty value in the list")
    if len(set(values)) != len(values):
        raise WorkbenchError(f"--grid {text!r}: a value is repeated")
    return key, values


@dataclass(frozen=True)
class Range:
    """``key.path=lo:hi[:log]``: a continuous parameter (``--random``, ``tune --param``)."""

    key: str
    lo: float
    hi: float
    log: bool = False

    def draw(self, rng) -> float:
        """A uniform (or log-uniform) sample."""
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.lo), math.log(self.hi))))
        return float(rng.uniform(self.lo, self.hi))


def parse_range(text: str, option: str) -> Range:
    """``key.path=lo:hi`` or ``key.path=lo:hi:log`` → :class:`Range` (checked)."""
    key, raw = _key_value(text, option)
    parts = raw.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2].strip() != "log"):
        raise WorkbenchError(f"{option} {text!r}: expected key.path=lo:hi or key.path=lo:hi:log")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise WorkbenchError(f"{option} {text!r}: lo and hi must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise WorkbenchError(f"{option} {text!r}: need finite lo < hi")
    log = len(parts) == 3
    if log and lo <= 0:
        raise WorkbenchError(f"{option} {text!r}: a log range needs lo > 0")
    return Range(key, lo, hi, log)


def format_value(value: float) -> str:
    """A float as TOML text that reads back to the same float."""
    return repr(float(value))


def make_points(grids=(), randoms=(), samples=None, sample_seed: int = 0):
    """The sweep's points: ``(parameter keys, [[value text per key] per point])``.

    The grid is the Cartesian product of the ``--grid`` lists (first option outermost); with
    ``--random`` every grid point is combined with each of the ``samples`` random draws (the same
    draws for every grid point, from ``sample_seed``). Neither: one point, the scenario itself.
    """
    import numpy as np

    grid = [parse_grid(g) for g in grids]
    ranges = [parse_range(r, "--random") for r in randoms]
    keys = [k for k, _ in grid] + [r.key for r in ranges]
    if len(set(keys)) != len(keys):
        raise WorkbenchError("a parameter is given twice in --grid/--random")
    if ranges and not samples:
        raise WorkbenchError("--random needs --samples N")
    if samples and not ranges:
        raise WorkbenchError("--samples needs at least one --random key.path=lo:hi")
    if samples is not None and samples < 1:
        raise WorkbenchError(f"--samples must be >= 1, got {samples}")
    draws: list[list[str]] = [[]]
    if ranges:
        rng = np.random.default_rng(sample_seed)
        draws = [[format_value(r.draw(rng)) for r in ranges] for _ in range(samples)]
    points = [list(g) + d for g in itertools.product(*(v for _, v in grid)) for d in draws]
    return keys, points


def overrides_of(keys, values) -> list[str]:
    """One point as ``--set`` strings."""
    return [f"{k}={v}" for k, v in zip(keys, values, strict=True)]


def validate_points(scenario_path, sets, keys, points):
    """Validate the scenario with ``sets`` and every point; returns the base configuration.

    Raises a one-line :class:`WorkbenchError` naming the point's overrides and the key at fault.
    """
    from workbench.scenario import apply_overrides, read_toml, validate

    path = Path(scenario_path)
    base = apply_overrides(read_toml(path), sets)
    config = validate(base, str(path))
    for values in points:
        ov = overrides_of(keys, values)
        try:
            validate(apply_overrides(base, ov), str(path))
        except WorkbenchError as exc:
            raise WorkbenchError(f"point {' '.join(ov)}: {exc}") from None
    return config
