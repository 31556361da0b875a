"""Options and argument types that several sub-commands share.

Kept in one place so that ``--set``, ``--plot``, ``--json`` and the executor options read and
behave the same on every command that has them. Only the standard library is imported here: the
command modules import this one when ``workbench --help`` builds the parser.
"""

from __future__ import annotations

import argparse


def positive_float(text):
    """argparse type: a finite number > 0 (the message names the offending text)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def options(p, *, sets=False, plot=None, as_json=None):
    """The options several commands share: ``--set``, ``--plot``, ``--json``."""
    if sets:
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a scenario value, e.g. --set vehicle.roll_amp_deg=10 "
                       "(repeatable); --set=-key.path removes a key or section")
    if plot:
        p.add_argument("--plot", metavar="FILE.png", help=plot)
        force_option(p, "an existing plot file")
    if as_json:
        p.add_argument("--json", action="store_true", help=as_json)


def force_option(p, what: str) -> None:
    """``--force``: the one way to let a command overwrite a file
    (:func:`workbench.io.outputs.refuse_overwrite`)."""
    p.add_argument("--force", action="store_true", help=f"overwrite {what}")


def executor_options(p):
    """``--workers N | --scheduler tcp://HOST:PORT`` and the connect timeout (sweep, tune)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: all cores)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on a running Dask scheduler instead (`dask scheduler`, "
                   "`dask worker`)")
    p.add_argument("--connect-timeout", type=positive_float, default=5.0, metavar="S",
                   help="give up on an unreachable --scheduler after S seconds (default 5)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def scenario_from_args(args):
    """The scenario of ``args.scenario`` with ``--set`` and, where the command has them,
    ``--duration`` / ``--seed`` applied (in that order: the dedicated options win)."""
    from workbench.scenario import load_scenario

    overrides = list(args.set or [])
    if getattr(args, "duration", None) is not None:
        overrides.append(f"duration_s={args.duration!r}")
    if getattr(args, "seed", None) is not None:
        overrides.append(f"seed={args.seed}")
    return load_scenario(args.scenario, overrides)


def self_command() -> str:
    """How to call this workbench again, as the user called it: ``workbench`` when that name on
    PATH is this program, else the script's path (``.venv/bin/workbench``, as ``make demo`` runs
    it), else ``python -m workbench`` with this interpreter — for the commands the tool prints."""
    import os
    import shutil
    import sys

    script = sys.argv[0] if sys.argv else ""
    on_path = shutil.which("workbench")
    if script and os.path.basename(script) == "workbench":
        if on_path and os.path.realpath(on_path) == os.path.realpath(script):
            return "workbench"
        inside = os.path.abspath(script).startswith(os.getcwd() + os.sep)
        return os.path.relpath(script) if inside else script
    python = sys.executable  # a venv's python is a link: its own path, not the link's target
    if os.path.abspath(python).startswith(os.getcwd() + os.sep):
        python = os.path.relpath(python)
    return f"{python} -m workbench"
