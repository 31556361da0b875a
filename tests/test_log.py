"""MCAP logs: self-describing (plain mcap + embedded schemas), exact round trip, rerun import, file safety."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from workbench import AXES
from workbench.bench.logging import bench_logging, synthetic_run
from workbench.errors import ParameterError, WorkbenchError
from workbench.io.log import (
    TOPICS,
    Recorder,
    format_info,
    info,
    read_log,
    scene,
    wire,
)
from workbench.models.kinematics import DHParams, joint_frames, rpy_matrix

N = 3000
BATCH = 1000
META = {"scenario": {"name": "ship_tracking", "path": "scenarios/ship_tracking.toml", "toml": "[vehicle]\n"},
        "run": {"seed": "42", "versions": json.dumps({"numpy": np.__version__})}}
KPIS = {"pointing_error_rms_deg": 0.0123, "time_within_0_2deg_fraction": 0.97}


def _matrix(quat):
    """Independent reference: scipy's rotation matrix of scalar-first quaternions."""
    return Rotation.from_quat(np.asarray(quat, dtype=float), scalar_first=True).as_matrix()


def _write(path, run, **kw):
    """A synthetic run as the runner would feed it: batches, frames, two signal topics, metadata."""
    with Recorder(path, META, **kw) as rec:
        rec.write_static_geometry()
        for a in range(0, run["time_ns"].size, BATCH):
            s = slice(a, a + BATCH)
            t = run["time_ns"][s]
            rec.write_frames(t, run["q"][s], run["rpy"][s], line_of_sight=run["los"][s])
            rec.write_signals("/joints", t, {"q": run["q"][s], "tau": run["tau"][s]},
                              {"q": list(AXES), "tau": list(AXES)})
            rec.write_signals("/pointing", t, {"error": run["error"][s], "error_deg": np.degrees(run["error"][s])})
        rec.set_kpis(KPIS)
    return path


@pytest.fixture(scope="module")
def run():
    r = synthetic_run(N)
    r["q"][5] = 0.0  # exact zeros, to check the fields proto3 encoders leave out
    r["error"][7] = -0.0
    return r


@pytest.fixture(scope="module")
def log_path(tmp_path_factory, run):
    return _write(tmp_path_factory.mktemp("log") / "run.mcap", run)


def _pool_class(schema):
    """The message class built from the file's FileDescriptorSet only (no compiled-in types)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def _compose(tf_list):
    """Cumulative rotation and translation of a chain of decoded FrameTransform messages."""
    R, p = np.eye(3), np.zeros(3)
    for tf in tf_list:
        q = np.array([tf.rotation.w, tf.rotation.x, tf.rotation.y, tf.rotation.z])
        p = p + R @ np.array([tf.translation.x, tf.translation.y, tf.translation.z])
        R = R @ _matrix(q)
    return R, p


# --------------------------------------------------------------------------------------------- plain readers
def test_plain_mcap_reader_decodes_every_channel(log_path, run):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    seen: dict[str, list] = {}
    with open(log_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            assert schema.encoding == "protobuf" and channel.message_encoding == "protobuf"
            seen.setdefault(channel.topic, []).append((message.log_time, decoded))
    topics = {ch.topic for ch in summary.channels.values()}
    assert topics == set(seen)
    assert {"/tf", "/tf_static", "/joints", "/pointing"} | {f"/geometry/{b}" for b in scene.BODY_FRAMES} <= topics

    joints = seen["/joints"]
    assert [t for t, _ in joints] == run["time_ns"].tolist()
    got = np.array([[m.q_azimuth, m.q_cross_level, m.q_elevation] for _, m in joints])
    assert np.array_equal(got, run["q"])
    assert np.array_equal([m.t for _, m in joints], run["time_ns"] * 1e-9)
    assert np.array_equal([m.tau_elevation for _, m in joints], run["tau"][:, 2])
    assert np.array_equal([m.error for _, m in seen["/pointing"]], run["error"])

    tf = seen["/tf"]
    assert len(tf) == N
    for i in (0, 5, 1234, N - 1):
        t_ns, m = tf[i]
        assert t_ns == run["time_ns"][i]
        names = [(x.parent_frame_id, x.child_frame_id) for x in m.transforms]
        assert names == [("world", "vehicle"), ("vehicle", "azimuth"), ("azimuth", "cross_level"),
                         ("cross_level", "elevation"), ("world", "line_of_sight")]
        assert all(x.timestamp.seconds * 10**9 + x.timestamp.nanos == t_ns for x in m.transforms)


def test_descriptor_pool_from_embedded_schema_decodes_frames(log_path, run):
    """Frames decoded with a pool built from the file agree with kinematics.joint_frames."""
    from mcap.reader import make_reader

    with open(log_path, "rb") as f:
        reader = make_reader(f)
        msgs = {}
        for schema, channel, message in reader.iter_messages(topics=["/tf", "/tf_static"]):
            cls = _pool_class(schema)
            msgs.setdefault(channel.topic, []).append(cls.FromString(message.data))
    static = msgs["/tf_static"][0].transforms[0]
    assert (static.parent_frame_id, static.child_frame_id, static.rotation.w) == ("elevation", "dish", 1.0)
    F = joint_frames(run["q"])
    for i in (0, 5, 999, 1000, N - 1):
        tfs = msgs["/tf"][i].transforms
        R, p = _compose(tfs[1:4])
        np.testing.assert_allclose(R, F[i, 3, :3, :3], atol=1e-13)
        np.testing.assert_allclose(p, F[i, 3, :3, 3], atol=1e-13)
        Rw, _ = _compose(tfs[:1])
        np.testing.assert_allclose(Rw, rpy_matrix(run["rpy"][i]), atol=1e-13)
        Rl, pl = _compose(tfs[4:5])
        np.testing.assert_allclose(Rl[:, 2], run["los"][i], atol=1e-13)  # z along the line of sight
        np.testing.assert_allclose(pl, Rw @ F[i, 3, :3, 3], atol=1e-13)  # at the dish centre


def test_frames_follow_other_dh_parameters():
    dh = DHParams(a=np.array([0.1, 0.05, 0.02]), d=np.array([0.5, 0.1, 0.03]),
                  alpha=np.array([0.7, -1.2, 1.5]), offset=np.array([0.3, 1.0, -0.4]))
    q = np.random.default_rng(1).uniform(-3, 3, (50, 3))
    links = scene.dh_links(q, dh)
    F = joint_frames(q, dh)
    R, p = np.broadcast_to(np.eye(3), (50, 3, 3)), np.zeros((50, 3))
    for k, (t, quat) in enumerate(links, start=1):
        p = p + (R @ t[..., None])[..., 0]
        R = R @ _matrix(quat)
        np.testing.assert_allclose(R, F[:, k, :3, :3], atol=1e-12)
        np.testing.assert_allclose(p, F[:, k, :3, 3], atol=1e-12)
    want = Rotation.from_euler("ZYX", np.asarray(q)[..., ::-1]).as_quat(scalar_first=True)
    np.testing.assert_allclose(_matrix(want), rpy_matrix(q), atol=1e-13)


def test_frame_transform_encoder_matches_protobuf_for_all_varint_widths():
    from foxglove.messages import FrameTransforms

    cls = _pool_class(type("S", (), {"data": FrameTransforms.get_schema().data, "name": "foxglove.FrameTransforms"}))
    t = np.array([0, 1, 127, 128, 999_999_999, 1_000_000_000, 16_383 * 10**9 + 5, 2**40, 2**62], np.int64)
    rng = np.random.default_rng(0)
    trans, quat = rng.normal(size=(t.size, 3)), rng.normal(size=(t.size, 4))
    trans[0], quat[1, 2] = 0.0, 0.0
    msgs = scene.encode_frame_transforms(t, [("a", "bb", trans, quat), ("bb", "c" * 200, -trans, quat)])
    for i, m in enumerate(msgs):
        d = cls.FromString(m)
        assert [x.child_frame_id for x in d.transforms] == ["bb", "c" * 200]
        assert d.transforms[1].timestamp.seconds * 10**9 + d.transforms[1].timestamp.nanos == t[i]
        r = d.transforms[0].rotation
        assert [r.w, r.x, r.y, r.z] == quat[i].tolist()
        v = d.transforms[1].translation
        assert [v.x, v.y, v.z] == (-trans[i]).tolist()
    values, stamps = wire.decode_stamped_items(b"".join(msgs), [len(m) for m in msgs], ["bb", "c" * 200],
                                               [(4, 3), (5, 4)])
    assert np.array_equal(stamps[:, 0], t) and np.array_equal(values[:, 0, :3], trans)
    assert np.array_equal(values[:, 1, 3:], quat[:, [1, 2, 3, 0]])
    assert wire.decode_stamped_items(b"".join(msgs), [len(m) for m in msgs], ["bb", "x"], [(4, 3), (5, 4)]) is None


# --------------------------------------------------------------------------------------------- our reader
def test_read_log_returns_the_arrays_written(log_path, run):
    log = read_log(log_path)
    j = log.topics["/joints"]
    assert j["time_ns"].dtype == np.int64 and np.array_equal(j["time_ns"], run["time_ns"])
    assert set(j) == {"time_ns"} | {f"{k}_{a}" for k in ("q", "tau") for a in AXES}
    assert np.array_equal(log.array("/joints", "q"), run["q"])
    assert np.array_equal(j["tau_cross_level"], run["tau"][:, 1])
    assert np.array_equal(log.topics["/pointing"]["error"], run["error"])
    assert log.schemas["/joints"] == "workbench.Joints" and log.schemas["/tf"] == "foxglove.FrameTransforms"
    tf = log.topics["/tf"]
    F = joint_frames(run["q"])
    R = _matrix(tf["azimuth.rotation"])
    np.testing.assert_allclose(R, F[:, 1, :3, :3], atol=1e-13)
    np.testing.assert_allclose(_matrix(tf["vehicle.rotation"]), rpy_matrix(run["rpy"]), atol=1e-13)
    assert log.topics["/geometry/dish"]["frame_id"][0] == "dish"
    only = read_log(log_path, topics=["/pointing"])
    assert set(only.topics) == {"/pointing"}
    with pytest.raises(WorkbenchError, match="no topic"):
        only.array("/joints", "q")


def test_read_log_falls_back_to_protobuf_for_other_encoders(tmp_path):
    """Flat messages written by the protobuf library (zeros left out), unchunked: still decoded."""
    from mcap.writer import Writer

    ftype = wire.flat_schema("Other", ["a", "b"])
    cls = _pool_class(type("S", (), {"data": ftype.schema, "name": ftype.full_name}))
    path = tmp_path / "other.mcap"
    vals = [(0.0, 1.5), (2.0, 0.0), (3.0, -4.0)]
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start()
        sid = w.register_schema(ftype.full_name, "protobuf", ftype.schema)
        cid = w.register_channel("/other", "protobuf", sid)
        for i, (a, b) in enumerate(vals):
            w.add_message(cid, log_time=10 * i, data=cls(t=i * 1e-8, a=a, b=b).SerializeToString(), publish_time=0)
        w.finish()
    got = read_log(path).topics["/other"]
    assert got["time_ns"].tolist() == [0, 10, 20]
    assert got["a"].tolist() == [0.0, 2.0, 3.0] and got["b"].tolist() == [1.5, 0.0, -4.0]


# --------------------------------------------------------------------------------------------- metadata, info
def test_metadata_kpis_status_and_info(log_path):
    log = read_log(log_path)
    assert log.metadata["scenario"] == META["scenario"] and log.metadata["run"] == META["run"]
    assert log.metadata["status"] == {"status": "complete", "reason": ""}
    assert {k: json.loads(v) for k, v in log.metadata["kpis"].items()} == KPIS
    d = info(log_path)
    assert (d["scenario"], d["seed"], d["status"], d["kpis"]) == ("ship_tracking", "42", "complete", KPIS)
    counts = {c["topic"]: c["messages"] for c in d["channels"]}
    assert counts["/tf"] == counts["/joints"] == N and counts["/tf_static"] == 1
    assert d["duration_s"] == pytest.approx((N - 1) * 1e-3)
    text = format_info(d)
    for needle in ("ship_tracking", "42", "workbench.Joints", "pointing_error_rms_deg", str(N)):
        assert needle in text


def test_exception_closes_log_as_incomplete(tmp_path):
    path = tmp_path / "broken.mcap"
    with pytest.raises(RuntimeError):
        with Recorder(path) as rec:
            rec.write_signals("/x", np.arange(3), {"v": np.ones(3)})
            raise RuntimeError("plant diverged at t=0.003 s")
    assert path.exists() and not Path(str(path) + ".part").exists()
    d = info(path)
    assert d["status"] == "incomplete" and "plant diverged" in d["reason"]
    assert read_log(path).topics["/x"]["v"].tolist() == [1.0, 1.0, 1.0]


# --------------------------------------------------------------------------------------------- file safety
def test_part_file_until_close_then_rename(tmp_path):
    path = tmp_path / "sub" / "run.mcap"
    rec = Recorder(path)
    rec.write_signals("/x", np.arange(5), {"v": np.arange(5.0)})
    assert not path.exists() and (tmp_path / "sub" / "run.mcap.part").exists()
    rec.close()
    assert path.exists() and not (tmp_path / "sub" / "run.mcap.part").exists()
    with pytest.raises(WorkbenchError, match="closed"):
        rec.write_signals("/x", np.arange(5), {"v": np.arange(5.0)})


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "run.mcap"
    Recorder(path).close()
    with pytest.raises(WorkbenchError, match="already exists"):
        Recorder(path)
    with Recorder(path, overwrite=True) as rec:
        rec.set_metadata("run", {"seed": "7"})
    assert info(path)["seed"] == "7"


@pytest.mark.parametrize("cut", [0.5, 0.99, 8])
def test_truncated_file_is_an_error_naming_it(log_path, tmp_path, cut):
    data = log_path.read_bytes()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[:int(len(data) * cut)] if cut < 1 else data[:cut])
    for fn in (read_log, info):
        with pytest.raises(WorkbenchError, match="cut.mcap"):
            fn(bad)


def test_not_mcap_and_missing_files(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_text("hello")
    with pytest.raises(WorkbenchError, match="junk.mcap"):
        read_log(junk)
    with pytest.raises(WorkbenchError, match="no such file"):
        info(tmp_path / "nope.mcap")


def test_corrupt_chunk_is_an_error(log_path, tmp_path):
    data = bytearray(log_path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(64)  # zeros inside compressed chunk data
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(WorkbenchError, match="corrupt.mcap"):
        read_log(bad)


# --------------------------------------------------------------------------------------------- validation
def test_write_signals_checks_its_input(tmp_path):
    with Recorder(tmp_path / "v.mcap") as rec:
        t = np.arange(4)
        with pytest.raises(ParameterError, match="time_ns"):
            rec.write_signals("/a", t * 1.0, {"v": np.ones(4)})
        with pytest.raises(ParameterError, match=r"fields\['v'\]"):
            rec.write_signals("/a", t, {"v": np.ones(3)})
        with pytest.raises(ParameterError, match="identifier"):
            rec.write_signals("/a", t, {"bad-name": np.ones(4)})
        with pytest.raises(ParameterError, match="reserved"):
            rec.write_signals("/a", t, {"t": np.ones(4)})
        with pytest.raises(ParameterError, match="labels"):
            rec.write_signals("/a", t, {"v": np.ones((4, 2))}, {"v": ["x"]})
        with pytest.raises(ParameterError, match=">= 0"):
            rec.write_signals("/a", t - 2, {"v": np.ones(4)})
        rec.write_signals("/a", t, {"v": np.ones((4, 2))})
        with pytest.raises(ParameterError, match="differ"):
            rec.write_signals("/a", t, {"w": np.ones(4)})
        with pytest.raises(ParameterError, match="q"):
            rec.write_frames(t, np.zeros((4, 2)), np.zeros((4, 3)))
        rec.write_signals("/a_b", t, {"v": np.ones(4)})
        rec.write_signals("/a/b", t, {"v": np.ones(4)})  # same derived name: made unique
    log = read_log(tmp_path / "v.mcap")
    assert log.schemas["/a_b"] != log.schemas["/a/b"]
    assert log.array("/a", "v").shape == (4, 2)


def test_topics_table_names_the_standard_topics():
    names = {t.name for t in TOPICS}
    assert {"/tf", "/tf_static", "/joints", "/vehicle", "/pointing"} <= names
    assert wire.message_name("/joints/command") == "JointsCommand"


def test_bench_logging_helper_runs():
    assert bench_logging(ticks=500) > 0.0


# --------------------------------------------------------------------------------------------- rerun
def _rerun_binary():
    local = Path(sys.executable).with_name("rerun")
    return str(local) if local.exists() else shutil.which("rerun")


def test_rerun_checks_converts_and_sees_transforms(log_path, run, tmp_path):
    exe = _rerun_binary()
    if exe is None:
        pytest.skip("rerun binary not found (pip install rerun-sdk)")
    rr_chunk = pytest.importorskip("rerun.chunk")
    check = subprocess.run([exe, "mcap", "check", str(log_path)], capture_output=True, text=True, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    rrd = tmp_path / "out.rrd"
    conv = subprocess.run([exe, "mcap", "convert", str(log_path), "-o", str(rrd)], capture_output=True, text=True,
                          timeout=300)
    assert conv.returncode == 0 and rrd.exists(), conv.stdout + conv.stderr

    columns: dict[str, dict] = {}
    for chunk in rr_chunk.RrdReader(str(rrd)).store().stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        cols = columns.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            cols.setdefault(name, []).extend(batch.column(name).to_pylist())

    tf = columns["/tf"]
    children = [c[0] for c in tf["Transform3D:child_frame"]]
    assert len(children) == 5 * N
    assert set(children) == {"vehicle", "azimuth", "cross_level", "elevation", "line_of_sight"}
    parents = dict(zip(children, (p[0] for p in tf["Transform3D:parent_frame"]), strict=True))
    assert parents["elevation"] == "cross_level" and parents["vehicle"] == "world"
    i = children.index("azimuth", 5 * 1234)  # tick 1234
    F = joint_frames(run["q"][1234])
    x, y, z, w = tf["Transform3D:quaternion"][i][0]
    np.testing.assert_allclose(_matrix([w, x, y, z]), F[1, :3, :3], atol=1e-6)  # float32
    assert "Transform3D:translation" in tf
    assert columns["/tf_static"]["Transform3D:child_frame"][0] == ["dish"]
    for body in scene.BODY_FRAMES:
        geo = columns[f"/geometry/{body}"]
        assert geo["CoordinateFrame:frame"][0] == [body] and len(geo["Points3D:positions"][0]) > 50
    joints = columns["/joints"]["workbench.Joints:message"]
    assert [row[0]["q_azimuth"] for row in joints] == run["q"][:, 0].tolist()
