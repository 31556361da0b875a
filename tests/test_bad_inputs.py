"""The bad-input corpus (tests/data/bad/): every damaged or malformed file, through the real CLI.

Each case of ``tests/data/bad/expected.toml`` runs ``workbench.commands.main.main`` and checks the exit
status, that the error is one ``error: …`` line with the expected text and no traceback, or, for
``--recover`` and intact files, what is printed. Further tests check that what ``--recover``
reads is exactly the intact part of the log, and a few cases run as real subprocesses.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from workbench.commands.main import main
from workbench.errors import WorkbenchError
from workbench.io.log import info, read_log

BAD = Path(__file__).resolve().parent / "data" / "bad"
EXPECTED = tomllib.loads((BAD / "expected.toml").read_text())


def _command(name: str, file: Path, estimator: str, tmp: Path) -> list[str]:
    base, _, flag = name.partition(" ")
    extra = [flag] if flag else []
    if base == "run":
        return ["run", str(file), "--no-log"] + extra
    if base == "info":
        return ["info", str(file)] + extra
    if base == "replay":
        return ["replay", str(file), "--estimator", estimator] + extra
    if base == "compare":
        return ["compare", str(file), "--plot", str(tmp / "c.png")] + extra
    if base == "view":
        return ["view", str(file), "--save", str(tmp / "v.rrd")] + extra
    raise AssertionError(f"unknown command {name!r} in expected.toml")


CASES = [(file, command, expect, spec.get("estimator"))
         for file, spec in EXPECTED.items()
         for command, expect in spec.items() if command != "estimator"]


def test_the_corpus_is_complete_and_small():
    listed = set(EXPECTED)
    on_disk = {str(p.relative_to(BAD)) for p in BAD.rglob("*")
               if p.is_file() and p.suffix in (".toml", ".csv", ".gz", ".mcap")
               and p.name != "expected.toml" and p.parent.name in ("scenario", "csv", "mcap")}
    helpers = {"csv/torque_missing_column.csv", "csv/track_time_backwards.csv"}  # referenced by scenarios
    assert on_disk - helpers == listed, (on_disk - helpers) ^ listed
    total = sum(p.stat().st_size for p in BAD.rglob("*") if p.is_file())
    assert total < 1_000_000, total
    assert len(CASES) >= 90


@pytest.mark.parametrize("file, command, expect, estimator", CASES,
                         ids=[f"{f}::{c}" for f, c, _, _ in CASES])
def test_corpus_case(file, command, expect, estimator, tmp_path, capsys):
    path = BAD / file
    est = estimator or ("kalman" if path.suffix == ".mcap" else "mahony")
    status = main(_command(command, path, est, tmp_path))
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    if isinstance(expect, str):
        lines = err.strip().splitlines()
        assert status == 2, (status, out, err)
        assert len(lines) == 1 and lines[0].startswith("error: "), lines
        assert expect in lines[0], lines[0]
    else:
        assert status == 0, (status, err)
        if "warning" in expect:  # it runs, with one line that says what is wrong
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("warning: "), lines
            assert expect["warning"] in lines[0], lines[0]
        else:
            assert err == "", err
        assert expect["out"] in out, out


# --------------------------------------------------------------------------------------------- recover
def _same_prefix(recovered, intact):
    """Every recovered topic is the start of the intact one, field by field."""
    for topic, fields in recovered.topics.items():
        n = len(fields["time_ns"])
        for name, values in fields.items():
            np.testing.assert_array_equal(values, intact.topics[topic][name][:n], err_msg=topic)


def test_recover_reads_exactly_the_intact_messages_of_a_cut_log():
    intact = read_log(BAD / "mcap" / "run.mcap")
    log = read_log(BAD / "mcap" / "truncated_mid_chunk.mcap", recover=True)
    rec = log.recovery
    assert rec["offset"] == 30693 and rec["size"] == 31782 and rec["messages"] == 265
    assert sum(rec["topics"].values()) == 265
    assert log.metadata["scenario"]["name"] == "static_station"  # written before the first chunk
    assert "status" not in log.metadata  # the run's end was never written
    _same_prefix(log, intact)
    full = [t for t, f in log.topics.items() if len(f["time_ns"]) == len(intact.topics[t]["time_ns"])]
    assert "/joints" in full and "/sensors/gyro" in full  # whole topics before the cut
    assert "/tf" not in log.topics  # its channel was first written after the cut


def test_recover_of_the_foxglove_file_cut_before_its_summary_loses_nothing():
    intact = read_log(BAD / "mcap" / "run.mcap")  # the same records, re-chunked
    log = read_log(BAD / "mcap" / "truncated_before_summary.mcap", recover=True)
    assert log.recovery["messages"] == 556 and set(log.topics) == set(intact.topics)
    for topic, fields in intact.topics.items():
        for name, values in fields.items():
            np.testing.assert_array_equal(log.topics[topic][name], values, err_msg=topic)
    assert log.metadata == intact.metadata  # scenario, run, KPIs and status were all written


def _messages_by_chunk(path):
    """The intact file's messages, per chunk in file order, read by the mcap library itself:
    ``[(chunk offset, {topic: [log times]})]``."""
    from mcap.reader import make_reader
    from mcap.stream_reader import Chunk, Message, StreamReader, breakup_chunk

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    offsets = sorted(c.chunk_start_offset for c in summary.chunk_indexes)
    topics = {c.id: c.topic for c in summary.channels.values()}
    out = []
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    for offset, chunk in zip(offsets, chunks, strict=True):
        times: dict[str, list[int]] = {}
        for r in breakup_chunk(chunk):
            if isinstance(r, Message):
                times.setdefault(topics[r.channel_id], []).append(r.log_time)
        out.append((offset, times))
    return out


def _recovered_is_the_intact_file_without(log, intact, lost: dict) -> None:
    """Every topic recovered is the intact one without the messages at the ``lost`` times."""
    for topic, fields in intact.topics.items():
        keep = ~np.isin(fields["time_ns"], lost.get(topic, []))
        if not keep.any():
            assert topic not in log.topics
            continue
        for name, values in fields.items():
            np.testing.assert_array_equal(log.topics[topic][name], values[keep], err_msg=topic)


def test_recover_skips_the_corrupt_chunk_and_reads_every_intact_one_after_it():
    """The chunk at byte 30693 fails its CRC: the scan skips exactly it (its framing is intact)
    and reads every later chunk — what is recovered is the intact file less that chunk's
    messages, as the mcap library reads them from the intact file."""
    intact = read_log(BAD / "mcap" / "run.mcap")
    log = read_log(BAD / "mcap" / "corrupt_chunk.mcap", recover=True)
    rec = log.recovery
    assert rec["damage"] == "corrupt: the chunk at byte 30693: CRC mismatch (its data is damaged)"
    by_chunk = dict(_messages_by_chunk(BAD / "mcap" / "run.mcap"))
    lost = by_chunk[30693]
    assert [(s["offset"], s["damage"]) for s in rec["skipped"]] == [(30693, rec["damage"])]
    total = sum(len(t) for times in by_chunk.values() for t in times.values())
    assert rec["messages"] == total - sum(len(t) for t in lost.values())
    _recovered_is_the_intact_file_without(log, intact, lost)
    assert log.metadata["status"] == intact.metadata["status"]  # written after the damage


def test_recover_resynchronises_past_a_chunk_whose_header_is_damaged(tmp_path):
    """Flipped bytes in a chunk record's own header (its length is garbage): the scan searches
    for the next intact chunk and goes on from there; only that chunk's messages are lost."""
    run = (BAD / "mcap" / "run.mcap").read_bytes()
    by_chunk = _messages_by_chunk(BAD / "mcap" / "run.mcap")
    offset, lost = by_chunk[len(by_chunk) // 2]
    damaged = bytearray(run)
    for i in range(offset + 1, offset + 9):  # the 8 length bytes after the opcode
        damaged[i] ^= 0x5A
    path = tmp_path / "bad_chunk_header.mcap"
    path.write_bytes(bytes(damaged))
    intact = read_log(BAD / "mcap" / "run.mcap")
    log = read_log(path, recover=True)
    skipped = log.recovery["skipped"]
    assert len(skipped) == 1 and skipped[0]["offset"] == offset
    assert skipped[0]["offset"] + skipped[0]["bytes"] == by_chunk[len(by_chunk) // 2 + 1][0]
    _recovered_is_the_intact_file_without(log, intact, lost)


def test_without_recover_every_reader_says_damaged_and_suggests_recover():
    for name in ("truncated_mid_chunk", "truncated_before_summary", "corrupt_chunk",
                 "corrupt_chunk_nocrc", "corrupt_summary", "no_summary", "truncated_in_header"):
        for fn in (read_log, info):
            with pytest.raises(WorkbenchError, match="--recover") as exc:
                fn(BAD / "mcap" / f"{name}.mcap")
            assert f"{name}.mcap: " in str(exc.value) and "\n" not in str(exc.value)


def test_recover_on_an_intact_log_is_the_normal_read():
    log = read_log(BAD / "mcap" / "run.mcap", recover=True)
    assert log.recovery is None
    assert "recovered" not in info(BAD / "mcap" / "run.mcap", recover=True)


def test_info_and_replay_recover_json(capsys):
    assert main(["info", str(BAD / "mcap" / "corrupt_chunk.mcap"), "--recover", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["recovered"]["offset"] == 30693 and d["message_count"] == 511
    assert d["recovered"]["skipped"] == [{"offset": 30693, "bytes": 2169,
                                          "damage": d["recovered"]["damage"]}]
    assert main(["info", str(BAD / "mcap" / "truncated_mid_chunk.mcap"), "--recover", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["recovered"]["offset"] == 30693 and d["message_count"] == 265
    assert d["recovered"]["topics"]["/joints"] == 50
    assert main(["replay", str(BAD / "mcap" / "truncated_mid_chunk.mcap"), "--estimator", "kalman",
                 "--recover", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    topics = d["recovered"]["topics"]
    assert d["recovered"]["messages"] == 265
    # the samples every input topic has (they were written topic after topic, the cut is in one)
    common = min(topics.get(t, 0) for t in ("/joints", "/sensors/gyro", "/sensors/encoder"))
    assert 0 < common < 50 and d["estimators"]["kalman"]["samples"] == common


def test_replay_of_recovered_log_matches_replay_of_the_intact_one(capsys):
    assert main(["replay", str(BAD / "mcap" / "run.mcap"), "--estimator", "kalman", "--json"]) == 0
    whole = json.loads(capsys.readouterr().out)["estimators"]["kalman"]
    assert main(["replay", str(BAD / "mcap" / "truncated_before_summary.mcap"), "--estimator",
                 "kalman", "--recover", "--json"]) == 0
    recovered = json.loads(capsys.readouterr().out)["estimators"]["kalman"]
    for key, value in whole.items():
        if key != "seconds":
            assert recovered[key] == value, key


def test_csv_recover_keeps_the_rows_before_the_damage():
    from workbench.io.imu import read_imu_csv

    rec = read_imu_csv(BAD / "csv" / "imu_cut_mid_line.csv", recover=True)
    assert len(rec) == 199 and rec.recovery == {
        "rows": 199, "line": 201, "damage": "line 201 has 2 fields, the header has 7"}
    np.testing.assert_allclose(rec.t, np.arange(199) / 100.0)
    gz = read_imu_csv(BAD / "csv" / "imu_truncated.csv.gz", recover=True)
    np.testing.assert_array_equal(gz.t, rec.t[:len(gz)])  # the same recording, a shorter intact part
    with pytest.raises(WorkbenchError, match="truncated gzip file"):
        read_imu_csv(BAD / "csv" / "imu_truncated.csv.gz")


# --------------------------------------------------------------------------------------------- subprocess
@pytest.mark.slow
@pytest.mark.parametrize("args, status, fragment", [
    (["run", "scenario/rate_sensor.toml", "--no-log"], 2, "sensors.gyro.rate_hz"),
    (["info", "mcap/truncated_mid_chunk.mcap"], 2, "--recover"),
    (["replay", "mcap/corrupt_chunk.mcap", "--estimator", "kalman", "--recover"], 0,
     "recovered 511 messages skipping 1 damaged stretch"),
])
def test_real_process_exit_status_and_no_traceback(args, status, fragment):
    proc = subprocess.run([sys.executable, "-m", "workbench", *args], cwd=BAD,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == status, proc.stderr
    assert "Traceback" not in proc.stderr
    assert fragment in (proc.stderr if status else proc.stdout)
    if status:
        assert len(proc.stderr.strip().splitlines()) == 1
