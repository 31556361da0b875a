"""``workbench view LOG.mcap …``: logs in the rerun viewer with a ready layout.

The recording and its layout are :mod:`workbench.io.viewer`; ``--save FILE.rrd`` writes the
recording instead of spawning a viewer window (headless machines, CI).
"""

from __future__ import annotations

from workbench.commands._options import force_option


def add_parser(subparsers):
    """Register ``view`` and its options."""
    p = subparsers.add_parser("view", help="open logs in the rerun viewer with a ready layout",
                              description="Show one or more MCAP logs in rerun: the antenna in "
                              "3D and time series of pointing error, joint angles, torques and "
                              "estimates. With --save, write the recording to a .rrd file "
                              "instead of opening a window (headless machines, CI).")
    p.add_argument("logs", nargs="+", metavar="LOG", help="MCAP log file(s)")
    p.add_argument("--save", metavar="FILE.rrd", help="write the recording here, open no window")
    force_option(p, "an existing --save file")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Show (or save) the recording of the logs."""
    from workbench.io.viewer import main

    if args.save:
        from workbench.io.outputs import refuse_overwrite

        refuse_overwrite(args.save, args.force)
    return main(args.logs, save=args.save, spawn=args.save is None)
