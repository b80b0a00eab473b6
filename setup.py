"""`pip install .` builds the native solver for this machine (zig from the build
requirements, or $CXX) and installs it beside the library, so the core works without make.
The package metadata is in pyproject.toml."""
import importlib.util
import os

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

ROOT = os.path.dirname(os.path.abspath(__file__))


def _build_wheel_module():
    spec = importlib.util.spec_from_file_location("build_wheel", os.path.join(ROOT, "native", "build_wheel.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class BuildWithNative(build_py):
    def run(self):
        super().run()
        target_dir = os.path.join(self.build_lib, "displacement_interpolation_native")
        _build_wheel_module().compile_library("host", target_dir, os.environ.get("CXX", "zig"))


class BinaryDistribution(Distribution):
    def has_ext_modules(self):  # the wheel carries a compiled library: tag it for this platform
        return True


setup(cmdclass={"build_py": BuildWithNative}, distclass=BinaryDistribution)
