"""Cycles render time per frame with 1, K and N sun lamps, light tree on and off, against
the map itself as world lighting and hybrid lighting (K lamps + residual world).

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
from common import write_json  # noqa: E402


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
    print(f"{'lighting':>36} {'light tree':>10} {'s/frame':>8}")

    def time_render(label):
        for tree in (True, False):
            scene.cycles.use_light_tree = tree
            t0 = time.perf_counter()
            bpy.ops.render.render(write_still=False)
            secs = time.perf_counter() - t0
            rows.append({"lighting": label, "light_tree": tree, "seconds": secs})
            print(f"{label:>36} {str(tree):>10} {secs:8.2f}", flush=True)

    for count in args.counts:
        bpy.ops.di.envmap_to_lights(filepath=path, count=count)
        time_render(f"{count} sun lamps")
    from displacement_interpolation.addon import scene_data
    scene_data.find_owned_collection(scene, scene_data.ROLE_MAP_LIGHTS).hide_render = True
    sunset = path.replace("sunrise.exr", "sunset.exr")
    bpy.ops.di.list_add(target="MAPS", filepath=path, frame=1)
    bpy.ops.di.list_add(target="MAPS", filepath=sunset, frame=2)
    bpy.ops.di.animate_envmaps(count=16, hybrid=True)
    scene.frame_set(1)
    time_render("hybrid: 16 lamps + residual world")
    # The map itself as the only light (what the lamps replace).
    scene_data.find_owned_collection(scene, scene_data.ROLE_LAMPS).hide_render = True
    world = bpy.data.worlds.new("Map only")
    world.use_nodes = True
    tex = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(path, check_existing=True)
    world.node_tree.links.new(tex.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
    scene.world = world
    time_render("map as world light")
    write_json("render_lamps", {"size": args.size, "samples": args.samples, "runs": 1, "rows": rows})


if __name__ == "__main__":
    main()
