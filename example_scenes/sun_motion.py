"""Sun motion between environment maps, rendered in Cycles.

    blender --background --python example_scenes/sun_motion.py -- --out out
    python example_scenes/sun_motion.py --out out        (with the bpy module)

Case 1: Blender's bundled CC0 maps sunrise.exr -> sunset.exr. For each rendered frame the
sheet shows our moving lamps (top) and the linear cross-fade of the maps (bottom). Frame 1
is also rendered lit by the map itself, and the mean difference to the lamps is printed.
Case 2: a day of three skies baked from Blender's own sky model at known sun positions
(morning, noon, evening); the sun of skies baked half-way between keys, never given to the
interpolation, is compared with the lamps' sun there (printed in degrees).
"""
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402


def build_set(scene):
    def add(mesh_op, loc, **kw):
        mesh_op(location=loc, **kw)
        return bpy.context.active_object

    add(bpy.ops.mesh.primitive_plane_add, (0, 0, 0), size=14)
    add(bpy.ops.mesh.primitive_cube_add, (-1.6, 0.4, 0.75), size=1.5)
    add(bpy.ops.mesh.primitive_cylinder_add, (1.4, -0.6, 1.0), radius=0.35, depth=2.0)
    add(bpy.ops.mesh.primitive_uv_sphere_add, (0.2, 1.8, 0.6), radius=0.6)
    add(bpy.ops.mesh.primitive_cone_add, (0.6, -2.0, 0.7), radius1=0.6, depth=1.4)


def set_lighting(scene, lamps_visible, world_gate):
    """lamps + black world for non-camera rays, or no lamps + the maps' own light."""
    from displacement_interpolation.addon import scene_data, sun_lamps

    coll = scene_data.find_owned_collection(scene, sun_lamps.ROLE_LAMPS)
    coll.hide_render = not lamps_visible
    nodes = scene.world.node_tree.nodes
    gate = [n for n in nodes if n.type == "LIGHT_PATH"][0].outputs["Is Camera Ray"].links[0].to_node
    gate.inputs[0].default_value = 0.0
    tree = scene.world.node_tree
    link = gate.inputs[0].links[0] if gate.inputs[0].links else None
    if world_gate and link is None:
        tree.links.new([n for n in nodes if n.type == "LIGHT_PATH"][0].outputs["Is Camera Ray"], gate.inputs[0])
    elif not world_gate and link is not None:
        tree.links.remove(link)
        gate.inputs[0].default_value = 1.0


def main():
    args = common.parse(__doc__.splitlines()[0], lambda ap: (
        ap.add_argument("--lights", type=int, default=48),
        ap.add_argument("--frames", type=int, default=48),
        ap.add_argument("--shots", type=int, default=5)))
    out = os.path.join(os.path.abspath(args.out), "sun_motion")
    os.makedirs(out, exist_ok=True)
    scene = common.new_scene(args, camera_location=(9.0, -9.0, 6.5), look_at=(0, 0, 0.6))
    common.enable_addon()
    build_set(scene)
    world = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    maps = [os.path.join(world, "sunrise.exr"), os.path.join(world, "sunset.exr")]
    t0 = time.perf_counter()
    res = bpy.ops.di.animate_envmaps(maps=[{"name": str(k), "filepath": p, "frame": f}
                                           for k, (p, f) in enumerate(zip(maps, (1, args.frames)))],
                                     count=args.lights)
    print(f"[sun_motion] animate_envmaps {res} in {time.perf_counter() - t0:.2f} s")
    scene.cycles.use_light_tree = False  # faster with many distant lights (see README)
    shots = np.linspace(1, args.frames, args.shots).round().astype(int)
    rows = {"lamps": [], "crossfade": []}
    for name, lamps, gate in (("lamps", True, True), ("crossfade", False, False)):
        set_lighting(scene, lamps, gate)
        for f in shots:
            t0 = time.perf_counter()
            rows[name].append(common.render_frame(scene, int(f), os.path.join(out, f"{name}_{f:04d}.png")))
            print(f"[sun_motion] {name} frame {f}: {time.perf_counter() - t0:.2f} s")
    sheet = common.contact_sheet([rows["lamps"], rows["crossfade"]])
    common.write_png(os.path.join(out, "contact_sheet.png"), sheet)
    err = np.abs(rows["lamps"][0][..., :3] - rows["crossfade"][0][..., :3]).mean()
    ref = rows["crossfade"][0][..., :3].mean()
    print(f"[sun_motion] frame 1, lamps vs the map's own light: mean |difference| {err:.4f} "
          f"({100 * err / max(ref, 1e-9):.1f} % of the mean pixel)")
    print(f"[sun_motion] wrote {out}/contact_sheet.png")
    day_sequence(args, out)


def sun(elevation_deg, azimuth_deg):
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def day_sequence(args, out):
    from displacement_interpolation.addon import scene_data, sky_bake, sun_lamps
    from displacement_interpolation.core import envmap as em
    from displacement_interpolation.core.manifold import Sphere

    scene = common.new_scene(args, camera_location=(9.0, -9.0, 6.5), look_at=(0, 0, 0.6))
    build_set(scene)
    keys = [sun(15, 150), sun(60, 90), sun(15, 30)]
    frames = [1, 25, 49]
    paths = [sky_bake.bake_sky(d, os.path.join(out, f"sky_key{k}.exr")) for k, d in enumerate(keys)]
    res = bpy.ops.di.animate_envmaps(maps=[{"name": str(k), "filepath": p, "frame": f}
                                           for k, (p, f) in enumerate(zip(paths, frames))], count=args.lights)
    print(f"[sun_motion] day sequence {res}")
    lights = [em.extract_lights(sun_lamps.read_map(p)[1], args.lights) for p in paths]
    interp = em.interpolate_sequence(lights)
    for k in range(2):
        held = Sphere().geodesic(keys[k][None], keys[k + 1][None], 0.5)[0]
        truth = em.dominant_direction(em.extract_lights(em.load(sky_bake.bake_sky(held, os.path.join(out, f"sky_held{k}.exr"))), 64))
        got = em.dominant_direction(interp.at(k + 0.5))
        err = np.degrees(np.arctan2(np.linalg.norm(np.cross(got, truth)), got @ truth))
        print(f"[sun_motion] held-out sky at frame {(frames[k] + frames[k + 1]) // 2}: sun error {err:.2f} degrees")
    scene.cycles.use_light_tree = False
    row = [common.render_frame(scene, int(f), os.path.join(out, f"day_{f:04d}.png")) for f in (1, 13, 25, 37, 49)]
    common.write_png(os.path.join(out, "day_sequence.png"), common.contact_sheet([row]))
    assert scene_data.find_owned_collection(scene, sun_lamps.ROLE_LAMPS) is not None
    print(f"[sun_motion] wrote {out}/day_sequence.png")


if __name__ == "__main__":
    main()
