"""Stipple warp between two images, rendered in Cycles, beside the greedy nearest-neighbour warp.

    blender --background --python example_scenes/stipple_warp.py -- --out out [--image-a A --image-b B]
    python example_scenes/stipple_warp.py --out out        (with the bpy module)

Without images the script draws two of its own (a shaded ring around a dot, and a block
letter L) and saves them with Blender, so nothing binary lives in the repository.
contact_sheet.png: top row the optimal warp (every stipple on a straight line, none ever
meet), bottom row the greedy pairing (crossing paths, clumps); animation.mp4 plays both.
"""
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402

ROLE_GREEDY = "greedy_comparison"


def make_images(out, n=256):
    yy, xx = np.mgrid[0:n, 0:n] / n
    r = np.hypot(xx - 0.5, yy - 0.5)
    ring = np.ones((n, n))
    band = (r > 0.24) & (r < 0.40)
    ring[band] = 0.1 + 0.6 * (xx[band] - 0.1)          # shaded: dense on the left
    ring[r < 0.09] = 0.0
    letter = np.ones((n, n))
    letter[(xx > 0.25) & (xx < 0.42) & (yy > 0.12) & (yy < 0.86)] = 0.1
    letter[(xx > 0.25) & (xx < 0.80) & (yy > 0.68) & (yy < 0.86)] = 0.25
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
    """A white card behind the plane of stipples, white light, an orthographic top camera."""
    bpy.ops.mesh.primitive_plane_add(size=2.6, location=(0, 0, -0.01))
    card = bpy.context.active_object
    mat = bpy.data.materials.new("Card")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.92, 0.91, 0.88, 1)
    card.data.materials.append(mat)
    world = bpy.data.worlds.new("Studio")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    background.inputs["Strength"].default_value = 1.0
    scene.world = world
    scene.cycles.use_denoising = False  # dark dots on a white card: 4 samples are clean
    scene.camera.data.type = "ORTHO"
    scene.camera.data.ortho_scale = 2.2
    scene.view_settings.view_transform = "Standard"


def main():
    args = common.parse(__doc__.splitlines()[0], lambda ap: (
        ap.add_argument("--image-a"), ap.add_argument("--image-b"),
        ap.add_argument("--count", type=int, default=3000),
        ap.add_argument("--frames", type=int, default=40),
        ap.add_argument("--shots", type=int, default=5)), size="360x360", samples=4)
    if args.quick:
        args.count, args.frames, args.shots = 300, 4, 3
    out = os.path.join(os.path.abspath(args.out), "stipple_warp")
    os.makedirs(out, exist_ok=True)
    scene = common.new_scene(args, camera_location=(0, 0, 5), look_at=(0, 0, 0))
    common.enable_addon()
    stage(scene)
    image_a, image_b = (args.image_a, args.image_b) if args.image_a else make_images(out)
    st = scene.di_settings
    for path, frame in ((image_a, 1), (image_b, args.frames)):
        bpy.ops.di.list_add(target="IMAGES", filepath=path, frame=frame)
    t0 = time.perf_counter()
    res = bpy.ops.di.animate_stipple_warp(count=args.count, iterations=25)
    print(f"[stipple_warp] animate_stipple_warp {res} in {time.perf_counter() - t0:.2f} s", flush=True)
    stipple, stipples, scene_data = (common.module(n) for n in ("core.stipple", "addon.stipples", "addon.scene_data"))
    ob = scene_data.find_owned_collection(scene, scene_data.ROLE_WARP).objects[0]
    blocks = ob.data.shape_keys.key_blocks
    a = np.array([v.co[:2] for v in blocks[0].data])
    b = np.array([v.co[:2] for v in blocks[1].data])
    greedy = stipple.greedy_pair(a, b)
    radius = float(ob.data.attributes["radius"].data[0].value)
    for name, target in (("optimal", b), ("greedy", b[greedy])):
        sep, hits = stipple.min_separation(a, target, radius=2 * radius)
        print(f"[stipple_warp] {name}: kinetic energy {stipple.kinetic_energy(a, target):.3f}, "
              f"min separation {sep:.5f}, dot overlaps (closer than a dot) {hits}")
    # The greedy control as its own object (same dots, greedy partners), shown in turn.
    to_px = lambda p: np.column_stack([p[:, 0] * 500 + 500, 500 - p[:, 1] * 500])  # noqa: E731
    stipples.build(scene, ROLE_GREEDY, "Greedy Warp (comparison)", to_px(a), (1000, 1000), radius * 500,
                   to_px(b[greedy]), (1, args.frames))
    colls = {"optimal": scene_data.find_owned_collection(scene, scene_data.ROLE_WARP),
             "greedy": scene_data.find_owned_collection(scene, ROLE_GREEDY)}
    frames = list(range(1, args.frames + 1))
    renders = {}
    for name in ("optimal", "greedy"):
        for key, coll in colls.items():
            coll.hide_render = key != name
        t0 = time.perf_counter()
        renders[name] = [common.render_frame(scene, f, os.path.join(out, f"{name}_{f:04d}.png")) for f in frames]
        print(f"[stipple_warp] rendered {len(frames)} frames of the {name} warp in {time.perf_counter() - t0:.1f} s",
              flush=True)
    os.makedirs(os.path.join(out, "frames"), exist_ok=True)
    paths = []
    for f, opt, gre in zip(frames, renders["optimal"], renders["greedy"]):
        pair = common.contact_sheet([[common.labelled(opt, "optimal transport"), common.labelled(gre, "greedy")]], gap=4)
        paths.append(os.path.join(out, "frames", f"frame_{f:04d}.png"))
        common.write_png(paths[-1], pair)
    common.encode_mp4(paths, os.path.join(out, "animation.mp4"), fps=16)
    shots = np.linspace(1, args.frames, args.shots).round().astype(int)
    rows = [[renders[name][f - 1] for f in shots] for name in ("optimal", "greedy")]
    sheet = common.contact_sheet(rows, row_titles=["optimal", "greedy"], column_titles=[f"frame {f}" for f in shots],
                                 title=f"{args.count} stipples: ring to letter L")
    common.write_png(os.path.join(out, "contact_sheet.png"), sheet)
    print(f"[stipple_warp] wrote {out}/contact_sheet.png and animation.mp4 (top: optimal transport, bottom: greedy)")


if __name__ == "__main__":
    main()
