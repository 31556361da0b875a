"""Memory bound: a logged run streams, so its resident memory grows only by the per-sample KPI
inputs; extrapolated to one hour at 1 kHz with full logging it stays under 2 GiB (the bench's
``memory_1h_logged`` entry runs the full hour)."""

from pathlib import Path

import pytest

from workbench.bench.memory import peak_rss_of_run

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_a_logged_run_streams_and_an_hour_fits_in_2_gib(tmp_path):
    scenario = ROOT / "scenarios" / "ship_tracking.toml"
    peak_rss_of_run(scenario, 0.5, tmp_path / "warm.mcap")  # compiled kernels in the cache
    short, _ = peak_rss_of_run(scenario, 20.0, tmp_path / "a.mcap")
    long, _ = peak_rss_of_run(scenario, 140.0, tmp_path / "b.mcap")
    per_s = max(0.0, (long - short) / 120.0)  # MiB per simulated second
    assert per_s < 0.4  # the 60 MB-per-minute log is streamed, not buffered
    assert 100.0 < short < 1024.0  # a real measurement of this program alone
    assert short + per_s * 3600.0 < 2048.0, (short, per_s)
    assert (tmp_path / "b.mcap").stat().st_size > 100e6  # it did log everything
