"""SATCOM-on-the-move antenna workbench.

A fast 3×SISO antenna plant with DH kinematics (after the paper in ``shared/reference``), a MuJoCo
multibody reference, and the tools around them. ``import workbench as wb`` gives the Python API
(:mod:`workbench.api`): ``wb.load``, ``wb.simulate``, ``wb.matrix``, ``wb.compare_estimators``,
``wb.sweep``, ``wb.design``, ``wb.register``. Heavy libraries are imported lazily so that the
command line answers quickly.
"""

import os as _os
from importlib.metadata import PackageNotFoundError, version as _version

# The workbench's matrices are tiny (3×3 … 6×6): BLAS threads only spin (OpenBLAS busy-waits after
# every call) and steal the core a parallel sweep's other worker needs. Set before numpy loads;
# an explicit setting in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

try:
    __version__ = _version("satcom-workbench")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

AXES = ("azimuth", "cross_level", "elevation")
"""Axis order used everywhere: index 0, 1, 2."""

_API = ("load", "simulate", "matrix", "compare_estimators", "sweep", "design", "register")
_LAZY = {**{name: "workbench.api" for name in _API}, "load_scenario": "workbench.scenario",
         "simulate_siso": "workbench.models.plant"}
__all__ = ["AXES", "__version__", *_API, "load_scenario", "simulate_siso"]


def __getattr__(name):
    """``workbench.simulate`` and the rest of the API without importing numba up front."""
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'workbench' has no attribute {name!r}")
