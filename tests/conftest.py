"""Shared test helpers. Tests import the installed package `displacement_interpolation`."""
import glob
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import settings

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Demo and test material (sky baking, the paper's figure inputs) lives with the examples,
# outside the shipped add-on.
sys.path.insert(0, os.path.join(ROOT, "example_scenes"))


def _truthy(name):
    return os.environ.get(name, "").strip().lower() in ("1", "true", "yes", "on")


def pytest_sessionstart(session):
    """In CI (CI=true) a bpy that cannot be imported is an error, not a reason to skip the
    Blender tests (checked in a child process, so this one stays untouched)."""
    if _truthy("CI"):
        proc = subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise pytest.UsageError(f"CI=true but bpy cannot be imported: {proc.stderr.strip()[-2000:]}")


# Hypothesis: derandomized (the same examples on every run and machine) unless the long
# fuzz is asked for (make fuzz sets DI_FUZZ_EXAMPLES).
settings.register_profile("fixed", derandomize=True, database=None, deadline=None)
settings.register_profile("long", deadline=None)
settings.load_profile("long" if os.environ.get("DI_FUZZ_EXAMPLES") else "fixed")
FUZZ_EXAMPLES = int(os.environ.get("DI_FUZZ_EXAMPLES", "400"))


def bundled_world_maps():
    """Folder of the CC0 HDRIs that ship inside the bpy wheel, found without importing bpy
    (pure-numpy tests read them with OpenEXR)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        if _truthy("CI"):
            raise RuntimeError("bpy is not installed, so its bundled maps are missing")
        pytest.skip("bpy (and the maps its wheel ships) is not installed")
    found = glob.glob(os.path.join(spec.submodule_search_locations[0], "*", "datafiles", "studiolights", "world"))
    assert found, f"no studiolights/world folder under {spec.submodule_search_locations[0]}"
    return found[0]


def check_certificate(res, C, a, b, rtol=1e-9):
    """Independent optimality check, in numpy: primal feasibility, dual feasibility over all
    pairs, complementary slackness on the plan, zero duality gap, basis size."""
    n, m = C.shape
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    assert res.status == "optimal"
    assert len(res.source) <= n + m - 1, "more plan entries than a basis has"
    assert (res.mass > 0).all()
    total = a.sum()
    row = np.bincount(res.source, weights=res.mass, minlength=n)
    col = np.bincount(res.target, weights=res.mass, minlength=m)
    assert np.abs(row - a).max() <= 1e-12 * total
    assert np.abs(col - b).max() <= 1e-12 * total
    # Rounding allowance: relative to the magnitudes in each constraint (no absolute floor,
    # so a violation on tiny costs next to huge ones is not excused).
    scale = np.abs(C) + np.abs(res.u)[:, None] + np.abs(res.v)[None, :]
    slack = C - res.u[:, None] - res.v[None, :]
    assert (slack >= -rtol * scale).all(), f"dual infeasible by {slack.min()}"
    on_plan = slack[res.source, res.target]
    assert (np.abs(on_plan) <= rtol * scale[res.source, res.target]).all(), "complementary slackness fails"
    primal = float(np.sum(res.mass * C[res.source, res.target]))  # the cost recomputed from the plan
    dual = float(a @ res.u + b @ res.v)
    assert abs(primal - res.cost) <= 1e-12 * abs(primal) + 1e-300
    gap_scale = float(np.sum(res.mass * scale[res.source, res.target])) + 1e-300
    assert abs(primal - dual) <= rtol * gap_scale, f"duality gap {primal - dual}"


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


def random_masses(rng, n, m, floor):
    """Points in the unit square and masses floor + U(0, 1), each side normalised to 1
    (drawn in this order: x, y, a, b)."""
    x, y = rng.random((n, 2)), rng.random((m, 2))
    a, b = rng.random(n) + floor, rng.random(m) + floor
    return x, y, a / a.sum(), b / b.sum()


def fill_list(target, entries):
    """Set a Displacement panel list ("MAPS" or "IMAGES") to (path, frame) entries through
    the list operators, as clicks (or a script) would."""
    import bpy

    from displacement_interpolation.addon import props

    st = bpy.context.scene.di_settings
    getattr(st, props.LISTS[target][0]).clear()
    for path, frame in entries:
        assert bpy.ops.di.list_add(target=target, filepath=str(path), frame=frame) == {"FINISHED"}


def blender_pixels(path):
    """RGB pixels of a file through Blender's own loader, top row first (as the operators
    read them); the image is not kept."""
    from sky_bake import read_pixels

    return read_pixels(path)


PLATFORMS = ("linux-x64", "windows-x64", "macos-arm64", "macos-x64")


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


def zig(*args, cwd=None):
    """Run zig's C++ compiler (the ziglang wheel): the platform builds and the native test
    programs."""
    subprocess.run([sys.executable, "-m", "ziglang", "c++", *args], check=True, capture_output=True, cwd=cwd)


def shipped_library(zip_path, dest):
    """The native library exactly as a zip ships it (inside its solver wheel)."""
    import io
    import zipfile

    with zipfile.ZipFile(zip_path) as zf:
        wheel = [n for n in zf.namelist() if n.startswith("wheels/displacement_interpolation_native-")]
        assert len(wheel) == 1, wheel
        with zipfile.ZipFile(io.BytesIO(zf.read(wheel[0]))) as whl:
            lib = [n for n in whl.namelist() if n.endswith((".so", ".dll", ".dylib"))]
            assert len(lib) == 1, lib
            path = os.path.join(dest, os.path.basename(lib[0]))
            with open(path, "wb") as fh:
                fh.write(whl.read(lib[0]))
    return path
