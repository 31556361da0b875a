"""Open-loop torque inputs of a scenario (``[input]``): harmonic, step, chirp, recorded.

The input is added to the controller's output; without a controller it drives the plant alone
(identification runs, the paper's harmonic test). Sampled in bulk per chunk by the runner.
"""

from __future__ import annotations

import numpy as np


def open_loop_torque(cfg, t: np.ndarray, duration: float, table=None) -> np.ndarray:
    """The scenario's open-loop input at times ``t``: (n, 3) N·m."""
    amp = np.asarray(cfg.amplitude_nm)
    if cfg.kind == "none":
        return np.zeros((t.size, 3))
    if cfg.kind == "harmonic":
        phase = np.radians(cfg.phase_deg)
        return amp * np.sin(2 * np.pi * cfg.frequency_hz * t[:, None] + phase)
    if cfg.kind == "step":
        return np.where(t[:, None] >= cfg.start_s, amp, 0.0)
    if cfg.kind == "chirp":
        f0, f1 = cfg.frequency_hz, cfg.end_frequency_hz
        phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / duration * t**2)
        return amp * np.sin(phase)[:, None] * np.ones(3)
    # recorded: zero-order hold of the table rows
    t_tab, tau_tab = table
    idx = np.clip(np.searchsorted(t_tab, t, side="right") - 1, 0, len(t_tab) - 1)
    return np.where((t >= t_tab[0])[:, None], tau_tab[idx], 0.0)


def read_torque_table(path):
    """Recorded torque CSV ``t,tau_azimuth,tau_cross_level,tau_elevation`` → (t, tau)."""
    from workbench.models.csvio import read_columns

    cols = read_columns(path, ["t", "tau_azimuth", "tau_cross_level", "tau_elevation"])
    return cols[0], np.stack(cols[1:], axis=1)
