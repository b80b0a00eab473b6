"""The solver binaries of the other platforms, exactly as their zips ship them: the Windows
DLL solves problems under wine through the C API and gives the costs computed on Linux; the
macOS dylibs are checked from their Mach-O headers (architecture, minimum OS, exported C
API); the Linux library needs no glibc newer than 2.28."""
import os
import re
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest

from helpers import ROOT, shipped_library, zig
from displacement_interpolation.core import transport as tr

BINDING = open(os.path.join(ROOT, "core", "_native.py")).read()
API_SYMBOLS = sorted(set(re.findall(r"\b(di_[a-z_]+)\b", BINDING)) - {"di_request", "di_result"})


def test_binding_uses_the_documented_api():
    header = open(os.path.join(ROOT, "native", "src", "capi.h")).read()
    assert API_SYMBOLS and all(f"{name}(" in header for name in API_SYMBOLS), API_SYMBOLS


def problems(rng):
    """Random problems (dense, |x-y|^2, sphere) with their optimal costs solved here."""
    out = []
    for k in range(9):
        n, m = int(rng.integers(5, 160)), int(rng.integers(5, 160))
        a, b = rng.random(n) + 0.05, rng.random(m) + 0.05
        a, b = a / a.sum(), b / b.sum()
        kind = k % 3
        if kind == 0:
            C = rng.random((n, m)) * 10
            out.append((0, a, b, 0, 1.0, [C.ravel()], tr.solve(a, b, cost=C).cost))
        elif kind == 1:
            x, y = rng.random((n, 2)), rng.random((m, 2))
            out.append((1, a, b, 2, 2.0, [x.ravel(), y.ravel()], tr.solve(a, b, x, y, multiscale=False).cost))
        else:
            x, y = rng.normal(size=(n, 3)), rng.normal(size=(m, 3))
            x /= np.linalg.norm(x, axis=1, keepdims=True)
            y /= np.linalg.norm(y, axis=1, keepdims=True)
            out.append((2, a, b, 3, 2.0, [x.ravel(), y.ravel()], tr.solve(a, b, x, y, metric="sphere").cost))
    return out


def write_problems(path, probs):
    with open(path, "w") as fh:
        fh.write(f"{len(probs)}\n")
        for metric, a, b, dim, p, arrays, _ in probs:
            fh.write(f"{metric} {len(a)} {len(b)} {dim} {p!r}\n")
            for arr in (a, b, *arrays):
                fh.write(" ".join(repr(float(v)) for v in arr) + "\n")


def test_windows_dll_solves_under_wine(zips, tmp_path, rng):
    wine = shutil.which("wine") or shutil.which("wine64")
    if wine is None:
        pytest.skip("wine is not installed (apt-get install wine64): the Windows DLL is not run here")
    dll = shipped_library(zips["windows-x64"], tmp_path)
    assert os.path.basename(dll) == "di_transport.dll" and open(dll, "rb").read(2) == b"MZ"
    exe = str(tmp_path / "driver.exe")
    zig("-target", "x86_64-windows-gnu", "-O2", "-std=c++17", os.path.join(ROOT, "native", "tests", "c_api_driver.cpp"),
        "-o", exe)
    probs = problems(rng)
    write_problems(tmp_path / "problems.txt", probs)
    env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all")
    proc = subprocess.run([wine, exe, dll, str(tmp_path / "problems.txt")], capture_output=True, text=True,
                          env=env, timeout=600, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    lines = [ln for ln in proc.stdout.splitlines() if ln.strip()]
    abi = re.search(r"ABI_VERSION = (\d+)", BINDING).group(1)
    assert lines[0] == f"abi {abi}"  # the DLL has the layout the binding expects
    rows = lines[1:1 + len(probs)]
    for (metric, a, b, *_, linux_cost), row in zip(probs, rows):
        status, cost, nnz = row.split()
        assert int(status) == 0, row
        assert float(cost) == pytest.approx(linux_cost, rel=1e-12, abs=0), (metric, row, linux_cost)
        assert 0 < int(nnz) <= len(a) + len(b) - 1
    assert lines[1 + len(probs)] == "cancelled 3"
    assert lines[2 + len(probs)].startswith("invalid -1 ") and "at least one source" in lines[2 + len(probs)]


# --- Mach-O ----------------------------------------------------------------------------
CPU = {"macos-arm64": 0x0100000C, "macos-x64": 0x01000007}
LC_SYMTAB, LC_BUILD_VERSION, LC_LOAD_DYLIB = 0x2, 0x32, 0xC


def macho(path):
    """Header fields, minimum macOS, linked libraries and exported symbols of a 64-bit Mach-O."""
    data = open(path, "rb").read()
    magic, cputype, _, filetype, ncmds, _, _, _ = struct.unpack_from("<IiiIIIII", data, 0)
    info = {"magic": magic, "cpu": cputype, "filetype": filetype, "minos": None, "dylibs": [], "exports": set()}
    off = 32
    for _ in range(ncmds):
        cmd, size = struct.unpack_from("<II", data, off)
        if cmd == LC_BUILD_VERSION:
            platform, minos = struct.unpack_from("<II", data, off + 8)
            info["platform"], info["minos"] = platform, (minos >> 16, (minos >> 8) & 0xFF)
        elif cmd == LC_LOAD_DYLIB:
            name_off = struct.unpack_from("<I", data, off + 8)[0]
            info["dylibs"].append(data[off + name_off:off + size].split(b"\0")[0].decode())
        elif cmd == LC_SYMTAB:
            symoff, nsyms, stroff, _ = struct.unpack_from("<IIII", data, off + 8)
            for k in range(nsyms):
                strx, ntype, nsect, _, _ = struct.unpack_from("<IBBHQ", data, symoff + 16 * k)
                if ntype & 0x01 and (ntype & 0x0E) == 0x0E and nsect != 0:  # external, defined in a section
                    info["exports"].add(data[stroff + strx:].split(b"\0")[0].decode())
        off += size
    return info


@pytest.mark.parametrize("platform", ["macos-arm64", "macos-x64"])
def test_macos_dylibs_from_their_headers(zips, tmp_path, platform):
    lib = shipped_library(zips[platform], tmp_path)
    info = macho(lib)
    assert info["magic"] == 0xFEEDFACF and info["filetype"] == 6  # 64-bit, MH_DYLIB
    assert info["cpu"] == CPU[platform]
    assert info.get("platform") == 1 and info["minos"] == (11, 0)  # macOS 11.0, as the wheel tag says
    assert set("_" + s for s in API_SYMBOLS) <= info["exports"], sorted(info["exports"])
    assert all(d.startswith("/usr/lib/") for d in info["dylibs"]), info["dylibs"]  # only the system's own


def test_linux_library_glibc_floor(zips, tmp_path):
    objdump = shutil.which("objdump")
    if objdump is None:
        pytest.skip("objdump (binutils) is not installed")
    lib = shipped_library(zips["linux-x64"], tmp_path)
    out = subprocess.run([objdump, "-T", lib], capture_output=True, text=True, check=True).stdout
    versions = {tuple(int(p) for p in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", out)}
    assert versions and max(versions) <= (2, 28), sorted(versions)
    exported = set(re.findall(r"\bDF \.text\s+\S+\s+(?:Base\s+)?(di_\w+)", out))
    assert set(API_SYMBOLS) <= exported, exported
    assert "libstdc++" not in out and "libc++" not in out


def test_loader_names_the_platform_when_the_library_is_missing(tmp_path):
    """A zip made for another platform: the error says which platform and what was found."""
    import displacement_interpolation_native as native
    pkg = tmp_path / "displacement_interpolation_native"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(open(native.__file__).read())
    (pkg / "di_transport.dll").write_bytes(b"MZ")
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import displacement_interpolation_native as n\n"
            "try:\n    n.library_path()\nexcept OSError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True).stdout
    assert f"no native solver for {sys.platform}" in out and "di_transport.dll" in out and "libdi_transport.so" in out
