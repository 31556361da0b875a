"""``workbench info LOG.mcap``: what a log holds (channels, counts, scenario, seed, KPIs).

Reading and summarising is :func:`workbench.io.log.info` (``--recover`` for damaged logs); this
module prints the summary as text or JSON.
"""

from __future__ import annotations


def add_parser(subparsers):
    """Register ``info`` and its options."""
    p = subparsers.add_parser("info",
                              help="summarise an MCAP log (channels, counts, scenario, KPIs)",
                              description="Print a log's channels, message counts, duration, "
                              "scenario name, seed and KPIs.")
    p.add_argument("log", help="MCAP file")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.add_argument("--recover", action="store_true",
                   help="on a damaged log (truncated, corrupt chunk, no summary), summarise the "
                   "messages before the damage and say where it starts")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Print the log's summary."""
    import json

    from workbench.io.log import format_info, info

    d = info(args.log, recover=args.recover)
    print(json.dumps(d, indent=2, default=str) if args.json else format_info(d))
    return 0
