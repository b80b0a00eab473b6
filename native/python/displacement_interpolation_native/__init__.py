"""The compiled transport solver of Displacement Interpolation (a plain C library).

This package only ships the shared library; ``displacement_interpolation.core`` loads it
with ctypes, so one binary serves every Python version.
"""
import os
import sys

__version__ = "0.1.0"

_NAMES = {"win32": "di_transport.dll", "darwin": "libdi_transport.dylib"}


def library_path():
    """Absolute path of the shared library inside this package."""
    name = _NAMES.get(sys.platform, "libdi_transport.so")
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), name)
