"""The ``workbench`` command line.

Each sub-command is a small function that imports what it needs when it runs, so that
``workbench --help`` answers without loading numba, MuJoCo or matplotlib. User mistakes
(:class:`~workbench.errors.WorkbenchError`, bad arguments) end as one line ``error: …`` and exit 2.
"""

from __future__ import annotations

import argparse
import sys

from workbench import __version__
from workbench.errors import WorkbenchError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one ``error:`` line and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        raise WorkbenchError(f"{message} (see `{self.prog} --help`)")


def _positive_float(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _cmd_validate(args):
    from workbench.commands.validate import main

    return main(friction=args.friction, duration=args.duration, out_dir=args.out,
                as_json=args.json, repeats=args.repeats, plots=not args.no_plots)


def _cmd_bench(args):
    from workbench.bench.harness import main

    return main(only=args.only, json_path=args.json, quick=args.quick, compare_path=args.compare,
                max_regression_pct=args.max_regression)


def _scenario_from_args(args):
    from workbench.scenario import load_scenario

    overrides = list(args.set or [])
    if getattr(args, "duration", None) is not None:
        overrides.append(f"duration_s={args.duration!r}")
    if getattr(args, "seed", None) is not None:
        overrides.append(f"seed={args.seed}")
    return load_scenario(args.scenario, overrides)


def _cmd_run(args):
    import json
    from datetime import datetime, timezone
    from pathlib import Path

    from workbench.scoring.kpi import format_kpis
    from workbench.sim import simulate

    scenario = _scenario_from_args(args)
    if args.print_config:
        print(scenario.resolved_toml(), end="")
        return 0
    log = None
    if not args.no_log:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        log = Path(args.out) if args.out else Path("logs") / f"{scenario.name}-{stamp}.mcap"
        log.parent.mkdir(parents=True, exist_ok=True)
    result = simulate(scenario, log, keep=False, overwrite=args.force)
    kpis = dict(result.kpis)
    if args.json:
        kpis["log"] = result.log
        print(json.dumps(kpis, indent=2))
    else:
        cfg = scenario.config
        print(f"{scenario.name}: {cfg.duration_s:g} s at {cfg.rates.plant_hz:g} Hz, seed "
              f"{cfg.seed}, {result.wall_seconds:.2f} s wall "
              f"({cfg.duration_s / result.wall_seconds:.0f}x real time)")
        print(format_kpis(kpis))
        if result.log:
            print(f"log: {result.log}\nview it: workbench view {result.log}")
    return 0


def _cmd_info(args):
    import json

    from workbench.io.log import format_info, info

    d = info(args.log, recover=args.recover)
    print(json.dumps(d, indent=2, default=str) if args.json else format_info(d))
    return 0


def _cmd_view(args):
    from workbench.io.viewer import main

    return main(args.logs, save=args.save, spawn=args.save is None)


def _cmd_replay(args):
    from workbench.studies.replay import main

    return main(args.log, args.estimator, fmt=args.format, as_json=args.json, sets=args.set,
                recover=args.recover)


def _cmd_compare_estimators(args):
    from workbench.studies.compare_estimators import main

    return main(args.scenario, args.estimator, seeds=args.seeds, sets=args.set or (),
                plot_path=args.plot, as_json=args.json)


def _cmd_matrix(args):
    from workbench.studies.matrix import main

    return main(args.scenario, args.estimator or [], args.controller or [], seeds=args.seeds,
                sets=args.set or (), plot=args.plot, as_json=args.json)


def _cmd_compare(args):
    from workbench.commands.compare import main

    return main(args.logs, plot=args.plot, as_json=args.json)


def _cmd_design(args):
    from workbench.commands.design import main

    return main(args.scenario, axis=args.axis, plot=args.plot, sets=args.set or (),
                as_json=args.json)


def _options(p, *, sets=False, plot=None, as_json=None):
    """The options several commands share: ``--set``, ``--plot``, ``--json``."""
    if sets:
        p.add_argument("--set", action="append", metavar="KEY=VALUE",
                       help="override a scenario value, e.g. --set vehicle.roll_amp_deg=10 "
                       "(repeatable)")
    if plot:
        p.add_argument("--plot", metavar="FILE.png", help=plot)
    if as_json:
        p.add_argument("--json", action="store_true", help=as_json)


def _cmd_check(args):
    from workbench.commands.check import main

    return main(args.scenarios, baseline=args.baseline, update_baseline=args.update_baseline,
                junit=args.junit, sets=args.set or ())


def _cmd_reproduce(args):
    from workbench.commands.reproduce import main

    return main(args.log, sets=args.set or (), out=args.out)


def _cmd_sweep(args):
    from workbench.studies.sweep import main

    return main(args.scenario, grids=args.grid or (), randoms=args.random or (),
                samples=args.samples, sample_seed=args.sample_seed, seeds=args.seeds,
                sets=args.set or (), workers=args.workers, scheduler=args.scheduler,
                out=args.out, resume=args.resume, force=args.force, batch=args.batch,
                sort=args.sort, maximize=args.maximize, top=args.top, as_json=args.json,
                progress=not args.no_progress, connect_timeout=args.connect_timeout)


def _cmd_tune(args):
    from workbench.studies.tune import main

    return main(args.scenario, params=args.param, objective=args.objective,
                maximize=args.maximize, trials=args.trials, sampler=args.sampler,
                seed=args.seed, seeds=args.seeds, storage=args.storage, study=args.study,
                workers=args.workers, scheduler=args.scheduler, out=args.out, batch=args.batch,
                sets=args.set or (), as_json=args.json, progress=not args.no_progress,
                connect_timeout=args.connect_timeout)


def _executor_options(p):
    """``--workers N | --scheduler tcp://HOST:PORT`` and the connect timeout (sweep, tune)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: all cores)")
    g.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on a running Dask scheduler instead (`dask scheduler`, "
                   "`dask worker`)")
    p.add_argument("--connect-timeout", type=_positive_float, default=5.0, metavar="S",
                   help="give up on an unreachable --scheduler after S seconds (default 5)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every sub-command (also used to document the CLI)."""
    parser = _Parser(prog="workbench", description="SATCOM-on-the-move antenna workbench: the "
                     "fast 3×SISO plant and its multibody check, scenarios, MCAP logs, benchmarks.",
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--plugin", action="append", metavar="NAME",
                        help="load the installed component plugin NAME (entry-point group "
                        "satcom_workbench.components) before the command (repeatable)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("validate", help="reproduce the paper's SISO vs multibody comparison",
                       description="Run the paper's harmonic test (Tab. 1) on the 3×SISO model "
                       "and on the MuJoCo multibody reference; print per-axis differences and "
                       "the speed ratio, write Fig. 7/8-style plots.")
    p.add_argument("--friction", default="sign", metavar="LAW",
                   help="friction law on both models: sign (default, the paper's eq. 2), "
                   "stick-slip, tanh or stribeck")
    p.add_argument("--duration", type=_positive_float, default=20.0, metavar="S",
                   help="simulated time in seconds (default 20)")
    p.add_argument("--out", default="logs", metavar="DIR", help="where plots go (default logs/)")
    p.add_argument("--repeats", type=int, default=20, metavar="N",
                   help="timed repetitions per model after a warm-up (median reported)")
    p.add_argument("--no-plots", action="store_true", help="skip writing the PNG figures")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("run", help="run a scenario, write its MCAP log and print the KPIs",
                       description="Run a scenario file: simulate, stream the MCAP log to "
                       "logs/<scenario>-<UTC time>.mcap (or --out) and print the KPI table.")
    p.add_argument("scenario", help="scenario TOML file (see scenarios/)")
    _options(p, sets=True)
    p.add_argument("--duration", type=_positive_float, metavar="S", help="override duration_s")
    p.add_argument("--seed", type=int, metavar="N", help="override the seed")
    p.add_argument("--out", metavar="FILE", help="log file to write (default under logs/)")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--json", action="store_true", help="print the KPIs (and log path) as JSON")
    p.add_argument("--print-config", action="store_true",
                   help="print the fully resolved scenario and exit")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("info", help="summarise an MCAP log (channels, counts, scenario, KPIs)",
                       description="Print a log's channels, message counts, duration, "
                       "scenario name, seed and KPIs.")
    p.add_argument("log", help="MCAP file")
    p.add_argument("--json", action="store_true", help="print as JSON")
    p.add_argument("--recover", action="store_true",
                   help="on a damaged log (truncated, corrupt chunk, no summary), summarise the "
                   "messages before the damage and say where it starts")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("view", help="open logs in the rerun viewer with a ready layout",
                       description="Show one or more MCAP logs in rerun: the antenna in 3D and "
                       "time series of pointing error, joint angles, torques and estimates. "
                       "With --save, write the recording to a .rrd file instead of opening a "
                       "window (headless machines, CI).")
    p.add_argument("logs", nargs="+", metavar="LOG", help="MCAP log file(s)")
    p.add_argument("--save", metavar="FILE.rrd", help="write the recording here, open no window")
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser("replay", help="re-run estimators on logged IMU data and score them",
                       description="Re-run estimators on the sensor data of a log (a CSV IMU "
                       "recording, plain or gzipped; a ROS 2 bag with sensor_msgs/msg/Imu) and "
                       "report each one's error against the reference orientation it carries.")
    p.add_argument("log", help="CSV (.csv, .csv.gz) or MCAP file")
    p.add_argument("--estimator", action="append", required=True, metavar="NAME",
                   help="estimator to run (repeatable), e.g. attitude-ekf, mahony")
    p.add_argument("--format", metavar="FMT", help="csv | ros2 | workbench (default: sniffed)")
    p.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="override an estimator parameter (repeatable)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--recover", action="store_true",
                   help="on a damaged log or CSV, replay the samples before the damage (and say "
                   "how many were recovered and where the damage starts)")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser("compare-estimators", help="several estimators on the same sensor data",
                       description="Simulate a scenario (per seed) and run every estimator on the "
                       "same sensor realisation; print angle RMSE / max / bias per axis and the "
                       "compute cost per sample, and write an overlay plot of the errors.")
    p.add_argument("scenario", help="scenario TOML file with [sensors.*]")
    p.add_argument("--estimator", action="append", required=True, metavar="NAME",
                   help="estimator to compare (repeatable), e.g. kalman, complementary")
    p.add_argument("--seeds", type=int, default=1, metavar="N",
                   help="number of seeds (noise and motion realisations), mean ± std reported")
    _options(p, sets=True, plot="overlay plot (default logs/compare-*.png)",
             as_json="print the figures as JSON")
    p.set_defaults(func=_cmd_compare_estimators)

    p = sub.add_parser("matrix", help="every estimator x controller combination, same seeds",
                       description="Run every combination of estimators and controllers on "
                       "identical disturbance and noise realisations (the same seeds); print KPIs "
                       "as mean ± std over seeds and write a grouped bar chart.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--estimator", metavar="A,B", help="comma-separated estimator names (none: no "
                   "estimator; default: the scenario's)")
    p.add_argument("--controller", metavar="C,D", help="comma-separated controller names")
    p.add_argument("--seeds", type=int, default=1, metavar="N", help="number of seeds")
    _options(p, sets=True, plot="bar chart (default logs/matrix-*.png)",
             as_json="print the figures as JSON")
    p.set_defaults(func=_cmd_matrix)

    p = sub.add_parser("compare", help="KPI tables of existing logs side by side, error overlay",
                       description="Print the KPI table of existing logs side by side and write "
                       "an overlay plot of their pointing error.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="MCAP logs")
    _options(p, plot="overlay plot (default logs/compare-*.png)",
             as_json="print the figures as JSON")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("design", help="controller design report: gains, margins, poles, plots",
                       description="Design (or check) the scenario's controller on the axis model "
                       "J s² + b s (viscous friction kept, Coulomb ignored), sampled with its rate "
                       "and latency: print gains, gain and phase margins, crossover, closed-loop "
                       "poles and bandwidth, and write Bode / step-response plots.")
    p.add_argument("scenario", help="scenario TOML file with a [controller] section")
    p.add_argument("--axis", metavar="AXIS", help="az | xl | el (or the full name); default all")
    _options(p, sets=True, plot="Bode and step-response plot", as_json="print the report as JSON")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("check", help="CI gate: scenario requirements and KPI baselines",
                       description="Run each scenario (seeded), check its [requirements] and, with "
                       "a baseline, flag any KPI worse than the baseline by more than its "
                       "tolerance. Exit status 1 on any failure.")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="scenario TOML files")
    p.add_argument("--baseline", metavar="FILE.json", help="KPI baseline to compare with")
    p.add_argument("--update-baseline", action="store_true",
                   help="write the current figures to --baseline instead of comparing")
    p.add_argument("--junit", metavar="FILE.xml", help="also write a JUnit XML report")
    _options(p, sets=True)
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser("reproduce", help="rerun a logged scenario from the log alone",
                       description="Rebuild the scenario from a log's metadata and run it again: "
                       "without --set the signals must be bit-identical (exit 1 otherwise); with "
                       "--set, the same disturbance and noise with one thing changed.")
    p.add_argument("log", help="MCAP log written by `workbench run`")
    p.add_argument("--out", metavar="FILE", help="keep the rerun's log here")
    _options(p, sets=True)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("sweep", help="run a grid / random sweep of overrides on many cores",
                       description="Run every point of a grid (--grid) and/or random sample "
                       "(--random, --samples) of scenario overrides, for each of --seeds seeds, "
                       "on local worker processes or a Dask cluster. Rows (point, seed, "
                       "parameters, KPIs, status, error) are appended to DIR/results.csv as "
                       "tasks finish; --resume skips the rows already there.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--grid", action="append", metavar="KEY=V1,V2,...",
                   help="values of one key (repeatable; the grid is their product)")
    p.add_argument("--random", action="append", metavar="KEY=LO:HI[:log]",
                   help="a uniformly (or log-uniformly) drawn key (repeatable, needs --samples)")
    p.add_argument("--samples", type=int, metavar="N", help="number of random draws")
    p.add_argument("--sample-seed", type=int, default=0, metavar="S",
                   help="seed of the random draws (default 0)")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="run each point with seeds seed … seed+K-1 (default 1)")
    _executor_options(p)
    p.add_argument("--batch", type=int, metavar="N",
                   help="runs per task (default: about 4 tasks per worker, at most 100)")
    p.add_argument("--out", metavar="DIR", help="results folder (default logs/sweep-<scenario>)")
    p.add_argument("--resume", action="store_true", help="continue the sweep in --out")
    p.add_argument("--force", action="store_true", help="replace an existing results table")
    p.add_argument("--sort", default="pointing_error_p95_deg", metavar="KPI",
                   help="rank the summary by this KPI (default pointing_error_p95_deg)")
    p.add_argument("--maximize", action="store_true", help="higher --sort values are better")
    p.add_argument("--top", type=int, default=10, metavar="N", help="points in the summary")
    _options(p, sets=True, as_json="print the summary as JSON")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("tune", help="optimise scenario parameters for a KPI with optuna",
                       description="Tune parameters (--param key.path=lo:hi[:log]) to minimise "
                       "(or maximise) a KPI with optuna, evaluating trials in parallel on local "
                       "worker processes or a Dask cluster. The study is stored (default "
                       "sqlite under --out), so running again continues it; the best values "
                       "are printed and written as a --set line, an override TOML and a plot.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--param", action="append", required=True, metavar="KEY=LO:HI[:log]",
                   help="a parameter to tune and its range (repeatable)")
    p.add_argument("--objective", default="pointing_error_p95_deg", metavar="KPI",
                   help="KPI to optimise (default pointing_error_p95_deg)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--minimize", dest="maximize", action="store_false", default=False,
                   help="lower is better (default)")
    g.add_argument("--maximize", dest="maximize", action="store_true", help="higher is better")
    p.add_argument("--trials", type=int, default=50, metavar="N",
                   help="new trials in this invocation (default 50)")
    p.add_argument("--sampler", choices=("tpe", "cmaes"), default="tpe",
                   help="optuna sampler (default tpe)")
    p.add_argument("--seed", type=int, metavar="S", help="sampler seed (reproducible study)")
    p.add_argument("--seeds", type=int, default=1, metavar="K",
                   help="average the objective over the scenario seeds seed … seed+K-1")
    p.add_argument("--storage", metavar="URL",
                   help="optuna storage (default sqlite:///<out>/study.db)")
    p.add_argument("--study", metavar="NAME", help="study name (default <scenario>-<objective>)")
    _executor_options(p)
    p.add_argument("--batch", type=int, metavar="N",
                   help="trials asked and evaluated together (default: 2 per worker)")
    p.add_argument("--out", metavar="DIR", help="output folder (default logs/tune-<scenario>)")
    _options(p, sets=True, as_json="print the result as JSON")
    p.set_defaults(func=_cmd_tune)

    p = sub.add_parser("bench", help="run the speed benchmarks (ratios against in-run baselines)",
                       description="Speed benchmarks. Every figure is reported with a baseline "
                       "measured in the same run, and the ratio between them.")
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these entries")
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON to FILE")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for smoke tests)")
    p.add_argument("--compare", metavar="OLD.json",
                   help="fail (exit 1) when a machine-normalised figure is slower than in OLD.json")
    p.add_argument("--max-regression", type=_positive_float, default=25.0, metavar="PCT",
                   help="allowed slow-down per figure for --compare, percent (default 25)")
    p.set_defaults(func=_cmd_bench)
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
        if args.plugin:
            from workbench.components.registry import load_plugins

            load_plugins(args.plugin)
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
    finally:
        warnings.showwarning = _show
    return 0 if status is None else int(status)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
