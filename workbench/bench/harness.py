"""``workbench bench``: speed benchmarks, each against a baseline measured in the same run.

This machine is shared and noisy, so a raw figure means little; every entry names the entry it
is compared with (``baseline``) and reports ``ratio`` = its speed-up over that baseline. Figures
are also normalised by a fixed calibration workload timed in the same run (:func:`calibrate`), so
that reports from different machines or days compare (``--compare OLD.json``).

This module is the harness: :class:`Result`, the entry registry (:func:`entry`),
:func:`median_time`, the calibration, machine information, the JSON report and its comparison,
and :func:`main`. The entries live by area in the modules of :data:`ENTRY_MODULES`, each
registering its own with :func:`entry`; the harness imports them when a run asks for the entries
(:func:`entries`), in that order, which is the order of the report.

JSON (``--json FILE``)::

    {"machine": {...}, "calibration": {"compiled_s", "python_s", "spread": {...}},
     "results": [{"name", "value", "unit", "baseline", "ratio", "target", "met", "normalised",
                  "interpreted"}, ...]}
"""

from __future__ import annotations

import importlib
import json
import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numba
import numpy as np

import workbench._numba_cache  # noqa: F401  (before any @njit: cross-file stale-cache safety)
from workbench.errors import WorkbenchError


@dataclass
class Result:
    """One benchmark figure. ``ratio`` is this entry's speed-up over ``baseline``.

    ``normalised`` is the figure in units of this machine's speed, so that figures from different
    machines compare (``workbench bench --compare``): a rate or speed-up times the seconds of the
    fixed calibration workload measured in the same run (:func:`calibrate`), a time divided by
    them.
    """

    name: str
    value: float
    unit: str
    baseline: str | None = None
    ratio: float | None = None
    target: str | None = None
    met: bool | None = None
    normalised: float | None = None
    interpreted: bool = False  # a plain-Python workload: normalised by the Python calibration


@dataclass
class _Entry:
    name: str
    fn: Callable[[Context], list[Result]]
    help: str


_ENTRIES: dict[str, _Entry] = {}

ENTRY_MODULES = ("workbench.bench.plant", "workbench.bench.logging", "workbench.bench.estimators",
                 "workbench.bench.loop", "workbench.bench.memory", "workbench.bench.sweep")
"""The modules whose entries ``workbench bench`` runs, in the order of the report."""


def entry(name: str, help: str):
    """Register a benchmark group; ``fn(ctx)`` returns its :class:`Result` list."""

    def register(fn):
        _ENTRIES[name] = _Entry(name, fn, help)
        return fn

    return register


def entries() -> dict[str, _Entry]:
    """Every registered entry, those of :data:`ENTRY_MODULES` first and in that order.

    The order does not depend on which entry module happened to be imported first (the logging
    one is also a library of :mod:`workbench.io.log`); entries registered from elsewhere (tests)
    come last.
    """
    for module in ENTRY_MODULES:
        importlib.import_module(module)
    rank = {m: i for i, m in enumerate(ENTRY_MODULES)}
    return dict(sorted(_ENTRIES.items(),
                       key=lambda item: rank.get(item[1].fn.__module__, len(rank))))


@dataclass
class Context:
    """Settings shared by the entries of one run."""

    repeats: int = 15
    quick: bool = False


def median_time(fn, repeats: int, warmup: int = 1) -> float:
    """Median wall time of ``fn()`` over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _check(value: float, op: str, limit: float) -> bool:
    return value >= limit if op == ">=" else value <= limit


def with_target(result: Result, op: str, limit: float) -> Result:
    """``result`` with its target (``op`` ``limit``, e.g. ``">=", 50.0``) and whether it is met."""
    result.target = f"{op} {limit:g}"
    result.met = _check(result.value, op, limit)
    return result


# --------------------------------------------------------------------------------------------
# What the figures were measured on.

def machine_info() -> dict:
    """What the figures were measured on."""
    import numba

    info = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    info["cpu_model"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:  # pragma: no cover
        pass
    try:
        load = os.getloadavg()
        info["load_average_1min"] = load[0]
    except OSError:  # pragma: no cover
        pass
    return info


# --------------------------------------------------------------------------------------------
# Machine normalisation: a fixed workload timed in the same run.

LOWER_IS_BETTER = {"s", "ms", "ns/step"}
"""Units of figures where smaller is faster; every other speed unit is a rate or a speed-up."""
NOT_SPEED = {"MB/min", "MB", "MiB"}
"""Units that are not speeds (sizes): reported, never normalised or compared."""


@numba.njit(cache=True)
def _calibration_kernel(n):
    """Scalar floating point, transcendental calls and data-dependent branches: the mix of the
    compiled loops benchmarked here (RK4 steps, kinematics, filters), without memory traffic."""
    q, v, acc = 0.0, 0.0, 0.0
    for k in range(n):
        u = 11.0 * math.sin(1e-3 * k)
        s = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
        a = (u - 0.2 * v - 10.0 * s) / 3.0
        v += 1e-3 * a
        q += 1e-3 * v
        acc += math.cos(q) * 1e-6
    return q + acc


def _python_calibration(n):
    q = v = 0.0
    for k in range(n):
        u = 11.0 * ((k % 628) / 100.0 - 3.14)
        s = (v > 0) - (v < 0)
        v += 1e-3 * (u - 0.2 * v - 10.0 * s) / 3.0
        q += 1e-3 * v
    return q


def calibrate(repeats: int = 7) -> dict:
    """Seconds of the fixed calibration workloads on this machine, now (best of ``repeats``).

    ``compiled``: 2·10⁶ iterations of a numba loop; ``python``: 2·10⁵ iterations of the same kind
    of loop in the interpreter. The best of several repeats is the machine's speed with the least
    interference from other processes.
    """
    _calibration_kernel(10)
    compiled = min(_timed(lambda: _calibration_kernel(2_000_000)) for _ in range(repeats))
    python = min(_timed(lambda: _python_calibration(200_000)) for _ in range(max(3, repeats // 2)))
    return {"compiled_s": compiled, "python_s": python}


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def normalise(result: Result, calibration: dict) -> None:
    """Fill ``result.normalised`` (see :class:`Result`); interpreted workloads (the plain-Python
    baselines) use the Python calibration, everything else the compiled one."""
    if result.unit in NOT_SPEED:
        return
    c = calibration["python_s" if result.interpreted else "compiled_s"]
    result.normalised = result.value / c if result.unit in LOWER_IS_BETTER else result.value * c


def run(only=None, quick=False, progress=None) -> dict:
    """Run the selected entries (all by default) and return the JSON-ready report;
    ``progress(name, help)`` is told of each entry before it runs."""
    known = entries()
    names = list(known) if not only else list(only)
    unknown = [n for n in names if n not in known]
    if unknown:
        raise WorkbenchError(f"--only: unknown benchmark {unknown[0]!r} "
                             f"(known: {', '.join(known)})")
    ctx = Context(repeats=5 if quick else 15, quick=quick)
    before = calibrate()
    results = []
    for name in names:
        if progress is not None:
            progress(name, known[name].help)
        results.extend(known[name].fn(ctx))
    after = calibrate()
    # The faster of the two measurements of each workload: the least disturbed one.
    calibration = {k: min(before[k], after[k]) for k in before}
    calibration["spread"] = {k: max(before[k], after[k]) / min(before[k], after[k]) - 1.0
                             for k in before}
    for r in results:
        normalise(r, calibration)
    return {"machine": machine_info(), "calibration": calibration,
            "results": [asdict(r) for r in results]}


def compare(report: dict, old: dict, max_regression_pct: float) -> tuple[list[dict], bool]:
    """Normalised figures of ``report`` against ``old``: rows and whether any regressed.

    A figure regresses when its normalised speed is worse than the old one by more than
    ``max_regression_pct`` percent; figures missing from either report are listed, not judged.
    """
    before = {r["name"]: r for r in old.get("results", [])}
    rows, failed = [], False
    for r in report["results"]:
        o = before.get(r["name"])
        if r.get("normalised") is None or o is None or o.get("normalised") in (None, 0):
            continue
        lower = r["unit"] in LOWER_IS_BETTER
        speed = o["normalised"] / r["normalised"] if lower else r["normalised"] / o["normalised"]
        change = (speed - 1.0) * 100.0  # + faster, − slower
        bad = change < -max_regression_pct
        failed |= bad
        rows.append({"name": r["name"], "old": o["value"], "new": r["value"], "unit": r["unit"],
                     "change_pct": change, "regressed": bad})
    return rows, failed


def format_compare(rows: list[dict], max_regression_pct: float) -> str:
    """The table printed by ``workbench bench --compare``."""
    lines = [f"{'benchmark':<48}{'old':>22}{'new':>22}{'normalised':>12}  verdict"]
    for r in rows:
        verdict = f"REGRESSED (> {max_regression_pct:g} % slower)" if r["regressed"] else "ok"
        lines.append(f"{r['name']:<48}{_fmt(r['old'], r['unit']):>22}"
                     f"{_fmt(r['new'], r['unit']):>22}{r['change_pct']:>+11.1f}%  {verdict}")
    n_bad = sum(r["regressed"] for r in rows)
    lines.append(f"compare: {len(rows) - n_bad} ok, {n_bad} regressed "
                 f"(machine-normalised figures; + is faster)")
    return "\n".join(lines)


def _fmt(value: float, unit: str) -> str:
    if unit == "s":
        return f"{value * 1e3:.3f} ms" if value < 1 else f"{value:.3f} s"
    if unit == "x":
        return f"{value:.1f}x"
    if unit == "samples/s":
        return f"{value:.3e} samples/s"
    if unit in ("MB/min", "MB", "MiB"):
        return f"{value:.1f} {unit}"
    return f"{value:.3e} {unit}"


def format_table(report: dict) -> str:
    """The readable table printed by ``workbench bench``."""
    rows = [f"{'benchmark':<52}{'value':>22}  {'vs baseline':<50}{'target':>12}"]
    for r in report["results"]:
        base = f"{r['ratio']:.1f}x over {r['baseline']}" if r["baseline"] else ""
        target = ""
        if r["target"]:
            target = f"{r['target']} {'ok' if r['met'] else 'MISSED'}"
        rows.append(f"{r['name']:<52}{_fmt(r['value'], r['unit']):>22}  {base:<50}{target:>12}")
    m = report["machine"]
    rows.append(f"\nmachine: {m.get('cpu_model', m['processor'])}, {m['cpu_count']} cores, "
                f"load {m.get('load_average_1min', float('nan')):.2f}, python {m['python']}")
    c = report.get("calibration")
    if c:
        rows.append(f"calibration: compiled {c['compiled_s'] * 1e3:.2f} ms, python "
                    f"{c['python_s'] * 1e3:.2f} ms (start/end spread "
                    f"{100 * c['spread']['compiled_s']:.0f} % / {100 * c['spread']['python_s']:.0f} %)")
    return "\n".join(rows)


def read_report(path) -> dict:
    """A ``workbench bench --json`` file (one-line error if it is not one)."""
    try:
        with open(path) as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise WorkbenchError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:
        raise WorkbenchError(f"{path}: not a bench JSON report ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("results"), list):
        raise WorkbenchError(f"{path}: not a bench JSON report (no 'results' list)")
    if not any(isinstance(r, dict) and r.get("normalised") is not None for r in data["results"]):
        raise WorkbenchError(f"{path}: has no machine-normalised figures (written by an older "
                             f"workbench bench; run it again)")
    return data


def format_entries() -> str:
    """The entries, one per line with what each measures (``workbench bench --list``)."""
    known = entries()
    width = max(map(len, known))
    return "\n".join(f"{name:<{width}}  {e.help}" for name, e in known.items())


def main(only=None, json_path=None, quick=False, compare_path=None,
         max_regression_pct: float = 25.0, list_entries: bool = False) -> int:
    """CLI body of ``workbench bench``; exit 1 when ``--compare`` finds a regression. Each entry
    is announced on stderr before it runs (a full run takes minutes)."""
    import sys

    if list_entries:
        print(format_entries())
        return 0
    old = read_report(compare_path) if compare_path else None  # fail before the long run

    def progress(name, help):
        print(f"bench: {name}: {help} ...", file=sys.stderr, flush=True)

    report = run(only=only, quick=quick, progress=progress)
    print(format_table(report))
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(report, fh, indent=2)
        print(f"wrote {json_path}")
    if old is not None:
        rows, failed = compare(report, old, max_regression_pct)
        print()
        print(format_compare(rows, max_regression_pct))
        return 1 if failed else 0
    return 0
