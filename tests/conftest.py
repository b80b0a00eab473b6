"""Fixtures and hooks (shared helpers live in helpers.py)."""
import glob
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import settings

from helpers import PLATFORMS, ROOT, truthy


def pytest_sessionstart(session):
    """In CI (CI=true) a bpy that cannot be imported is an error, not a reason to skip the
    Blender tests (checked in a child process, so this one stays untouched)."""
    if truthy("CI"):
        proc = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise pytest.UsageError(f"CI=true but bpy cannot be imported: {proc.stderr.strip()[-2000:]}")


# Hypothesis: derandomized (the same examples on every run and machine) unless the long
# fuzz is asked for (make fuzz sets DI_FUZZ_EXAMPLES).
settings.register_profile("fixed", derandomize=True, database=None, deadline=None)
settings.register_profile("long", deadline=None)
settings.load_profile("long" if os.environ.get("DI_FUZZ_EXAMPLES") else "fixed")


@pytest.fixture(scope="module")
def fresh_addon():
    """An empty Blender scene with the add-on registered, for one test module."""
    import bpy

    import displacement_interpolation as di

    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    yield
    di.unregister()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def zips(tmp_path_factory):
    """The extension zips as `make extension` builds them, one per platform."""
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "build_extension.py"), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    found = {p: glob.glob(str(out / f"displacement_interpolation-*-{p.replace('-', '_')}.zip")) for p in PLATFORMS}
    assert all(len(v) == 1 for v in found.values()), found
    return {p: v[0] for p, v in found.items()}
