"""Property-based fuzzing of every reader of user files: only WorkbenchError, never a hang.

Random bytes and mutated valid files (byte flips, truncations, insertions, deletions, splices of
one valid file into another) are fed to the scenario loader, the MCAP log readers (normal and
``recover``), the CSV / IMU readers and the replay format sniffer. The valid files are a shipped
scenario, the corpus's real run log (tests/data/bad/mcap/run.mcap, also re-written without CRCs,
without compression and with lz4, so that mutations reach the decompressors and the record
parsers instead of stopping at a CRC; and the .part file of a killed writer) and an IMU CSV.
Each example runs under a hypothesis deadline and a hard SIGALRM guard. Examples run per test are
counted and printed at the end of the module (``pytest -s``); ``WORKBENCH_FUZZ_EXAMPLES=N`` sets
the number per test (default 1000), ``WORKBENCH_FUZZ_RANDOM=1`` draws new examples each run.
"""

from __future__ import annotations

import gzip
import os
import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from workbench.errors import WorkbenchError
from workbench.io.imu import read_imu_csv
from workbench.io.log import info, read_log
from workbench.models.csvio import read_table
from workbench.scenario import load_scenario, validate
from workbench.studies.replay import load_imu, sniff_format

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "data" / "bad"
GUARD_S = 10.0  # hard bound on one example (the hypothesis deadline is the soft one)
COUNTS: dict[str, int] = {}
SLOWEST: dict[str, float] = {}

FUZZ = settings(max_examples=int(os.environ.get("WORKBENCH_FUZZ_EXAMPLES", "1000")),
                deadline=3000, derandomize="WORKBENCH_FUZZ_RANDOM" not in os.environ,
                database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])


class Hang(AssertionError):
    """An example ran past GUARD_S."""


@contextmanager
def bounded(name: str):
    """Count the example and fail it if it runs longer than GUARD_S (SIGALRM)."""
    COUNTS[name] = COUNTS.get(name, 0) + 1

    def alarm(signum, frame):
        raise Hang(f"{name}: example ran longer than {GUARD_S} s")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, GUARD_S)
    t0 = time.perf_counter()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        took = time.perf_counter() - t0
        SLOWEST[name] = max(SLOWEST.get(name, 0.0), took)
        assert took < GUARD_S


@pytest.fixture(scope="module", autouse=True)
def report():
    t0 = time.perf_counter()
    yield
    total = sum(COUNTS.values())
    lines = [f"  {k:<28} {v:>6}  (slowest {SLOWEST.get(k, 0) * 1e3:.0f} ms)"
             for k, v in COUNTS.items()]
    print(f"\nfuzz examples run: {total} in {time.perf_counter() - t0:.1f} s\n" + "\n".join(lines),
          file=sys.stderr)


# --------------------------------------------------------------------------------------------- inputs
class _Valid(dict):
    def __repr__(self):  # hypothesis prints the arguments of a failing example: keep it short
        return f"<valid files: {', '.join(self)}>"


@pytest.fixture(scope="module")
def valid(tmp_path_factory):
    """The valid files mutations start from (bytes)."""
    sys.path.insert(0, str(BAD))
    try:
        from make_corpus import rechunk
    finally:
        sys.path.remove(str(BAD))
    tmp = tmp_path_factory.mktemp("valid")
    run = BAD / "mcap" / "run.mcap"
    rechunk(run, tmp / "nocrc.mcap", crcs=False)
    rechunk(run, tmp / "plain.mcap", crcs=False, compression="none", chunk_size=2048)
    rechunk(run, tmp / "lz4.mcap", crcs=False, compression="lz4")
    t = np.arange(60) / 100.0
    rows = "".join(f"{x:.2f},0.01,-0.02,0.03,0.1,0.2,9.8,1,0,0,0,1\n" for x in t)
    csv = ("t,gx,gy,gz,ax,ay,az,qw,qx,qy,qz,valid\n" + rows).encode()
    return _Valid({
        "toml": (ROOT / "scenarios" / "static_station.toml").read_bytes(),
        "mcap": run.read_bytes(),
        "mcap_nocrc": (tmp / "nocrc.mcap").read_bytes(),
        "mcap_plain": (tmp / "plain.mcap").read_bytes(),
        "mcap_lz4": (tmp / "lz4.mcap").read_bytes(),
        "mcap_killed": (BAD / "mcap" / "killed_writer.mcap").read_bytes(),
        "csv": csv,
        "csv_gz": gzip.compress(csv, mtime=0),
    })


@st.composite
def mutate(draw, base: bytes, others: list[bytes]):
    """``base`` after 1-4 random edits: flips, truncation, insertion, deletion, splice."""
    data = bytearray(base)
    for op in draw(st.lists(st.sampled_from(["flip", "flip", "cut", "insert", "delete",
                                             "splice", "zero"]), min_size=1, max_size=4)):
        n = len(data)
        at = draw(st.integers(0, max(n - 1, 0)))
        if op == "flip" and n:
            data[at] ^= draw(st.integers(1, 255))
        elif op == "cut":
            del data[at:]
        elif op == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=64))
        elif op == "delete":
            del data[at:at + draw(st.integers(1, 256))]
        elif op == "zero" and n:
            k = draw(st.integers(1, 64))
            data[at:at + k] = bytes(len(data[at:at + k]))
        elif op == "splice":
            other = draw(st.sampled_from(others))
            a = draw(st.integers(0, max(len(other) - 1, 0)))
            b = draw(st.integers(a, min(len(other), a + 4096)))
            data[at:at] = other[a:b]
    return bytes(data)


def _inputs(valid, key):
    others = list(valid.values())
    return st.one_of(st.binary(max_size=2048), mutate(valid[key], others))


def _only_workbench_errors(fn, *args, **kw):
    try:
        fn(*args, **kw)
    except WorkbenchError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg, repr(msg)  # one line, for `error: …`


# --------------------------------------------------------------------------------------------- scenarios
@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_scenario_loader_on_random_and_mutated_files(valid, tmp_path, data):
    raw = data.draw(_inputs(valid, "toml"))
    path = tmp_path / "fuzz.toml"
    path.write_bytes(raw)
    with bounded("scenario file"):
        _only_workbench_errors(load_scenario, path)
        _only_workbench_errors(load_scenario, path, ["duration_s=0.5", "seed=3"])


_LEAF = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70),
                  st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                  st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
                  st.dictionaries(st.text(max_size=6), st.integers(), max_size=2))


@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_scenario_validation_on_mutated_values(valid, data):
    """A valid scenario with random leaves replaced by values of any type (TOML cannot say
    None, but --set and in-memory dicts can)."""
    import tomllib

    base = tomllib.loads(valid["toml"].decode())
    tree = __import__("copy").deepcopy(base)
    for _ in range(data.draw(st.integers(1, 4))):
        node, path = tree, []
        while isinstance(node, dict) and node and data.draw(st.booleans()):
            key = data.draw(st.sampled_from(sorted(node)))
            path.append(key)
            if not isinstance(node[key], dict):
                break
            node = node[key]
        if not path:
            tree[data.draw(st.text(min_size=1, max_size=8))] = data.draw(_LEAF)
            continue
        parent = tree
        for key in path[:-1]:
            parent = parent[key]
        parent[path[-1]] = data.draw(_LEAF)
    with bounded("scenario values"):
        _only_workbench_errors(validate, tree, "fuzz.toml")


# --------------------------------------------------------------------------------------------- logs
@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_log_readers_on_random_and_mutated_mcap(valid, tmp_path, data):
    key = data.draw(st.sampled_from(["mcap", "mcap_nocrc", "mcap_plain", "mcap_lz4",
                                     "mcap_killed"]))
    raw = data.draw(st.one_of(mutate(valid[key], list(valid.values())),
                              st.binary(max_size=512).map(lambda b: b"\x89MCAP0\r\n" + b)))
    path = tmp_path / "fuzz.mcap"
    path.write_bytes(raw)
    with bounded(f"mcap ({key})"):
        for recover in (False, True):
            _only_workbench_errors(read_log, path, recover=recover)
            _only_workbench_errors(info, path, recover=recover)
            _only_workbench_errors(read_log, path, topics=["/pointing"], recover=recover)


# --------------------------------------------------------------------------------------------- CSV
@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_csv_readers_on_random_and_mutated_files(valid, tmp_path, data):
    key = data.draw(st.sampled_from(["csv", "csv_gz"]))
    raw = data.draw(_inputs(valid, key))
    path = tmp_path / ("fuzz.csv.gz" if key == "csv_gz" else "fuzz.csv")
    path.write_bytes(raw)
    with bounded(f"csv ({key})"):
        for recover in (False, True):
            _only_workbench_errors(read_imu_csv, path, recover=recover)
            _only_workbench_errors(read_table, path, ["t", "gx"], ["qw"], allow_nan=["qw"],
                                   recover=recover)


@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_replay_input_sniffing_and_loading(valid, tmp_path, data):
    """What `workbench replay` does before it runs an estimator: sniff, then read."""
    key = data.draw(st.sampled_from(["csv", "csv_gz", "mcap", "mcap_plain"]))
    raw = data.draw(_inputs(valid, key))
    path = tmp_path / data.draw(st.sampled_from(["in.csv", "in.mcap", "in.bin"]))
    path.write_bytes(raw)
    with bounded("replay input"):
        for recover in (False, True):
            try:
                kind = sniff_format(path, recover)
            except WorkbenchError:
                continue
            if kind == "workbench":
                _only_workbench_errors(read_log, path, recover=recover)
            else:
                _only_workbench_errors(load_imu, path, kind, recover=recover)
