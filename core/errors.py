"""One error hierarchy for the library. The add-on reports ``DisplacementError`` (and its
subclasses) to the user; anything else is a bug and shows a traceback.

    DisplacementError
    ├── InputError (also a ValueError): an argument, file or value cannot be used
    │   ├── TransportInputError, EnvmapError, StippleError, InterpolationError, ColourError
    ├── LimitReached: a time or iteration limit ended the work before its result
    │   └── SolverLimitReached (also a SolverError)
    ├── SolverError (also a RuntimeError): the solver stopped before the optimum
    │   └── NativeError: the native library reported an internal error (a bug in it)
    ├── NativeUnavailable (also an ImportError): the compiled solver cannot be loaded
    ├── ResourceError (also a MemoryError): not enough memory for the problem
    └── OperationCancelled: a cancel token was set
        └── SolverCancelled

``InputWarning`` (a UserWarning) says that input was repaired, not refused (NaN pixels of a
map set to 0, for instance).
"""


class DisplacementError(Exception):
    """Base of every error the library raises on purpose."""


class InputError(DisplacementError, ValueError):
    """An argument, file or value cannot be used; the message names it."""


class TransportInputError(InputError):
    """An argument of transport.solve/assign is malformed; the message names it."""


class EnvmapError(InputError):
    """A map file or array cannot be used; the message names the file or the value."""


class StippleError(InputError):
    """Bad image or stippling parameters; the message names the value."""


class InterpolationError(InputError):
    """Bad samples, values or parameters for displacement interpolation."""


class ColourError(InputError):
    """An image or setting colour transfer cannot use; the message names it."""


class LimitReached(DisplacementError):
    """A time (or iteration) limit ended the work before it had its result."""


class SolverError(DisplacementError, RuntimeError):
    """The transport solver stopped before reaching the optimum."""


class SolverLimitReached(SolverError, LimitReached):
    """The solve stopped on an explicit iteration or time limit before reaching optimality."""


class NativeError(SolverError):
    """The native library reported an internal error: a bug in it, not in the caller's input."""


class NativeUnavailable(DisplacementError, ImportError):
    """The compiled solver is not installed or cannot be loaded on this platform."""


class ResourceError(DisplacementError, MemoryError):
    """Not enough memory for the requested problem; the message gives the estimate."""


class OperationCancelled(DisplacementError):
    """A cancel token was set while work was running."""


class SolverCancelled(OperationCancelled):
    """The solve was cancelled through its cancel token."""


class InputWarning(UserWarning):
    """Input was repaired rather than refused; the message says what and how much."""
