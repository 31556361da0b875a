"""``workbench run SCENARIO``: simulate a scenario, stream its MCAP log, print the KPIs.

The run itself is :func:`workbench.sim.simulate`; this module resolves the scenario from the file
and the overrides, chooses the log path (``logs/<scenario>-<UTC time>.mcap`` unless ``--out`` or
``--no-log``) and prints the KPI table or JSON, then the verdict (:mod:`workbench.scoring.verdict`):
acquisition, each requirement, 47 CFR 25.222 and warnings; ``--strict`` makes a failed verdict
exit status 1.
"""

from __future__ import annotations

from workbench.commands._options import (
    options,
    positive_float,
    scenario_from_args,
    self_command,
)


def add_parser(subparsers):
    """Register ``run`` and its options."""
    p = subparsers.add_parser("run", help="run a scenario, write its MCAP log and print the KPIs",
                              description="Run a scenario file: simulate, stream the MCAP log to "
                              "logs/<scenario>-<UTC time>.mcap (or --out) and print the KPI "
                              "table.")
    p.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    options(p, sets=True)
    p.add_argument("--duration", type=positive_float, metavar="S", help="override duration_s")
    p.add_argument("--seed", type=int, metavar="N", help="override the seed")
    p.add_argument("--out", metavar="FILE", help="log file to write (default under logs/)")
    p.add_argument("--force", action="store_true",
                   help="overwrite an existing --out, --plot or --export file")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--export", metavar="FILE",
                   help="also write every signal (SI units, one row per logged step) to FILE: "
                   ".csv, .csv.gz or .parquet")
    p.add_argument("--plot", metavar="FILE.png",
                   help="also write the run's figure: pointing error against the limits with "
                   "the transmit state, joints, torques, estimate errors (no display needed)")
    p.add_argument("--json", action="store_true",
                   help="print every KPI, the verdict and the log path as JSON")
    p.add_argument("--all", action="store_true",
                   help="print every KPI (default: the headline ones and those the "
                   "requirements name)")
    p.add_argument("--strict", action="store_true",
                   help="exit status 1 when the verdict fails (requirements, 47 CFR 25.222, "
                   "acquisition)")
    p.add_argument("--print-config", action="store_true",
                   help="print the fully resolved scenario and exit")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the scenario (or print its resolved configuration) and print the KPIs."""
    import json

    from workbench.io.outputs import default_output, refuse_overwrite, table_path, write_frame
    from workbench.io.tables import format_kpis, format_verdict
    from workbench.scoring.verdict import headline, verdict
    from workbench.sim import simulate

    scenario = scenario_from_args(args)
    if args.print_config:
        print(scenario.resolved_toml(), end="")
        return 0
    log = None
    if not args.no_log:
        log = refuse_overwrite(args.out, args.force) if args.out else \
            default_output(scenario.name, ".mcap")
        log.parent.mkdir(parents=True, exist_ok=True)
    plot = refuse_overwrite(args.plot, args.force) if args.plot else None
    export = table_path(args.export, args.force) if args.export else None
    result = simulate(scenario, log, keep=plot is not None or export is not None,
                      overwrite=args.force)
    kpis = dict(result.kpis)
    judged = verdict(scenario.config, kpis)
    if args.json:
        kpis["verdict"] = judged.to_json()
        kpis["log"] = result.log
        print(json.dumps(kpis, indent=2))
    else:
        cfg = scenario.config
        print(f"{scenario.name}: {cfg.duration_s:g} s at {cfg.rates.plant_hz:g} Hz, seed "
              f"{cfg.seed}, {result.wall_seconds:.2f} s wall "
              f"({cfg.duration_s / result.wall_seconds:.0f}x real time)")
        shown = kpis if args.all else headline(kpis, cfg)
        print(format_kpis(shown))
        if len(shown) < len(kpis):
            print(f"({len(kpis) - len(shown)} more KPIs with --all or --json)")
        print("\n".join(format_verdict(judged)))
        if result.log:
            print(f"log: {result.log}\nview it: {self_command()} view {result.log}")
    for path, write in ((plot, result.plot),
                        (export, lambda p: write_frame(result.to_frame(), p))):
        if path is not None:
            write(path)
            if not args.json:
                print(f"wrote {path}")
    return 1 if args.strict and not judged.passed else 0
