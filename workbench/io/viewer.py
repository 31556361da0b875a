"""``workbench view``: one or more run logs as one rerun recording with a ready layout.

Each log is read with :func:`workbench.io.log.read_log` and sent to rerun under its own prefix
``/run/<log stem>``; a blueprint (the layout) travels with the recording. Times are simulated
seconds on the ``sim_time`` timeline (a duration timeline, so the viewer shows seconds, not dates).

Entity tree (per log; ``<root>`` is ``/run/<log stem>``)::

    <root>/world                                         static offset: runs side by side
    <root>/world/vehicle                                 Transform3D per /tf tick, outline
    <root>/world/vehicle/azimuth                         (the DH chain, as in the MCAP /tf)
    <root>/world/vehicle/azimuth/cross_level
    <root>/world/vehicle/azimuth/cross_level/elevation
    <root>/world/vehicle/azimuth/cross_level/elevation/dish   static (/tf_static); rim + boresight
    <root>/world/line_of_sight                           Transform3D per tick; line to the satellite
    <root>/signals/<topic>/<field>                       Scalars: every numeric field of every signal
                                                         topic (a field the log declares in rad,
                                                         rad/s … in degrees, ``_deg`` / ``_deg_s``
                                                         appended)
    <root>/decisions/<NN>_<field>                        Scalars: every 0/1 field as a lane of the
                                                         decisions panel (NN: its lane, top down)
    /reference/limit_0_2deg, /reference/limit_0_5deg     constant lines of the pointing-error panel

Outlines come from :func:`workbench.io.log.scene.outlines` (the same geometry the MCAP carries), drawn
as line strips in each body's own entity so they move with the transforms. With several logs the 3D
view shows all of them, 2.5 m apart along world x (east), each labelled with its stem; every
time-series panel overlays one series per log. Any topic beyond the standard ones (sensors,
estimators, controllers …) gets a tab of its own, estimator topics first, one panel per unit.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from workbench import AXES
from workbench.errors import WorkbenchError

APP_ID = "satcom-workbench"
TIMELINE = "sim_time"
LIMITS_DEG = (0.2, 0.5)
"""Reference lines of the pointing-error panel [deg]."""
FLUSH_TIMEOUT_S = 120.0
"""How long to wait for the file or the viewer to take the whole recording."""
RUN_SPACING_M = 2.5
"""Distance between runs in the 3D view (world x): a run's whole outline fits in about 2 m."""

_PLOTTED = ("/joints", "/joints/command", "/vehicle", "/pointing")
"""Signal topics with panels of their own; any other signal topic gets a generic panel."""
_SCENE = ("/tf", "/tf_static")
_STANDARD = _PLOTTED + _SCENE
_DEG = 180.0 / np.pi
_SHOWN_AS = {"rad": ("deg", _DEG, "_deg"), "rad/s": ("deg/s", _DEG, "_deg_s"),
             "rad/s²": ("deg/s²", _DEG, "_deg_s2"), "rad²": ("deg²", _DEG ** 2, "_deg2"),
             "rad·s": ("deg·s", _DEG, "_deg_x_s")}
"""Radian units, drawn in degrees (DESIGN: degrees at the edges): (unit shown, factor, the suffix
of the entity name)."""
_LEGACY_UNITS = {"/joints": {"q_": "rad", "qd_": "rad/s", "tau_": "N·m"},
                 "/joints/command": {"q_": "rad", "qd_": "rad/s"},
                 "/vehicle": {"rpy_": "rad", "rate_": "rad/s"}, "/pointing": {"error_deg": "deg"}}
"""Units of the standard topics in a log that does not carry its units (written before they were
logged, or by hand)."""

_AXIS_RGB = {"azimuth": (255, 153, 26), "cross_level": (77, 153, 255), "elevation": (220, 100, 230)}
_RPY_RGB = {"roll": (255, 90, 90), "pitch": (90, 220, 120), "yaw": (120, 170, 255)}
_RUN_RGB = ((255, 153, 26), (77, 200, 255), (230, 90, 200), (120, 230, 90), (250, 230, 80), (180, 130, 255))
_COMMAND_RGB = (170, 170, 170)
_LIMIT_RGB = {0.2: (240, 200, 40), 0.5: (240, 70, 60)}


# --------------------------------------------------------------------------------------------- input
def _load(path):
    """Read a log; a file that is not one of ours is a one-line error naming it."""
    from workbench.io.log import read_log

    log = read_log(path)
    if not any(t in log.topics for t in _STANDARD):
        has = ", ".join(sorted(log.topics)) or "no decodable topics"
        raise WorkbenchError(f"{path}: not a workbench run log (no /tf, /joints or /pointing topic; has {has})")
    return log


def _roots(paths) -> list[str]:
    """``/run/<stem>`` per log; stems made entity-safe and unique (two logs may share a name)."""
    roots: list[str] = []
    for p in paths:
        stem = re.sub(r"[^A-Za-z0-9_-]", "_", Path(p).stem) or "log"
        name, i = stem, 2
        while f"/run/{name}" in roots:
            name, i = f"{stem}_{i}", i + 1
        roots.append(f"/run/{name}")
    return roots


def _dh(log):
    """The run's DH parameters, rebuilt from the scenario the log carries (default if unusable)."""
    import tomllib

    text = log.metadata.get("scenario", {}).get("toml")
    if not text:
        return None
    try:
        from workbench.models.antenna import build_plant
        from workbench.scenario import scenario_from_dict

        return build_plant(scenario_from_dict(tomllib.loads(text)).config).dh
    except Exception:  # noqa: BLE001 - an older or foreign scenario: the default outline is still a fair picture
        return None


# --------------------------------------------------------------------------------------------- 3D scene
def _frame_paths(world: str) -> dict[str, str]:
    """Entity path of each frame: the MCAP frame tree as an entity hierarchy under ``world``."""
    from workbench.io.log import scene

    paths, parent = {}, world
    for name in ("vehicle",) + scene.DH_FRAMES + ("dish",):
        parent = paths[name] = f"{parent}/{name}"
    paths[scene.LOS_FRAME] = f"{world}/{scene.LOS_FRAME}"
    return paths


def _strips(points, colours, gap=0.025):
    """Split a sampled outline into line strips: the scene samples each part every 1-2 cm (fit for a
    point cloud), so a jump longer than ``gap`` or a change of colour starts a new strip."""
    jump = np.linalg.norm(np.diff(points, axis=0), axis=1) > gap
    jump |= np.any(np.diff(colours, axis=0) != 0, axis=1)
    cuts = np.flatnonzero(jump) + 1
    strips, rgb = [], []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(points)], strict=True):
        s = points[a:b]
        if len(s) < 2:
            continue
        if len(s) > 3 and 0 < np.linalg.norm(s[-1] - s[0]) <= gap:  # a circle sampled without its end
            s = np.vstack([s, s[:1]])
        strips.append(s)
        rgb.append(np.round(np.asarray(colours[a]) * 255).astype(np.uint8))
    return strips, rgb


def _send_scene(rec, rr, log, root: str, index: int, label: str | None) -> None:
    from workbench.io.log import scene

    world = f"{root}/world"
    paths = _frame_paths(world)
    rec.log(world, rr.Transform3D(translation=[RUN_SPACING_M * index, 0.0, 0.0]), static=True)
    shapes = scene.outlines(_dh(log))
    for frame, (pts, col) in shapes.items():
        strips, rgb = _strips(pts, col)
        rec.log(paths[frame], rr.LineStrips3D(strips, colors=rgb, radii=0.008), static=True)
    los_tip = shapes[scene.LOS_FRAME][0][-1]
    rec.log(f"{paths[scene.LOS_FRAME]}/satellite",
            rr.Points3D([los_tip], radii=0.03, colors=[(60, 230, 80)], labels=[label or "to satellite"]),
            static=True)
    static = log.topics.get("/tf_static", {})
    tf = log.topics.get("/tf", {})
    for child, path in paths.items():
        for data, is_static in ((static, True), (tf, False)):
            tr, q = data.get(f"{child}.translation"), data.get(f"{child}.rotation")
            if tr is None or q is None or not len(tr):
                continue
            xyzw = np.asarray(q)[:, [1, 2, 3, 0]]  # the log is scalar-first, rerun wants x y z w
            if is_static:
                rec.log(path, rr.Transform3D(translation=tr[-1], quaternion=xyzw[-1]), static=True)
            else:
                rec.send_columns(path, indexes=[_time(rr, data["time_ns"])],
                                 columns=rr.Transform3D.columns(translation=tr, quaternion=xyzw), strict=True)


# --------------------------------------------------------------------------------------------- signals
def _time(rr, time_ns):
    return rr.TimeColumn(TIMELINE, duration=np.asarray(time_ns, dtype=np.int64).astype("timedelta64[ns]"))


def _signal_fields(log, topic: str) -> dict[str, np.ndarray]:
    """Plottable fields of a topic: numeric, one value per message (flat signals and scalar leaves)."""
    data = log.topics[topic]
    n = data["time_ns"].size
    return {k: v for k, v in data.items()
            if k != "time_ns" and isinstance(v, np.ndarray) and v.ndim == 1 and v.size == n
            and v.dtype.kind in "fiu" and n > 0}


def field_unit(log, topic: str, name: str) -> str:
    """The unit a log declares for a field (``""``: none declared)."""
    declared = getattr(log, "units", {}).get(topic)
    if declared is not None:
        return declared.get(name, "")
    return _legacy_unit(topic, name)


def _legacy_unit(topic: str, name: str) -> str:
    """A standard topic's unit for a field, by its prefix (:data:`_LEGACY_UNITS`)."""
    return next((u for prefix, u in _LEGACY_UNITS.get(topic, {}).items() if name.startswith(prefix)), "")


def shown(unit: str) -> tuple[str, float, str]:
    """How a unit is drawn: (unit shown, factor, entity-name suffix)."""
    return _SHOWN_AS.get(unit, (unit, 1.0, ""))


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)


def _signal_path(root: str, topic: str, field: str, unit: str = "") -> str:
    """The entity of a field: ``<root>/signals/<topic>/<field><suffix>``, the suffix naming the
    unit it is drawn in where that is not the logged one (``q_azimuth_deg``)."""
    parts = [_safe(p) for p in topic.strip("/").split("/") if p]
    return "/".join([root, "signals", *parts, _safe(field + shown(unit)[2])])


def _standard_path(root: str, topic: str, field: str) -> str:
    """The entity of a standard topic's field, whose unit the layout knows."""
    return _signal_path(root, topic, field, _legacy_unit(topic, field))


class Sent:
    """What :func:`_send_signals` sent: entity paths by topic, the unit each is drawn in, the
    components' flags (unit ``0/1``: the terminal's decisions) and, from :func:`_send_lanes`,
    their lanes, top lane first."""

    def __init__(self):
        self.by_topic: dict[str, list[str]] = {}
        self.unit: dict[str, str] = {}
        self.flags: list[tuple] = []  # (root, topic, field, legend name, time, values)
        self.lanes: list[str] = []  # the lane entities, top lane first


def _send_signals(rec, rr, log, root: str, tag: str, sent: Sent) -> None:
    """Every numeric field of every signal topic as a Scalars column, radians in degrees; every
    flag also as a lane of the decisions panel. Series of topics beyond the standard ones are
    named ``<tag><field>`` here."""
    from workbench.components import FLAG

    for topic in sorted(log.topics):
        if topic in _SCENE or topic.startswith("/geometry/"):
            continue
        fields = _signal_fields(log, topic)
        if not fields:
            continue
        time = _time(rr, log.topics[topic]["time_ns"])
        for field, values in fields.items():
            unit = field_unit(log, topic, field)
            label, factor, suffix = shown(unit)
            if suffix and field + suffix in fields:  # logged in degrees too (/pointing error_deg)
                continue
            path = _signal_path(root, topic, field, unit)
            rec.send_columns(path, indexes=[time], columns=rr.Scalars.columns(
                scalars=values.astype(np.float64) * factor), strict=True)
            sent.by_topic.setdefault(topic, []).append(path)
            sent.unit[path] = label
            if topic not in _PLOTTED:
                rec.log(path, rr.SeriesLines(names=[tag + field]), static=True)
            if unit == FLAG and topic not in _PLOTTED:  # the components' decisions (the standard
                # /pointing's transmit is the monitor's, repeated)
                sent.flags.append((root, topic, field, f"{tag}{field} ({topic})", time, values))


def _lane_rank(field: str) -> int:
    """The order of the decisions panel, top down: transmit, acquisition, a cable unwind, lock,
    aiding, health, validity, the rest."""
    return next((i for i, key in enumerate(_LANE_ORDER) if key in field), len(_LANE_ORDER))


_LANE_ORDER = ("transmit", "acquired", "unwind", "locked", "aided", "health", "valid")


def _send_lanes(rec, rr, sent: Sent) -> None:
    """The flags as the lanes of the decisions panel, the most telling on top; entities and
    legend names are numbered from the top lane down (the legend sorts by entity path)."""
    order = sorted(range(len(sent.flags)), key=lambda k: (_lane_rank(sent.flags[k][2]), k))
    for rank, k in enumerate(order):
        root, topic, field, name, time, values = sent.flags[k]
        where = f"{root}/decisions/{rank + 1:02d}_{_safe(field)}"  # unique by its number
        lane = len(order) - 1 - rank
        rec.send_columns(where, indexes=[time], columns=rr.Scalars.columns(
            scalars=lane + LANE_HEIGHT * (np.asarray(values, dtype=np.float64) > 0.5)), strict=True)
        rec.log(where, rr.SeriesLines(names=[f"{rank + 1} {name}"], widths=[2.0],
                                      colors=[_RUN_RGB[rank % len(_RUN_RGB)]]), static=True)
        sent.lanes.append(where)


LANE_HEIGHT = 0.7
"""The decisions panel draws flag k as a lane from k (0) to k + LANE_HEIGHT (1)."""


def _style(rec, rr, path: str, name: str, rgb, width: float = 1.5, sent=None) -> None:
    if sent is None or path in sent:  # no style-only entities for fields a log does not have
        rec.log(path, rr.SeriesLines(colors=[rgb], names=[name], widths=[width]), static=True)


def _shade(rgb, k: int):
    """The k-th shade of a run's colour: the axes of one run stay one hue, told apart by lightness."""
    f = (1.0, 0.7, 0.45)[k % 3]
    return tuple(int(c * f) for c in rgb)


def _send_styles(rec, rr, roots, stems, sent: set[str]) -> None:
    """Series names and colours: by axis for one log; by log (shaded per axis) for several."""
    many = len(roots) > 1

    def style(*args, **kw):
        _style(rec, rr, *args, **kw, sent=sent)

    for i, (root, stem) in enumerate(zip(roots, stems, strict=True)):
        tag = f"{stem} " if many else ""
        run = _RUN_RGB[i % len(_RUN_RGB)]
        style(_standard_path(root, "/pointing", "error_deg"), f"{tag}pointing error", run if many else (255, 255, 255))
        for k, axis in enumerate(AXES):
            colour = _shade(run, k) if many else _AXIS_RGB[axis]
            style(_standard_path(root, "/joints", f"q_{axis}"), f"{tag}{axis} true", run if many else colour)
            style(_standard_path(root, "/joints/command", f"q_{axis}"), f"{tag}{axis} command",
                  _shade(run, 2) if many else _COMMAND_RGB, 1.0)
            style(_standard_path(root, "/joints", f"tau_{axis}"), f"{tag}{axis}", colour)
        for k, part in enumerate(("roll", "pitch", "yaw")):
            style(_standard_path(root, "/vehicle", f"rpy_{part}"), f"{tag}{part}",
                  _shade(run, k) if many else _RPY_RGB[part])


def _limit_path(limit: float) -> str:
    return f"/reference/limit_{str(limit).replace('.', '_')}deg"


def _send_limits(rec, rr, logs) -> None:
    """Constant pointing-error limits over the span of all logs (two samples draw the line)."""
    times = [log.topics[t]["time_ns"] for log in logs for t in log.topics if log.topics[t]["time_ns"].size]
    if not times:
        return
    span = np.array([min(t[0] for t in times), max(t[-1] for t in times)], dtype=np.int64)
    for limit in LIMITS_DEG:
        path = _limit_path(limit)
        _style(rec, rr, path, f"{limit}°", _LIMIT_RGB.get(limit, (200, 200, 200)), 1.0)
        rec.send_columns(path, indexes=[_time(rr, span)], columns=rr.Scalars.columns(scalars=[limit, limit]),
                         strict=True)


# --------------------------------------------------------------------------------------------- layout
def _series(name: str, paths, unit: str = "", axis_y=None, legend: Any = "LeftTop"):
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(name=f"{name} [{unit}]" if unit else name, origin="/", contents=list(paths),
                              plot_legend=rrb.PlotLegend(corner=legend), axis_y=axis_y)


_RF_LEVEL = ("cn0_dbhz",)
"""Entity-name ending of the RF level panel (a receiver's C/N0): any log with one gets it on
the first screen."""


def rf_panels(sent: Sent) -> list[str]:
    """Entity paths of the C/N0 panel (empty: a run without a beacon)."""
    return [p for ps in sent.by_topic.values() for p in ps if p.endswith(_RF_LEVEL)]


def component_panels(sent: Sent) -> dict[str, dict[str, list[str]]]:
    """The panels of the topics beyond the standard ones: per topic (estimator topics first),
    its series grouped by the unit they are drawn in, so no panel mixes degrees with rates or
    torques; the flags are left to the decisions panel."""
    from workbench.components import FLAG

    out: dict[str, dict[str, list[str]]] = {}
    for topic in sorted(sent.by_topic, key=lambda t: (not t.startswith("/estimator"), t)):
        if topic in _PLOTTED:
            continue
        groups: dict[str, list[str]] = {}
        for path in sent.by_topic[topic]:
            if sent.unit.get(path) != FLAG:
                groups.setdefault(sent.unit.get(path, ""), []).append(path)
        if groups:
            out[topic] = groups
    return out


def tracking_view(logs) -> tuple[float | None, tuple[int, int] | None]:
    """``(top, span)``: the pointing panel's upper limit [deg] — the tracking phase's largest
    error with a margin, and at least the 0.5° mute limit doubled, so the limits and an error of
    hundredths of a degree stay readable while the acquisition slew runs off the top — and the
    tracking phase ``(start, end)`` [ns] from the first log's acquisition time to the last
    sample, from the logs' KPIs; ``None`` where no log acquired (the panel scales itself)."""
    tops, starts = [], []
    for log in logs:
        kpis = log.metadata.get("kpis", {})
        try:
            acquired = float(kpis["acquisition_time_s"])
            worst = float(kpis["pointing_error_max_deg"])
        except (KeyError, TypeError, ValueError):  # never acquired ("None"), or no KPIs
            continue
        if np.isfinite(acquired) and np.isfinite(worst):
            tops.append(max(2 * max(LIMITS_DEG), 1.25 * worst))
            starts.append(acquired)
    if not tops:
        return None, None
    end = max(int(log.topics[t]["time_ns"][-1]) for log in logs for t in log.topics
              if log.topics[t]["time_ns"].size)
    return max(tops), (int(round(min(starts) * 1e9)), end)


def blueprint(roots, sent: Sent | None = None, scene_roots=None, tracking=(None, None)):
    """The layout: 3D view on the left, the time-series panels on the right.

    Parameters
    ----------
    roots : list of str
        Entity prefix of each log (``/run/<stem>``).
    sent : Sent, optional
        What was sent: the topics beyond the standard ones get a tab each (estimator topics
        first), one panel per unit; the flags (transmit, lock, acquired, health, valid) a
        decisions panel under the pointing error, one lane each; a receiver's C/N0 a panel of
        its own, so an RF-tracking run shows why it mutes on its first screen.
    scene_roots : list of str, optional
        Logs with a frame tree (default all).
    tracking : tuple
        :func:`tracking_view`: the pointing panel's upper limit [deg] and the tracking phase
        [ns], selected on the time panel and played in a loop (``None``: not known).
    """
    import rerun.blueprint as rrb

    sent = sent or Sent()

    def paths(topic, fmt):
        return [_standard_path(r, topic, fmt) for r in roots]

    scene_roots = roots if scene_roots is None else scene_roots
    view3d = rrb.Spatial3DView(
        name="antenna (world ENU)", origin="/", contents=[f"+ {r}/world/**" for r in scene_roots],
        # From the east-north-east, a little above the dish: the antenna fills the view and the line
        # of sight (south, up) crosses it, so all three axes and the dish are seen from the side.
        eye_controls=rrb.EyeControls3D(position=(-2.3, 1.5, 1.7), look_target=(0.1, -0.2, 0.45), eye_up=(0, 0, 1)),
        line_grid=rrb.LineGrid3D(visible=True, spacing=0.5))
    top, span = tracking
    pointing = _series("pointing error" + (" (tracking phase; the acquisition slew runs off the top)"
                                           if top is not None else ""),
                       paths("/pointing", "error_deg") + [_limit_path(x) for x in LIMITS_DEG], "deg",
                       axis_y=rrb.ScalarAxis(range=(0.0, top)) if top is not None else None)
    joints = rrb.Horizontal(*[_series(f"{axis} angle", paths("/joints", f"q_{axis}")
                                      + paths("/joints/command", f"q_{axis}"), "deg") for axis in AXES])
    torque = _series("torque", [p for axis in AXES for p in paths("/joints", f"tau_{axis}")], "N·m")
    attitude = _series("vehicle attitude", [p for part in ("roll", "pitch", "yaw")
                                            for p in paths("/vehicle", f"rpy_{part}")], "deg")
    rows = [pointing, joints, rrb.Horizontal(torque, attitude)]
    shares = [1.2, 1.0, 1.0]
    level = rf_panels(sent)
    if sent.lanes:
        rows.insert(1, _series("terminal decisions (one lane per flag: low 0, high 1)",
                               sent.lanes, "", axis_y=rrb.ScalarAxis(
                                   range=(-0.15, len(sent.lanes) - 1 + LANE_HEIGHT + 0.15)),
                               legend="RightTop"))
        shares.insert(1, 0.45 + 0.12 * len(sent.lanes))
    if level:
        rows.insert(1, _series("RF: C/N0", level, "dB-Hz"))
        shares.insert(1, 0.8)
    extras = component_panels(sent)
    if extras:
        tabs = []
        for topic, groups in extras.items():
            panels = [_series(topic, ps, unit) for unit, ps in groups.items()]
            tabs.append(panels[0] if len(panels) == 1 else rrb.Horizontal(*panels, name=topic))
        rows.append(rrb.Tabs(*tabs, active_tab=0))
        shares.append(1.1)
    return rrb.Blueprint(
        rrb.Horizontal(view3d, rrb.Vertical(*rows, row_shares=shares), column_shares=[0.42, 0.58]),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, loop_mode=None if span is None else "selection",
                      time_selection=None if span is None else rrb.components.AbsoluteTimeRange(*span)),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
    )


# --------------------------------------------------------------------------------------------- entry
def _viewer_executable() -> str | None:
    """The ``rerun`` next to this interpreter (a venv's bin is often not on PATH)."""
    local = Path(sys.executable).with_name("rerun")
    return str(local) if local.exists() else None


def main(logs: list[str], save: str | None = None, spawn: bool = True) -> int:
    """Body of ``workbench view LOG.mcap [LOG2.mcap …] [--save FILE.rrd]``.

    Parameters
    ----------
    logs : list of str
        MCAP logs of runs (one series per log in every panel).
    save : str, optional
        Write the recording (with its layout) to this ``.rrd`` file instead of opening a viewer.
    spawn : bool
        Open the rerun viewer when not saving. With neither, the recording is built and dropped
        (the logs are still checked).

    Returns
    -------
    int
        Exit status (0).

    Raises
    ------
    WorkbenchError
        A log is missing, not MCAP, or not a run log; the save folder does not exist; there is no
        display for the viewer, or the viewer did not take the recording within ``FLUSH_TIMEOUT_S``.
    """
    import rerun as rr

    if not logs:
        raise WorkbenchError("view: no log given")
    runs = [_load(p) for p in logs]  # all read (and checked) before anything is written or opened
    if save is not None and not Path(save).parent.is_dir():
        raise WorkbenchError(f"{save}: folder {Path(save).parent} does not exist")
    roots = _roots(logs)
    stems = [r.rsplit("/", 1)[-1] for r in roots]

    viewer = save is None and spawn
    if viewer and sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                           or os.environ.get("WAYLAND_DISPLAY")):
        # The viewer would die at once and the SDK wait for it: say so instead of hanging.
        raise WorkbenchError("view: no display to open the rerun viewer on (DISPLAY is not set); "
                             "use --save FILE.rrd and open it elsewhere")
    rec = rr.RecordingStream(APP_ID)
    if save is not None:
        rec.save(save)
    elif viewer:
        rr.spawn(recording=rec, executable_path=_viewer_executable())
    rec.send_recording_name(" vs ".join(stems))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)  # world is ENU: z up
    sent = Sent()
    scene_roots = []
    for i, (log, root) in enumerate(zip(runs, roots, strict=True)):
        if "/tf" in log.topics:
            _send_scene(rec, rr, log, root, i, stems[i] if len(runs) > 1 else None)
            scene_roots.append(root)
        _send_signals(rec, rr, log, root, f"{stems[i]} " if len(runs) > 1 else "", sent)
    _send_styles(rec, rr, roots, stems, set(sent.unit))
    _send_lanes(rec, rr, sent)
    _send_limits(rec, rr, runs)
    # Active, not just default: a layout the user kept from an earlier view would hide new panels.
    rec.send_blueprint(blueprint(roots, sent, scene_roots, tracking_view(runs)),
                       make_active=True, make_default=True)
    try:
        rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
    except Exception as exc:  # a viewer that died or never listened (the SDK raises on timeout)
        what = f"{save}: could not write the recording" if save else "view: the rerun viewer did not take the recording"
        raise WorkbenchError(f"{what} ({exc})") from exc
    finally:
        rec.disconnect()  # finishes the file (footer) or the connection now, not at interpreter exit
    if viewer:
        _start_at_tracking(rr, tracking_view(runs)[1])
    return 0


VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
"""Where :func:`rerun.spawn` puts the viewer (its default port)."""


def _start_at_tracking(rr, span) -> None:
    """Move the spawned viewer's time cursor to the start of tracking and play (a blueprint cannot
    place the cursor): the 3D view then opens on a dish that points at the satellite, not on the
    start of the acquisition slew. Best effort: an older or busy viewer keeps its cursor."""
    if span is None:
        return
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the client API is marked experimental
            rr.Viewer.connect(VIEWER_URL).set_time(TIMELINE, duration=span[0] * 1e-9, play_state="playing")
    except Exception:  # noqa: BLE001 - the recording is shown either way; only the cursor stays at 0
        pass
