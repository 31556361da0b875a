"""``workbench view``: the rerun recording (entities, values, layout) and what the viewer shows, headless."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

rr_chunk = pytest.importorskip("rerun.chunk")

from workbench import AXES  # noqa: E402
from workbench.errors import WorkbenchError  # noqa: E402
from workbench.io.log import Recorder, read_log, scene  # noqa: E402
from workbench.io.viewer import APP_ID, TIMELINE, main  # noqa: E402
from workbench.scenario import load_scenario  # noqa: E402
from workbench.sim import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "ship_tracking.toml"
README_SHOT = ROOT / "docs" / "images" / "closed-loop.png"
FRAMES = {"vehicle": "world/vehicle", "azimuth": "world/vehicle/azimuth",
          "cross_level": "world/vehicle/azimuth/cross_level",
          "elevation": "world/vehicle/azimuth/cross_level/elevation", "line_of_sight": "world/line_of_sight"}
DISH = "world/vehicle/azimuth/cross_level/elevation/dish"
ORANGE, GREEN = (255, 153, 26), (51, 230, 76)  # scene colours of the azimuth turntable and the line of sight
DECISIONS = "terminal decisions (one lane per flag: low 0, high 1)"


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("view") / "run.mcap"
    simulate(load_scenario(SCENARIO, ["duration_s=3"]), path)
    return path


@pytest.fixture(scope="module")
def rrd(run_log):
    out = run_log.with_name("run.rrd")
    assert main([str(run_log)], save=str(out), spawn=False) == 0
    return out


def _estimator_log(path, like):
    """A log shaped like ``like`` plus topics no panel knows about (an estimator, a sensor)."""
    src = read_log(like)
    t = src.topics["/joints"]["time_ns"]
    err = 1e-3 * np.sin(np.outer(t * 1e-9, [1.0, 2.0, 3.0]))
    with Recorder(path, {"scenario": src.metadata["scenario"]}) as rec:
        rec.write_static_geometry()
        rec.write_frames(t, src.array("/joints", "q"), src.array("/vehicle", "rpy"),
                         line_of_sight=np.broadcast_to(src.array("/pointing", "los")[0], (t.size, 3)))
        rec.write_signals("/joints", t, {"q": src.array("/joints", "q") + err, "tau": src.array("/joints", "tau")},
                          {"q": list(AXES), "tau": list(AXES)})
        rec.write_signals("/pointing", t, {"error_deg": src.topics["/pointing"]["error_deg"] * 0.5})
        rec.write_signals("/estimator/attitude", t, {"error": err}, {"error": ["roll", "pitch", "yaw"]})
        rec.write_signals("/sensors/gyro", t, {"rate": np.cos(err)}, {"rate": ["x", "y", "z"]})
    return path


# --------------------------------------------------------------------------------------------- reading an .rrd
def _columns(path):
    """(temporal, static): entity -> component -> stacked rows (time-sorted, ``sim_time`` in int ns)."""
    temporal: dict[str, dict[str, list]] = {}
    static: dict[str, dict] = {}
    for chunk in rr_chunk.RrdReader(str(path)).store().stream():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if not n.startswith("rerun.controls")]
        if chunk.is_static:
            static.setdefault(chunk.entity_path, {}).update({n: batch.column(n).to_pylist()[-1] for n in names})
            continue
        cols = temporal.setdefault(chunk.entity_path, {})
        for n in names:
            col = batch.column(n)
            value = col.to_numpy().astype("timedelta64[ns]").astype(np.int64) if n == TIMELINE else col.to_pylist()
            cols.setdefault(n, []).extend(list(value))
    out = {}
    for entity, cols in temporal.items():
        order = np.argsort(cols[TIMELINE], kind="stable")
        out[entity] = {n: [v[i] for i in order] for n, v in cols.items()}
    return out, static


def _scalars(cols):
    return np.array(cols[TIMELINE], dtype=np.int64), np.array([row[0] for row in cols["Scalars:scalars"]])


def _panels(path) -> dict[str, list[str]]:
    """View name -> its contents query, from the blueprint stored in the file."""
    reader = rr_chunk.RrdReader(str(path))
    names, queries = {}, {}
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names[chunk.entity_path] = batch.column("ViewBlueprint:display_name").to_pylist()[-1][0]
        if "ViewContents:query" in batch.schema.names:
            queries[chunk.entity_path.rsplit("/", 1)[0]] = batch.column("ViewContents:query").to_pylist()[-1]
    return {name: queries.get(view, []) for view, name in names.items()}


@pytest.fixture(scope="module")
def recording(rrd):
    return _columns(rrd)


# --------------------------------------------------------------------------------------------- the recording
def test_recording_has_the_frame_tree_outlines_and_signals(rrd, recording):
    temporal, static = recording
    entries = rr_chunk.RrdReader(str(rrd)).recordings()
    assert [e.application_id for e in entries] == [APP_ID]
    root = "/run/run"
    for path in FRAMES.values():
        assert f"{root}/{path}" in temporal, path
        assert "Transform3D:quaternion" in temporal[f"{root}/{path}"]
    assert "Transform3D:quaternion" in static[f"{root}/{DISH}"]  # /tf_static: elevation -> dish
    for body in scene.BODY_FRAMES + (scene.LOS_FRAME,):
        path = f"{root}/{DISH}" if body == "dish" else f"{root}/{FRAMES[body]}"
        assert len(static[path]["LineStrips3D:strips"]) >= 1, body
    for name in ("pointing/error_deg", "joints/q_azimuth_deg", "joints/command/q_elevation_deg",
                 "joints/tau_cross_level", "vehicle/rpy_roll_deg", "vehicle/rate_z_deg_s"):
        assert f"{root}/signals/{name}" in temporal, name
    assert static["/"]["ViewCoordinates:xyz"] is not None
    assert {"/reference/limit_0_2deg", "/reference/limit_0_5deg"} <= set(temporal)


def test_pointing_error_and_joint_angles_equal_the_log(run_log, recording):
    temporal, _ = recording
    log = read_log(run_log)
    t, err = _scalars(temporal["/run/run/signals/pointing/error_deg"])
    np.testing.assert_array_equal(t, log.topics["/pointing"]["time_ns"])  # sim_time is the log time, exactly
    np.testing.assert_array_equal(err, log.topics["/pointing"]["error_deg"])
    for axis in AXES:
        _, q = _scalars(temporal[f"/run/run/signals/joints/q_{axis}_deg"])
        np.testing.assert_allclose(q, np.degrees(log.topics["/joints"][f"q_{axis}"]), rtol=1e-15)
    _, limit = _scalars(temporal["/reference/limit_0_5deg"])
    assert limit.tolist() == [0.5, 0.5]


def test_transforms_equal_the_logged_frame_tree(run_log, recording):
    temporal, _ = recording
    tf = read_log(run_log).topics["/tf"]
    k = 123
    for child, path in FRAMES.items():
        cols = temporal[f"/run/run/{path}"]
        assert cols[TIMELINE][k] == tf["time_ns"][k]
        w, x, y, z = tf[f"{child}.rotation"][k]
        np.testing.assert_allclose(cols["Transform3D:quaternion"][k][0], [x, y, z, w], atol=1e-7)  # float32
        np.testing.assert_allclose(cols["Transform3D:translation"][k][0], tf[f"{child}.translation"][k], atol=1e-7)


def test_outlines_are_the_scene_geometry(recording):
    _, static = recording
    strips = static[f"/run/run/{FRAMES['azimuth']}"]["LineStrips3D:strips"]
    drawn = np.unique(np.round(np.concatenate([np.asarray(s) for s in strips]), 5), axis=0)
    pts, _ = scene.outlines()["azimuth"]  # ship_tracking uses the default DH parameters
    expected = np.unique(np.round(pts.astype(np.float32), 5), axis=0)
    np.testing.assert_allclose(drawn, expected, atol=2e-5)


def test_layout_has_the_panels(rrd):
    panels = _panels(rrd)
    assert {"antenna (world ENU)", "pointing error [deg]", "torque [N·m]", "vehicle attitude [deg]"} <= set(panels)
    assert all(f"{axis} angle [deg]" in panels for axis in AXES)
    assert "/reference/limit_0_2deg" in panels["pointing error [deg]"]
    assert set(panels["azimuth angle [deg]"]) == {"/run/run/signals/joints/q_azimuth_deg",
                                                  "/run/run/signals/joints/command/q_azimuth_deg"}
    # every further topic of the run (sensors, estimator, tracker, controller) gets its own panel
    extra = {name.split(" [")[0] for name in panels if name.startswith("/")}
    assert {"/sensors/gyro", "/estimator", "/tracker", "/controller"} <= extra
    assert "/sensors/gyro [deg/s]" in panels and "/controller [N·m]" in panels  # named by their unit


def test_two_logs_overlay_and_extra_topics_get_panels(run_log, tmp_path):
    other = _estimator_log(tmp_path / "kalman.mcap", run_log)
    same_stem = tmp_path / "b" / "run.mcap"
    same_stem.parent.mkdir()
    shutil.copy(run_log, same_stem)
    out = tmp_path / "three.rrd"
    assert main([str(run_log), str(other), str(same_stem)], save=str(out), spawn=False) == 0
    temporal, static = _columns(out)
    for root in ("/run/run", "/run/kalman", "/run/run_2"):
        assert f"{root}/signals/pointing/error_deg" in temporal, root
        assert f"{root}/{FRAMES['elevation']}" in temporal, root
    _, err = _scalars(temporal["/run/kalman/signals/pointing/error_deg"])
    np.testing.assert_array_equal(err, read_log(other).topics["/pointing"]["error_deg"])
    # Runs stand side by side in the 3D view; series carry the log's name.
    assert static["/run/kalman/world"]["Transform3D:translation"][0][0] > 1.0
    assert static["/run/kalman/signals/pointing/error_deg"]["SeriesLines:names"] == ["kalman pointing error"]
    panels = _panels(out)
    assert {"/run/run/signals/pointing/error_deg", "/run/kalman/signals/pointing/error_deg",
            "/run/run_2/signals/pointing/error_deg"} <= set(panels["pointing error [deg]"])
    assert panels["/estimator/attitude"] == [f"/run/kalman/signals/estimator/attitude/error_{c}"
                                             for c in ("roll", "pitch", "yaw")]
    assert "/sensors/gyro" in panels


def test_bad_input_is_one_error_naming_the_file(run_log, tmp_path):
    missing = tmp_path / "nope.mcap"
    with pytest.raises(WorkbenchError, match="nope.mcap"):
        main([str(missing)], save=str(tmp_path / "x.rrd"), spawn=False)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file" * 10)
    with pytest.raises(WorkbenchError, match="junk.mcap"):
        main([str(run_log), str(junk)], save=str(tmp_path / "x.rrd"), spawn=False)
    foreign = tmp_path / "foreign.mcap"
    with Recorder(foreign) as rec:
        rec.write_signals("/weather", np.arange(3), {"wind": np.ones(3)})
    with pytest.raises(WorkbenchError, match="foreign.mcap.*not a workbench run log"):
        main([str(foreign)], save=str(tmp_path / "x.rrd"), spawn=False)
    with pytest.raises(WorkbenchError, match="no_such_dir"):
        main([str(run_log)], save=str(tmp_path / "no_such_dir" / "x.rrd"), spawn=False)
    with pytest.raises(WorkbenchError, match="no log"):
        main([], spawn=False)
    assert not (tmp_path / "x.rrd").exists()  # every log is checked before anything is written
    assert main([str(run_log)], spawn=False) == 0  # neither save nor spawn: a dry run


def test_no_display_is_an_error_not_a_hang(run_log, monkeypatch):
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(WorkbenchError, match="no display.*--save"):
        main([str(run_log)])


# --------------------------------------------------------------------------------------------- headless viewer
def _viewer():
    local = Path(sys.executable).with_name("rerun")
    exe = str(local) if local.exists() else shutil.which("rerun")
    if exe is None:
        pytest.skip("rerun binary not found (pip install rerun-sdk)")
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run not found: install the Debian packages xvfb, xauth and mesa-vulkan-drivers "
                    "to check the viewer's picture headless")
    return exe


def screenshot(source, png, size="1400x900"):
    """Render ``source`` (.rrd or .mcap) in the real viewer on a virtual X display (CPU Vulkan)."""
    exe = _viewer()
    # RUST_LOG=error: warnings (software renderer, container) would pop up as toasts over the plots.
    env = {**os.environ, "RUST_LOG": "error"}
    proc = subprocess.run(["xvfb-run", "-a", exe, str(source), "--port", "auto", "--screenshot-to", str(png),
                           "--window-size", size], capture_output=True, text=True, timeout=180, env=env)
    assert proc.returncode == 0 and Path(png).exists(), (proc.stdout + proc.stderr)[-3000:]
    return png


def _region(png, x0, y0, x1, y1):
    Image = pytest.importorskip("PIL.Image")
    im = np.asarray(Image.open(png).convert("RGB")).astype(int)
    h, w, _ = im.shape
    return im[int(y0 * h):int(y1 * h), int(x0 * w):int(x1 * w)].reshape(-1, 3)


def _share(pixels, rgb, tol=60):
    return float(np.mean(np.abs(pixels - np.asarray(rgb)).sum(axis=1) < tol))


def _not_blank(pixels, min_colours):
    colours, counts = np.unique(pixels, axis=0, return_counts=True)
    background = colours[counts.argmax()]
    drawn = float(np.mean(np.abs(pixels - background).sum(axis=1) > 60))
    assert len(colours) >= min_colours and drawn > 0.01, (len(colours), drawn)


@pytest.mark.slow
def test_viewer_shows_the_saved_recording(rrd, tmp_path):
    png = screenshot(rrd, tmp_path / "view.png")
    view3d = _region(png, 0.0, 0.06, 0.42, 0.95)  # left: the antenna
    _not_blank(view3d, 50)
    assert _share(view3d, ORANGE) > 5e-4 and _share(view3d, GREEN) > 5e-4  # turntable and line of sight
    plots = _region(png, 0.43, 0.06, 1.0, 0.95)  # right: the time series
    _not_blank(plots, 200)
    assert _share(plots, (255, 255, 255)) > 5e-4  # the pointing-error curve
    assert _share(plots, (255, 90, 90)) > 2e-4 and _share(plots, (90, 220, 120)) > 2e-4  # roll, pitch


@pytest.mark.slow
def test_viewer_shows_rerun_own_mcap_import(run_log, tmp_path):
    png = screenshot(run_log, tmp_path / "mcap.png")
    view3d = _region(png, 0.15, 0.06, 0.78, 0.7)  # rerun's default layout: one 3D view in the middle
    _not_blank(view3d, 50)
    assert _share(view3d, ORANGE) > 3e-5 and _share(view3d, GREEN) > 1e-4  # point-cloud outlines drawn


def test_readme_screenshot_is_kept_small():
    assert README_SHOT.exists() and README_SHOT.stat().st_size < 400_000


def test_an_rf_run_shows_its_c_n0_lock_and_transmit_on_the_first_screen(tmp_path, rrd):
    """A run with a beacon gets a C/N0 panel (dB-Hz) holding the receiver's and the tracker's
    series, and its lock beside the transmit decision in the decisions panel; a run without one
    (ship_tracking) gets no C/N0 panel."""
    log = tmp_path / "rf.mcap"
    simulate(load_scenario(ROOT / "scenarios" / "ship_rf_tracking.toml", ["duration_s=2"]), log)
    out = tmp_path / "rf.rrd"
    assert main([str(log)], save=str(out), spawn=False) == 0
    panels = _panels(out)
    assert set(panels["RF: C/N0 [dB-Hz]"]) == {"/run/rf/signals/sensors/beacon/beacon_cn0_dbhz",
                                               "/run/rf/signals/estimators/rf/rf_cn0_dbhz"}
    lanes = panels[DECISIONS]
    assert lanes[0] == "/run/rf/decisions/01_monitor_transmit"
    assert any(p.endswith("_rf_locked") for p in lanes)
    assert not any(name.startswith("RF:") for name in _panels(rrd))


def test_the_decisions_panel_draws_each_flag_in_its_lane(run_log, recording, rrd):
    """Every 0/1 column the components declare (transmit, acquired, aided, health, valid) is a
    lane: flag k of n (top down) is drawn at n − 1 − k when 0 and that + 0.7 when 1, with the
    same samples as the log."""
    lanes = _panels(rrd)[DECISIONS]
    log = read_log(run_log)
    assert [p.rsplit("/", 1)[1] for p in lanes[:2]] == ["01_monitor_transmit", "02_tracker_acquired"]
    n = len(lanes)
    for k, (topic, field) in enumerate([("/monitor", "monitor_transmit"), ("/tracker", "tracker_acquired")]):
        t, drawn = _scalars(recording[0][lanes[k]])
        np.testing.assert_array_equal(t, log.topics[topic]["time_ns"])
        np.testing.assert_allclose(drawn, n - 1 - k + 0.7 * log.topics[topic][field], atol=1e-12)
    assert all(log.units[t][f] == "0/1" for t, f in (("/monitor", "monitor_transmit"),
                                                     ("/estimator", "estimator_health_gyro")))


def test_component_tabs_draw_radians_in_degrees_one_panel_per_unit(run_log, recording, rrd):
    """The estimator's angles (declared ``rad``) are drawn in degrees, its rates in deg/s, each
    unit in a panel of its own; its health flags stay out of it (they are lanes)."""
    log = read_log(run_log)
    assert log.units["/estimator"]["estimator_angle_azimuth"] == "rad"
    assert log.units["/estimator"]["estimator_rate_azimuth"] == "rad/s"
    panels = _panels(rrd)
    root = "/run/run/signals/estimator"
    assert set(panels["/estimator [deg]"]) == {f"{root}/estimator_angle_{a}_deg" for a in AXES}
    assert f"{root}/estimator_rate_azimuth_deg_s" in panels["/estimator [deg/s]"]
    assert not any("health" in p for p in panels["/estimator [deg]"] + panels["/estimator [deg/s]"])
    _, drawn = _scalars(recording[0][f"{root}/estimator_angle_elevation_deg"])
    np.testing.assert_allclose(drawn, np.degrees(log.topics["/estimator"]["estimator_angle_elevation"]))


def test_the_pointing_panel_is_scaled_to_the_tracking_phase():
    """Its top: 1.25 × the tracking phase's largest error, at least twice the 0.5° mute limit;
    the time panel selects tracking, from the first acquisition to the last sample."""
    from types import SimpleNamespace

    from workbench.io.viewer import tracking_view

    def log(kpis, end_s=20.0):
        return SimpleNamespace(metadata={"kpis": kpis},
                               topics={"/pointing": {"time_ns": np.array([0, int(end_s * 1e9)])}})

    small = log({"acquisition_time_s": "4.733", "pointing_error_max_deg": "0.031"})
    large = log({"acquisition_time_s": "6.5", "pointing_error_max_deg": "2.0"}, end_s=30.0)
    never = log({"acquisition_time_s": "None", "pointing_error_max_deg": "120.6"})
    assert tracking_view([small]) == (1.0, (4_733_000_000, 20_000_000_000))
    assert tracking_view([small, large, never]) == (2.5, (4_733_000_000, 30_000_000_000))
    assert tracking_view([never]) == (None, None)
    assert tracking_view([log({})]) == (None, None)


# --------------------------------------------------------------------------------------------- shapes on screen
ROLL_RGB, PITCH_RGB = (255, 90, 90), (90, 220, 120)
LIMIT_02_RGB, LIMIT_05_RGB, ERROR_RGB = (240, 200, 40), (240, 70, 60), (255, 255, 255)
ROLL_PERIOD_S, DURATION_S, ROLL_DEG, PITCH_DEG = 4.0, 40.0, 10.0, 5.0
TRACKING_ERROR_DEG, ACQUIRED_S = 0.1, 3.0


@pytest.fixture(scope="module")
def shapes_png(tmp_path_factory):
    """The real viewer's picture of ``workbench view``'s recording of a log whose shapes are known:
    roll ±10° and pitch ±5° sines of period 4 s over 40 s, yaw constant; a pointing error of 50°
    during a 3 s acquisition slew, then exactly 0.1°."""
    folder = tmp_path_factory.mktemp("shapes")
    t = np.arange(0.0, DURATION_S, 0.02)
    t_ns = np.round(t * 1e9).astype(np.int64)
    phase = 2 * np.pi * t / ROLL_PERIOD_S
    rpy = np.radians(np.column_stack([ROLL_DEG * np.sin(phase), PITCH_DEG * np.sin(phase + 1.0),
                                      np.full_like(t, 3.0)]))
    error_deg = np.where(t < ACQUIRED_S, 50.0, TRACKING_ERROR_DEG)
    log = folder / "shapes.mcap"
    kpis = {"acquisition_time_s": ACQUIRED_S, "pointing_error_max_deg": TRACKING_ERROR_DEG}
    with Recorder(log) as rec:
        rec.write_signals("/vehicle", t_ns, {"rpy": rpy}, {"rpy": ["roll", "pitch", "yaw"]}, {"rpy": "rad"})
        rec.write_signals("/pointing", t_ns, {"error_deg": error_deg}, units={"error_deg": "deg"})
        rec.write_signals("/joints", t_ns, {"q": np.zeros((t.size, 3))}, {"q": list(AXES)}, {"q": "rad"})
        rec.set_kpis(kpis)
    rrd = folder / "shapes.rrd"
    assert main([str(log)], save=str(rrd), spawn=False) == 0
    return screenshot(rrd, folder / "shapes.png", size="2000x1300")


def _pixels_of(png, rgb, tol=40):
    """Boolean mask of the pixels within ``tol`` (L1) of a series colour, right half only (the
    time-series panels; the 3D scene draws in colours of its own)."""
    Image = pytest.importorskip("PIL.Image")
    im = np.asarray(Image.open(png).convert("RGB")).astype(int)
    mask = np.abs(im - np.asarray(rgb)).sum(axis=2) < tol
    mask[:, : int(0.43 * im.shape[1])] = False
    return mask


def _curve(mask):
    """Per pixel column the mean row of the curve's pixels (NaN where it has none)."""
    count = mask.sum(axis=0)
    rows = (mask * np.arange(mask.shape[0])[:, None]).sum(axis=0)
    return np.where(count > 0, rows / np.maximum(count, 1), np.nan)


def _crossings(y):
    """Mid-line crossings of a curve with hysteresis (±30 % of its half-range)."""
    y = y[np.isfinite(y)]
    mid, half = (np.percentile(y, 95) + np.percentile(y, 5)) / 2, (np.percentile(y, 95) - np.percentile(y, 5)) / 2
    state, n = 0, 0
    for v in y:
        s = 1 if v > mid + 0.3 * half else -1 if v < mid - 0.3 * half else 0
        if s and state and s != state:
            n += 1
        state = s or state
    return n


@pytest.mark.slow
def test_the_attitude_panel_draws_the_roll_and_pitch_sines(shapes_png):
    """The attitude panel's roll curve crosses its mid-line twice per roll period (20 times in
    40 s; vertical bars, as an earlier layout drew, or a flat line would not), and pitch's swing
    on screen is half of roll's (the panel shares one axis: ±5° against ±10°)."""
    roll, pitch = _curve(_pixels_of(shapes_png, ROLL_RGB)), _curve(_pixels_of(shapes_png, PITCH_RGB))
    expected = 2 * DURATION_S / ROLL_PERIOD_S
    assert abs(_crossings(roll) - expected) <= 2, (_crossings(roll), expected)
    assert abs(_crossings(pitch) - expected) <= 2, (_crossings(pitch), expected)

    def swing(y):
        y = y[np.isfinite(y)]
        return np.percentile(y, 97) - np.percentile(y, 3)

    assert swing(pitch) / swing(roll) == pytest.approx(PITCH_DEG / ROLL_DEG, rel=0.15)
    assert swing(roll) > 40  # a sine drawn over the panel's height, not a flat line


@pytest.mark.slow
def test_the_pointing_panel_shows_the_limits_and_the_tracking_error_to_scale(shapes_png):
    """On the pointing panel the 0.2° and 0.5° limits are horizontal lines and the tracking error
    (0.1°) a line below them, at heights in proportion: (y(0.2) − y(0.5)) / (y(0.1) − y(0.2)) = 3
    on a linear axis from 0 — the acquisition slew (50°) runs off the top instead of flattening them."""
    def row(mask, rows=slice(None)):
        """The row of the one horizontal line of a colour within ``rows``, right of the legend
        and of the slew."""
        band = np.zeros_like(mask)
        band[rows, int(0.7 * mask.shape[1]):] = mask[rows, int(0.7 * mask.shape[1]):]
        found = np.flatnonzero(band.sum(axis=1) > 0.05 * mask.shape[1])
        assert found.size and np.ptp(found) <= 8, found  # one horizontal line, a few pixels thick
        return found.mean()

    height = _pixels_of(shapes_png, ERROR_RGB).shape[0]
    y02 = row(_pixels_of(shapes_png, LIMIT_02_RGB, 30))  # the one yellow line: it finds the panel
    y05 = row(_pixels_of(shapes_png, LIMIT_05_RGB, 30), slice(max(0, int(y02 - 0.25 * height)), int(y02)))
    y01 = row(_pixels_of(shapes_png, ERROR_RGB, 30), slice(int(y02) + 3, int(y02 + 0.1 * height)))
    assert y05 < y02 < y01  # rows grow downwards
    assert y01 - y05 > 0.04 * height  # readable: on an axis scaled by the 50° slew they would be 7 px apart
    assert (y02 - y05) / (y01 - y02) == pytest.approx((0.5 - 0.2) / (0.2 - TRACKING_ERROR_DEG), rel=0.1)
