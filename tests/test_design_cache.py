"""The design cache (workbench.components.design_cache): a repeated build loads its controller
design without importing python-control; other inputs or a damaged entry design afresh."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.components import design_cache

ROOT = Path(__file__).resolve().parents[1]
PROBE = ("import sys, workbench as wb; "
         "r = wb.simulate(wb.load('scenarios/ship_tracking.toml', duration=0.2)); "
         "print('control' in sys.modules, r.kpis['torque_rms_azimuth_nm'])")


def _probe(cache: Path) -> tuple[bool, str]:
    env = {**os.environ, "WORKBENCH_CACHE_DIR": str(cache)}
    out = subprocess.run([sys.executable, "-c", PROBE], cwd=ROOT, env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    imported, torque = out.stdout.split()
    return imported == "True", torque


@pytest.mark.slow
def test_a_second_run_loads_the_design_without_python_control(tmp_path):
    first = _probe(tmp_path)
    assert first[0]  # designed: python-control was needed
    assert list((tmp_path / "designs").rglob("*"))  # and the designs were kept
    second = _probe(tmp_path)
    assert second == (False, first[1])  # loaded: the same run, python-control never imported
    off = _probe(Path("off"))  # WORKBENCH_CACHE_DIR=off: memory only, designed again
    assert off == (True, first[1])


def test_other_inputs_design_afresh_and_a_damaged_entry_is_redesigned(tmp_path, monkeypatch):
    monkeypatch.setenv("WORKBENCH_CACHE_DIR", str(tmp_path))
    calls = []

    @design_cache.cached
    def design(a: float, b: tuple = ()) -> dict:
        calls.append((a, b))
        return {"gain": a * 2.0, "b": list(b)}

    assert design(1.5, (1, 2)) == {"gain": 3.0, "b": [1, 2]}
    got = design(1.5, (1, 2))
    got["gain"] = -1.0  # a caller changing its copy does not change the next call's
    assert design(1.5, (1, 2)) == {"gain": 3.0, "b": [1, 2]} and len(calls) == 1
    design.cache_clear()  # a new process: only the disk holds it
    assert design(1.5, (1, 2))["gain"] == 3.0 and len(calls) == 1
    assert design(1.5000000000000002, (1, 2))["gain"] == 3.0000000000000004 and len(calls) == 2
    for entry in (tmp_path / "designs").rglob("*"):
        if entry.is_file():
            entry.write_bytes(b"damaged")
    design.cache_clear()
    assert design(1.5, (1, 2))["gain"] == 3.0 and len(calls) == 3  # designed again, not an error
