"""One error hierarchy for the library. The add-on reports ``DisplacementError`` (and its
subclasses) to the user; anything else is a bug and shows a traceback.

    DisplacementError
    ├── InputError (also a ValueError): an argument, file or value cannot be used
    │   ├── TransportInputError, EnvmapError, StippleError, InterpolationError
    ├── SolverError (also a RuntimeError): the solver stopped before the optimum
    │   └── SolverLimitReached
    ├── ResourceError (also a MemoryError): not enough memory for the problem
    └── OperationCancelled: a cancel token was set
        └── SolverCancelled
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


class SolverError(DisplacementError, RuntimeError):
    """The transport solver stopped before reaching the optimum."""


class SolverLimitReached(SolverError):
    """The solve stopped on an explicit iteration or time limit before reaching optimality."""


class ResourceError(DisplacementError, MemoryError):
    """Not enough memory for the requested problem; the message gives the estimate."""


class OperationCancelled(DisplacementError):
    """A cancel token was set while work was running."""


class SolverCancelled(OperationCancelled):
    """The solve was cancelled through its cancel token."""
