"""``workbench reproduce``: run a logged scenario again from the log alone.

The log's metadata carries the resolved scenario (TOML), the seed and the package versions. Without
``--set`` the rerun must give bit-identical signals (every flat topic is compared value by value;
a difference in package versions is reported, since compiled maths may change between them); with
``--set`` it is the same disturbance and noise realisation with one thing changed — the "what if"
of a logged run — and the KPIs of both are shown side by side.

:func:`main` is the command's body (:func:`command` passes it the parsed options). numpy is
imported inside it because ``workbench --help`` imports this module to build its parser.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from workbench.commands._options import force_option, options
from workbench.errors import WorkbenchError


def add_parser(subparsers):
    """Register ``reproduce`` and its options."""
    p = subparsers.add_parser("reproduce", help="rerun a logged scenario from the log alone",
                              description="Rebuild the scenario from a log's metadata and run it "
                              "again: without --set the signals must be bit-identical (exit 1 "
                              "otherwise); with --set, the same disturbance and noise with one "
                              "thing changed.")
    p.add_argument("log", help="MCAP log written by `workbench run`")
    p.add_argument("--out", metavar="FILE", help="keep the rerun's log here")
    force_option(p, "an existing --out file")
    options(p, sets=True)
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Rerun the log's scenario (see :func:`main`)."""
    return main(args.log, sets=args.set or (), out=args.out, force=args.force)


def main(log_path, sets=(), out=None, force=False) -> int:
    """CLI body of ``workbench reproduce``; exit 1 when an unchanged rerun differs."""
    import tomllib

    import numpy as np

    from workbench.io.log import read_log
    from workbench.io.log.runlog import package_versions
    from workbench.scenario import scenario_from_dict
    from workbench.sim import simulate

    original = read_log(log_path)
    meta = original.metadata
    toml_text = meta.get("scenario", {}).get("toml", "")
    if not toml_text:
        raise WorkbenchError(f"{log_path}: the log carries no scenario to reproduce")
    data = tomllib.loads(toml_text)
    scenario = scenario_from_dict(data, meta["scenario"].get("name", "log"), sets)
    source = meta["scenario"].get("path")
    if source:
        scenario.path = Path(source)  # relative files (recordings) resolve as in the original
    logged_versions = json.loads(meta.get("run", {}).get("versions", "{}") or "{}")
    with tempfile.TemporaryDirectory(prefix="wb-reproduce-") as tmp:
        target = Path(out) if out else Path(tmp) / "rerun.mcap"
        result = simulate(scenario, target, keep=False, overwrite=force)
        rerun = read_log(target)
    if sets:
        print(f"{log_path}: rerun with {', '.join(sets)} (same seed, same disturbances)")
        old = {k: json.loads(v) for k, v in meta.get("kpis", {}).items()}
        for key, value in result.kpis.items():
            print(f"  {key:<38} {str(old.get(key, '-')):>14}  ->  {value}")
        return 0
    diffs = []
    for topic, fields in original.topics.items():
        other = rerun.topics.get(topic)
        if other is None:
            diffs.append(f"{topic}: missing in the rerun")
            continue
        for name, values in fields.items():
            if name not in other or not np.array_equal(np.asarray(values), np.asarray(other[name])):
                diffs.append(f"{topic}.{name}")
    now = package_versions()
    changed = {k: (v, now.get(k)) for k, v in logged_versions.items() if now.get(k) != v}
    if not diffs:
        print(f"{log_path}: reproduced bit for bit ({len(original.topics)} topics)")
        return 0
    print(f"{log_path}: {len(diffs)} signals differ, e.g. {', '.join(diffs[:5])}")
    if changed:
        print("package versions differ from the log's: " +
              ", ".join(f"{k} {a} -> {b}" for k, (a, b) in changed.items()))
    return 1
