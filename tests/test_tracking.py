"""The tracker: acquisition from stow, IK references from the estimated attitude, the keyhole."""

from typing import Literal

import numba as nb
import numpy as np
import pytest

from workbench.components import CONTROLLERS, STEP_SIGNATURE, Fields, Input, Model, Output, Spec
from workbench.components.schema import Section
from workbench.scenario import scenario_from_dict
from workbench.sim import simulate


class TruthPDConfig(Section):
    type: Literal["test-truth-pd"] = "test-truth-pd"
    kp: float = 400.0
    kd: float = 40.0


PD = Spec(params=Fields(J=3, kp=1, kd=1),
          inputs=(Input("reference", 3, "q_ref"), Input("angle", 3, "q"), Input("rate", 3, "qd")),
          outputs=(Output("torque", signal="tau_cmd"),))
P, I = PD.P, PD.I


@nb.njit(STEP_SIGNATURE, cache=True)
def _truth_pd(f, i, s, bus, k):
    # a test stand-in for a controller: PD on the true joint state (the tracker is under test)
    for a in range(3):
        e = bus[i[I.reference] + a] - bus[i[I.angle] + a]
        bus[i[I.torque] + a] = f[P.J + a] * (f[P.kp] * e - f[P.kd] * bus[i[I.rate] + a])


def _build(cfg, ctx):
    return Model(params={"J": ctx.plant.params[:, 0], "kp": cfg.kp, "kd": cfg.kd},
                 ideal="test stand-in: PD on the true joint state")


@pytest.fixture(autouse=True)
def _components(register):
    register(CONTROLLERS, "test-truth-pd", TruthPDConfig, PD, _truth_pd, _build)


def station(**extra):
    data = {"duration_s": 12.0,
            "antenna": {"inertia_kg_m2": [0.9, 0.45, 0.25], "damping_nms": [0.05] * 3,
                        "coulomb_nm": [0.0] * 3, "friction": "sign"},
            "site": {"latitude_deg": 49.195, "longitude_deg": 16.608},
            "satellite": {"longitude_deg": 13.0},
            "tracking": {"attitude": "installed", "slew_rate_deg_s": 60.0},
            "controller": {"type": "test-truth-pd"}}
    data.update(extra)
    return scenario_from_dict(data)


def test_static_station_acquires_from_stow_and_converges_below_1e_3_deg():
    r = simulate(station())
    acquired = r.signals["tracker"][:, 6]
    first = int(np.argmax(acquired == 1.0))
    assert 0 < first < len(acquired) and np.all(acquired[first:] == 1.0)
    # slewing: the reference moves at most 60°/s per axis
    steps = np.abs(np.diff(r.q_ref, axis=0))
    assert np.max(steps) <= np.radians(60.0) * 1e-3 * (1 + 1e-9)
    tail = np.degrees(r.pointing_error[-2000:])
    assert np.max(tail) < 1e-3, np.max(tail)


def test_reference_is_ikine_of_the_estimated_attitude_on_a_rolling_ship():
    """With an exact AHRS the reference equals ikine under the true attitude (truth not used)."""
    from workbench.models import kinematics as kin

    r = simulate(station(vehicle={"profile": "ship", "roll_amp_deg": 10, "pitch_amp_deg": 5,
                                  "yaw_amp_deg": 3}, duration_s=6.0,
                         sensors={"ahrs": {"type": "ahrs", "rate_hz": 1000.0}},
                         tracking={"attitude": "ahrs", "slew_rate_deg_s": 200.0}))
    acquired = r.signals["tracker"][:, 6] == 1.0
    los = r.line_of_sight[0]
    target = kin.ikine(los, r.vehicle_rpy[acquired])
    np.testing.assert_allclose(r.signals["tracker"][acquired, :3], target, atol=1e-10)
