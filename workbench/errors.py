"""The one exception family for user mistakes.

The CLI turns a :class:`WorkbenchError` into a single line ``error: <message>`` and exit status 2.
Anything else that escapes is a bug and keeps its traceback.
"""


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


class StabilityWarning(UserWarning):
    """A configuration that will run but is numerically doubtful (e.g. a plant step above the
    RK4 stability bound); the CLI prints it as one line ``warning: …``."""


class Diverged(Exception):
    """A run stopped because its state left the physical range (not a user mistake: exit 1).

    ``t``: simulated time [s]; ``axis``: the axis name; ``reason``: what was out of range.
    """

    def __init__(self, t: float, axis: str, reason: str, log: str | None = None):
        self.t, self.axis, self.reason, self.log = t, axis, reason, log
        super().__init__(f"diverged at t={t:.6g} s (axis {axis}): {reason}")


class Terminated(BaseException):
    """SIGTERM, raised in the main thread like ``KeyboardInterrupt`` is for SIGINT (see
    :func:`sigterm_raises`), so that ``finally`` blocks finalise what is being written."""


def _raise_terminated(signum, frame):
    raise Terminated()


class sigterm_raises:
    """Context manager: inside it, SIGTERM raises :class:`Terminated` in the main thread."""

    def __enter__(self):
        import signal
        import threading

        self._old = None
        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGTERM, _raise_terminated)
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGTERM, self._old)
        return False
