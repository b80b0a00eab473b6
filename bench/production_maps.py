"""Production-size maps, the way an artist meets them: the built zip installed into an
environment with only bpy, Environment Map to Lights on one map and Animate Between Environment
Maps (the panel's defaults: 64 lights, Moving Sun; and Moving Sky over 150 frames) on two,
at 4k, 8k and 16k. Each operator
runs in a process of its own; the figures are its wall time and the process's peak resident
memory (what Blender itself would hold).

The maps are made here from Blender's bundled sunrise.exr and sunset.exr: upsampled, with a
sharp sun of the real 0.545 degrees painted on (it vanishes below 2k), saved as half-float
EXR as HDRI sites ship them (cached in build/maps)."""
import argparse
import json
import os
import subprocess
import sys
import textwrap
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT_DIR, write_json  # noqa: E402

sys.path.insert(0, os.path.join(ROOT_DIR, "tools"))
from only_bpy import INSTALL, clean_environment, only_bpy_environment  # noqa: E402

SIZES = (4096, 8192, 16384)
SUN_DEG = 0.545
SUNS = {"sunrise": (0.6, -0.55, 0.15), "sunset": (-0.5, 0.6, 0.35)}
BUILD = os.path.join(ROOT_DIR, "build")


def make_map(width, which):
    """build/maps/<which>_<width>.exr: the bundled map upsampled (bilinear, rows at a time)
    with a sun disc of SUN_DEG degrees; half float, ZIP compression."""
    import OpenEXR
    import bpy

    from displacement_interpolation.core import envmap as em
    from displacement_interpolation.core.envmap import sky

    path = os.path.join(BUILD, "maps", f"{which}_{width}.exr")
    if os.path.isfile(path):
        return path
    os.makedirs(os.path.dirname(path), exist_ok=True)
    base = em.load(os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world", f"{which}.exr"))
    h = width // 2
    sun = np.array(SUNS[which]) / np.linalg.norm(SUNS[which])
    img = np.empty((h, width, 3), np.float16)
    for r0 in range(0, h, 256):
        rows = np.arange(r0, min(h, r0 + 256))
        ry = (rows + 0.5) * base.shape[0] / h - 0.5
        rx = (np.arange(width) + 0.5) * base.shape[1] / width - 0.5
        strip = sky._bilinear(base, ry[:, None], rx[None, :])
        dirs = _directions(rows, width, h)
        strip[dirs @ sun > np.cos(np.radians(SUN_DEG / 2))] = [60000.0, 52000.0, 40000.0]
        img[r0:r0 + len(rows)] = np.minimum(strip, 65000.0)
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {c: np.ascontiguousarray(img[..., k]) for k, c in enumerate("RGB")}) as f:
        f.write(path)
    return path


def _directions(rows, width, height):
    """Pixel directions of some rows of a map (envmap.pixel_directions, a strip at a time)."""
    elev = (0.5 - (rows + 0.5) / height) * np.pi
    azim = (0.5 - (np.arange(width) + 0.5) / width) * 2 * np.pi
    ce = np.cos(elev)[:, None]
    return np.stack([ce * np.cos(azim)[None], ce * np.sin(azim)[None],
                     np.repeat(np.sin(elev)[:, None], width, axis=1)], axis=-1)


CHILD = textwrap.dedent("""
    import json, os, resource, sys, threading, time
    {install}
    op, maps = sys.argv[2], sys.argv[3:]
    page = os.sysconf("SC_PAGE_SIZE")

    def rss():
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * page

    base, peak, done = rss(), [rss()], threading.Event()

    def sample():  # the operator's own peak (ru_maxrss would include installing the zip)
        while not done.wait(0.005):
            peak[0] = max(peak[0], rss())

    threading.Thread(target=sample, daemon=True).start()
    t0 = time.perf_counter()
    if op == "lights":
        result = bpy.ops.di.envmap_to_lights(filepath=maps[0])
    else:
        for frame, path in zip((1, 150), maps):
            bpy.ops.di.list_add(target="MAPS", filepath=path, frame=frame)
        if op == "moving_sky":  # its motion layers are written next to the saved .blend
            bpy.ops.wm.save_as_mainfile(filepath=os.path.join(os.getcwd(), "moving_sky.blend"))
            result = bpy.ops.di.animate_envmaps(visible_sky="MOVING_SKY")
        else:
            result = bpy.ops.di.animate_envmaps()
    seconds = time.perf_counter() - t0
    done.set()
    lamps = sum(1 for o in bpy.data.objects if o.type == "LIGHT" and o.name.startswith("DI Sun"))
    print("RESULT " + json.dumps({{"result": sorted(result), "seconds": seconds, "lamps": lamps,
          "peak_mb": max(peak[0], rss()) / 2**20, "base_mb": base / 2**20}}), flush=True)
""").format(install=INSTALL)


def build_zip():
    out = os.path.join(BUILD, "bench-dist")
    subprocess.run([sys.executable, os.path.join(ROOT_DIR, "tools", "build_extension.py"), "--out", out], check=True,
                   capture_output=True)
    return [os.path.join(out, f) for f in os.listdir(out) if f.endswith("linux_x64.zip")][0]


def run(python, zip_path, op, maps, folder):
    script = os.path.join(folder, "child.py")
    with open(script, "w") as fh:
        fh.write("import sys\n" + CHILD)
    env = clean_environment(os.path.join(folder, f"user-{op}-{time.time_ns()}"))
    proc = subprocess.run([python, script, zip_path, op, *maps], env=env, capture_output=True, text=True,
                          timeout=3600, cwd=folder)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        raise SystemExit(f"{op} failed: {proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return json.loads(lines[-1][len("RESULT "):])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    args = ap.parse_args()
    folder = os.path.join(BUILD, "bench-only-bpy")
    os.makedirs(folder, exist_ok=True)
    python, dists = only_bpy_environment(folder)
    assert "scipy" not in dists and "openexr" not in dists, dists
    zip_path = build_zip()
    rows = []
    for width in args.sizes:
        maps = [make_map(width, "sunrise"), make_map(width, "sunset")]
        for op, given in (("lights", maps[:1]), ("animate", maps), ("moving_sky", maps)):
            got = run(python, zip_path, op, given, folder)
            row = {"width": width, "height": width // 2, "operator": op, **got}
            print(f"{width}x{width // 2} {op}: {got['seconds']:.1f} s, peak {got['peak_mb'] / 1024:.2f} GB "
                  f"(process before: {got['base_mb'] / 1024:.2f} GB), {got['lamps']} lamps", flush=True)
            rows.append(row)
    write_json("production_maps", {"rows": rows, "only_bpy": dists, "sun_deg": SUN_DEG})


if __name__ == "__main__":
    main()
