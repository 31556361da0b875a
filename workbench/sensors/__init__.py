"""Sensor models: gyro, accelerometer, joint encoders, a heading aid, a vehicle AHRS, a GNSS
velocity and the satellite's beacon receiver.

Each is one file here, a registered component (kind ``sensor``) chosen by ``type`` in a scenario's
``[sensors.<name>]`` section, in datasheet units converted once at build time. A sensor reads the
loop block of the bus (the truth it measures) and writes its slot ``sensors.<name>`` (logged as
``/sensors/<name>``). Modules starting with ``_`` are the shared models behind them.

=================  ==========================================  ==============================
type               slot columns                                module
=================  ==========================================  ==============================
``gyro``           x, y, z [rad/s], sensor frame               :mod:`~.gyro`
``accelerometer``  x, y, z [m/s²], specific force, sensor frame :mod:`~.accelerometer`
``encoder``        azimuth, cross_level, elevation [rad]       :mod:`~.encoder`
``compass``        yaw [rad, ENU], valid [0/1]                 :mod:`~.compass`
``ahrs``           roll, pitch, yaw [rad] of the vehicle        :mod:`~.ahrs`
``gnss``           east, north, up [m/s] of its antenna         :mod:`~.gnss`
``beacon``         cn0_dbhz; monopulse error_x, error_y [rad],  :mod:`~.beacon`
                   valid
=================  ==========================================  ==============================

:mod:`~.faults` is the fault stage that corrupts their outputs on a schedule; :func:`drive` runs a
built sensor offline on a truth record (tests, noise studies).
"""

__all__ = ["drive"]


def __getattr__(name):
    """:func:`drive` on first use: its compiled loop is not needed by a run (a quarter of a
    second of start-up)."""
    if name == "drive":
        from workbench.sensors.offline import drive

        return drive
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
