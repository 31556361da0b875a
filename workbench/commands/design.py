"""``workbench design SCENARIO``: the scenario's controller, designed and analysed per axis.

Loads the scenario, builds its controller's gains exactly as a run would (given, or designed from
the ``design`` specification) and prints per axis: what the loops read (sensors, estimator,
their delays), the gains, the gain and phase margins, crossover and sensitivity peak of each
loop and of the whole loop broken at the plant input, the closed-loop poles and bandwidth, and
the base-motion isolation (vehicle rotation → pointing error) — all on the linear axis model
``J θ̈ + b θ̇ = τ`` (Coulomb friction ignored) sampled at the controller rate with its
computation delay and its measurement chain — with ``[antenna.transmission]``, for the cascade,
the linear flexible chain (resonances, rigid vs flexible rate-loop margins, a warning with the
highest reachable rate crossover; ``docs/transmission.md``) — (:mod:`controllers.synthesis`,
:mod:`controllers.report`; ``docs/control-design.md``). ``--plot FILE.png`` writes the loops'
Bode diagrams, the sensitivity, the closed-loop step responses and the isolation; ``--json``
prints the same numbers as JSON.

:func:`main` is the command's body (:func:`command` passes it the parsed options); the analysis
and report helpers below serve this command alone. numpy is imported inside the functions because
``workbench --help`` imports this module to build its parser.
"""

from __future__ import annotations

import json
import math

from workbench.commands._options import options
from workbench.errors import WorkbenchError


def add_parser(subparsers):
    """Register ``design`` and its options."""
    p = subparsers.add_parser("design",
                              help="controller design report: gains, margins, poles, plots",
                              description="Design (or check) the scenario's controller on the "
                              "axis model J s² + b s (viscous friction kept, Coulomb ignored; "
                              "with [antenna.transmission], the cascade on the linear flexible "
                              "chain, with its resonances, rigid vs flexible margins and a "
                              "warning when the rate crossover is out of reach), "
                              "sampled at its rate with its computation delay and the latency "
                              "and bandwidth of the sensors and estimator it reads: print gains, "
                              "gain and phase margins, crossover, sensitivity peak, closed-loop "
                              "poles and bandwidth, the base-motion isolation, and write Bode / "
                              "sensitivity / step-response / isolation plots.")
    p.add_argument("scenario", help="scenario TOML file with a [controller] section")
    p.add_argument("--axis", metavar="AXIS", help="az | xl | el (or the full name); default all")
    options(p, sets=True, plot="Bode, sensitivity, step-response and isolation plot",
            as_json="print the report as JSON")
    p.set_defaults(func=command)
    return p


def command(args) -> int:
    """Print (and plot) the design report (see :func:`main`)."""
    return main(args.scenario, axis=args.axis, plot=args.plot, sets=args.set or (), force=args.force,
                as_json=args.json)

_AXIS_NAMES = {"az": 0, "azimuth": 0, "0": 0, "xl": 1, "cross_level": 1, "cross-level": 1,
               "crosslevel": 1, "1": 1, "el": 2, "elevation": 2, "2": 2}


def parse_axis(text) -> list[int]:
    """``az``/``xl``/``el`` (or full names, or 0-2) → axis indices; ``None``: all three."""
    if text is None:
        return [0, 1, 2]
    try:
        return [_AXIS_NAMES[str(text).strip().lower()]]
    except KeyError:
        raise WorkbenchError(f"--axis {text!r}: expected az, xl, el (or azimuth, cross_level, "
                             f"elevation)") from None


def _fmt(x: float, unit: str = "", digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if math.isinf(x):
        return "∞"
    return f"{x:.{digits}g}{unit}"


def _poles_text(report) -> list[str]:
    """Closed-loop poles, z plane and their s-plane equivalents ``ln(z)/T`` (Hz, ζ); the poles at
    ``z = 0`` (delay lines) on one line."""
    import numpy as np

    T = report.closed.dt
    lines = []
    delays = 0
    for z in sorted(report.poles, key=lambda z: (-abs(z), z.imag)):
        if z.imag < -1e-12:  # shown with its conjugate
            continue
        if abs(z) < 1e-9:
            delays += 1
            continue
        if abs(z - 1.0) < 1e-9:
            lines.append("z = 1 (an integrator a zero at z = 1 cancels: the angle in a rate "
                         "loop)")
            continue
        s = np.log(complex(z)) / T
        wn = abs(s)
        zeta = -s.real / wn if wn > 0 else 1.0
        zt = f"{z.real:.6f}" + (f" ± {abs(z.imag):.6f}j" if abs(z.imag) > 1e-12 else "")
        lines.append(f"z = {zt}  ({wn / (2 * math.pi):.3g} Hz, ζ {zeta:.2f})")
    if delays:
        lines.append("z = 0 (delay)" if delays == 1 else f"z = 0 (×{delays}: delays)")
    return lines


def _loop_line(r) -> str:
    gm = f"{_fmt(r.upper_gain_margin_db, ' dB', 3)} at {_fmt(r.upper_phase_crossover_hz, ' Hz', 3)}"
    if r.gain_margin_db < 0:
        gm += (f", {r.gain_margin_db:.3g} dB at {r.phase_crossover_hz:.3g} Hz (gain "
               f"decrease: conditionally stable)")
    if math.isinf(r.sensitivity_peak_db):
        peak = "UNSTABLE closed loop"
    else:
        peak = f"|S| peak {r.sensitivity_peak_db:.3g} dB at {r.sensitivity_peak_hz:.3g} Hz"
    return (f"crossover {r.crossover_hz:.4g} Hz, phase margin {r.phase_margin_deg:.2f}°, gain "
            f"margin {gm}; {peak}")


def format_report(result: dict) -> str:
    """The human-readable table of :func:`controllers.report.design_report`."""
    delay = result["latency_s"]
    T = 1.0 / result["rate_hz"]
    what = "one sample" if abs(delay - T) < 1e-12 else f"{delay / T:g} samples"
    rows = [f"{result['scenario']}: controller {result['controller']} at "
            f"{result['rate_hz']:g} Hz, computation delay {delay * 1e3:g} ms ({what}) — linear "
            f"axis model J·θ̈ + b·θ̇ = τ (Coulomb friction ignored), sampled (ZOH), with the "
            f"delays of the sensors and estimator it reads"
            + ("; with the transmission's linear chain in place of J (see each axis)"
               if any(ax.get("transmission") for ax in result["axes"].values()) else "")]
    for name, ax in result["axes"].items():
        rows.append("")
        rows.append(f"{name}: J = {ax['J_kg_m2']:g} kg·m², b = {ax['b_nms']:g} N·m·s, "
                    f"τ_max = {ax['tau_max_nm']:g} N·m")
        for line in ax.get("measurement", []):
            rows.append(f"  reads {line}")
        gains = ", ".join(f"{k} = {_gain_text(v)}" for k, v in ax["gains"].items())
        rows.append(f"  gains: {gains}")
        if ax.get("rate_filters"):
            rows.append(f"  rate-loop filters: {'; '.join(ax['rate_filters'])}")
        rows.extend(_transmission_lines(ax.get("transmission")))
        for r in ax["reports"]:
            rows.append(f"  {r.name} loop: {_loop_line(r)}")
            bw = f"  closed loop: bandwidth {_fmt(r.bandwidth_hz, ' Hz')}"
            if not math.isnan(r.continuous_bandwidth_hz):
                bw += f" (continuous equivalent {r.continuous_bandwidth_hz:.4g} Hz)"
            rows.append(bw + "; poles:")
            rows.extend(f"      {p}" for p in _poles_text(r))
        loop = ax.get("input")
        if loop is not None and all(loop is not r for r in ax["reports"]):
            rows.append(f"  broken at the plant input, all loops closed: {_loop_line(loop)}")
        iso = ax.get("isolation")
        if iso and loop is not None and math.isinf(loop.sensitivity_peak_db):
            rows.append("  base-motion isolation: none (the closed loop is unstable)")
        elif iso:
            figures = ", ".join(f"{db:.1f} dB at {f:g} Hz" for f, db in
                                zip(iso["frequency_hz"], iso["isolation_db"], strict=True))
            ff = ax.get("feedforward", "none")
            rows.append(f"  base-motion isolation (vehicle rotation → pointing error"
                        f"{'' if ff == 'none' else f', {ff} feed-forward'}): {figures}")
    return "\n".join(rows)


def _hz_list(pairs) -> str:
    return ", ".join(f"{f:.4g} Hz (ζ {z:.3g})" for f, z in pairs) or "none"


def _transmission_lines(tr) -> list[str]:
    """The transmission's part of an axis: frequencies, the rate loop rigid and flexible, and
    the warnings."""
    if tr is None:
        return []
    rows = ["  transmission (linear: belt in contact, backlash and Coulomb friction left out): "
            f"resonances {_hz_list(tr['resonances'])}; anti-resonances, torque → hub rate "
            f"{_hz_list(tr['hub_antiresonances'])}, torque → motor rate "
            f"{_hz_list(tr['motor_antiresonances'])}",
            f"  rate loop on the rigid plant (same gains): {_loop_line(tr['rigid_rate'])}",
            f"  rate loop on the flexible plant: {_loop_line(tr['flexible_rate'])}"]
    rows.extend(f"  WARNING: {w}" for w in tr["warnings"])
    return rows


def _gain_text(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_gain_text(x) for x in v) + "]"
    if isinstance(v, float):
        return f"{v:.5g}"
    return str(v)


def to_json(result: dict) -> dict:
    """:func:`controllers.report.design_report` as plain JSON data; non-finite numbers (an
    infinite gain margin: the phase never crosses −180°) become ``null``, so the output is strict
    JSON."""
    out = {k: v for k, v in result.items() if k != "axes"}
    out["axes"] = {}
    for name, ax in result["axes"].items():
        entry = {k: v for k, v in ax.items()
                 if k not in ("reports", "input", "isolation_model", "transmission")}
        entry["loops"] = [r.as_dict() for r in ax["reports"]]
        tr = ax.get("transmission")
        if tr is not None:
            entry["transmission"] = {k: (v.as_dict() if hasattr(v, "as_dict") else v)
                                     for k, v in tr.items()}
        if ax.get("input") is not None:
            entry["plant_input_loop"] = ax["input"].as_dict()
        out["axes"][name] = entry
    return _finite(out)


def _finite(x):
    import numpy as np

    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def plot_report(result: dict, path) -> None:
    """One column per axis: the loops' Bode diagrams (with the sensitivity ``|S|`` of the loop
    broken at the plant input), the closed-loop step responses and the base-motion isolation."""
    import control as ct
    import matplotlib
    import numpy as np

    from controllers.report import isolation, sensitivity

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes = list(result["axes"].items())
    fig, grid = plt.subplots(4, len(axes), figsize=(5.2 * len(axes), 12.5), squeeze=False)
    for col, (name, ax) in enumerate(axes):
        mag_ax, ph_ax, step_ax, iso_ax = grid[:, col]
        t_end = 0.0
        for r, style in zip(ax["reports"], ("-", "--", ":"), strict=False):
            T = r.loop.dt
            f = np.logspace(-1, math.log10(0.4995 / T), 1500)
            w = 2 * math.pi * f
            resp = ct.frequency_response(r.loop, w)
            mag = np.abs(np.squeeze(resp.complex))
            phase = np.degrees(np.unwrap(np.angle(np.squeeze(resp.complex))))
            phase -= 360.0 * np.round((phase[np.argmin(abs(w - 2 * math.pi * r.crossover_hz))]
                                       + 180.0 - r.phase_margin_deg) / 360.0)
            mag_ax.semilogx(f, 20 * np.log10(mag), style, label=f"{r.name} loop")
            ph_ax.semilogx(f, phase, style, label=f"{r.name}: PM {r.phase_margin_deg:.1f}° at "
                                                  f"{r.crossover_hz:.3g} Hz")
            mag_ax.axvline(r.crossover_hz, color="0.6", lw=0.8, ls=style)
            ph_ax.plot([r.crossover_hz], [r.phase_margin_deg - 180.0], "o", color="C3", ms=4)
            if math.isfinite(r.bandwidth_hz):  # a few time constants of the slowest loop
                t_end = max(t_end, min(5.0, max(0.3, 4.0 / r.bandwidth_hz)))
        t_end = t_end or 1.0
        loop = ax.get("input")
        if loop is not None:
            T = loop.loop.dt
            f = np.logspace(-1, math.log10(0.4995 / T), 1500)
            s_db = 20 * np.log10(np.abs(sensitivity(loop.loop, 2 * math.pi * f)))
            label = "|S| at the plant input" + (
                "" if math.isinf(loop.sensitivity_peak_db) else
                f": peak {loop.sensitivity_peak_db:.2f} dB at {loop.sensitivity_peak_hz:.3g} Hz")
            mag_ax.semilogx(f, s_db, "-", color="C3", lw=1.2, label=label)
        for r, style in zip(ax["reports"], ("-", "--", ":"), strict=False):
            T = r.closed.dt
            resp = ct.step_response(r.closed, T=np.arange(int(round(t_end / T)) + 1) * T)
            step_ax.plot(resp.time, np.squeeze(resp.outputs), style,
                         label=f"{r.name}: bandwidth {_fmt(r.bandwidth_hz, ' Hz', 3)}")
        model = ax.get("isolation_model")
        if model is not None and loop is not None and math.isinf(loop.sensitivity_peak_db):
            iso_ax.text(0.5, 0.5, "the closed loop is unstable", ha="center",
                        transform=iso_ax.transAxes)
        elif model is not None:
            f = np.logspace(-2, 1.3, 400)
            iso_ax.semilogx(f, isolation(model[0], model[1], model[2], model[3], f, *model[4:]),
                            label=f"feed-forward: {model[3]}")
            for fi, db in zip(ax["isolation"]["frequency_hz"], ax["isolation"]["isolation_db"],
                              strict=True):
                iso_ax.plot([fi], [db], "o", color="C3", ms=4)
                iso_ax.annotate(f"{db:.1f} dB", (fi, db), textcoords="offset points",
                                xytext=(4, 4), fontsize=7)
        iso_ax.set_xlabel("frequency [Hz]")
        iso_ax.set_ylabel("pointing error / vehicle rotation [dB]")
        iso_ax.set_title("base-motion isolation", fontsize=9)
        mag_ax.axhline(0.0, color="k", lw=0.6)
        ph_ax.axhline(-180.0, color="k", lw=0.6)
        mag_ax.set_title(f"{name}: J = {ax['J_kg_m2']:g} kg·m² — {result['controller']}")
        mag_ax.set_ylabel("loop gain, |S| [dB]")
        ph_ax.set_ylabel("loop phase [deg]")
        ph_ax.set_xlabel("frequency [Hz]")
        step_ax.set_xlabel("time [s]")
        step_ax.set_ylabel("closed-loop step response")
        step_ax.axhline(1.0, color="k", lw=0.6)
        for a_ in (mag_ax, ph_ax, step_ax, iso_ax):
            a_.grid(True, which="both", alpha=0.3)
            if a_.get_legend_handles_labels()[0]:
                a_.legend(fontsize=8)
    fig.tight_layout()
    from workbench.io.plots import save_figure

    save_figure(fig, path)


def main(scenario_path, axis=None, plot=None, sets=(), as_json=False, force=False) -> int:
    """Body of ``workbench design SCENARIO [--axis az] [--plot FILE.png] [--set …] [--json]``.

    Parameters
    ----------
    scenario_path : str or Path
        The scenario file; its ``[controller]`` section is analysed.
    axis : str, optional
        ``az``/``xl``/``el`` (or ``azimuth``, ``cross_level``, ``elevation``); default all three.
    plot : str or Path, optional
        Where to write the Bode + step-response PNG.
    sets : iterable of str
        ``key.path=value`` overrides (``--set``).
    as_json : bool
        Print JSON instead of the table.
    """
    from controllers.report import design_report
    from workbench.scenario import load_scenario

    scenario = load_scenario(scenario_path, list(sets or ()))
    if plot:
        from workbench.io.outputs import refuse_overwrite

        refuse_overwrite(plot, force)
    result = design_report(scenario, parse_axis(axis))
    if plot:
        plot_report(result, plot)
    if as_json:
        data = to_json(result)
        if plot:
            data["plot"] = str(plot)
        print(json.dumps(data, indent=2, default=_json_default, allow_nan=False))
    else:
        print(format_report(result))
        if plot:
            print(f"plot: {plot}")
    return 0


def _json_default(x):
    import numpy as np

    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)
