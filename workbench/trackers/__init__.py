"""Trackers: the components that turn what the terminal knows into joint references (``q_ref``)."""
