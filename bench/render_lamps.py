"""Cycles render time per frame with 1, K and N sun lamps, light tree on and off.

    python bench/render_lamps.py [--size 160x90] [--samples 16]

Same scene and camera for every row; lamps come from sunrise.exr (luminance mode).
Used to choose the default lamp count and `cycles.use_light_tree`.
"""
import argparse
import os
import sys
import time

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import machine, write_json  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="160x90")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--counts", type=int, nargs="+", default=[1, 16, 64, 300])
    args = ap.parse_args()
    import displacement_interpolation as di

    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    scene = bpy.context.scene
    w, h = (int(v) for v in args.size.split("x"))
    scene.render.engine = "CYCLES"
    scene.cycles.samples = args.samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = w, h
    bpy.ops.mesh.primitive_plane_add(size=10)
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0.5))
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (6, -6, 4)
    cam.rotation_euler = (1.1, 0, 0.785)
    scene.collection.objects.link(cam)
    scene.camera = cam
    path = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world", "sunrise.exr")
    rows = []
    print(f"{'lamps':>6} {'light tree':>10} {'s/frame':>8}")
    for count in args.counts:
        bpy.ops.di.envmap_to_lights(filepath=path, count=count)
        for tree in (True, False):
            scene.cycles.use_light_tree = tree
            scene.render.filepath = "/tmp/di_render_bench.png"
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=False)
            secs = time.perf_counter() - t0
            rows.append({"lamps": count, "light_tree": tree, "seconds": secs})
            print(f"{count:6d} {str(tree):>10} {secs:8.2f}", flush=True)
    write_json("render_lamps.json", {"machine": machine(), "size": args.size, "samples": args.samples, "rows": rows})


if __name__ == "__main__":
    main()
