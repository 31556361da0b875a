"""``workbench sweep SCENARIO``: a grid and/or random sample of overrides, run on many cores.

Expanding the points, running them on local processes or a Dask cluster, the results table and
its summary are :mod:`workbench.studies.sweep`, which also prints the summary and returns the exit
status (130 / 143 when interrupted).
"""

from __future__ import annotations

from workbench.commands._options import executor_options, options


def add_parser(subparsers):
    """Register ``sweep`` and its options."""
    p = subparsers.add_parser("sweep",
                              help="run a grid / random sweep of overrides on many cores",
                              description="Run every point of a grid (--grid) and/or random "
                              "sample (--random, --samples) of scenario overrides, for each of "
                              "--seeds seeds, on local worker processes or a Dask cluster. Rows "
                              "(point, seed, parameters, KPIs, status, error) are appended to "
                              "DIR/results.csv as tasks finish; --resume skips the rows already "
                              "there.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--grid", action="append", metavar="KEY=V1,V2,...",
                   help="values of one key (repeatable; the grid is their product)")
    p.add_argument("--random", action="append", metavar="KEY=LO:HI[:log]",
                   help="a uniformly (or log-uniformly) drawn key (repeatable, needs --samples)")
    p.add_argument("--samples", type=int, metavar="N", help="number of random draws")
    p.add_argument("--sample-seed", type=int, default=0, metavar="S",
                   help="seed of the random draws (default 0)")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="run each point with seeds seed … seed+K-1 (default 1)")
    executor_options(p)
    p.add_argument("--batch", type=int, metavar="N",
                   help="runs per task (default: about 4 tasks per worker, at most 100)")
    p.add_argument("--out", metavar="DIR", help="results folder (default logs/sweep-<scenario>)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    p.add_argument("--force", action="store_true", help="replace an existing results table")
    p.add_argument("--sort", default="pointing_error_p95_deg", metavar="KPI",
                   help="rank the summary by this KPI (default pointing_error_p95_deg)")
    p.add_argument("--maximize", action="store_true", help="higher --sort values are better")
    p.add_argument("--top", type=int, default=10, metavar="N", help="points in the summary")
    options(p, sets=True, as_json="print the summary as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the sweep and print its summary."""
    from workbench.studies.sweep import main

    return main(args.scenario, grids=args.grid or (), randoms=args.random or (),
                samples=args.samples, sample_seed=args.sample_seed, seeds=args.seeds,
                sets=args.set or (), workers=args.workers, scheduler=args.scheduler,
                out=args.out, resume=args.resume, force=args.force, batch=args.batch,
                sort=args.sort, maximize=args.maximize, top=args.top, as_json=args.json,
                progress=not args.no_progress, connect_timeout=args.connect_timeout)
