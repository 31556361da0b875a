"""State estimators, one file each (discovered: no list here to edit).

- :mod:`estimators.kalman`, :mod:`estimators.complementary` — per-axis joint-angle filters on
  encoder + gyro (loop components; what they share: :mod:`estimators._joint`, the filter maths
  and its filterpy reference: :mod:`estimators.axis`);
- :mod:`estimators.attitude` — 3D attitude filters on gyro + accelerometer (``attitude-ekf``,
  ``mahony``) for IMU recordings (``workbench replay``).
"""
