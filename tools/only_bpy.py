"""An environment with only bpy, for trying the built zip as a user would (tests and benches).

    python, dists = only_bpy_environment(folder)

The venv's site-packages links bpy and what bpy itself requires from the running
environment, nothing else: no scipy, no OpenEXR, no POT, not this checkout. Everything the
add-on imports must then come from the installed zip.
"""
import importlib.metadata as md
import os
import re
import subprocess
import sys


def only_bpy_environment(folder):
    """A venv in ``folder``/only-bpy: (its python, the distributions linked into it)."""
    seen = {}

    def closure(name):
        try:
            dist = md.distribution(name)
        except md.PackageNotFoundError:
            return
        key = dist.metadata["Name"].lower()
        if key in seen:
            return
        seen[key] = dist
        for req in dist.requires or []:
            if "extra ==" not in req:
                closure(re.split(r"[<>=!~;\[ ]", req)[0])

    closure("bpy")
    venv = os.path.join(str(folder), "only-bpy")
    python = os.path.join(venv, "bin", "python")
    if not os.path.exists(python):
        subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", "--without-pip", venv],
                       check=True)
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    for dist in seen.values():
        base = dist.locate_file("")
        for top in {str(f).split("/")[0] for f in dist.files} - {"..", "__pycache__"}:
            src = os.path.join(base, top)
            if os.path.exists(src) and not os.path.exists(os.path.join(site, top)):
                os.symlink(src, os.path.join(site, top))
    return python, sorted(seen)


def clean_environment(user_resources):
    """os.environ for a child that installs the zip into ``user_resources`` (isolated from
    the machine's Blender settings) and sees no Python paths of this process."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["BLENDER_USER_RESOURCES"] = str(user_resources)
    return env


# The lines a child runs first: install and enable the zip given as argv[1].
INSTALL = """
import bpy
result = bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default", enable_on_install=True)
assert result == {"FINISHED"}, result
"""
