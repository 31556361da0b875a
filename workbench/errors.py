"""How a run fails: the exception family for user mistakes, and the other ways a command ends.

The CLI turns a :class:`WorkbenchError` into a single line ``error: <message>`` and exit status 2
(:func:`read_user_file` gives the ones of a file that cannot be read); :class:`Diverged` ends a
run with exit 1; :func:`interruptible` turns SIGINT / SIGTERM into exceptions that unwind (exit
130 / 143). Anything else that escapes is a bug and keeps its traceback.
"""

import contextlib


class WorkbenchError(Exception):
    """A mistake in what the user gave us (a parameter, a file, a command-line value)."""


def read_user_file(path, what: str, size: int = -1) -> bytes:
    """The bytes of a file the user named (the first ``size`` bytes; all with ``-1``), or one
    :class:`WorkbenchError` line: ``<path>: no such file`` / ``is a directory, not a <what>`` /
    ``cannot read (<reason>)``."""
    try:
        with open(path, "rb") as fh:
            return fh.read(size)
    except FileNotFoundError:
        raise WorkbenchError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise WorkbenchError(f"{path}: is a directory, not a {what}") from None
    except OSError as exc:
        raise WorkbenchError(f"{path}: cannot read ({exc.strerror or exc})") from None


class ParameterError(WorkbenchError, ValueError):
    """A numeric parameter is out of its valid range; the message names the parameter."""


class WorkbenchWarning(UserWarning):
    """Something the user should know that does not stop the command; the CLI prints it as one
    line ``warning: …``."""


class StabilityWarning(WorkbenchWarning):
    """A configuration that will run but is numerically doubtful (e.g. a plant step above the
    RK4 stability bound)."""


class PlausibilityWarning(WorkbenchWarning):
    """A configuration that will run but is unlike any real antenna: most often a unit mistake
    (g·m² typed as kg·m²)."""


class UnusedSignalWarning(WorkbenchWarning):
    """A component's output that no stage reads and nothing scores (it is still logged)."""


class Diverged(Exception):
    """A run stopped because its state left the physical range (not a user mistake: exit 1).

    ``t``: simulated time [s]; ``axis``: the axis name; ``reason``: what was out of range.
    """

    def __init__(self, t: float, axis: str, reason: str, log: str | None = None):
        self.t, self.axis, self.reason, self.log = t, axis, reason, log
        super().__init__(f"diverged at t={t:.6g} s (axis {axis}): {reason}")


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like ``KeyboardInterrupt`` is for SIGINT (see
    :func:`interruptible`), so that ``finally`` blocks finalise what is being written."""


_STOP: list = []
_DEFERRED: list = []


@contextlib.contextmanager
def interruptible():
    """Inside it, SIGINT raises ``KeyboardInterrupt`` and SIGTERM :class:`Terminated` in the main
    thread, and the signal is remembered: one that lands where Python swallows exceptions (a
    weakref callback, a ``__del__``) still stops a loop that calls :func:`check_stop`. The CLI
    runs every command inside it; sweeps and tunes check between tasks."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        _STOP.append(signum)
        if not _DEFERRED:
            check_stop()

    outer = list(_STOP)
    _STOP.clear()
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _STOP[:] = outer


@contextlib.contextmanager
def deferred(reraise: bool = True):
    """Inside it, a signal is only remembered; one received in the block is raised when it ends
    (not at all with ``reraise=False``: for clean-up that already runs because of a signal). For
    writes that must not be cut in the middle: an exception raised inside a database transaction
    leaves the session unusable, and what follows cannot close the study cleanly."""
    seen = len(_STOP)
    _DEFERRED.append(True)
    try:
        yield
    finally:
        _DEFERRED.pop()
    if reraise and not _DEFERRED and len(_STOP) > seen:
        check_stop()


def check_stop():
    """Raise for a signal received inside :func:`interruptible` (see there)."""
    import signal

    if _STOP:
        raise KeyboardInterrupt() if _STOP[-1] == signal.SIGINT else Terminated()
