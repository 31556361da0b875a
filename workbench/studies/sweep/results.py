"""What a sweep leaves on disk: ``DIR/results.csv``, ``DIR/sweep.json``, and ``--resume``.

Results are appended to ``DIR/results.csv`` as tasks finish (one flushed write per task,
:class:`ResultsTable`): one row per point × seed with the point id, seed, parameter values, KPIs,
``status`` (``ok`` / ``failed``) and ``error``. ``DIR/sweep.json`` records what the sweep is
(:func:`manifest`); ``--resume`` checks it (:func:`prepare_out`) and skips every (point, seed)
already in the table, a line torn by a kill mid-write dropped.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from workbench.errors import WorkbenchError

RESULTS = "results.csv"
MANIFEST = "sweep.json"
FIXED_HEAD = ("point", "seed")
FIXED_TAIL = ("status", "error")


class ResultsTable:
    """``results.csv``: rows appended as tasks finish, one flush per task.

    The KPI columns are those of the first rows written; a later row with a new KPI makes the
    file be rewritten with the wider header (to a temporary name, then renamed).
    """

    def __init__(self, path: Path, params):
        self.path = Path(path)
        self.params = list(params)
        self.kpis: list[str] = []
        self.done: dict[tuple[int, int], dict] = {}
        self._fh = None
        self._writer = None

    @property
    def header(self):
        return [*FIXED_HEAD, *self.params, *self.kpis, *FIXED_TAIL]

    def load(self):
        """Read an existing table (resume): complete rows only; a torn last line is dropped."""
        with open(self.path, newline="") as fh:
            reader = csv.reader(fh)
            head = next(reader, None)
            if head is None:
                return
            params = [c for c in head[len(FIXED_HEAD):] if c in self.params]
            if head[:2] != list(FIXED_HEAD) or head[-2:] != list(FIXED_TAIL) or \
                    params != self.params:
                raise WorkbenchError(f"{self.path}: not the results table of this sweep "
                                     f"(columns {', '.join(head[:6])}…)")
            self.kpis = head[len(FIXED_HEAD) + len(self.params):-len(FIXED_TAIL)]
            torn = False
            for row in reader:
                if len(row) != len(head):
                    torn = True
                    continue
                d = dict(zip(head, row, strict=False))
                try:
                    key = (int(d["point"]), int(d["seed"]))
                except ValueError:
                    torn = True
                    continue
                self.done[key] = d
        if torn:
            self._rewrite()

    def _rewrite(self):
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, self.header, restval="")
            w.writeheader()
            w.writerows(self.done.values())
        os.replace(tmp, self.path)

    def append(self, rows):
        """Write finished rows (dicts with the header's keys) and flush."""
        rows = list(rows)
        if not rows:
            return
        new = [k for r in rows for k in r if k not in self.header]
        if new:
            self.kpis += list(dict.fromkeys(new))
            self.close()
            if self.path.exists() and self.path.stat().st_size > 0:
                self._rewrite()
        if self._fh is None:
            fresh = not self.path.exists() or self.path.stat().st_size == 0
            self._fh = open(self.path, "a", newline="")
            self._writer = csv.DictWriter(self._fh, self.header, restval="")
            if fresh:
                self._writer.writeheader()
        self._writer.writerows(rows)
        self._fh.flush()
        for r in rows:
            self.done[(int(r["point"]), int(r["seed"]))] = {k: _csv_text(v) for k, v in r.items()}

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = self._writer = None


def _csv_text(v) -> str:
    return "" if v is None else str(v)


def parse_number(text):
    """A cell of the table as a finite float, else ``None`` (empty, ``nan``, not a number)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def manifest(scenario_path, sets, grids, randoms, samples, sample_seed, seeds) -> dict:
    """What the sweep is (``sweep.json``): ``--resume`` continues only the same sweep."""
    return {"scenario": str(Path(scenario_path).resolve()), "set": list(sets),
            "grid": list(grids), "random": list(randoms), "samples": samples,
            "sample_seed": sample_seed, "seeds": seeds}


def prepare_out(out: Path, spec: dict, resume: bool, force: bool) -> Path:
    """Create ``out``; refuse to mix sweeps. Returns the results path."""
    out = Path(out)
    results, man = out / RESULTS, out / MANIFEST
    if resume:
        if man.exists():
            try:
                old = json.loads(man.read_text())
            except (OSError, ValueError) as exc:
                raise WorkbenchError(f"{man}: unreadable ({exc})") from None
            diff = [k for k in spec if old.get(k) != spec[k]]
            if diff:
                raise WorkbenchError(f"--resume: {out} holds a different sweep ({', '.join(diff)} "
                                     f"differ{'s' if len(diff) == 1 else ''}); use the same "
                                     "options or another --out")
        elif results.exists():
            raise WorkbenchError(f"--resume: {results} exists but {man} is missing")
    elif results.exists() and not force:
        raise WorkbenchError(f"{results} exists: --resume to continue that sweep, --force to "
                             "start over, or another --out")
    out.mkdir(parents=True, exist_ok=True)
    if force and not resume:
        results.unlink(missing_ok=True)
    tmp = man.with_name(man.name + ".tmp")
    tmp.write_text(json.dumps(spec, indent=2) + "\n")
    os.replace(tmp, man)
    return results
