"""``workbench compare-estimators SCENARIO``: several estimators on one sensor realisation.

Simulating the scenario per seed, running every estimator on the same samples, the error
statistics and the overlay plot are :mod:`workbench.studies.compare_estimators`, which also prints
the figures.
"""

from __future__ import annotations

from workbench.commands._options import options


def add_parser(subparsers):
    """Register ``compare-estimators`` and its options."""
    p = subparsers.add_parser("compare-estimators",
                              help="several estimators on the same sensor data",
                              description="Simulate a scenario (per seed) and run every "
                              "estimator on the same sensor realisation. Joint-angle estimators "
                              "(--estimator kalman …): angle RMSE / max / bias per axis and the "
                              "compute cost per sample. A scenario with attitude estimators "
                              "([estimators.<name>] type = attitude-ekf, mahony, "
                              "tilt-complementary): they run side by side in one simulation; "
                              "inclination, heading and total RMSE against the true attitude "
                              "(the keys of workbench replay --json). Writes an overlay plot of "
                              "the errors.")
    p.add_argument("scenario", help="scenario TOML file with [sensors.*]")
    p.add_argument("--estimator", action="append", metavar="NAME",
                   help="estimator to compare (repeatable): a joint-angle estimator type, e.g. "
                   "kalman, complementary; or, in a scenario with attitude estimators, one of "
                   "its [estimators.<name>] (default: all of them)")
    p.add_argument("--reference", action="append", metavar="NAME",
                   help="a scenario with attitude estimators: also run a third-party reference "
                   "estimator (repeatable): vqf (VQF 2.1, the vqf package) or madgwick (the ahrs "
                   "package, gain 0.033), at its default parameters, on the same base-IMU samples "
                   "— outside the compiled loop, after the run, without lever-arm compensation")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="number of seeds (noise and motion realisations), mean ± std reported")
    options(p, sets=True, plot="overlay plot (default logs/compare-*.png)",
            as_json="print the figures as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Compare the estimators and print the figures."""
    from workbench.studies.compare_estimators import main

    return main(args.scenario, args.estimator or [], seeds=args.seeds, sets=args.set or (),
                plot_path=args.plot, as_json=args.json, force=args.force,
                references=args.reference or ())
