"""Helpers the tests share (import them from here; conftest.py holds only fixtures and
hooks). Tests import the installed package `displacement_interpolation`."""
import glob
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# Demo and test material (sky baking, the paper's figure inputs) lives with the examples,
# outside the shipped add-on.
sys.path.insert(0, os.path.join(ROOT, "example_scenes"))
FUZZ_EXAMPLES = int(os.environ.get("DI_FUZZ_EXAMPLES", "400"))
PLATFORMS = ("linux-x64", "windows-x64", "macos-arm64", "macos-x64")


def truthy(name):
    return os.environ.get(name, "").strip().lower() in ("1", "true", "yes", "on")


def bundled_world_maps():
    """Folder of the CC0 HDRIs that ship inside the bpy wheel, found without importing bpy
    (pure-numpy tests read them with OpenEXR)."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        if truthy("CI"):
            raise RuntimeError("bpy is not installed, so its bundled maps are missing")
        pytest.skip("bpy (and the maps its wheel ships) is not installed")
    found = glob.glob(os.path.join(spec.submodule_search_locations[0], "*", "datafiles", "studiolights", "world"))
    assert found, f"no studiolights/world folder under {spec.submodule_search_locations[0]}"
    return found[0]



def certified(res, a, b, x=None, y=None, rtol=1e-9, **problem):
    """transport.verify over all pairs, asserted: the certificate, checked independently of
    the solver (marginals, slackness, the cost from the plan, dual feasibility)."""
    from displacement_interpolation.core import transport

    cert = transport.verify(res, a, b, x, y, rtol=rtol, **problem)
    assert cert.ok, cert
    return cert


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



def render_pixels(scene, path, frame=None):
    """Render the scene (at ``frame``) to ``path`` and read it back through Blender's loader:
    RGBA float pixels, top row first (linear when the file format is OPEN_EXR)."""
    import bpy

    if frame is not None:
        scene.frame_set(frame)
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(str(path))
    try:
        px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(px)
        return px.reshape(img.size[1], img.size[0], 4)[::-1].copy()
    finally:
        bpy.data.images.remove(img)


def zig(*args, cwd=None):
    """Run zig's C++ compiler (the ziglang wheel): the platform builds and the native test
    programs."""
    subprocess.run([sys.executable, "-m", "ziglang", "c++", *args], check=True, capture_output=True, cwd=cwd)


def run_native_check(name, folder, pattern):
    """Build native/tests/<name>.cpp with zig, run it; (return code, stdout, the rows of
    numbers its lines matching ``pattern`` report)."""
    import re

    exe = os.path.join(str(folder), name)
    zig("-O2", "-std=c++17", os.path.join(ROOT, "native", "tests", f"{name}.cpp"), "-o", exe)
    run = subprocess.run([exe], capture_output=True, text=True)
    return run.returncode, run.stdout, [tuple(map(float, m)) for m in re.findall(pattern, run.stdout)]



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
