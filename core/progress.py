"""Progress, cancellation and time limits shared by every long-running core function.

A progress callback is ``progress(stage: str, fraction: float | None, message: str)``;
``fraction`` is None when the amount of work left is unknown (e.g. simplex pivots).
A cancel token is any object with ``is_set()`` (a ``threading.Event`` works).

Each public function that can run long takes ``progress``, ``cancel`` and ``max_seconds``
and turns them into one :class:`Budget` at its start; the stages it calls get the same
budget (or, for another public function, what is left of it: ``**budget.forward()``), so
one deadline bounds the whole run: the fits, the coarse and fine solves, the frames.
"""
import threading
import time

from . import checks
from .errors import InputError, LimitReached, OperationCancelled


class CancelToken(threading.Event):
    """A threading.Event with a clearer name for its one job."""

    def cancel(self):
        self.set()


class Budget:
    """One run's progress callback, cancel token, deadline and (for solves) pivot count."""

    def __init__(self, progress=None, cancel=None, max_seconds=None, max_iterations=None, *, error=InputError):
        if progress is not None and not callable(progress):
            raise error(f"progress must be a callable or None, got {checks.describe(progress)}")
        if cancel is not None and not callable(getattr(cancel, "is_set", None)):
            raise error(f"cancel must have an is_set() method (a threading.Event), got {checks.describe(cancel)}")
        self.progress, self.cancel = progress, cancel
        self.max_seconds = None if max_seconds is None else \
            checks.number(max_seconds, "max_seconds", error, low=0, low_open=True)
        self.iterations_left = None if max_iterations is None else \
            checks.integer(max_iterations, "max_iterations", error, low=1)
        self.deadline = None if self.max_seconds is None else time.monotonic() + self.max_seconds

    def remaining(self):
        """Seconds left before the deadline (None: no limit)."""
        return None if self.deadline is None else self.deadline - time.monotonic()

    def cancelled(self):
        return self.cancel is not None and self.cancel.is_set()

    def check(self, what, limit_error=LimitReached, cancel_error=OperationCancelled):
        """Raise ``cancel_error`` once the token is set, ``limit_error`` past the deadline."""
        if self.cancelled():
            raise cancel_error(f"{what} was cancelled")
        left = self.remaining()
        if left is not None and left <= 0:
            raise limit_error(f"{what} stopped at the time limit of {self.max_seconds:g} s before it finished")

    def report(self, stage, fraction=None, message=""):
        if self.progress is not None:
            self.progress(stage, fraction, message)

    def forward(self, what="the work"):
        """Keyword arguments handing what is left of this budget to another public function."""
        self.check(what)
        left = self.remaining()
        return {"progress": self.progress, "cancel": self.cancel, "max_seconds": None if left is None else left}


def print_progress(stage, fraction, message):
    """A progress callback for headless runs: one line per report."""
    pct = "" if fraction is None else f" {100.0 * fraction:5.1f}%"
    print(f"[displacement] {stage}{pct} {message}".rstrip(), flush=True)
