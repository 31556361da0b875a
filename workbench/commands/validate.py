"""``workbench validate``: the paper's Results (Figs. 7–8, Tab. 3) reproduced on this machine,
and (``--moving-base``) the SISO model checked against the multibody chain on a moving base.

The work — both models on the Tab. 1 harmonic test, their differences, the speed ratio, the
plots and the MCAP log — is :mod:`workbench.bench.validation`; the moving-base comparison and its
error budget are :mod:`workbench.studies.moving_base`. This module parses the options and prints
the report (a table, or ``--json``).
"""

from __future__ import annotations

from workbench.commands._options import force_option, options, positive_float, self_command

_PAPER_ONLY = ("friction", "out", "repeats", "no_plots", "force")


def add_parser(subparsers):
    """Register ``validate`` and its options."""
    p = subparsers.add_parser("validate",
                              help="reproduce the paper's SISO vs multibody comparison",
                              description="Run the paper's harmonic test (Tab. 1) on the 3×SISO "
                              "model and on the MuJoCo multibody reference; print per-axis "
                              "differences and the speed ratio, write Fig. 7/8-style plots. With "
                              "--moving-base: the scenario's SISO plant against the MuJoCo chain "
                              "on its moving base, with the error budget of the dropped terms.")
    p.add_argument("--moving-base", nargs="?", const="", default=None, metavar="SCENARIO",
                   help="compare the base-coupled SISO model with the multibody chain on the "
                   "scenario's vehicle motion (default scenarios/ship_tracking.toml)")
    p.add_argument("--horizon", type=positive_float, default=None, metavar="S",
                   help="with --moving-base: open-loop horizon in seconds after which the "
                   "multibody models restart from the closed loop's state (default 1)")
    p.add_argument("--whole-run", action="store_true",
                   help="with --moving-base: one open-loop run over the whole duration")
    options(p, sets=True)
    p.add_argument("--friction", default=None, metavar="LAW",
                   help="friction law on both models: sign (default, the paper's eq. 2), "
                   "stick-slip, tanh or stribeck")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="simulated time in seconds (default 20; with --moving-base the "
                   "scenario's duration_s)")
    p.add_argument("--out", default=None, metavar="DIR", help="where plots go (default logs/)")
    p.add_argument("--repeats", type=int, default=None, metavar="N",
                   help="timed repetitions per model after a warm-up (median reported)")
    p.add_argument("--no-plots", action="store_true", help="skip writing the PNG figures")
    force_option(p, "the plots and the log of an earlier validation")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Run the validation, write its plots and log, print the figures."""
    import json
    from pathlib import Path

    from workbench.bench import validation
    from workbench.errors import WorkbenchError

    if args.moving_base is not None:
        return moving_base(args)
    for name in ("horizon", "set"):
        if getattr(args, name):
            raise WorkbenchError(f"--{name}: applies with --moving-base only")
    if args.whole_run:
        raise WorkbenchError("--whole-run: applies with --moving-base only")
    args.friction = "sign" if args.friction is None else args.friction
    args.duration = 20.0 if args.duration is None else args.duration
    args.out = "logs" if args.out is None else args.out
    args.repeats = 20 if args.repeats is None else args.repeats
    if args.repeats < 1:
        raise WorkbenchError(f"--repeats: must be >= 1, got {args.repeats}")
    from workbench.io.outputs import refuse_overwrite

    out = Path(args.out)
    log = out / f"validate-{args.friction}.mcap"
    for path in ([] if args.no_plots else validation.plot_paths(out, args.friction)) + [log]:
        refuse_overwrite(path, args.force)  # before minutes of work, not after
    result = validation.run(friction=args.friction, duration=args.duration, repeats=args.repeats)
    paths = validation.plot(result, out) if not args.no_plots else []
    result.figures["plots"] = [str(p) for p in paths]
    log = validation.write_log(result, log)
    result.figures["log"] = str(log)
    if args.json:
        print(json.dumps(result.figures, indent=2))
    else:
        print(format_table(result.figures))
        for p in paths:
            print(f"wrote {p}")
        print(f"wrote {log} (both models; view it: {self_command()} view {log})")
    return 0


def format_table(fig: dict) -> str:
    """The human-readable report of the figures of :func:`workbench.bench.validation.run`."""
    import numpy as np

    from workbench import AXES

    lines = [
        f"Paper validation (Tab. 1 harmonic test): friction '{fig['friction']}', "
        f"{fig['duration_s']:g} s at dt = {fig['dt_s'] * 1e3:g} ms ({fig['steps']} steps)",
        f"SISO inertias derived from the bodies: J = {np.round(fig['siso_inertia_kg_m2'], 6)}",
        "",
        f"{'axis':<12}{'pos RMS diff':>14}{'pos max diff':>14}{'vel RMS diff':>14}"
        f"{'vel max diff':>14}{'pos peak':>10}",
        f"{'':<12}{'[rad]':>14}{'[rad]':>14}{'[rad/s]':>14}{'[rad/s]':>14}{'[rad]':>10}",
    ]
    for i, axis in enumerate(AXES):
        lines.append(f"{axis:<12}{fig['position_rms_diff_rad'][i]:>14.3e}"
                     f"{fig['position_max_diff_rad'][i]:>14.3e}"
                     f"{fig['velocity_rms_diff_rad_s'][i]:>14.3e}"
                     f"{fig['velocity_max_diff_rad_s'][i]:>14.3e}"
                     f"{fig['position_peak_rad'][i]:>10.4f}")
    lines += [
        "",
        f"wall time (median, warm): SISO {fig['siso_seconds'] * 1e3:.3f} ms, "
        f"MuJoCo native {fig['multibody_seconds'] * 1e3:.2f} ms "
        f"-> SISO is {fig['speed_ratio']:.1f}x faster",
        f"(MuJoCo with the same friction law through its Python callback, used for accuracy: "
        f"{fig['multibody_callback_seconds']:.2f} s)",
    ]
    return "\n".join(lines)


def moving_base(args) -> int:
    """``validate --moving-base [SCENARIO]``: run :func:`workbench.studies.moving_base.run`."""
    import json

    from workbench.errors import WorkbenchError
    from workbench.studies import moving_base as mbv

    for name in _PAPER_ONLY:
        if getattr(args, name) not in (None, False):
            raise WorkbenchError(f"--{name.replace('_', '-')}: applies to the paper validation, "
                                 f"not with --moving-base")
    if args.whole_run and args.horizon is not None:
        raise WorkbenchError("--horizon: cannot be combined with --whole-run")
    horizon = None if args.whole_run else (mbv.HORIZON_S if args.horizon is None
                                           else args.horizon)
    result = mbv.run(args.moving_base or None, args.duration, horizon, sets=args.set or ())
    if args.json:
        print(json.dumps(result.figures, indent=2))
    else:
        print(format_moving_base(result.figures))
    return 0


def format_moving_base(fig: dict) -> str:
    """The human-readable report of :func:`workbench.studies.moving_base.run`."""
    from workbench import AXES

    horizon = "the whole run" if fig["horizon_s"] >= fig["duration_s"] else \
        f"{fig['horizon_s']:g} s horizons (restarted from the closed loop's state)"
    lines = [
        f"Moving-base validation: {fig['scenario']}",
        f"{fig['duration_s']:g} s at dt = {fig['dt_s'] * 1e3:g} ms, the closed loop's torque "
        f"replayed open loop over {horizon}",
        f"closed loop (SISO plant): pointing error RMS {fig['closed_loop_pointing_error_rms_deg']:.4f}"
        f" deg; its plant replayed: max |dq| {fig['siso_replay_max_diff_rad']:.1e} rad",
        "",
        f"SISO - multibody (full) pointing difference: RMS {fig['pointing_diff']['rms_deg']:.4g} "
        f"deg, max {fig['pointing_diff']['max_deg']:.4g} deg; about the boresight: RMS "
        f"{fig['polarisation_diff']['rms_deg']:.4g} deg",
        "joint angle difference [rad]:  " + "  ".join(
            f"{a} RMS {r:.3e} max {m:.3e}" for a, r, m in
            zip(AXES, fig["joint_rms_diff_rad"], fig["joint_max_diff_rad"], strict=True)),
        f"SISO - SISO-equivalent multibody (the harness and the SISO step): RMS "
        f"{fig['siso_equivalent_diff']['rms_deg']:.3g} deg, max "
        f"{fig['siso_equivalent_diff']['max_deg']:.3g} deg",
        "",
        "error budget, each term switched on after the ones above it: the pointing change, the",
        "dish's turn about its boresight (polarisation) and the torque the term adds along the",
        "closed loop's trajectory",
        f"{'':<14}{'pointing [deg]':>20}{'about boresight':>18}{'torque RMS [N·m]':>30}",
        f"{'term':<14}{'RMS':>10}{'max':>10}{'RMS [deg]':>18}{'az, xl, el':>30}",
    ]
    for name, b in fig["budget"].items():
        mark = "  <- dominant" if name == fig["dominant_term"] else ""
        nm = "  ".join(f"{x:.2e}" for x in fig["torque_budget"][name]["rms_nm"])
        lines.append(f"{name:<14}{b['rms_deg']:>10.3g}{b['max_deg']:>10.3g}"
                     f"{fig['polarisation_budget'][name]['rms_deg']:>18.3g}{nm:>30}{mark}")
    applied = "  ".join(f"{x:.2e}" for x in fig["torque_rms_nm"])
    lines += [f"{'all (full)':<14}{fig['full_vs_equivalent']['rms_deg']:>10.3g}"
              f"{fig['full_vs_equivalent']['max_deg']:>10.3g}",
              f"{'(applied torque)':<52}{applied:>30}",
              "", f"dominant dropped term: {fig['dominant_term']} (pointing); "
              f"{fig['dominant_polarisation_term']} about the boresight, "
              f"{fig['dominant_torque_term']} in torque",
              f"({'generic bodies from the SISO inertias' if fig['generic_bodies'] else 'given bodies'}"
              f"; {fig['seconds']:.1f} s)"]
    return "\n".join(lines)
