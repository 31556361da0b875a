"""Scenarios: the strict schema of a scenario file, loading, ``--set`` overrides, the resolved config.

The first stage of the data flow (scenario → validated config → built components → compiled loop →
record → KPIs / log → viewer).
"""

from pathlib import Path

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
"""The folder of the shipped scenarios (``scenarios/`` of the source tree)."""


def shipped(name: str) -> Path:
    """The path of the shipped scenario ``name`` (``"ship_tracking"`` → ``scenarios/ship_tracking.toml``)."""
    return SCENARIOS / f"{name}.toml"
