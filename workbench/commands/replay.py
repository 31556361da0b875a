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
                              "reference orientation it carries.")
    p.add_argument("log", help="CSV (.csv, .csv.gz) or MCAP file")
    p.add_argument("--estimator", action="append", required=True, metavar="NAME",
                   help="estimator to run (repeatable), e.g. attitude-ekf, mahony")
    p.add_argument("--format", metavar="FMT", help="csv | ros2 | workbench (default: sniffed)")
    p.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="override an estimator parameter (repeatable)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--export", metavar="FILE",
                   help="write the estimated attitudes (quaternions and roll/pitch/yaw, and the "
                   "reference when there is one) to FILE: .csv, .csv.gz or .parquet")
    p.add_argument("--plot", metavar="FILE.png",
                   help="draw the estimated roll, pitch and yaw (and the reference)")
    force_option(p, "an existing --export or --plot file")
    p.add_argument("--recover", action="store_true",
                   help="on a damaged log or CSV, replay the samples before the damage (and say "
                   "how many were recovered and where the damage starts)")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Replay the log through the estimators and print their scores."""
    from workbench.studies.replay import main

    return main(args.log, args.estimator, fmt=args.format, as_json=args.json, sets=args.set,
                recover=args.recover, export=args.export, plot=args.plot, force=args.force)
