"""Build the installable Blender extension zip with Blender's own extension tooling.

    python tools/build_extension.py --out dist      (run with a Python that has bpy)

Stages a copy of the extension root, adds the wheels (our native solver, scipy for
Python 3.11 and 3.13 unmodified from PyPI; numpy is Blender's own), lists them in the staged
manifest, validates strictly and builds one zip per platform.
"""
import argparse
import glob
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCIPY = "scipy==1.17.1"
# (Blender platform, pip platform tags, native wheel tag glob)
PLATFORMS = {"linux-x64": (["manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64"], "x86_64")}
PYTHONS = ["3.11", "3.13"]
SKIP = {".git", ".venv", "build", "dist", "out", "__pycache__", ".pytest_cache", ".hypothesis"}


def download_scipy(cache, pip_platforms, arch):
    os.makedirs(cache, exist_ok=True)
    found = []
    for ver in PYTHONS:
        tag = "cp" + ver.replace(".", "")
        pattern = os.path.join(cache, f"scipy-{SCIPY.split('==')[1]}-{tag}-{tag}-*{arch}.whl")
        have = glob.glob(pattern)
        if not have:
            cmd = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
                   "--python-version", ver, "-d", cache, SCIPY]
            for pp in pip_platforms:
                cmd += ["--platform", pp]
            subprocess.check_call(cmd)
            have = glob.glob(pattern)
        if not have:
            raise SystemExit(f"no scipy wheel for Python {ver} on {pip_platforms}")
        found.append(sorted(have)[-1])
    return found


def stage(staging, wheels):
    if os.path.exists(staging):
        shutil.rmtree(staging)
    shutil.copytree(ROOT, staging, ignore=lambda d, names: [n for n in names if n in SKIP])
    wheel_dir = os.path.join(staging, "wheels")
    os.makedirs(wheel_dir)
    for w in wheels:
        shutil.copy2(w, wheel_dir)
    manifest = os.path.join(staging, "blender_manifest.toml")
    with open(manifest) as fh:
        text = fh.read()
    listed = ",\n".join(f'  "./wheels/{os.path.basename(w)}"' for w in wheels)
    text, count = re.subn(r"^wheels = \[\]", f"wheels = [\n{listed},\n]", text, flags=re.M)
    if count != 1:
        raise SystemExit("blender_manifest.toml must contain the line 'wheels = []'")
    with open(manifest, "w") as fh:
        fh.write(text)


def blender_cli(args):
    import bpy  # noqa: F401  (puts Blender's bundled add-ons on sys.path)
    from bl_pkg import bl_extension_cli

    code = bl_extension_cli.cli_extension_handler(args)
    if code:
        raise SystemExit(f"blender extension {' '.join(args)} failed with {code}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "dist"))
    args = ap.parse_args()
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    wheels = []
    for plat, (pip_platforms, arch) in PLATFORMS.items():
        native = glob.glob(os.path.join(ROOT, "build", "wheels", f"displacement_interpolation_native-*{arch}.whl"))
        if not native:
            raise SystemExit(f"no native solver wheel for {plat} in build/wheels (run 'make native')")
        wheels += native + download_scipy(os.path.join(ROOT, "build", "wheel-cache"), pip_platforms, arch)
    staging = os.path.join(ROOT, "build", "extension", "displacement_interpolation")
    stage(staging, wheels)
    blender_cli(["validate", staging])
    blender_cli(["build", "--source-dir", staging, "--output-dir", out, "--split-platforms"])
    for z in sorted(glob.glob(os.path.join(out, "displacement_interpolation-*.zip"))):
        print(z)


if __name__ == "__main__":
    main()
