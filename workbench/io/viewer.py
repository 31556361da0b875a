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
                                                         topic (angles of the standard topics in
                                                         degrees, ``_deg`` / ``_deg_s`` appended)
    /reference/limit_0_2deg, /reference/limit_0_5deg     constant lines of the pointing-error panel

Outlines come from :func:`workbench.io.log.scene.outlines` (the same geometry the MCAP carries), drawn
as line strips in each body's own entity so they move with the transforms. With several logs the 3D
view shows all of them, 2.5 m apart along world x (east), each labelled with its stem; every
time-series panel overlays one series per log. Any topic beyond the standard ones (sensors,
estimators, controllers …) gets a panel of its own, estimator topics first.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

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
# Radian-valued fields of the standard topics, shown in degrees (DESIGN: degrees at the edges).
_DEGREES = {"/joints": ("q_", "qd_"), "/joints/command": ("q_", "qd_"), "/vehicle": ("rpy_", "rate_")}
_RATE_PREFIXES = ("qd_", "rate_")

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


def _entity_name(topic: str, field: str) -> str:
    prefixes = _DEGREES.get(topic, ())
    if field.startswith(prefixes):
        return field + ("_deg_s" if field.startswith(_RATE_PREFIXES) else "_deg")
    return field


def _signal_path(root: str, topic: str, field: str) -> str:
    parts = [re.sub(r"[^A-Za-z0-9_-]", "_", p) for p in topic.strip("/").split("/") if p]
    return "/".join([root, "signals", *parts, re.sub(r"[^A-Za-z0-9_-]", "_", _entity_name(topic, field))])


def _send_signals(rec, rr, log, root: str, tag: str = "") -> dict[str, list[str]]:
    """Every numeric field of every signal topic as a Scalars column; returns the entity paths by
    topic. Series of topics beyond the standard ones are named ``<tag><field>`` here."""
    sent: dict[str, list[str]] = {}
    for topic in sorted(log.topics):
        if topic in _SCENE or topic.startswith("/geometry/"):
            continue
        fields = _signal_fields(log, topic)
        if not fields:
            continue
        time = _time(rr, log.topics[topic]["time_ns"])
        for field, values in fields.items():
            v = values.astype(np.float64)
            if field.startswith(_DEGREES.get(topic, ())):
                v = np.degrees(v)
            path = _signal_path(root, topic, field)
            rec.send_columns(path, indexes=[time], columns=rr.Scalars.columns(scalars=v), strict=True)
            sent.setdefault(topic, []).append(path)
            if topic not in _PLOTTED:
                rec.log(path, rr.SeriesLines(names=[tag + field]), static=True)
    return sent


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
        style(_signal_path(root, "/pointing", "error_deg"), f"{tag}pointing error", run if many else (255, 255, 255))
        for k, axis in enumerate(AXES):
            colour = _shade(run, k) if many else _AXIS_RGB[axis]
            style(_signal_path(root, "/joints", f"q_{axis}"), f"{tag}{axis} true", run if many else colour)
            style(_signal_path(root, "/joints/command", f"q_{axis}"), f"{tag}{axis} command",
                  _shade(run, 2) if many else _COMMAND_RGB, 1.0)
            style(_signal_path(root, "/joints", f"tau_{axis}"), f"{tag}{axis}", colour)
        for k, part in enumerate(("roll", "pitch", "yaw")):
            style(_signal_path(root, "/vehicle", f"rpy_{part}"), f"{tag}{part}",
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
def _series(name: str, paths, unit: str = "", axis_y=None):
    import rerun.blueprint as rrb

    return rrb.TimeSeriesView(name=f"{name} [{unit}]" if unit else name, origin="/", contents=list(paths),
                              plot_legend=rrb.PlotLegend(corner="LeftTop"), axis_y=axis_y)


_RF_LEVEL = ("cn0_dbhz",)
_RF_STATE = ("_locked", "/monitor_transmit")
"""Entity-name endings of the RF panels (a receiver's C/N0; a tracker's lock, the terminal's
transmit decision): any log with a C/N0 gets them on the first screen."""


def rf_panels(sent: dict[str, list[str]]) -> dict[str, list[str]]:
    """``{"level": paths, "state": paths}`` of the RF panels from the sent paths by topic; empty
    without a C/N0 series (a run without a beacon)."""
    paths = [p for ps in sent.values() for p in ps]
    level = [p for p in paths if p.endswith(_RF_LEVEL)]
    if not level:
        return {}
    return {"level": level, "state": [p for p in paths if p.endswith(_RF_STATE)]}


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


def blueprint(roots, extras, scene_roots=None, rf=None, tracking=(None, None)):
    """The layout: 3D view on the left, the time-series panels on the right.

    Parameters
    ----------
    roots : list of str
        Entity prefix of each log (``/run/<stem>``).
    extras : dict of str to list of str
        Entity paths of the topics beyond the standard ones, by topic (each topic gets a panel,
        estimator topics first).
    scene_roots : list of str, optional
        Logs with a frame tree (default all).
    rf : dict, optional
        :func:`rf_panels`: a row under the pointing error with the beacon's C/N0 and the lock and
        transmit states, so an RF-tracking run shows why it mutes on its first screen.
    tracking : tuple
        :func:`tracking_view`: the pointing panel's upper limit [deg] and the tracking phase
        [ns], selected on the time panel (``None``: not known).
    """
    import rerun.blueprint as rrb

    def paths(topic, fmt):
        return [_signal_path(r, topic, fmt) for r in roots]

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
    if rf:
        level = _series("RF: C/N0", rf["level"], "dB-Hz")
        rows.insert(1, rrb.Horizontal(level, _series("RF: lock, transmit", rf["state"], "0/1"))
                    if rf["state"] else level)
        shares.insert(1, 0.9)
    if extras:
        order = sorted(extras, key=lambda t: (not t.startswith("/estimator"), t))
        tabs = [_series(t, extras[t]) for t in order]
        rows.append(rrb.Tabs(*tabs, active_tab=0))
        shares.append(1.1)
    return rrb.Blueprint(
        rrb.Horizontal(view3d, rrb.Vertical(*rows, row_shares=shares), column_shares=[0.42, 0.58]),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, time_selection=None if span is None else
                      rrb.components.AbsoluteTimeRange(*span)),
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
    extras: dict[str, list[str]] = {}
    by_topic: dict[str, list[str]] = {}
    sent: set[str] = set()
    scene_roots = []
    for i, (log, root) in enumerate(zip(runs, roots, strict=True)):
        if "/tf" in log.topics:
            _send_scene(rec, rr, log, root, i, stems[i] if len(runs) > 1 else None)
            scene_roots.append(root)
        tag = f"{stems[i]} " if len(runs) > 1 else ""
        for topic, paths in _send_signals(rec, rr, log, root, tag).items():
            sent.update(paths)
            by_topic.setdefault(topic, []).extend(paths)
            if topic not in _PLOTTED:
                extras.setdefault(topic, []).extend(paths)
    _send_styles(rec, rr, roots, stems, sent)
    _send_limits(rec, rr, runs)
    # Active, not just default: a layout the user kept from an earlier view would hide new panels.
    rec.send_blueprint(blueprint(roots, extras, scene_roots, rf_panels(by_topic), tracking_view(runs)),
                       make_active=True, make_default=True)
    try:
        rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
    except Exception as exc:  # a viewer that died or never listened (the SDK raises on timeout)
        what = f"{save}: could not write the recording" if save else "view: the rerun viewer did not take the recording"
        raise WorkbenchError(f"{what} ({exc})") from exc
    finally:
        rec.disconnect()  # finishes the file (footer) or the connection now, not at interpreter exit
    return 0
