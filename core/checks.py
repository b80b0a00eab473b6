"""Argument checks shared by the public functions. Each raises the caller's error class
(a subclass of errors.InputError) with a message that names the argument and what it got,
before any work starts."""
import numbers

import numpy as np


def describe(value):
    """A short account of a bad value for a message."""
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    text = repr(value)
    return text if len(text) <= 60 else f"a {type(value).__name__}"


def array(value, name, error, *, ndims=None, dtype=np.float64, finite=True):
    """``value`` as a C-contiguous numpy array of ``dtype`` with one of the dimension counts
    ``ndims`` and (for floats, by default) only finite entries."""
    if value is None:
        raise error(f"{name} is missing (got None)")
    try:
        arr = np.ascontiguousarray(np.asarray(value, dtype=dtype))
    except (TypeError, ValueError, OverflowError):
        raise error(f"{name} must be an array of numbers, got {describe(value)}") from None
    if ndims is not None and arr.ndim not in ndims:
        want = " or ".join(f"{d}-D" for d in ndims)
        raise error(f"{name} must be a {want} array, got shape {arr.shape}")
    if finite and arr.dtype.kind == "f":
        bad = ~np.isfinite(arr)
        if bad.any():
            first = tuple(int(k) for k in np.unravel_index(int(np.argmax(bad)), arr.shape))
            raise error(f"{name} has {int(bad.sum())} non-finite value(s), the first at index "
                        f"{first[0] if len(first) == 1 else first}")
    return arr


def number(value, name, error, *, low=None, high=None, low_open=False, high_open=False):
    """A finite real number within [low, high] (open ends where asked), as a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise error(f"{name} must be a number, got {describe(value)}")
    v = float(value)
    if not np.isfinite(v):
        raise error(f"{name} must be finite, got {value!r}")
    below = low is not None and (v <= low if low_open else v < low)
    above = high is not None and (v >= high if high_open else v > high)
    if below or above:
        if low is not None and high is not None:
            span = f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        elif low is not None:
            span = f"{'>' if low_open else '>='} {low:g}"
        else:
            span = f"{'<' if high_open else '<='} {high:g}"
        raise error(f"{name} must be {span}, got {value!r}")
    return v


def integer(value, name, error, *, low=None, high=None):
    """A whole number within [low, high] (a float with no fraction is accepted), as an int."""
    if isinstance(value, (bool, np.bool_)):
        raise error(f"{name} must be a whole number, got {value!r}")
    if isinstance(value, numbers.Integral):
        v = int(value)
    elif isinstance(value, numbers.Real) and np.isfinite(float(value)) and float(value).is_integer():
        v = int(value)
    else:
        raise error(f"{name} must be a whole number, got {describe(value)}")
    if (low is not None and v < low) or (high is not None and v > high):
        span = f"from {low} to {high}" if low is not None and high is not None else \
            (f">= {low}" if low is not None else f"<= {high}")
        raise error(f"{name} must be {span}, got {value!r}")
    return v


def choice(value, name, error, options):
    if not isinstance(value, str) or value not in options:
        raise error(f"{name} must be one of {', '.join(repr(o) for o in options)}, got {describe(value)}")
    return value


def flag(value, name, error):
    if not isinstance(value, (bool, np.bool_)):
        raise error(f"{name} must be True or False, got {describe(value)}")
    return bool(value)
