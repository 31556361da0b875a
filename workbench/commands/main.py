"""The ``workbench`` command line: the top-level parser and the error handling of every command.

Each sub-command is a module of this package named after it (``compare-estimators`` →
:mod:`~workbench.commands.compare_estimators`) with ``add_parser(subparsers)``, which declares its
options, and the function the parser calls (``args -> exit status``). A command module imports
what it needs when it runs, so that ``workbench --help`` answers without loading numba, MuJoCo or
matplotlib. :data:`COMMANDS` lists the modules in the order ``--help`` shows them.

User mistakes (:class:`~workbench.errors.WorkbenchError`, bad arguments) end as one line
``error: …`` and exit 2; a diverged run exits 1; Ctrl-C and SIGTERM exit 130 and 143 after the
logs are finalised. No traceback reaches a user.

Component code beyond the built-in components is imported only when the command line names it:
``--plugin NAME`` (an installed entry point) or ``--components FILE.py`` (a Python file); a
scenario or a log never selects code to import.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from workbench import __version__
from workbench.commands import (
    bench,
    check,
    compare,
    compare_estimators,
    design,
    info,
    matrix,
    replay,
    reproduce,
    run,
    sweep,
    tune,
    validate,
    view,
)
from workbench.errors import WorkbenchError

COMMANDS = (validate, run, info, view, replay, compare_estimators, matrix, compare, design, check,
            reproduce, sweep, tune, bench)
"""The sub-command modules, in the order of ``workbench --help``."""


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one ``error:`` line and exit status 2."""

    def error(self, message):
        raise WorkbenchError(f"{message} (see `{self.prog} --help`)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command (also used to document the CLI)."""
    parser = _Parser(prog="workbench", description="SATCOM-on-the-move antenna workbench: the "
                     "fast 3×SISO plant and its multibody check, scenarios, MCAP logs, benchmarks.",
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--plugin", action="append", metavar="NAME",
                        help="load the installed component plugin NAME (entry-point group "
                        "satcom_workbench.components) before the command (repeatable)")
    parser.add_argument("--components", action="append", metavar="FILE.py",
                        help="import the Python file FILE.py, and the components it registers, "
                        "before the command (repeatable)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``workbench`` console script; returns the exit status."""
    import warnings

    from workbench.errors import Diverged, Terminated, WorkbenchWarning, interruptible

    def one_line(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, WorkbenchWarning):
            print(f"warning: {message}", file=sys.stderr)
        else:
            _show(message, category, filename, lineno, file, line)

    _show, warnings.showwarning = warnings.showwarning, one_line
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.plugin or args.components:
            from workbench.components.registry import load_module_file, load_plugins

            if args.plugin:
                load_plugins(args.plugin)
            for path in args.components or ():
                load_module_file(path)
        if args.command is None:
            parser.print_help()
            return 2
        with interruptible():  # SIGTERM unwinds like Ctrl-C: logs are finalised on the way out
            status = args.func(args)
    except WorkbenchError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Diverged as exc:
        print(f"error: {exc}" + (f" (log kept: {exc.log})" if exc.log else ""), file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("error: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:  # e.g. `workbench run … | head`: the reader left, not an error
        sys.stderr.close()
        return 0
    except Exception as exc:  # a bug, or a failure in a component's own code
        if os.environ.get("WORKBENCH_DEBUG"):
            raise
        where = exc.__traceback__
        while where is not None and where.tb_next is not None:
            where = where.tb_next
        at = f" (at {Path(where.tb_frame.f_code.co_filename).name}:{where.tb_lineno})" \
            if where is not None else ""
        print(f"error: {type(exc).__name__}: {exc}{at}; WORKBENCH_DEBUG=1 shows the traceback",
              file=sys.stderr)
        return 1
    finally:
        warnings.showwarning = _show
    return 0 if status is None else int(status)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
