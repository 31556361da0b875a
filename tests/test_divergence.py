"""Numerical faults: divergence stops a run with a valid log that says why; too large a plant
step is warned about before the run, with the RK4 stability bound."""

import math
import warnings
from typing import Literal

import numba as nb
import numpy as np
import pytest

from workbench.commands.main import main
from workbench.components import CONTROLLERS, STEP_SIGNATURE, Fields, Model, Output, Spec, bus as B
from workbench.components.schema import Section
from workbench.errors import Diverged, StabilityWarning
from workbench.io.log import read_log
from workbench.models.plant.siso import RK4_REAL_STABILITY, pack_params, stable_step, stiffness
from workbench.scenario import scenario_from_dict
from workbench.sim import simulate, simulate_many


class NanTorqueConfig(Section):
    type: Literal["test-nan"] = "test-nan"
    after_s: float = 0.5


NAN = Spec(params=Fields(after=1), outputs=(Output("torque", signal="tau_cmd"),))
NP, NI = NAN.P, NAN.I


@nb.njit(STEP_SIGNATURE, cache=True)
def _nan_step(f, i, s, bus, k):
    bus[i[NI.torque] + 1] = math.nan if bus[B.TIME] >= f[NP.after] else 0.1


@pytest.fixture(autouse=True)
def _components(register):
    register(CONTROLLERS, "test-nan", NanTorqueConfig, NAN, _nan_step,
             lambda cfg, ctx: Model(params={"after": cfg.after_s}))


def unstable(**antenna):
    """A P controller with an absurd gain on a frictionless axis: the discrete loop is unstable
    (|1 − K·dt²/J| ≫ 1), so the rate grows by orders of magnitude per step."""
    return {"name": "unstable", "duration_s": 5.0,
            "antenna": {"inertia_kg_m2": [0.9, 0.45, 0.25], "damping_nms": [0.0, 0.0, 0.0],
                        "coulomb_nm": [0.0, 0.0, 0.0], "friction": "sign",
                        "initial_deg": [10.0, 0.0, 30.0], **antenna},
            "tracking": {"attitude": "installed"},
            "controller": {"type": "pid", "angle_source": "truth", "kp_nm_per_rad": [5e5] * 3,
                           "kd_nms_per_rad": [0.0] * 3, "ki_nm_per_rad_s": [0.0] * 3}}


def test_a_rate_beyond_the_limit_stops_the_run_and_the_log_says_why(tmp_path, capsys):
    import tomli_w

    path = tmp_path / "unstable.toml"
    path.write_text(tomli_w.dumps(unstable(max_rate_deg_s=1000.0)))
    log = tmp_path / "run.mcap"
    assert main(["run", str(path), "--out", str(log)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: diverged at t=")
    assert "(axis " in err[0] and "> antenna.max_rate_deg_s = 1000" in err[0]
    got = read_log(log)  # a valid, finalised MCAP under its final name
    assert not (tmp_path / "run.mcap.part").exists()
    status = got.metadata["status"]
    assert status["status"] == "incomplete" and status["reason"].startswith("diverged at t=")
    t_stop = float(got.metadata["stop"]["t_s"])
    assert 0 < t_stop < 0.1  # it blew up within a few steps, and the run stopped there
    qd = got.array("/joints", "qd")
    assert np.all(np.isfinite(qd))
    # everything logged is within the limit, up to the step it was exceeded
    t = got.topics["/joints"]["time_ns"] * 1e-9
    assert t[-1] <= t_stop + 1e-9
    assert np.degrees(np.abs(qd[:-1])).max() <= 1000.0


def test_a_non_finite_state_is_caught_where_it_appears():
    sc = scenario_from_dict({"duration_s": 2.0, "controller": {"type": "test-nan",
                                                                "after_s": 0.7}})
    with pytest.raises(Diverged) as info:
        simulate(sc, keep=False)
    assert info.value.axis == "cross_level" and "non-finite" in info.value.reason
    # the torque commanded at t = 0.7 s reaches the plant in that step: the state after it
    assert info.value.t == pytest.approx(0.7, abs=1.5e-3)


def test_in_a_batch_a_diverged_point_is_reported_and_the_others_are_unaffected():
    good = scenario_from_dict(unstable(), overrides=[
        "controller.kp_nm_per_rad=[100.0, 100.0, 100.0]",
        "controller.kd_nms_per_rad=[20.0, 20.0, 20.0]"])
    bad = scenario_from_dict(unstable())
    out = simulate_many([good, bad, good])
    assert isinstance(out[1], Diverged)
    alone = simulate(good, keep=False).kpis
    assert out[0] == alone and out[2] == alone


def test_the_stability_bound_is_where_rk4_amplification_reaches_one():
    """Independent check of the bound: RK4's amplification polynomial on the linearised axis."""
    def amp(z):
        return abs(1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24)

    assert amp(-RK4_REAL_STABILITY) == pytest.approx(1.0, abs=1e-12)
    assert amp(-RK4_REAL_STABILITY * 0.999) < 1 < amp(-RK4_REAL_STABILITY * 1.001)
    p, law = pack_params([0.5, 1.0, 2.0], [0.1, 0.2, 0.3], [1.0, 2.0, 3.0], width=1e-3,
                         law="tanh")
    lam = stiffness(p[0], law)
    np.testing.assert_allclose(lam, (np.array([0.1, 0.2, 0.3]) + np.array([1, 2, 3]) / 1e-3)
                               / np.array([0.5, 1.0, 2.0]))
    bound = stable_step(p[0], law)
    np.testing.assert_allclose(bound, RK4_REAL_STABILITY / lam)
    # the linearised axis v' = −λ v under RK4, just below / above the bound
    for factor, decays in ((0.99, True), (1.01, False)):
        h = factor * bound[0]
        z = -lam[0] * h
        v = 1.0
        for _ in range(2000):
            v *= 1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24
        assert bool(abs(v) < 1) is decays
    # sign / stick-slip: only the viscous term
    p, law = pack_params([0.5, 1.0, 2.0], [0.1, 0.0, 0.3], 1.0, law="stick-slip")
    np.testing.assert_allclose(stable_step(p[0], law), [RK4_REAL_STABILITY * 5.0, np.inf,
                                                        RK4_REAL_STABILITY / 0.15])


def test_too_large_a_plant_step_is_warned_about_before_the_run(tmp_path, capsys):
    stiff = {"duration_s": 0.05, "antenna": {"friction": "tanh", "friction_width_rad_s": 1e-5,
                                             "inertia_kg_m2": [1.0, 1.0, 1.0],
                                             "coulomb_nm": [1.0, 1.0, 1.0]}}
    with pytest.warns(StabilityWarning, match=r"exceeds the RK4 stability bound 2\.79e-05 s"):
        simulate(scenario_from_dict(stiff), keep=False)
    fine = dict(stiff, antenna=dict(stiff["antenna"], friction_width_rad_s=1e-2))
    with warnings.catch_warnings():
        warnings.simplefilter("error", StabilityWarning)
        simulate(scenario_from_dict(fine), keep=False)
    import tomli_w

    path = tmp_path / "stiff.toml"
    path.write_text(tomli_w.dumps(stiff))
    assert main(["run", str(path), "--no-log"]) == 0
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln]
    assert len(err) == 1 and err[0].startswith("warning: rates.plant_hz = 1000: the step")
    need = math.ceil((0.2 + 1.0 / 1e-5) / RK4_REAL_STABILITY)  # default damping 0.2 N·m·s
    assert f"use plant_hz >= {need} " in err[0]
