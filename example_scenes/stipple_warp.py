"""Stipple warp between two images, rendered in Cycles, beside the greedy nearest-neighbour warp.

    blender --background --python example_scenes/stipple_warp.py -- --out out [--image-a A --image-b B]
    python example_scenes/stipple_warp.py --out out        (with the bpy module)

Without images the script draws two of its own (a ring with a dot, and a block letter L)
and saves them with Blender, so nothing binary lives in the repository.
"""
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def make_images(out, n=256):
    yy, xx = np.mgrid[0:n, 0:n] / n
    ring = np.ones((n, n))
    r = np.hypot(xx - 0.5, yy - 0.5)
    ring[(r > 0.25) & (r < 0.38)] = 0.15
    ring[np.hypot(xx - 0.5, yy - 0.5) < 0.08] = 0.0
    letter = np.ones((n, n))
    letter[(xx > 0.25) & (xx < 0.42) & (yy > 0.15) & (yy < 0.85)] = 0.1
    letter[(xx > 0.25) & (xx < 0.78) & (yy > 0.68) & (yy < 0.85)] = 0.1
    paths = []
    for name, grey in (("image_a", ring), ("image_b", letter)):
        img = bpy.data.images.new(name, n, n)
        px = np.ones((n, n, 4), np.float32)
        px[..., :3] = grey[::-1, :, None]
        img.pixels.foreach_set(px.ravel())
        img.filepath_raw = os.path.join(out, name + ".png")
        img.file_format = "PNG"
        img.save()
        bpy.data.images.remove(img)
        paths.append(os.path.join(out, name + ".png"))
    return paths


def stage(scene):
    """White card behind the plane of stipples, soft light, orthographic top camera."""
    bpy.ops.mesh.primitive_plane_add(size=2.6, location=(0, 0, -0.01))
    card = bpy.context.active_object
    mat = bpy.data.materials.new("Card")
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.9, 0.9, 0.88, 1)
    card.data.materials.append(mat)
    world = bpy.data.worlds.new("Studio")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    scene.world = world
    scene.camera.data.type = "ORTHO"
    scene.camera.data.ortho_scale = 2.2


def main():
    args = common.parse(__doc__.splitlines()[0], lambda ap: (
        ap.add_argument("--image-a"), ap.add_argument("--image-b"),
        ap.add_argument("--count", type=int, default=3000),
        ap.add_argument("--frames", type=int, default=40),
        ap.add_argument("--shots", type=int, default=5)))
    args.size = args.size if args.size != "192x108" else "160x160"
    out = os.path.join(os.path.abspath(args.out), "stipple_warp")
    os.makedirs(out, exist_ok=True)
    scene = common.new_scene(args, camera_location=(0, 0, 5), look_at=(0, 0, 0))
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.exposure = 0.0
    pkg = common.enable_addon()
    stage(scene)
    image_a, image_b = (args.image_a, args.image_b) if args.image_a else make_images(out)
    t0 = time.perf_counter()
    res = bpy.ops.di.animate_stipple_warp(image_a=image_a, image_b=image_b, count=args.count, iterations=25,
                                          frame_start=1, frame_end=args.frames)
    print(f"[stipple_warp] animate_stipple_warp {res} in {time.perf_counter() - t0:.2f} s")
    from displacement_interpolation.addon import stipples as addon_stipples
    from displacement_interpolation.core import stipple as st

    ob = bpy.data.objects["DI Stipple Warp"]
    blocks = ob.data.shape_keys.key_blocks
    a = np.array([v.co[:2] for v in blocks[0].data])
    b = np.array([v.co[:2] for v in blocks[1].data])
    greedy = st.greedy_pair(a, b)
    radius = float(ob.data.attributes["radius"].data[0].value)
    for name, target in (("optimal", b), ("greedy", b[greedy])):
        sep, hits = st.min_separation(a, target, radius=2 * radius)
        print(f"[stipple_warp] {name}: kinetic energy {st.kinetic_energy(a, target):.3f}, "
              f"min separation {sep:.5f}, dot overlaps (closer than a dot) {hits}")
    shots = np.linspace(1, args.frames, args.shots).round().astype(int)
    rows = []
    for name, target in (("optimal", b), ("greedy", b[greedy])):
        if name == "greedy":
            size = (1000, 1000)
            to_px = lambda p: np.column_stack([p[:, 0] * 500 + 500, 500 - p[:, 1] * 500])  # noqa: E731
            addon_stipples.build(scene, "DI Stipple Warp", to_px(a), size, radius * 500, to_px(target), (1, args.frames))
        row = []
        for f in shots:
            row.append(common.render_frame(scene, int(f), os.path.join(out, f"{name}_{f:04d}.png")))
        rows.append(row)
        print(f"[stipple_warp] rendered {name}")
    common.write_png(os.path.join(out, "contact_sheet.png"), common.contact_sheet(rows))
    print(f"[stipple_warp] wrote {out}/contact_sheet.png (top: optimal transport, bottom: greedy)")
    del pkg


if __name__ == "__main__":
    main()
