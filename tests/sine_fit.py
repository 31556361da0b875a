"""The sine-sweep tests' one fit: the complex amplitude of a sampled response at one frequency."""

import numpy as np


def fit_sinusoid(t, y, f):
    """Complex amplitude of ``y`` at ``f`` (``y ≈ Re(c·e^{jωt})``): least squares on cos, sin,
    an offset and a trend."""
    X = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t), np.ones(t.size),
                         t - t.mean()])
    c = np.linalg.lstsq(X, y, rcond=None)[0]
    return c[0] - 1j * c[1]
