"""What a simulation run writes to its log: metadata records and the standard topics.

The runner streams each chunk through :func:`write_part`; the topic table is in
:mod:`workbench.log`. Every bus slot a component declares becomes its own topic, so adding a
component needs nothing here.
"""

from __future__ import annotations

from datetime import UTC
from pathlib import Path

import numpy as np

from workbench import AXES
from workbench.components import bus as B
from workbench.components.contract import FLAG


def package_versions() -> dict:
    """Versions of Python and of the packages that shape a run's numbers."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    versions = {"python": platform.python_version()}
    for pkg in ("satcom-workbench", "numpy", "numba", "scipy", "mujoco", "pydantic",
                "foxglove-sdk", "control", "filterpy"):
        try:
            versions[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    return versions


def run_metadata(scenario, stages=()) -> dict:
    """The ``scenario`` and ``run`` metadata records: enough to reproduce the run from its log;
    and ``ideal``, when a component of the run reads the truth in an ideal-sensor study mode
    (which one, and why)."""
    import json
    import subprocess
    from datetime import datetime

    versions = package_versions()
    run = {"seed": str(scenario.config.seed), "versions": json.dumps(versions),
           "start_time": datetime.now(UTC).isoformat(timespec="seconds")}
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=5)
        if rev.returncode == 0:
            run["git_revision"] = rev.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    out = {"scenario": {"name": scenario.name, "path": str(scenario.path or ""),
                        "toml": scenario.resolved_toml()}, "run": run}
    ideal = {st.where: st.model.ideal for st in stages if st.model.ideal}
    if ideal:
        out["ideal"] = ideal
    return out


# Standard topics: (topic, {field name in the log: bus slot}); see workbench.io.log for the table.
_TOPICS = (
    ("/joints", {"q": "q", "qd": "qd", "tau": "tau"}),
    ("/joints/command", {"q": "q_ref", "tau": "tau_cmd"}),
    ("/vehicle", {"rpy": "vehicle_rpy", "rate": "vehicle_omega", "alpha": "vehicle_alpha",
                  "accel": "vehicle_accel"}),
)


def _group_unit(layout, slot: str, prefix: str) -> str:
    """The unit of the columns ``<prefix>_*`` of a slot (an estimate's error has the estimate's)."""
    try:
        found = layout.get(slot)
    except KeyError:
        return ""
    return next((u for c, u in zip(found.columns, found.units, strict=True)
                 if c.startswith(prefix + "_")), "")


def write_part(recorder, part, layout, plant, frames_every):
    """Stream one chunk to the log: standard topics, every component slot, the frame tree."""
    rows = part["bus"]
    los = rows[:, B.LOS:B.LOS + 3]  # the true line of sight, per step (it moves)
    t_ns = np.round(rows[:, B.TIME] * 1e9).astype(np.int64)
    for topic, fields in _TOPICS:
        slots = {name: layout.get(slot) for name, slot in fields.items()}
        recorder.write_signals(topic, t_ns, {n: rows[:, s.slice] for n, s in slots.items()},
                               {n: s.columns for n, s in slots.items()},
                               {n: s.units for n, s in slots.items()})
    if plant.has_drive:  # the drives' motor currents (zero without [antenna.drive]: not written)
        recorder.write_signals("/joints/drive", t_ns,
                               {"current": rows[:, B.MOTOR_CURRENT:B.MOTOR_CURRENT + 3]},
                               {"current": list(AXES)}, {"current": "A"})
    if plant.has_transmission:  # the motor side, the shaft torque, the flank in contact
        recorder.write_signals("/joints/transmission", t_ns,
                               {name: rows[:, layout.get(name).slice]
                                for name in ("motor_q", "motor_qd", "shaft_torque", "contact")},
                               {name: list(AXES) for name in ("motor_q", "motor_qd",
                                                              "shaft_torque", "contact")},
                               {name: layout.get(name).units for name in ("motor_q", "motor_qd",
                                                                          "shaft_torque", "contact")})
    err = part["pointing_error"]
    recorder.write_signals("/pointing", t_ns,
                           {"error": err, "error_deg": np.degrees(err), "transmit": part["tx"],
                            "boresight": part["boresight"],
                            "los": los},
                           {"boresight": ["x", "y", "z"], "los": ["x", "y", "z"]},
                           {"error": "rad", "error_deg": "deg", "transmit": FLAG, "boresight": "1",
                            "los": "1"})
    for slot in layout.slots[len(B.TRUTH_SLOTS):]:  # every component's outputs, by slot name
        leaf = slot.name.split(".")[-1]
        recorder.write_signals("/" + slot.name.replace(".", "/"), t_ns,
                               {leaf: rows[:, slot.slice]}, {leaf: slot.columns}, {leaf: slot.units})
    errors = part.get("estimate_errors", {})
    for slot in sorted({name.rsplit(".", 1)[0] for name in errors}):  # "estimators.cf.angle"
        fields = {n.rsplit(".", 1)[1]: e for n, e in errors.items()
                  if n.rsplit(".", 1)[0] == slot}
        recorder.write_signals("/" + slot.replace(".", "/") + "/error", t_ns, fields,
                               {k: list(AXES) for k in fields},
                               {k: _group_unit(layout, slot, k) for k in fields})
    sel = slice(None, None, frames_every)
    recorder.write_frames(t_ns[sel], rows[sel, B.Q:B.Q + 3], rows[sel, B.VEH_RPY:B.VEH_RPY + 3],
                          plant.dh, line_of_sight=los[sel])
