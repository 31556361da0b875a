"""Sensor models: gyro, accelerometer, joint encoders, a heading aid and a vehicle AHRS.

Each is a registered component (:data:`workbench.components.registry.SENSORS`) chosen by ``type`` in a
scenario's ``[sensors.<name>]`` section, in datasheet units converted once at build time. A built
sensor is a compiled ``step(f, i, s, bus, k)`` that the runner calls every ``every`` plant steps; it
reads the truth block of the bus and writes its slot ``sensors.<name>`` (logged as
``/sensors/<name>``).

=================  ==========================================  ==============================
type               slot columns                                module
=================  ==========================================  ==============================
``gyro``           x, y, z [rad/s], sensor frame               :mod:`~.inertial`
``accelerometer``  x, y, z [m/s²], specific force, sensor frame :mod:`~.inertial`
``encoder``        azimuth, cross_level, elevation [rad]       :mod:`~.aiding`
``compass``        yaw [rad, ENU], valid [0/1]                 :mod:`~.aiding`
``ahrs``           roll, pitch, yaw [rad] of the vehicle        :mod:`~.ahrs`
=================  ==========================================  ==============================

:func:`drive` runs a built sensor offline on a truth record (tests, noise studies).
"""

from workbench.sensors import ahrs, aiding, inertial  # noqa: F401  (registers the components)
from workbench.sensors.aiding import CompassConfig, EncoderConfig
from workbench.sensors.common import drive
from workbench.sensors.inertial import AccelerometerConfig, GyroConfig

__all__ = ["AccelerometerConfig", "CompassConfig", "EncoderConfig", "GyroConfig", "drive"]
