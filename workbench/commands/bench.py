"""``workbench bench``: the speed benchmarks, each figure beside a baseline of the same run.

The harness (entries, calibration, the JSON report, ``--compare``) is
:mod:`workbench.bench.harness`, which also prints the table; the entries live by area in
:mod:`workbench.bench`.
"""

from __future__ import annotations

from workbench.commands._options import positive_float


def add_parser(subparsers):
    """Register ``bench`` and its options."""
    p = subparsers.add_parser("bench",
                              help="run the speed benchmarks (ratios against in-run baselines)",
                              description="Speed benchmarks. Every figure is reported with a "
                              "baseline measured in the same run, and the ratio between them.")
    p.add_argument("--only", nargs="+", metavar="NAME",
                   help="run only these entries (--list names them)")
    p.add_argument("--list", action="store_true", help="list the entries and what each measures")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON to FILE")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for smoke tests)")
    p.add_argument("--compare", metavar="OLD.json",
                   help="fail (exit 1) when a machine-normalised figure is slower than in OLD.json")
    p.add_argument("--max-regression", type=positive_float, default=25.0, metavar="PCT",
                   help="allowed slow-down per figure for --compare, percent (default 25)")
    p.epilog = ("A full run takes several minutes; each entry is announced on stderr as it "
                "starts. `workbench bench --list` names the entries.")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the benchmarks; exit 1 when ``--compare`` finds a regression."""
    from workbench.bench.harness import main

    return main(only=args.only, json_path=args.json, quick=args.quick, compare_path=args.compare,
                max_regression_pct=args.max_regression, list_entries=args.list)
