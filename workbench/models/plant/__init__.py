"""Antenna plant models.

- :func:`simulate_siso` — the fast 3×SISO model of the paper (eq. 2), compiled RK4;
- :mod:`workbench.models.plant.friction` — the friction laws it offers;
- :mod:`workbench.models.plant.mechanism` — the rigid-body parameter set (the paper's Tab. 1) from which
  both models are built, and the SISO inertias derived from it;
- :mod:`workbench.models.plant.multibody` — the full rigid-body MuJoCo reference (imported on demand:
  MuJoCo is heavy).
"""

from workbench.models.plant.friction import DEFAULT_LAW, LAWS
from workbench.models.plant.siso import simulate_siso, step_axis

__all__ = ["simulate_siso", "step_axis", "LAWS", "DEFAULT_LAW"]
