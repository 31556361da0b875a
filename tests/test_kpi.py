"""KPIs and the 47 CFR 25.222 mute logic, on synthetic traces with closed-form expectations."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from workbench.errors import ParameterError
from workbench.scoring.compliance import MuteLogic, check, evaluate, transmit_state
from workbench.scoring.kpi import (
    acquisition_time,
    compliance_kpis,
    pointing_kpis,
    run_kpis,
    torque_kpis,
)

DT = 1e-3
T = np.arange(5000) * DT  # 5 s at 1 kHz, t_k = k·dt exactly as the runner makes them


def trace(*pieces, base=0.1, n=T.size):
    """Error [deg]: ``base`` with ``(start_s, end_s, value)`` pieces on [start, end)."""
    e = np.full(n, base)
    for a, b, v in pieces:
        e[int(round(a / DT)):int(round(b / DT))] = v
    return e


def edges(tx):
    """Sample indices where the transmit state changes."""
    return (np.flatnonzero(np.diff(tx)) + 1).tolist()


# ------------------------------------------------------------------------------ mute logic
def test_step_above_half_a_degree_mutes_after_the_delay_and_resumes_below_0_2():
    e = trace((1.0, 2.0, 0.8))
    tx = transmit_state(T, e, mute_delay_s=0.05, start_muted=False)
    assert edges(tx) == [1050, 2000]  # muted at 1.000 s + 50 ms, resumed at the first 0.1° sample
    r = check(T, e, tx)
    assert r.mute_count == 1 and not r.late_mutes and not r.early_resumes
    # The 50 ms before the mute are transmitting above 0.2°: a violation of (a), reported exactly.
    [v] = r.transmit_violations
    assert v == pytest.approx({"start_s": 1.0, "end_s": 1.05, "duration_s": 0.05,
                               "peak_error_deg": 0.8}, abs=1e-12)
    assert r.tx_fraction == pytest.approx(1 - 0.95 / 5, abs=1e-12)
    assert r.muted_fraction == pytest.approx(0.95 / 5, abs=1e-12)
    assert not r.passed and r.violations == 1


@pytest.mark.parametrize("delay, mute_index, late", [(0.0, 1000, False), (0.001, 1001, False),
                                                     (0.1, 1100, False), (0.101, 1101, True)])
def test_mute_timing_is_exact_at_the_sample_level(delay, mute_index, late):
    e = trace((1.0, 3.0, 0.8))
    r = evaluate(T, e, mute_delay_s=delay, start_muted=False)
    assert edges(r.tx)[0] == mute_index
    # 100 ms is "within" 100 ms; one sample more is late, and says when it did mute.
    assert bool(r.late_mutes) == late
    if late:
        assert r.late_mutes[0] == pytest.approx(
            {"onset_s": 1.0, "deadline_s": 1.1, "muted_s": 1.101, "error_deg": 0.8}, abs=1e-12)


def test_between_0_2_and_0_5_never_mutes_but_violates_while_transmitting():
    e = trace((1.0, 3.0, 0.35), (3.5, 3.6, 0.5))  # 0.5° exactly does not *exceed* 0.5°
    r = evaluate(T, e, start_muted=False)
    assert np.all(r.tx == 1) and r.mute_count == 0
    got = [x for v in r.transmit_violations for x in (v["start_s"], v["end_s"], v["peak_error_deg"])]
    assert got == pytest.approx([1.0, 3.0, 0.35, 3.5, 3.6, 0.5], abs=1e-12)
    assert r.transmit_violation_s == pytest.approx(2.1, abs=1e-12)
    assert not r.late_mutes and not r.early_resumes and not r.passed


def test_a_trace_within_0_2_transmits_all_along_and_passes():
    e = 0.15 + 0.05 * np.sin(2 * np.pi * 3 * T)  # touches 0.2° exactly: still within
    r = evaluate(T, e, start_muted=False)
    assert np.all(r.tx == 1) and r.passed and r.violations == 0 and r.tx_fraction == 1.0


def test_resume_only_at_or_below_0_2_with_the_dwell_counted_from_the_first_good_sample():
    # 0.8° → muted; back to 0.25° (still muted: above 0.2°); 0.2° exactly from 2.0 s.
    e = trace((1.0, 1.5, 0.8), (1.5, 2.0, 0.25), base=0.2)
    e[:1000] = 0.1
    assert edges(transmit_state(T, e, start_muted=False)) == [1050, 2000]
    assert edges(transmit_state(T, e, start_muted=False, resume_dwell_s=0.25)) == [1050, 2250]
    # A blip above 0.2° during the dwell restarts it.
    e[2100] = 0.21
    assert edges(transmit_state(T, e, start_muted=False, resume_dwell_s=0.25)) == [1050, 2351]


def test_a_one_sample_excursion_still_mutes_once_detected():
    e = trace((1.0, 1.001, 0.9))
    tx = transmit_state(T, e, mute_delay_s=0.02, start_muted=False)
    # muted at 1.020 s although the error is long back; the mute sample itself stays muted,
    # and the terminal resumes at the next sample (dwell 0).
    assert edges(tx) == [1020, 1021]
    assert check(T, e, tx).passed is False  # the excursion sample was transmitted: (a)


def test_mute_with_zero_delay_mutes_the_detecting_sample():
    e = trace((1.0, 1.2, 0.9))
    r = evaluate(T, e, mute_delay_s=0.0, start_muted=False)
    assert edges(r.tx) == [1000, 1200] and r.passed


def test_start_muted_until_within_tolerance_then_transmit():
    e = np.maximum(2.0 * (1 - T / 2.0), 0.1)  # from 2° down, through 0.2° at 1.8 s
    tx = transmit_state(T, e)
    first = int(np.argmax(e <= 0.2))
    assert tx[first - 1] == 0 and np.all(tx[first:] == 1)
    r = check(T, e, tx)
    assert r.passed and r.mute_count == 0  # starting muted is not a mute event


def test_nan_error_counts_as_out_of_tolerance():
    e = trace((1.0, 1.01, np.nan))
    r = evaluate(T, e, start_muted=False)
    assert edges(r.tx) == [1050, 1051] and not r.passed


def test_check_reports_late_and_missing_mutes_and_early_resumes_of_a_given_trace():
    e = trace((1.0, 1.5, 0.8), (2.0, 2.2, 0.3), (4.0, 5.0, 0.9))
    tx = np.ones(T.size, dtype=np.int8)
    tx[1200:2100] = 0  # muted 200 ms late, resumed at 2.1 s with 0.3°
    r = check(T, e, tx)
    assert [v["onset_s"] for v in r.late_mutes] == pytest.approx([1.0, 4.0])
    assert [v["muted_s"] for v in r.late_mutes] == [pytest.approx(1.2), None]  # never muted
    assert r.early_resumes == [{"time_s": pytest.approx(2.1), "error_deg": 0.3}]
    # (a): 1.0–1.2 s (late mute), 2.1–2.2 s (early resume), 4–5 s; (b) twice; (c) once
    assert [v["start_s"] for v in r.transmit_violations] == pytest.approx([1.0, 2.1, 4.0])
    assert r.mute_count == 1 and r.violations == 3 + 2 + 1


def test_an_obligation_past_the_end_of_the_trace_is_not_judged():
    e = trace((4.95, 5.0, 0.8))
    r = check(T, e, np.ones(T.size, np.int8))
    assert not r.late_mutes and len(r.transmit_violations) == 1


def test_chunked_mute_logic_equals_the_whole_trace():
    rng = np.random.default_rng(5)
    e = np.abs(0.3 * np.sin(2 * np.pi * 0.7 * T) + 0.15 * rng.standard_normal(T.size))
    whole = transmit_state(T, e, mute_delay_s=0.03, resume_dwell_s=0.02)
    logic = MuteLogic(mute_delay_s=0.03, resume_dwell_s=0.02)
    cuts = [0, 1, 37, 1030, 1031, 2500, T.size]
    parts = [logic.update(T[a:b], e[a:b]) for a, b in zip(cuts[:-1], cuts[1:], strict=True)]
    assert np.array_equal(np.concatenate(parts), whole) and whole.min() == 0


def test_the_logic_is_compliant_with_b_and_c_on_random_traces():
    """Whatever the error does, a terminal muting within 100 ms never violates (b) or (c)."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        e = np.abs(np.cumsum(rng.normal(0, 0.02, T.size))) + rng.uniform(0, 0.3, T.size)
        r = evaluate(T, e, mute_delay_s=rng.uniform(0, 0.1), resume_dwell_s=rng.uniform(0, 0.1))
        assert not r.late_mutes and not r.early_resumes


def test_mute_logic_parameters_are_checked():
    with pytest.raises(ParameterError, match="mute_delay_s"):
        MuteLogic(mute_delay_s=-0.01)
    with pytest.raises(ParameterError, match="resume_deg"):
        MuteLogic(resume_deg=0.6)


# ------------------------------------------------------------------------------ acquisition
def test_acquisition_time_of_an_exponential_decay():
    tau, e0 = 0.5, 2.0  # e(t) = 2°·exp(−t/τ) crosses 0.2° at τ·ln 10
    err = np.radians(e0 * np.exp(-T / tau))
    t_a = acquisition_time(T, err)
    assert t_a == T[np.argmax(np.degrees(err) <= 0.2)]
    assert 0 <= t_a - tau * np.log(10) < DT  # the first sample at or after the crossing


def test_acquisition_needs_the_whole_hold_window():
    err = np.radians(trace((0.0, 1.0, 1.0), (2.0, 2.3, 0.4), base=0.1))
    assert acquisition_time(T, err) == pytest.approx(2.3)  # 1.0–2.0 s was only 1 s minus a sample
    # samples 1.000 … 2.000 s within: exactly 1 s, both ends included → acquired at 1.0 s
    err = np.radians(trace((0.0, 1.0, 1.0), (2.001, 2.3, 0.4), base=0.1))
    assert acquisition_time(T, err) == pytest.approx(1.0)
    assert acquisition_time(T, err, hold_s=1.5) == pytest.approx(2.3)


def test_acquisition_never_or_too_late_is_none_and_a_good_start_is_zero():
    assert acquisition_time(T, np.radians(np.full(T.size, 0.3))) is None
    assert acquisition_time(T, np.radians(trace((0.0, 4.5, 1.0)))) is None  # 0.5 s left < 1 s
    assert acquisition_time(T, np.radians(np.full(T.size, 0.05))) == 0.0


# ------------------------------------------------------------------------------ run KPIs
def test_tracking_phase_kpis_against_numpy():
    # Acquisition (decay from 3°) then a 0.1° sine over 4 whole periods from t = 1 s.
    e = np.where(T < 1.0, 3.0 * (1 - T), 0.1 * np.abs(np.sin(2 * np.pi * (T - 1.0))))
    e[3000] = 0.3  # one tracking loss: counts in the tracking phase, does not move t_a
    k = run_kpis(T, np.radians(e))
    # confirmed after 1 s within 0.2° (the dwell), and the tracking phase starts there
    assert k["acquisition_time_s"] == pytest.approx(T[np.argmax(e <= 0.2)] + 1.0)
    track = e[T >= k["acquisition_time_s"] - 1e-9]
    assert k["pointing_error_rms_deg"] == pytest.approx(np.sqrt(np.mean(track**2)), rel=1e-12)
    assert k["pointing_error_p95_deg"] == pytest.approx(np.percentile(track, 95), rel=1e-12)
    assert k["pointing_error_max_deg"] == pytest.approx(0.3, rel=1e-12)
    assert k["time_within_0_2deg_fraction"] == pytest.approx(1 - 1 / track.size, rel=1e-12)
    assert k["pointing_error_max_all_deg"] == pytest.approx(3.0)
    assert k["pointing_error_rms_all_deg"] == pytest.approx(np.sqrt(np.mean(e**2)), rel=1e-12)
    # The sine alone (without the loss and the 67 ms of decay below 0.2°): RMS = A/√2 exactly.
    sine = e[T >= 1.0].copy()
    sine[2000] = 0.1 * abs(np.sin(2 * np.pi * 2.0))
    assert np.sqrt(np.mean(sine**2)) == pytest.approx(0.1 / np.sqrt(2), rel=1e-12)


def test_run_kpis_compose_every_group_and_compliance():
    tau = np.zeros((T.size, 3))
    tau[:, 0] = np.where(T < 1.0, 5.0, 1.0)  # at the 5 N·m limit for the first second
    est = {"estimator.angle": np.full((T.size, 3), np.radians(0.01))}
    e = trace((3.0, 3.5, 0.8), base=0.1)
    k = run_kpis(T, np.radians(e), tau, np.array([5.0, np.inf, np.inf]), est,
                 mute={"mute_delay_s": 0.05})
    assert k["acquisition_time_s"] == 1.0  # within 0.2° from the start, confirmed after 1 s
    assert k["saturation_azimuth_fraction"] == pytest.approx(0.2)
    assert "saturation_cross_level_fraction" not in k  # unlimited axis
    assert k["torque_peak_azimuth_nm"] == 5.0
    assert k["estimator_angle_rmse_azimuth_deg"] == pytest.approx(0.01)
    assert k["mute_count"] == 1 and k["cfr25222_transmit_violations"] == 1
    assert k["cfr25222_transmit_violation_s"] == pytest.approx(0.05)
    assert k["tx_fraction"] == pytest.approx(1 - 0.45 / 5)
    assert k["cfr25222_pass"] is False and k["cfr25222_violations"] == 1
    # The same with a precomputed (e.g. logged) transmit state.
    tx = transmit_state(T, e)
    assert run_kpis(T, np.radians(e), tx=tx)["tx_fraction"] == k["tx_fraction"]


def test_compliance_kpis_keys_and_json_roundtrip():
    import json

    r = evaluate(T, trace((1.0, 2.0, 0.8)))
    k = compliance_kpis(r)
    assert set(k) == {"tx_fraction", "muted_fraction", "mute_count",
                      "cfr25222_transmit_violations", "cfr25222_transmit_violation_s",
                      "cfr25222_late_mutes", "cfr25222_early_resumes", "cfr25222_violations",
                      "cfr25222_pass"}
    assert json.loads(json.dumps(r.to_dict()))["transmit_violations"][0]["start_s"] == 1.0
    assert "FAIL" in r.format() and "(a)" in r.format()


def test_existing_kpi_functions_keep_their_keys():
    e = np.radians(np.full(100, 0.1))
    assert set(pointing_kpis(e)) == {"pointing_error_rms_deg", "pointing_error_p95_deg",
                                     "pointing_error_max_deg", "time_within_0_2deg_fraction"}
    assert "torque_rms_azimuth_nm" in torque_kpis(np.ones((10, 3)))


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=300),
       st.floats(0, 100))
def test_percentile_is_numpys_bit_for_bit(values, q):
    """The one-partition percentile against ``numpy.percentile`` (linear method): equal bits,
    ends and ties included."""
    from workbench.scoring.kpi import percentile

    x = np.array(values)
    assert percentile(x, q) == float(np.percentile(x, q))


def test_percentile_of_a_run_and_with_nan():
    from workbench.scoring.kpi import percentile

    x = np.abs(np.random.default_rng(2).standard_normal(60000))
    for q in (95, 99.5, 50, 0, 100):
        assert percentile(x, q) == float(np.percentile(x, q))
    x[7] = np.nan
    assert math.isnan(percentile(x, 95)) and math.isnan(float(np.percentile(x, 95)))
