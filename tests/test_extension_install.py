"""The built extension zip installs into bpy, enables, and its own bundled native solver
(not the developer copy in this venv) solves a problem inside Blender."""
import glob
import json
import os
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

pytest.importorskip("bpy")

INSIDE_BLENDER = textwrap.dedent(r"""
    import importlib.machinery, json, os, sys
    user = os.environ["BLENDER_USER_RESOURCES"]

    class OnlyFromExtension:
        # Hide the venv's developer installs, so imports can only be satisfied by what the
        # extension installed under the isolated user resources.
        names = ("displacement_interpolation_native", "displacement_interpolation")
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] not in self.names:
                return None
            paths = [p for p in (path or sys.path) if os.path.abspath(p).startswith(user)]
            spec = importlib.machinery.PathFinder.find_spec(name, paths)
            if spec is None:
                raise ModuleNotFoundError(f"{name} not found under {user}")
            return spec
    sys.meta_path.insert(0, OnlyFromExtension())

    import bpy
    zip_path = sys.argv[1]
    result = bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default", enable_on_install=True)
    import addon_utils
    mod_name = "bl_ext.user_default.displacement_interpolation"
    enabled = mod_name in {m.module for m in bpy.context.preferences.addons}
    import importlib
    transport = importlib.import_module(mod_name + ".core.transport")
    import displacement_interpolation_native as native
    import numpy as np
    rng = np.random.default_rng(0)
    x, y = rng.random((300, 2)), rng.random((300, 2))
    res = transport.assign(x, y)
    C = ((x[:, None] - y[None]) ** 2).sum(-1)
    from scipy.optimize import linear_sum_assignment
    import scipy
    r, c = linear_sum_assignment(C)
    print("RESULT " + json.dumps({
        "op": sorted(result), "enabled": enabled, "native": native.library_path(),
        "cost": float(C[np.arange(300), res.perm].sum()), "oracle": float(C[r, c].sum()),
        "python": sys.version_info[:2], "scipy": scipy.__file__,
    }))
""")


def test_extension_zip_installs_and_solves(tmp_path):
    out = tmp_path / "dist"
    subprocess.run([sys.executable, os.path.join(ROOT, "tools", "build_extension.py"), "--out", str(out)],
                   check=True, capture_output=True, text=True)
    zips = glob.glob(str(out / "displacement_interpolation-*.zip"))
    assert len(zips) == 1
    user = tmp_path / "user"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(user))
    script = tmp_path / "inside.py"
    script.write_text(INSIDE_BLENDER)
    proc = subprocess.run([sys.executable, str(script), zips[0]], env=env, capture_output=True, text=True, timeout=600)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    info = json.loads(lines[-1][len("RESULT "):])
    assert info["op"] == ["FINISHED"]
    assert info["enabled"]
    assert info["native"].startswith(str(user)), info["native"]
    assert info["cost"] == pytest.approx(info["oracle"], rel=1e-9)
    assert tuple(info["python"]) == sys.version_info[:2]
