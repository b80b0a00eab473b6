"""Compile the native transport solver and pack it as a wheel, for any Blender platform.

    python native/build_wheel.py --target linux-x64 [--out DIR]     (also windows-x64,
                                                                     macos-arm64, macos-x64)
    python native/build_wheel.py --target host --cxx g++ --extra-flags "..."  (sanitizers)

Cross-compiling uses zig's clang (the pinned ``ziglang`` package from PyPI: no SDK, no
other toolchain). The library is plain C ABI loaded with ctypes, so the wheel is tagged
py3-none-<platform> and installs on every Python 3 (Blender 4.5's 3.11 and 5.1+'s 3.13).
Each target fixes its floor: glibc 2.28 on Linux, macOS 11.0; the tag says so.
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

# Blender platform -> (zig target, wheel platform tag, library file name)
TARGETS = {
    "linux-x64": ("x86_64-linux-gnu.2.28", "manylinux_2_28_x86_64", "libdi_transport.so"),
    "windows-x64": ("x86_64-windows-gnu", "win_amd64", "di_transport.dll"),
    "macos-arm64": ("aarch64-macos.11.0", "macosx_11_0_arm64", "libdi_transport.dylib"),
    "macos-x64": ("x86_64-macos.11.0", "macosx_11_0_x86_64", "libdi_transport.dylib"),
}
COMMON = ["-O3", "-std=c++17", "-shared", "-fvisibility=hidden", "-D_USE_MATH_DEFINES"]


def host_library_name():
    return {"win32": "di_transport.dll", "darwin": "libdi_transport.dylib"}.get(sys.platform, "libdi_transport.so")


def host_platform_tag():
    if sys.platform.startswith("linux"):
        libc, ver = platform.libc_ver()
        if libc != "glibc":
            raise SystemExit("only glibc Linux builds are supported (Blender does not install musllinux wheels)")
        major, minor = ver.split(".")[:2]
        return f"manylinux_{major}_{minor}_{platform.machine()}"
    return sysconfig.get_platform().replace("-", "_").replace(".", "_")


def zig_command():
    """zig's C++ driver from the ziglang package of this Python."""
    try:
        import ziglang  # noqa: F401
    except ImportError:
        raise SystemExit("the ziglang package is missing: pip install -r requirements-build.txt "
                         "(or build for this machine with --target host)")
    return [sys.executable, "-m", "ziglang", "c++"]


def compile_library(target, out_dir, cxx="c++", extra="", sources=None):
    """Build the shared library for a Blender platform (zig) or for this machine ("host",
    the given compiler, "zig" meaning zig for the host). ``sources``: the capi.cpp to build
    (another revision's, for bench/native_ab.py); this checkout's by default. Returns its path."""
    os.makedirs(out_dir, exist_ok=True)
    files = [sources] if sources else SOURCES
    if target == "host":
        name = host_library_name()
        out = os.path.join(out_dir, name)
        if cxx == "zig":
            cmd = zig_command() + ["-target", "native", *COMMON, "-fPIC", "-pthread", *files, "-o", out]
        else:
            cmd = [cxx, *COMMON, "-fPIC", "-pthread", *files, "-o", out]
            if sys.platform.startswith("linux"):
                # Blender and other hosts bring their own libstdc++; don't depend on one.
                cmd[1:1] = ["-static-libstdc++", "-static-libgcc"]
    else:
        triple, _, name = TARGETS[target]
        out = os.path.join(out_dir, name)
        cmd = zig_command() + ["-target", triple, *COMMON, "-s", *files, "-o", out]
        if target.startswith("linux"):
            cmd[-3:-3] = ["-fPIC", "-pthread"]
    cmd += shlex.split(extra)
    print(" ".join(cmd), flush=True)
    subprocess.check_call(cmd)
    return out


def _record_line(name, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def pack_wheel(library, out_dir, plat_tag):
    tag = f"py3-none-{plat_tag}"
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
    ap.add_argument("--target", default="linux-x64", choices=[*TARGETS, "host"])
    ap.add_argument("--out", default=os.path.join(HERE, "..", "build", "wheels"))
    ap.add_argument("--build-dir", default=os.path.join(HERE, "..", "build", "native"))
    ap.add_argument("--cxx", default=os.environ.get("CXX", "c++"), help="compiler for --target host ('zig' for zig)")
    ap.add_argument("--extra-flags", default="")
    args = ap.parse_args()
    build_dir = os.path.join(os.path.abspath(args.build_dir), args.target)
    lib = compile_library(args.target, build_dir, args.cxx, args.extra_flags)
    tag = host_platform_tag() if args.target == "host" else TARGETS[args.target][1]
    print(pack_wheel(lib, os.path.abspath(args.out), tag))


if __name__ == "__main__":
    main()
