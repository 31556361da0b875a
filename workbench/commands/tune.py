"""``workbench tune SCENARIO``: optimise scenario parameters for a KPI with optuna.

The study (its storage, sampler, parallel trials on local processes or a Dask cluster) and the
outputs (best values as a ``--set`` line, an override TOML and a plot) are
:mod:`workbench.studies.tune`, which also prints the result and returns the exit status (130 / 143
when interrupted).
"""

from __future__ import annotations

from workbench.commands._options import executor_options, options


def add_parser(subparsers):
    """Register ``tune`` and its options."""
    p = subparsers.add_parser("tune", help="optimise scenario parameters for a KPI with optuna",
                              description="Tune parameters (--param key.path=lo:hi[:log]) to "
                              "minimise (or maximise) a KPI with optuna, evaluating trials in "
                              "parallel on local worker processes or a Dask cluster. The study "
                              "is stored (default sqlite under --out), so running again "
                              "continues it; the best values are printed and written as a --set "
                              "line, an override TOML and a plot.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--param", action="append", required=True, metavar="KEY=LO:HI[:log]",
                   help="a parameter to tune and its range (repeatable)")
    p.add_argument("--objective", default="pointing_error_p95_deg", metavar="KPI",
                   help="KPI to optimise (default pointing_error_p95_deg)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--minimize", dest="maximize", action="store_false", default=False,
                   help="lower is better (default)")
    g.add_argument("--maximize", dest="maximize", action="store_true", help="higher is better")
    p.add_argument("--trials", type=int, default=50, metavar="N",
                   help="new trials in this invocation (default 50)")
    p.add_argument("--sampler", choices=("tpe", "cmaes"), default="tpe",
                   help="optuna sampler (default tpe)")
    p.add_argument("--seed", type=int, metavar="S", help="sampler seed (reproducible study)")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="average the objective over the scenario seeds seed … seed+K-1")
    p.add_argument("--storage", metavar="URL",
                   help="optuna storage (default sqlite:///<out>/study.db)")
    p.add_argument("--study", metavar="NAME", help="study name (default <scenario>-<objective>)")
    executor_options(p)
    p.add_argument("--batch", type=int, metavar="N",
                   help="trials asked and evaluated together (default: 2 per worker)")
    p.add_argument("--out", metavar="DIR", help="output folder (default logs/tune-<scenario>)")
    options(p, sets=True, as_json="print the result as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the study and print the best values."""
    from workbench.studies.tune import main

    return main(args.scenario, params=args.param, objective=args.objective,
                maximize=args.maximize, trials=args.trials, sampler=args.sampler,
                seed=args.seed, seeds=args.seeds, storage=args.storage, study=args.study,
                workers=args.workers, scheduler=args.scheduler, out=args.out, batch=args.batch,
                sets=args.set or (), as_json=args.json, progress=not args.no_progress,
                connect_timeout=args.connect_timeout)
