"""Regenerate the damaged-log files of the bad-input corpus (``tests/data/bad/mcap/``).

    .venv/bin/python tests/data/bad/make_corpus.py

The MCAP cases derive from one real run, made through the command line exactly as a user would
(``workbench run scenarios/static_station.toml`` with a short duration, logging at 100 Hz so the
files stay small; the estimator runs at the log rate so ``workbench replay`` can re-run it):

- ``real.mcap``-derived: the log as the Foxglove writer wrote it (one 4 MB-target chunk);
- ``run.mcap``: the same records re-chunked with the ``mcap`` library's writer into 4 KB chunks,
  which is what a long run looks like (many chunks), so that a cut or a flipped byte in the middle
  leaves intact chunks before it.

The scenario and CSV cases are small hand-written text files kept in the repository as they are;
``expected.toml`` says what each command must answer for every file.
"""

from __future__ import annotations

import contextlib
import io
import struct
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # tests/: shared test data
from ros2_imu import IMU_MSGDEF

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
OUT = HERE / "mcap"


def real_run(tmp: Path) -> Path:
    """A short real run through the CLI."""
    from workbench.commands.main import main

    log = tmp / "real.mcap"
    with contextlib.redirect_stdout(io.StringIO()):
        status = main(["run", str(ROOT / "scenarios" / "static_station.toml"),
                       "--set", "duration_s=0.5", "--set", "log.rate_hz=100",
                       "--set", "estimator.rate_hz=100", "--out", str(log), "--force"])
    assert status == 0 and log.exists()
    return log


def records(data: bytes):
    """``(offset, opcode, length)`` of the top-level records up to the footer."""
    pos = 8
    while pos < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, pos)
        yield pos, opcode, length
        if opcode == 0x02:
            return
        pos += 9 + length


def rechunk(src: Path, dst: Path, chunk_size: int = 4096, status=None, data_crcs=True,
            crcs=True, compression="zstd") -> None:
    """The records of ``src`` in file order, written again in chunks of ``chunk_size`` bytes
    (``crcs=False``: no CRCs at all; ``compression``: "zstd", "lz4" or "none")."""
    from mcap.records import Channel, DataEnd, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader
    from mcap.writer import CompressionType, Writer

    with open(src, "rb") as fin, open(dst, "wb") as fout:
        w = Writer(fout, chunk_size=chunk_size, compression=CompressionType[compression.upper()],
                   enable_crcs=crcs, enable_data_crcs=data_crcs and crcs)
        w.start(profile="", library="workbench corpus (re-chunked)")
        schemas, channels = {}, {}
        for r in StreamReader(fin).records:
            if isinstance(r, DataEnd):
                break
            if isinstance(r, Schema) and r.id not in schemas:
                schemas[r.id] = w.register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel) and r.id not in channels:
                channels[r.id] = w.register_channel(r.topic, r.message_encoding,
                                                    schemas.get(r.schema_id, 0), dict(r.metadata))
            elif isinstance(r, Message):
                w.add_message(channels[r.channel_id], r.log_time, r.data, r.publish_time,
                              r.sequence)
            elif isinstance(r, Metadata):
                meta = dict(r.metadata)
                if r.name == "status" and status is not None:
                    meta = status
                w.add_metadata(r.name, meta)
        w.finish()


def chunks(data: bytes) -> list[tuple[int, int]]:
    return [(pos, length) for pos, op, length in records(data) if op == 0x06]


def data_end(data: bytes) -> int:
    return next(pos for pos, op, _ in records(data) if op == 0x0F)


def foreign(dst: Path) -> None:
    """A valid MCAP file of another tool: JSON messages on /chatter, no workbench metadata."""
    import json

    from mcap.writer import Writer

    with open(dst, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="another tool")
        sid = w.register_schema("std_msgs/String", "jsonschema",
                                json.dumps({"type": "object"}).encode())
        cid = w.register_channel("/chatter", "json", sid)
        for k in range(20):
            w.add_message(cid, k * 10**8, json.dumps({"data": f"hello {k}"}).encode(), k * 10**8)
        w.finish()


def ros2_bag(dst: Path, n: int = 300, rate: float = 100.0) -> None:
    """A ROS 2 bag of sensor_msgs/msg/Imu: a slow roll, gravity up, with its orientation."""
    from mcap_ros2.writer import Writer

    t = np.arange(n) / rate
    ang = 0.3 * np.sin(t)
    rate_x = 0.3 * np.cos(t)
    with open(dst, "wb") as fh:
        w = Writer(fh, chunk_size=4096)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        for k in range(n):
            g = (0.0, 9.81 * np.sin(ang[k]), 9.81 * np.cos(ang[k]))
            msg = {"header": {"stamp": {"sec": 100 + int(t[k]),
                                        "nanosec": int(round((t[k] % 1) * 1e9))},
                              "frame_id": "imu"},
                   "orientation": {"w": np.cos(ang[k] / 2), "x": np.sin(ang[k] / 2), "y": 0.0, "z": 0.0},
                   "orientation_covariance": [0.0] * 9,
                   "angular_velocity": {"x": rate_x[k], "y": 0.0, "z": 0.0},
                   "angular_velocity_covariance": [0.0] * 9,
                   "linear_acceleration": dict(zip("xyz", g, strict=True)),
                   "linear_acceleration_covariance": [0.0] * 9}
            w.write_message("/imu", schema, msg, log_time=int((100 + t[k]) * 1e9))
        w.finish()


def killed_writer(src: Path, dst: Path, tmp: Path, batches: int = 3) -> None:
    """What the run's own writer (:class:`workbench.io.log.Recorder`, the Foxglove SDK) has put on
    disk after ``batches`` batches of 10 ticks, while the file is still ``.part``: a writer killed
    there (``kill -9``) leaves exactly this. The signals are the real run's."""
    from workbench.io.log import Recorder, read_log

    log = read_log(src)
    flat = [t for t in log.topics if log.schemas[t].startswith("workbench.")]
    meta = {k: v for k, v in log.metadata.items() if k in ("scenario", "run")}
    rec = Recorder(tmp / "killed.mcap", metadata=meta, chunk_size=16384)
    n = len(log.topics["/joints"]["time_ns"])
    for i, b in enumerate(range(0, n, 10)):
        for topic in flat:
            d = log.topics[topic]
            rec.write_signals(topic, d["time_ns"][b:b + 10],
                              {k: v[b:b + 10] for k, v in d.items() if k != "time_ns"})
        if i + 1 == batches:
            dst.write_bytes(rec.part_path.read_bytes())
    rec.close()


def flip(data: bytes, at: int, n: int = 16) -> bytes:
    out = bytearray(data)
    for i in range(at, at + n):
        out[i] ^= 0xA5
    return bytes(out)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.glob("*.mcap"):
        old.unlink()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        real = real_run(tmp)
        rechunk(real, OUT / "run.mcap")
        rechunk(real, tmp / "incomplete.mcap",
                status={"status": "incomplete", "reason": "interrupted at t=0.3 s (SIGTERM)"})
        rechunk(real, tmp / "nocrc.mcap", data_crcs=False)
        killed_writer(real, OUT / "killed_writer.mcap", tmp)
        raw = real.read_bytes()
        run = (OUT / "run.mcap").read_bytes()
        nocrc = (tmp / "nocrc.mcap").read_bytes()
        (OUT / "incomplete.mcap").write_bytes((tmp / "incomplete.mcap").read_bytes())

    cs = chunks(run)
    mid = cs[len(cs) // 2]
    files = {
        # the Foxglove writer's own file, cut where the summary would start (all data intact)
        "truncated_before_summary.mcap": raw[:data_end(raw)],
        # a long run's file cut in the middle of one of its chunks
        "truncated_mid_chunk.mcap": run[:mid[0] + 9 + mid[1] // 2],
        # cut inside the header record: nothing to recover
        "truncated_in_header.mcap": run[:30],
        # bytes flipped inside the compressed data of a chunk (data-section CRC and chunk fail)
        "corrupt_chunk.mcap": flip(run, mid[0] + 9 + mid[1] // 2),
        # the same, in a file written without a data-section CRC (only the chunk's CRC tells)
        "corrupt_chunk_nocrc.mcap": flip(nocrc, chunks(nocrc)[len(cs) // 2][0] + 9
                                         + chunks(nocrc)[len(cs) // 2][1] // 2),
        # the summary section damaged (its CRC fails)
        "corrupt_summary.mcap": flip(run, data_end(run) + 13 + 40, 8),
        # complete data section and a footer, but no summary (summary start 0)
        "no_summary.mcap": run[:data_end(run) + 13]
        + struct.pack("<BQQQI", 0x02, 20, 0, 0, 0) + run[:8],
        "not_mcap.mcap": b"this is not a log, just a text file\n",
        "empty.mcap": b"",
    }
    for name, data in files.items():
        (OUT / name).write_bytes(data)
    foreign(OUT / "foreign.mcap")
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "imu.mcap"
        ros2_bag(bag)
        data = bag.read_bytes()
        c = chunks(data)
        (OUT / "ros2_truncated.mcap").write_bytes(data[:c[len(c) // 2][0] + 5])
    total = sum(p.stat().st_size for p in HERE.rglob("*") if p.is_file())
    print(f"wrote {len(list(OUT.glob('*.mcap')))} MCAP files to {OUT}; corpus total {total} bytes",
          file=sys.stderr)


if __name__ == "__main__":
    main()
