"""Sun motion between environment maps, rendered in Cycles: the paper's Figure 15.

    blender --background --python example_scenes/sun_motion.py -- --out out
    python example_scenes/sun_motion.py --out out        (with the bpy module)

Day: three skies baked from Blender's own sky model (real sun size, 0.545 degrees) at
morning, noon and evening sun positions are the keys. Rows of day_comparison.png, five
times of the day left to right: our lamps (moving on great circles: the shadow turns),
the cross-fade of the keys' lamp sets (two fixed shadows trading places), and the sky
model itself at that time (the reference the maps never showed). day_animation.mp4 plays
ours beside the cross-fade. The sun of skies baked half-way between keys, never given to
the interpolation, is compared with the lamps' sun (printed in degrees).
Bundled maps: Blender's CC0 sunrise.exr -> sunset.exr, rows ours / cross-faded lamp sets /
the cross-faded maps as world light (bundled_comparison.png), and the sky itself between
them in Cycles, a wide camera on the horizon: Visible Sky: Moving Sky beside the cross-fade
of the maps (moving_sky.png, moving_sky.mp4).
"""
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import common  # noqa: E402
import sky_bake  # noqa: E402

ROLE_CROSSFADE = "crossfade_comparison"


def build_set():
    """A sundial on a ground plane, with a few shapes whose shadows show the sun's path."""
    def add(mesh_op, loc, color, **kw):
        mesh_op(location=loc, **kw)
        ob = bpy.context.active_object
        mat = bpy.data.materials.new(ob.name)
        if bpy.app.version < (5, 0, 0):
            mat.use_nodes = True
        mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*color, 1.0)
        mat.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 0.7
        ob.data.materials.append(mat)
        return ob

    add(bpy.ops.mesh.primitive_plane_add, (0, 0, 0), (0.55, 0.53, 0.5), size=400)
    add(bpy.ops.mesh.primitive_cylinder_add, (0, 0, 1.6), (0.8, 0.25, 0.15), radius=0.12, depth=3.2)
    add(bpy.ops.mesh.primitive_cube_add, (-2.6, 1.2, 0.6), (0.2, 0.35, 0.7), size=1.2)
    add(bpy.ops.mesh.primitive_uv_sphere_add, (2.2, 1.8, 0.7), (0.85, 0.75, 0.3), radius=0.7)
    add(bpy.ops.mesh.primitive_cone_add, (1.6, -2.2, 0.8), (0.3, 0.6, 0.35), radius1=0.6, depth=1.6)


def stage(args):
    # Looking down at 34 degrees: the horizon stays out of frame, the ground is the screen.
    scene = common.new_scene(args, camera_location=(9.0, -9.0, 8.5), look_at=(0, 0, 0.2), lens=30)
    common.enable_addon()
    build_set()
    scene.cycles.use_light_tree = False  # faster with many distant lights (README, bench)
    return scene


def crossfade_paths(sets):
    """The control: every key's own lamps, fixed in place, fading in and out with the keys."""
    envmap = common.module("core.envmap")
    keys, total = len(sets), sum(s.count for s in sets)
    directions = np.concatenate([s.directions for s in sets])
    rgb = np.zeros((keys, total, 3))
    start = 0
    for k, s in enumerate(sets):
        rgb[k, start:start + s.count] = s.rgb_power
        start += s.count
    return envmap.LightPaths(np.repeat(directions[None], keys, axis=0), rgb,
                             np.repeat(np.concatenate([s.angle for s in sets])[None], keys, axis=0),
                             np.concatenate([s.channel for s in sets]))


def animate(scene, maps, frames, lights, visible_sky="SUN_DISCS"):
    """Our lamps (the add-on, from its list) and the cross-fade control beside them."""
    st = scene.di_settings
    st.envmaps.clear()
    for path, frame in zip(maps, frames):
        bpy.ops.di.list_add(target="MAPS", filepath=path, frame=frame)
    t0 = time.perf_counter()
    assert bpy.ops.di.animate_envmaps(count=lights, visible_sky=visible_sky) == {"FINISHED"}
    print(f"[sun_motion] animate_envmaps: {time.perf_counter() - t0:.2f} s", flush=True)
    envmap, sun_lamps = common.module("core.envmap"), common.module("addon.sun_lamps")
    sets = [envmap.extract_lights(envmap.validate(envmap.load(p))[0], lights) for p in maps]
    sun_lamps.build_lamps(scene, crossfade_paths(sets), frames, ROLE_CROSSFADE, "Cross-fade Lamps (comparison)")
    return sets


def show(scene, variant):
    """Which lighting renders: 'ours', 'crossfade' or 'world' (lamps off, the world lights)."""
    scene_data = common.module("addon.scene_data")
    for role, on in ((scene_data.ROLE_LAMPS, variant == "ours"), (ROLE_CROSSFADE, variant == "crossfade")):
        scene_data.find_owned_collection(scene, role).hide_render = not on


def world_lights_everything(world):
    """The add-on's world shows the maps to camera rays only; this makes them light the
    scene too (the cross-faded maps as world light)."""
    nt = world.node_tree
    path = next(n for n in nt.nodes if n.type == "LIGHT_PATH")
    link = path.outputs["Is Camera Ray"].links[0]
    gate = link.to_node
    nt.links.remove(link)
    gate.inputs[0].default_value = 1.0


def render_rows(scene, out, name, shots, variants):
    rows = {v: [] for v in variants}
    for variant, prepare in variants.items():
        prepare()
        for f in shots:
            t0 = time.perf_counter()
            rows[variant].append(common.render_frame(scene, int(f), os.path.join(out, f"{name}_{variant}_{f:03d}.png")))
            print(f"[sun_motion] {name} {variant} frame {f}: {time.perf_counter() - t0:.1f} s", flush=True)
    return rows


def sun(elevation_deg, azimuth_deg):
    e, a = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def day(args, out):
    scene = stage(args)
    Sphere = common.module("core.manifold").Sphere
    envmap = common.module("core.envmap")
    keys = [sun(14, 125), sun(58, 190), sun(14, 255)]  # morning, noon, evening
    frames = [1, (args.frames + 1) // 2, args.frames]
    # Real sun size at 1024 x 512 (the disc spans 1.5 pixels); a wider sun in quick runs,
    # where a 128-pixel bake could miss a real one.
    width, sun_size = (128, 4.0) if args.quick else (1024, sky_bake.SUN_DIAMETER_DEG)
    maps = [sky_bake.bake_sky(d, os.path.join(out, f"sky_key{k}.exr"), width=width, samples=16,
                              sun_size_deg=sun_size) for k, d in enumerate(keys)]
    sets = animate(scene, maps, frames, args.lights)
    # Held-out skies half-way between keys: where the interpolated sun should be.
    paths = envmap.interpolate_sequence(sets)
    for k in range(2):
        held = Sphere().geodesic(keys[k][None], keys[k + 1][None], 0.5)[0]
        truth = envmap.dominant_direction(envmap.extract_lights(envmap.load(sky_bake.bake_sky(
            held, os.path.join(out, f"sky_held{k}.exr"), width=width, sun_size_deg=sun_size)), 64))
        got = envmap.dominant_direction(paths.at(k + 0.5))
        err = np.degrees(np.arctan2(np.linalg.norm(np.cross(got, truth)), got @ truth))
        print(f"[sun_motion] held-out sky half-way between keys {k} and {k + 1}: sun error {err:.2f} degrees")
    show(scene, "ours")
    exposure = common.auto_exposure(scene, frames)
    print(f"[sun_motion] exposure {exposure:.2f} stops (AgX)")
    every = list(range(1, args.frames + 1))
    rows = render_rows(scene, out, "day", every, {"ours": lambda: show(scene, "ours"),
                                                  "crossfade": lambda: show(scene, "crossfade")})
    # The animation: ours beside the cross-fade, labelled.
    common.side_by_side_movie(every, ("ours: moving lamps", rows["ours"]), ("cross-fade of lamp sets", rows["crossfade"]),
                              os.path.join(out, "day_frames"), os.path.join(out, "day_animation.mp4"))
    # The comparison sheet: five times of the day, with the sky model itself as reference.
    shots = np.linspace(1, args.frames, args.shots).round().astype(int)
    index = [every.index(int(f)) for f in shots]
    reference = []
    for f in shots:
        t = float(np.interp(f, frames, [0, 1, 2]))
        k = min(int(t), 1)
        truth = Sphere().geodesic(keys[k][None], keys[k + 1][None], t - k)[0]
        scene.world, keep = sky_bake.sky_world(truth, f"Sky at frame {f}"), scene.world
        show(scene, "world")
        reference.append(common.render_frame(scene, int(f), os.path.join(out, f"day_reference_{f:03d}.png")))
        bpy.data.worlds.remove(scene.world)
        scene.world = keep
    sheet = common.contact_sheet([[rows["ours"][i] for i in index], [rows["crossfade"][i] for i in index], reference],
                                 row_titles=["ours", "cross-fade", "sky model"],
                                 column_titles=[f"frame {f}" for f in shots],
                                 title="day: three baked skies as keys (morning, noon, evening)")
    common.write_png(os.path.join(out, "day_comparison.png"), sheet)
    print(f"[sun_motion] wrote {out}/day_comparison.png and day_animation.mp4")
    sky_shots(args, out, scene, maps, frames)


def sky_shots(args, out, scene, maps, frames):
    """The sun in frame: a low camera looking past the sundial towards the morning sky. Ours:
    the sun disc climbs from its morning place; the cross-fade of the maps: the morning sun
    stays where it was and fades while the noon sun (out of frame) fades in."""
    cam = bpy.data.objects.new("Sky Camera", bpy.data.cameras.new("Sky Camera"))
    cam.data.lens = 14
    scene.collection.objects.link(cam)
    import mathutils
    cam.location = (7.5, -2.7, 1.2)
    look = mathutils.Vector((np.cos(np.radians(150)), np.sin(np.radians(150)), np.tan(np.radians(22))))
    cam.rotation_euler = look.to_track_quat("-Z", "Y").to_euler()
    keep = scene.camera
    scene.camera = cam
    shots = [frames[0], (frames[0] + frames[1]) // 2, frames[1]]
    rows, titles = [], []
    for view, title in (("SUN_DISCS", "ours: the sun moves"), ("CROSSFADE", "cross-fade of the maps")):
        animate(scene, maps, frames, args.lights, visible_sky=view)
        show(scene, "ours")
        rows.append([common.render_frame(scene, int(f), os.path.join(out, f"sky_{view.lower()}_{f:03d}.png"))
                     for f in shots])
        titles.append(title)
    scene.camera = keep
    sheet = common.contact_sheet(rows, row_titles=titles, column_titles=[f"frame {f}" for f in shots],
                                 title="the sun in frame (morning to noon)")
    common.write_png(os.path.join(out, "day_sky.png"), sheet)
    print(f"[sun_motion] wrote {out}/day_sky.png")


def bundled(args, out):
    scene = stage(args)
    world_dir = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    maps = [os.path.join(world_dir, "sunrise.exr"), os.path.join(world_dir, "sunset.exr")]
    frames = [1, args.frames]
    animate(scene, maps, frames, args.lights)
    show(scene, "ours")
    common.auto_exposure(scene, frames)
    shots = np.linspace(1, args.frames, args.shots).round().astype(int)

    def world_light():
        show(scene, "world")
        world_lights_everything(scene.world)

    rows = render_rows(scene, out, "bundled", shots, {"ours": lambda: show(scene, "ours"),
                                                      "crossfade": lambda: show(scene, "crossfade"),
                                                      "maps": world_light})
    sheet = common.contact_sheet([rows["ours"], rows["crossfade"], rows["maps"]],
                                 row_titles=["ours", "cross-fade", "maps as light"],
                                 column_titles=[f"frame {f}" for f in shots],
                                 title="bundled maps: sunrise.exr to sunset.exr")
    common.write_png(os.path.join(out, "bundled_comparison.png"), sheet)
    print(f"[sun_motion] wrote {out}/bundled_comparison.png")


def moving_sky(args, out):
    """The sky itself in Cycles between sunrise.exr and sunset.exr, a wide camera looking
    towards the horizon between the two suns: Visible Sky: Moving Sky (the maps at their own
    resolution plus the motion layers; the sun a disc that travels) beside the cross-fade of
    the maps (one sun fades out where it was while the other fades in). moving_sky.mp4 plays
    them side by side; moving_sky.png holds args.shots frames of each."""
    envmap = common.module("core.envmap")
    scene = stage(args)
    world_dir = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    maps = [os.path.join(world_dir, "sunrise.exr"), os.path.join(world_dir, "sunset.exr")]
    frames = [1, args.frames]
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "moving_sky.blend"))  # the layers go next to it
    suns = [envmap.dominant_direction(envmap.extract_lights(envmap.summarize(envmap.load(p)), 64)) for p in maps]
    middle = suns[0] + suns[1]
    azimuth = float(np.arctan2(middle[1], middle[0]))
    cam = bpy.data.objects.new("Sky Camera", bpy.data.cameras.new("Sky Camera"))
    cam.data.lens = 12
    scene.collection.objects.link(cam)
    import mathutils
    # Beyond the set, looking out over the plain towards the horizon between the suns.
    cam.location = (5.0 * np.cos(azimuth), 5.0 * np.sin(azimuth), 1.2)
    look = mathutils.Vector((np.cos(azimuth), np.sin(azimuth), np.tan(np.radians(20))))
    cam.rotation_euler = look.to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    every = list(range(frames[0], frames[1] + 1))
    rows = {}
    for view in ("MOVING_SKY", "CROSSFADE"):
        animate(scene, maps, frames, args.lights, visible_sky=view)
        show(scene, "ours")
        if view == "MOVING_SKY":
            common.auto_exposure(scene, frames)
        rows[view] = [common.render_frame(scene, f, os.path.join(out, f"moving_sky_{view.lower()}_{f:03d}.png"))
                      for f in every]
    common.side_by_side_movie(every, ("ours: Moving Sky", rows["MOVING_SKY"]), ("cross-fade of the maps", rows["CROSSFADE"]),
                              os.path.join(out, "moving_sky_frames"), os.path.join(out, "moving_sky.mp4"))
    shots = np.linspace(frames[0], frames[1], args.shots).round().astype(int)
    sheet = common.contact_sheet([[rows[v][every.index(int(f))] for f in shots] for v in ("MOVING_SKY", "CROSSFADE")],
                                 row_titles=["ours: Moving Sky", "cross-fade of the maps"],
                                 column_titles=[f"frame {f}" for f in shots],
                                 title="the sky in Cycles: sunrise.exr to sunset.exr")
    common.write_png(os.path.join(out, "moving_sky.png"), sheet)
    print(f"[sun_motion] wrote {out}/moving_sky.png and moving_sky.mp4")


def main():
    args = common.parse(__doc__.splitlines()[0], lambda ap: (
        ap.add_argument("--lights", type=int, default=64),
        ap.add_argument("--frames", type=int, default=36),
        ap.add_argument("--shots", type=int, default=5)), samples=8)
    if args.quick:
        args.frames, args.shots, args.lights = 5, 3, 8
    out = os.path.join(os.path.abspath(args.out), "sun_motion")
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    day(args, out)
    bundled(args, out)
    moving_sky(args, out)
    print(f"[sun_motion] done in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
