"""State estimators; a registry by name (:data:`workbench.components.registry.ESTIMATORS`).

- :mod:`estimators.axis` — per-axis Kalman (filterpy design) and complementary filters;
- :mod:`estimators.joint` — the same as runner components (``kalman``, ``complementary``) on
  encoder + gyro sensors;
- :mod:`estimators.attitude` — 3D attitude filters on gyro + accelerometer (``attitude-ekf``,
  ``mahony``) for IMU recordings (``workbench replay``).
"""

from estimators import joint  # noqa: F401  (registers the runner components)
