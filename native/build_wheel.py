"""Compile the native transport solver and pack it as a wheel.

    python native/build_wheel.py [--out DIR] [--cxx g++] [--extra-flags "..."]

The library is plain C ABI (loaded with ctypes), so the wheel is tagged py3-none-<platform>
and installs on every Python 3 (Blender 4.5's 3.11 and 5.1+'s 3.13 alike). On Linux the
platform tag is manylinux_<glibc of the build machine>; build on an older glibc (for
example in the manylinux_2_28 image, see .github/workflows/wheels.yml) to cover older systems.
"""
import argparse
import base64
import hashlib
import os
import platform
import shlex
import subprocess
import sys
import sysconfig
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
DIST = "displacement_interpolation_native"
VERSION = "0.1.0"
SOURCES = [os.path.join(HERE, "src", "capi.cpp")]


def library_name():
    return {"win32": "di_transport.dll", "darwin": "libdi_transport.dylib"}.get(sys.platform, "libdi_transport.so")


def platform_tag():
    if sys.platform.startswith("linux"):
        libc, ver = platform.libc_ver()
        if libc != "glibc":
            raise SystemExit("only glibc Linux builds are supported (Blender does not install musllinux wheels)")
        major, minor = ver.split(".")[:2]
        return f"manylinux_{major}_{minor}_{platform.machine()}"
    return sysconfig.get_platform().replace("-", "_").replace(".", "_")


def compile_library(out_dir, cxx, extra):
    os.makedirs(out_dir, exist_ok=True)
    target = os.path.join(out_dir, library_name())
    if sys.platform == "win32":
        cmd = ["cl", "/O2", "/EHsc", "/std:c++17", "/LD", *SOURCES, f"/Fe:{target}"]
    else:
        cmd = [cxx, "-O3", "-std=c++17", "-fPIC", "-shared", "-fvisibility=hidden", "-pthread", *SOURCES, "-o", target]
        if sys.platform.startswith("linux"):
            # Blender and other hosts bring their own libstdc++; don't depend on one.
            cmd[1:1] = ["-static-libstdc++", "-static-libgcc"]
    cmd += shlex.split(extra)
    print(" ".join(cmd), flush=True)
    subprocess.check_call(cmd)
    return target


def _record_line(name, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def pack_wheel(library, out_dir):
    tag = f"py3-none-{platform_tag()}"
    wheel_name = f"{DIST}-{VERSION}-{tag}.whl"
    dist_info = f"{DIST}-{VERSION}.dist-info"
    with open(os.path.join(HERE, "python", DIST, "__init__.py"), "rb") as fh:
        init_py = fh.read()
    with open(library, "rb") as fh:
        lib_bytes = fh.read()
    metadata = (f"Metadata-Version: 2.1\nName: {DIST.replace('_', '-')}\nVersion: {VERSION}\n"
                "Summary: Native network simplex of Displacement Interpolation\nLicense: GPL-3.0-or-later\n"
                "Requires-Python: >=3.8\n").encode()
    wheel_meta = f"Wheel-Version: 1.0\nGenerator: build_wheel.py\nRoot-Is-Purelib: false\nTag: {tag}\n".encode()
    files = [
        (f"{DIST}/__init__.py", init_py),
        (f"{DIST}/{os.path.basename(library)}", lib_bytes),
        (f"{dist_info}/METADATA", metadata),
        (f"{dist_info}/WHEEL", wheel_meta),
        (f"{dist_info}/top_level.txt", f"{DIST}\n".encode()),
    ]
    record = "\n".join([_record_line(n, d) for n, d in files] + [f"{dist_info}/RECORD,,", ""]).encode()
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, wheel_name)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files + [(f"{dist_info}/RECORD", record)]:
            info = zipfile.ZipInfo(name, date_time=(2026, 1, 1, 0, 0, 0))
            info.external_attr = (0o755 if name.endswith((".so", ".dylib", ".dll")) else 0o644) << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, data)
    return path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(HERE, "..", "build", "wheels"))
    ap.add_argument("--build-dir", default=os.path.join(HERE, "..", "build", "native"))
    ap.add_argument("--cxx", default=os.environ.get("CXX", "g++"))
    ap.add_argument("--extra-flags", default="")
    args = ap.parse_args()
    lib = compile_library(os.path.abspath(args.build_dir), args.cxx, args.extra_flags)
    print(pack_wheel(lib, os.path.abspath(args.out)))


if __name__ == "__main__":
    main()
