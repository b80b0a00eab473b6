"""Progress reporting and cancellation shared by every long-running core function.

A progress callback is ``progress(stage: str, fraction: float | None, message: str)``;
``fraction`` is None when the amount of work left is unknown (e.g. simplex pivots).
A cancel token is any object with ``is_set()`` (a ``threading.Event`` works).
"""
import threading

from .errors import OperationCancelled


class CancelToken(threading.Event):
    """A threading.Event with a clearer name for its one job."""

    def cancel(self):
        self.set()


def check_cancel(cancel, what):
    if cancel is not None and cancel.is_set():
        raise OperationCancelled(f"{what} was cancelled")


def report(progress, stage, fraction=None, message=""):
    if progress is not None:
        progress(stage, fraction, message)


def print_progress(stage, fraction, message):
    """A progress callback for headless runs: one line per report."""
    pct = "" if fraction is None else f" {100.0 * fraction:5.1f}%"
    print(f"[displacement] {stage}{pct} {message}".rstrip(), flush=True)
