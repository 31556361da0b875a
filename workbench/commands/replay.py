"""``workbench replay LOG``: estimators re-run on logged IMU data, scored against its reference.

Reading the recording (CSV, gzipped CSV, ROS 2 bag, workbench MCAP), running the estimators and
scoring them is :mod:`workbench.studies.replay`, which also prints the figures.
"""

from __future__ import annotations

from workbench.commands._options import force_option


def add_parser(subparsers):
    """Register ``replay`` and its options."""
    p = subparsers.add_parser("replay",
                              help="re-run estimators on logged IMU data and score them",
                              description="Re-run estimators on the sensor data of a log (a CSV "
                              "IMU recording, plain or gzipped; a ROS 2 bag with "
                              "sensor_msgs/msg/Imu) and report each one's error against the "
                              "reference orientation it carries. Several recordings or a folder: "
                              "a benchmark — the per-recording table, the winner of each, the "
                              "mean per estimator and a plot. Besides ours, the third-party "
                              "reference estimators vqf (VQF 2.1, the vqf package) and madgwick "
                              "(the ahrs package, gain 0.033) run on the same samples, in their "
                              "own packages, outside the compiled loop.")
    p.add_argument("log", nargs="+", metavar="LOG",
                   help="CSV (.csv, .csv.gz) or MCAP file; several, or a folder of .csv/.csv.gz "
                   "recordings, for a benchmark")
    p.add_argument("--estimator", action="append", required=True, metavar="NAME",
                   help="estimator to run (repeatable): ours, e.g. attitude-ekf, mahony, "
                   "tilt-complementary, or a third-party reference (outside the compiled "
                   "loop, default parameters): vqf, madgwick")
    p.add_argument("--format", metavar="FMT", help="csv | ros2 | workbench (default: sniffed)")
    p.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="override an estimator parameter (repeatable)")
    p.add_argument("--json", action="store_true",
                   help="print the figures as JSON (a benchmark: per recording and the means)")
    p.add_argument("--export", metavar="FILE",
                   help="write the estimated attitudes (quaternions and roll/pitch/yaw, and the "
                   "reference when there is one) to FILE: .csv, .csv.gz or .parquet")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the estimated roll, pitch and yaw (and the reference); a "
                   "benchmark: per-recording bars and the error over time of the worst "
                   "recording (default logs/replay-benchmark-<time>.png)")
    force_option(p, "an existing --export or --plot file")
    p.add_argument("--recover", action="store_true",
                   help="on a damaged log or CSV, replay the samples before the damage (and say "
                   "how many were recovered and where the damage starts)")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Replay the log through the estimators and print their scores."""
    from pathlib import Path

    if len(args.log) > 1 or Path(args.log[0]).is_dir():
        from workbench.studies.replay_many import main as benchmark

        return benchmark(args.log, args.estimator, fmt=args.format, as_json=args.json,
                         sets=args.set, plot=args.plot, force=args.force, export=args.export,
                         recover=args.recover)
    from workbench.studies.replay import main

    return main(args.log[0], args.estimator, fmt=args.format, as_json=args.json, sets=args.set,
                recover=args.recover, export=args.export, plot=args.plot, force=args.force)
