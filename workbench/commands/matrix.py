"""``workbench matrix SCENARIO``: every estimator × controller combination on the same seeds.

Running the combinations on identical disturbance and noise realisations, the statistics over
seeds and the bar chart are :mod:`workbench.studies.matrix`, which also prints the figures.
"""

from __future__ import annotations

from workbench.commands._options import options


def add_parser(subparsers):
    """Register ``matrix`` and its options."""
    p = subparsers.add_parser("matrix",
                              help="every estimator x controller combination, same seeds",
                              description="Run every combination of estimators and controllers "
                              "on identical disturbance and noise realisations (the same seeds); "
                              "print KPIs as mean ± std over seeds and write a grouped bar "
                              "chart.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--estimator", metavar="A,B", help="comma-separated estimator names (none: no "
                   "estimator; default: the scenario's)")
    p.add_argument("--controller", metavar="C,D", help="comma-separated controller names")
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="number of seeds")
    options(p, sets=True, plot="bar chart (default logs/matrix-*.png)",
            as_json="print the figures as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the matrix and print the figures."""
    from workbench.studies.matrix import main

    return main(args.scenario, args.estimator or [], args.controller or [], seeds=args.seeds,
                sets=args.set or (), plot=args.plot, as_json=args.json)
