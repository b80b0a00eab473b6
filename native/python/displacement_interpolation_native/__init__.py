"""The compiled transport solver of Displacement Interpolation (a plain C library).

This package only ships the shared library; ``displacement_interpolation.core`` loads it
with ctypes, so one binary serves every Python version.
"""
import os
import platform
import sys

__version__ = "0.1.0"

_NAMES = {"win32": "di_transport.dll", "darwin": "libdi_transport.dylib"}


def library_path():
    """Absolute path of the shared library for this platform inside this package. Raises
    OSError naming the platform when the package holds no library for it (for example a
    zip built for another platform)."""
    here = os.path.dirname(os.path.abspath(__file__))
    name = _NAMES.get(sys.platform, "libdi_transport.so")
    path = os.path.join(here, name)
    if not os.path.isfile(path):
        found = sorted(f for f in os.listdir(here) if f.endswith((".so", ".dll", ".dylib")))
        raise OSError(f"no native solver for {sys.platform} {platform.machine()} in {here} (expected {name}, "
                      f"found {', '.join(found) or 'none'}): install the build made for this platform")
    return path
