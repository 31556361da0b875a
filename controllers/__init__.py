"""Controllers designed with python-control (PID, cascade, LQG), one file each (discovered: no list
here to edit).

- :mod:`controllers.pid` — ``pid``: discrete PID per axis (derivative on the measurement,
  anti-windup, setpoint weighting, feed-forward, friction compensation);
- :mod:`controllers.cascade` — ``cascade``: inertial rate PI inside a position loop, vehicle-rate
  feed-forward from a base gyro;
- :mod:`controllers.lqg` — ``lqg``: LQR with integral action + Kalman filter (``control.dlqr`` /
  ``control.dlqe``);
- :mod:`controllers.common` — what they share: config keys, inputs, the axis model, helpers;
- :mod:`controllers.synthesis` — the sampled axis model; loop-shaping design from crossover and
  phase margin; LQR/Kalman design;
- :mod:`controllers.report` — margins, crossovers, closed-loop poles and bandwidth of the
  designed loops (behind ``workbench design``).

Each controller module keeps a readable Python reference of its compiled law (``PidReference``,
``CascadeReference``, ``LqgReference``), tested step by step against it, and a
``report(cfg, ctx)`` for ``workbench design``.
"""
