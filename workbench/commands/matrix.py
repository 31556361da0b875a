"""``workbench matrix SCENARIO``: every variant × estimator × controller combination on the same
seeds.

Running the combinations on identical disturbance and noise realisations, the variants (named sets
of scenario overrides), the statistics over seeds and the bar chart are
:mod:`workbench.studies.matrix`, which also prints the figures.
"""

from __future__ import annotations

import argparse

from workbench.commands._options import options


def add_parser(subparsers):
    """Register ``matrix`` and its options."""
    p = subparsers.add_parser(
        "matrix", help="every variant x estimator x controller combination, same seeds",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run every combination of scenario variants, estimators and controllers on\n"
        "identical disturbance and noise realisations (the same seeds); print KPIs as\n"
        "mean ± std over seeds and write a grouped bar chart (with RF panels when the\n"
        "scenario has a beacon).",
        epilog="example (the RF methods and INS-only side by side, docs/rf-tracking.md):\n"
        "  workbench matrix scenarios/ship_rf_tracking.toml --seeds 2 \\\n"
        "    --variant 'ins-only:-tracking.rf;-compliance.rf;-estimators.rf' \\\n"
        "    --variant 'monopulse:estimators.rf.method=\"monopulse\"' \\\n"
        "    --variant 'step-track:estimators.rf.method=\"step-track\"'")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--estimator", metavar="A,B", help="comma-separated estimator names (none: no "
                   "estimator; default: the scenario's)")
    p.add_argument("--controller", metavar="C,D", help="comma-separated controller names")
    p.add_argument("--variant", action="append", metavar="NAME:KEY=VALUE;...",
                   help="a named set of scenario overrides, applied after --set (repeatable: "
                   "one per variant). Items are separated by ';' (not inside a quoted string); "
                   "each is KEY=VALUE as for --set (TOML value: [0.0,0.0,1.0], \"step-track\") "
                   "or -KEY, which removes that key or section. Every variant is validated before "
                   "anything runs; the combinations become variant x estimator x controller")
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="number of seeds")
    options(p, sets=True, plot="bar chart (default logs/matrix-*.png)",
            as_json="print the figures as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the matrix and print the figures."""
    from workbench.studies.matrix import main

    return main(args.scenario, args.estimator or [], args.controller or [], seeds=args.seeds,
                sets=args.set or (), plot=args.plot, as_json=args.json, force=args.force,
                variants=args.variant or ())
