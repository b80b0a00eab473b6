"""Build the installable Blender extension zips, one per platform, with Blender's own tooling.

    python tools/build_extension.py --out dist      (run with a Python that has bpy)

Stages a copy of the extension root, adds the wheels (our native solver for each platform;
scipy and OpenEXR for Python 3.11 and 3.13 of each platform, unmodified from PyPI; numpy is
Blender's own), lists them in the staged manifest, validates strictly and builds one zip per
platform (Blender's --split-platforms keeps each zip's wheels and manifest to its platform).
"""
import argparse
import glob
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
THIRD_PARTY = ["scipy==1.17.1", "OpenEXR==3.5.3"]
# Blender platform -> (pip platform tags to accept, native wheel tag)
PLATFORMS = {
    "linux-x64": (["manylinux_2_28_x86_64", "manylinux_2_27_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"],
                  "manylinux_2_28_x86_64"),
    "windows-x64": (["win_amd64"], "win_amd64"),
    "macos-arm64": ([f"macosx_{v}_arm64" for v in ("11_0", "12_0", "13_0", "14_0")], "macosx_11_0_arm64"),
    "macos-x64": ([f"macosx_{v}_x86_64" for v in ("10_13", "10_14", "10_15", "11_0", "12_0", "13_0", "14_0")],
                  "macosx_11_0_x86_64"),
}
PYTHONS = ["3.11", "3.13"]
SKIP = {".git", ".venv", "build", "dist", "out", "__pycache__", ".pytest_cache", ".hypothesis"}


def download(cache, requirement, python, pip_platforms):
    """The one wheel of `requirement` for this Python and platform, from PyPI (cached)."""
    name, version = requirement.split("==")
    tag = "cp" + python.replace(".", "")
    pattern = os.path.join(cache, f"{name.lower()}-{version}-{tag}-{tag}-*.whl")
    plat_ok = lambda path: any(p in os.path.basename(path) for p in pip_platforms)  # noqa: E731
    have = [w for w in glob.glob(pattern) if plat_ok(w)]
    if not have:
        cmd = [sys.executable, "-m", "pip", "download", "-q", "--no-deps", "--only-binary=:all:",
               "--python-version", python, "-d", cache, requirement]
        for pp in pip_platforms:
            cmd += ["--platform", pp]
        subprocess.check_call(cmd)
        have = [w for w in glob.glob(pattern) if plat_ok(w)]
    if not have:
        raise SystemExit(f"no {requirement} wheel for Python {python} on {pip_platforms}")
    return sorted(have)[0]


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
    cache = os.path.join(ROOT, "build", "wheel-cache")
    wheels = []
    for plat, (pip_platforms, native_tag) in PLATFORMS.items():
        native = glob.glob(os.path.join(ROOT, "build", "wheels", f"displacement_interpolation_native-*-{native_tag}.whl"))
        if len(native) != 1:
            raise SystemExit(f"no native solver wheel for {plat} ({native_tag}) in build/wheels (run 'make native')")
        wheels += native
        wheels += [download(cache, req, py, pip_platforms) for req in THIRD_PARTY for py in PYTHONS]
    staging = os.path.join(ROOT, "build", "extension", "displacement_interpolation")
    stage(staging, wheels)
    blender_cli(["validate", staging])
    for old in glob.glob(os.path.join(out, "displacement_interpolation-*.zip")):
        os.remove(old)
    blender_cli(["build", "--source-dir", staging, "--output-dir", out, "--split-platforms"])
    for z in sorted(glob.glob(os.path.join(out, "displacement_interpolation-*.zip"))):
        print(z)


if __name__ == "__main__":
    main()
