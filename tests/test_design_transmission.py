"""Designs that see the transmission (#14 item 5): ``workbench design`` on the flexible chain.

Independent references: closed forms of the two-mass chain (resonance ``√(k/J_eff)``, motor-side
anti-resonance ``√(k/J_l)``), of the notch (its depth at the centre), and the compiled closed loop
itself (a sine sweep: a sinusoidal torque at the plant input through the scenario's ``[input]``,
the applied torque fitted by least squares at the injected frequency; ``|S| = τ/d``).

The loop is linear for the comparison: no backlash, Coulomb friction 0 with the ``sign`` law, a
24-bit encoder (the 16-bit one's 0.0055° counts are larger than the response to the injection at
the mode), the rest as ``scenarios/static_station.toml`` ships it (the ``kalman`` estimator on the
dish gyro and the encoder). The axis: azimuth on docs/transmission.md's belt with a 30 Hz reflector
mode (20 % of J), started at the satellite's azimuth and elevation.
"""

import math

import numpy as np
import pytest
from sine_fit import fit_sinusoid

import workbench as wb
from controllers.common import AxisModel
from controllers.report import design_report
from controllers.synthesis import chain_frequencies, notch_biquad
from workbench.errors import WorkbenchError
from workbench.models.plant.transmission import N_TRANS, T_C, T_IJH, T_IJM, T_JH, T_K, T_ON

STATION = "scenarios/static_station.toml"
BELTS = ('antenna.transmission={stiffness_nm_rad=[8000.0,7100.0,6200.0], '
         'damping_nms_rad=[1.8,1.5,1.1], motor_side_inertia_kg_m2=[0.043,0.030,0.019], '
         'modes=[{name="reflector", frequency_hz=[30.0,30.0,30.0], '
         'damping_ratio=[0.02,0.02,0.02], inertia_fraction=[0.2,0.3,0.3]}]}')
LINEAR = [BELTS, "antenna.coulomb_nm=[0.0,0.0,0.0]", 'antenna.friction="sign"',
          "sensors.encoder.counts_per_rev=[16777216,16777216,16777216]",
          "antenna.initial_deg=[185.0,0.0,33.5]"]
SLOW_LOOP = ["controller.design={rate_crossover_hz=5.5, position_crossover_hz=1.2}"]
NOTCHED = ['controller.design={rate_crossover_hz=8.0, position_crossover_hz=1.6, '
           'notch_hz="auto"}']
SETTLE_S = 2.0


def _swept(sets, f, amplitude=1.0, periods=20):
    """|S| at the plant input of the simulated loop (azimuth) at ``f``: the applied torque over
    the injected one, in dB."""
    n = max(periods, int(math.ceil(1.0 * f)))
    r = wb.simulate(STATION, sets=[*sets, f"duration_s={SETTLE_S + n / f!r}",
                                   'input.kind="harmonic"',
                                   f"input.amplitude_nm=[{amplitude!r},0.0,0.0]",
                                   f"input.frequency_hz={f!r}"])
    sel = r.t >= SETTLE_S
    tau = fit_sinusoid(r.t[sel], r.signals["tau"][sel, 0], f)
    return 20 * math.log10(abs(tau / (-1j * amplitude)))


def _designed_db(ax, f):
    S = ax["input"].base  # r, w, d → θ, τ: S = τ/d
    return 20 * math.log10(abs(complex(S(np.exp(2j * np.pi * f * S.dt))[1, 2])))


# ------------------------------------------------------------------------------------------
# The chain's frequencies and the notch, against closed forms

def test_two_mass_frequencies_are_the_closed_forms():
    """Undamped belt, no modes: resonance √(k·(J_m + J_l)/(J_m·J_l)), motor-side anti-resonance
    √(k/J_l); the hub rate has no finite anti-resonance."""
    jm, jl, k = 0.043, 0.9, 8000.0
    row = np.zeros(N_TRANS)
    row[T_ON], row[T_IJM], row[T_IJH], row[T_JH], row[T_K], row[T_C] = 1, 1 / jm, 1 / jl, jl, k, 0
    m = AxisModel(jm + jl, 0.0, 1e-3, transmission=tuple(row))
    fr = chain_frequencies(m)
    res = math.sqrt(k * (jm + jl) / (jm * jl)) / (2 * math.pi)
    anti = math.sqrt(k / jl) / (2 * math.pi)
    assert [f for f, _ in fr["resonances"]] == [pytest.approx(res, rel=1e-9)]
    assert [f for f, _ in fr["motor_antiresonances"]] == [pytest.approx(anti, rel=1e-9)]
    assert fr["hub_antiresonances"] == []


def test_the_notch_has_its_depth_at_its_centre():
    """Tustin prewarped at the centre: the gain there is −depth exactly, 1 far from it."""
    T = 1e-3
    b0, b1, b2, a1, a2 = notch_biquad(70.0, 20.0, 0.5, T)

    def gain(f):
        z = np.exp(2j * np.pi * f * T)
        return abs((b0 * z * z + b1 * z + b2) / (z * z + a1 * z + a2))

    assert 20 * math.log10(gain(70.0)) == pytest.approx(-20.0, abs=1e-9)
    assert gain(0.0) == pytest.approx(1.0, abs=1e-12)
    assert 20 * math.log10(gain(5.0)) == pytest.approx(0.0, abs=0.05)


# ------------------------------------------------------------------------------------------
# Sine sweep of the compiled closed loop against the designed sensitivity

@pytest.mark.slow
def test_a_sine_sweep_of_the_flexible_axis_matches_the_designed_sensitivity():
    """Azimuth on belt + 30 Hz reflector mode, rate loop designed at 5.5 Hz on the flexible
    chain: the simulated |S| at the plant input within 1 dB of the designed one below, at and
    above the crossover, at the mode and at the belt resonance's sensitivity peak; the rigid model
    of the same loop misses that peak by far more."""
    ax = design_report(wb.load(STATION, [*LINEAR, *SLOW_LOOP]), [0])["axes"]["azimuth"]
    peak_db, peak_hz = ax["input"].sensitivity_peak_db, ax["input"].sensitivity_peak_hz
    assert 60.0 < peak_hz < 75.0 and 4.0 < peak_db < 20.0  # the belt's resonance (70.8 Hz)
    errors = {}
    for f in (3.0, 6.0, 30.0, 50.0, peak_hz):
        sim = _swept([*LINEAR, *SLOW_LOOP], f)
        errors[f] = sim - _designed_db(ax, f)
        assert sim == pytest.approx(_designed_db(ax, f), abs=1.0), f"at {f:.3g} Hz"
    print("max |ΔS| dB:", max(abs(e) for e in errors.values()), errors)
    rigid = ax["transmission"]["rigid_rate"]
    assert ax["transmission"]["flexible_rate"].sensitivity_peak_db - rigid.sensitivity_peak_db > 3


@pytest.mark.slow
def test_the_notch_moves_the_margins_as_designed_and_the_loop_runs_them():
    """notch_hz = "auto" at 8 Hz: the notch sits on the belt's resonance (70.8 Hz, the closed
    form with the hub carrying the reflector); with it the flexible rate loop is stable with a
    gain margin of 6 dB or more, without it the same request is unstable; the sine sweep of the
    notched loop (the compiled biquad) matches the design within 1 dB at its sensitivity peak and
    at the notch."""
    notched = design_report(wb.load(STATION, [*LINEAR, *NOTCHED]), [0])["axes"]["azimuth"]
    plain = design_report(wb.load(STATION, [*LINEAR, NOTCHED[0].replace(
        ', notch_hz="auto"', "")]), [0])["axes"]["azimuth"]
    assert "notch 70.78 Hz" in notched["rate_filters"][0]
    tr_n, tr_p = notched["transmission"], plain["transmission"]
    assert np.any(np.abs(tr_p["flexible_rate"].poles) >= 1.0)  # unstable without
    assert np.all(np.abs(tr_n["flexible_rate"].poles) < 1.0)
    assert tr_n["flexible_rate"].upper_gain_margin_db >= 6.0
    assert tr_n["warnings"] == [] and tr_p["warnings"]
    loop = notched["input"]
    for f in (loop.sensitivity_peak_hz, 70.78):
        sim = _swept([*LINEAR, *NOTCHED], f)
        print(f"notched: ΔS at {f:.4g} Hz = {sim - _designed_db(notched, f):.3f} dB")
        assert sim == pytest.approx(_designed_db(notched, f), abs=1.0), f"at {f:.3g} Hz"


# ------------------------------------------------------------------------------------------
# The warning and the configuration

def test_an_unreachable_crossover_warns_with_the_highest_reachable_one():
    """The shipped 40 Hz rate crossover on the belt with the reflector: unstable on the flexible
    chain (stable on the rigid one); the warning names the crossover, the resonance and the
    highest crossover that keeps the margins, and a design there keeps them."""
    ax = design_report(wb.load(STATION, LINEAR), [0])["axes"]["azimuth"]
    tr = ax["transmission"]
    assert np.any(np.abs(tr["flexible_rate"].poles) >= 1.0)
    assert np.all(np.abs(tr["rigid_rate"].poles) < 1.0)
    (text,) = tr["warnings"]
    assert text.startswith("rate crossover 40 Hz is out of reach of the transmission")
    best = tr["reachable_rate_crossover_hz"]
    assert 3.0 < best < 10.0
    assert f"the highest rate crossover that keeps them is {best:.3g} Hz" in text
    ok = design_report(wb.load(STATION, [*LINEAR, f"controller.design={{rate_crossover_hz="
                                                  f"{0.97 * best!r}, position_crossover_hz="
                                                  f"{0.2 * best!r}}}"]), [0])
    assert ok["axes"]["azimuth"]["transmission"]["warnings"] == []


def test_rigid_designs_are_unchanged_and_bad_filter_keys_are_one_line_errors():
    """Without a transmission no transmission entry; the filters' keys are checked."""
    ax = design_report(wb.load(STATION), [2])["axes"]["elevation"]
    assert "transmission" not in ax and "rate_filters" not in ax
    with pytest.raises(WorkbenchError, match=r"controller.design.notch_hz: \"auto\""):
        design_report(wb.load(STATION, ['controller.design={notch_hz="auto"}']), [0])
    with pytest.raises(WorkbenchError, match="controller.design.notch_hz: 600 Hz"):
        design_report(wb.load(STATION, ["controller.design={notch_hz=600.0}"]), [0])
    with pytest.raises(WorkbenchError, match="notch_depht_db"):
        wb.load(STATION, ["controller.design={notch_depht_db=10.0}"])
