"""Estimates against the truth: the groups the components declare (:class:`Scored`) and their
errors per sample (the running sums of a streamed run are taken in the compiled loop)."""

from __future__ import annotations

from workbench.models.angles import wrap_angle


def scored_groups(stages) -> list[tuple[str, list, list, list]]:
    """Every stage's scored groups, ``(name, estimate columns, truth columns, angle flags)``, e.g.
    ``("estimator.angle", [80, 81, 82], [1, 2, 3], [1, 1, 1])``, in stage order."""
    return [g for st in stages for g in st.scored()]


def estimate_errors(rows, groups, truth_rows=None) -> dict:
    """``estimate − truth`` per scored group, e.g. ``{"estimator.angle": (n, 3)}``.

    ``rows`` are bus records holding the estimates; the truth comes from ``truth_rows`` (default:
    the same rows), e.g. the logged truth when replaying. An angle's error is taken the shorter
    way round.
    """
    truth_rows = rows if truth_rows is None else truth_rows
    out = {}
    for name, est, truth, angle in groups:
        # contiguous columns (the usual case) as slices: views, not fancy-index copies
        e = rows[:, est[0]:est[-1] + 1] if est == list(range(est[0], est[-1] + 1)) else rows[:, est]
        err = e - truth_rows[:, truth[0]:truth[-1] + 1]
        if angle[0]:  # angles: the shorter way round
            err = wrap_angle(err)
        out[name] = err
    return out
