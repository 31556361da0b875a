"""What a finished run returns: named arrays on the log time base and the KPIs."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.components import bus as B
from workbench.components.contract import FLAG


@dataclass
class Result:
    """A finished run: named arrays on the log time base (row ``j`` at ``t[j]``) and the KPIs.

    Angles in rad, rates in rad/s, torques in N·m; vectors in the world frame unless named.
    ``signals`` holds every bus slot by name (components' outputs included); ``units`` their
    units. The arrays are empty for a run made with ``keep=False`` (KPIs only).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_ref: np.ndarray
    vehicle_rpy: np.ndarray
    dish_quat: np.ndarray  # world ← dish, scalar first [w, x, y, z]
    boresight: np.ndarray
    line_of_sight: np.ndarray
    pointing_error: np.ndarray
    signals: dict
    kpis: dict
    log: str | None = None
    wall_seconds: float = 0.0
    transmit: np.ndarray | None = None  # the terminal's transmit state (1 on, 0 muted)
    columns: dict = field(default_factory=dict)  # slot name → column names
    units: dict = field(default_factory=dict)  # slot name → the unit of each column

    def to_frame(self, signals=None):
        """The signals as a :class:`pandas.DataFrame`: index ``t`` [s], one column per bus entry
        named ``<signal>.<column>`` (``q.azimuth``, ``sensors.gyro.x``, ``estimator.angle_azimuth``;
        a one-column signal by its name alone, ``pointing_error``), plus ``transmit``. SI units;
        ``df.attrs["units"]`` maps every column to its unit.

        ``signals``: the names to include (default all but the chain matrices of the loop block,
        ``r_vehicle_dish`` and ``joint_axes``). Needs a run made with ``keep=True``.
        """
        import pandas as pd

        if self.t.size == 0 and not self.signals.get("time", np.empty(0)).size:
            raise ValueError("no signals kept: simulate(..., keep=True) keeps them")
        names = [n for n in self.signals if n != "time" and
                 n not in ("r_vehicle_dish", "joint_axes")] if signals is None else list(signals)
        data, units = {}, {}
        for name in names:
            values, cols = self.signals[name], self.columns.get(name) or [
                str(j) for j in range(self.signals[name].shape[1])]
            slot_units = self.units.get(name) or ("",) * len(cols)
            for j, col in enumerate(cols):
                key = name if len(cols) == 1 else f"{name}.{col}"
                data[key] = values[:, j]
                units[key] = slot_units[j]
        if signals is None and self.transmit is not None and self.transmit.size == self.t.size:
            data["transmit"], units["transmit"] = self.transmit, FLAG
        frame = pd.DataFrame(data, index=pd.Index(self.t, name="t"))
        frame.attrs["units"] = units
        return frame

    def plot(self, path=None):
        """The usual figures of a run (pointing error with the 0.2° / 0.5° limits, joint angles
        against the reference, torques, estimate errors) as one matplotlib figure; saved as a PNG
        when ``path`` is given. Needs a run made with ``keep=True``."""
        from workbench.io.plots import run_figure

        return run_figure(self, path)


def make_result(parts, layout, kpis, log, wall, keep, dh, stages=()) -> Result:
    """The :class:`Result` of a run from its kept record parts."""
    if keep and parts:
        from scipy.spatial.transform import Rotation

        from workbench.models import kinematics as kin

        rows = np.concatenate([p["bus"] for p in parts])
        cat = {k: np.concatenate([p[k] for p in parts])
               for k in ("boresight", "pointing_error", "tx")}
        R = kin.total_transform(rows[:, B.Q:B.Q + 3], rows[:, B.VEH_RPY:B.VEH_RPY + 3], dh)
        cat["dish_quat"] = Rotation.from_matrix(R[..., :3, :3]).as_quat(scalar_first=True)
    else:
        rows = np.empty((0, layout.size))
        cat = {"boresight": np.empty((0, 3)), "pointing_error": np.empty(0),
               "dish_quat": np.empty((0, 4)), "tx": np.empty(0)}
    sig = {s.name: rows[:, s.slice] for s in layout.slots}
    return Result(t=rows[:, B.TIME], q=sig["q"], qd=sig["qd"], tau=sig["tau"], q_ref=sig["q_ref"],
                  vehicle_rpy=sig["vehicle_rpy"], dish_quat=cat["dish_quat"],
                  boresight=cat["boresight"],
                  line_of_sight=sig["line_of_sight"],
                  pointing_error=cat["pointing_error"],
                  signals=sig, kpis=kpis, log=log, wall_seconds=wall, transmit=cat["tx"],
                  columns={s.name: list(s.columns) for s in layout.slots},
                  units={s.name: s.units for s in layout.slots})
