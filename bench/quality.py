"""The quality figures README quotes, measured in bpy (one run): light extraction against the
bundled maps, the sun in skies baked from Blender's sky model, the visible sun half-way
between two of them, lamps against the map in Cycles, and the 1-D special case.

    python bench/quality.py
"""
import math
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from common import write_json  # noqa: E402

sys.path.append(os.path.join(HERE, "..", "example_scenes"))
import sky_bake  # noqa: E402


def direction(el, az):
    el, az = math.radians(el), math.radians(az)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def angle_deg(a, b):
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def main():
    import displacement_interpolation as di
    from displacement_interpolation.core import envmap as em
    from displacement_interpolation.core.interpolate import DisplacementInterpolation
    from displacement_interpolation.core.manifold import Sphere

    out = os.path.join(bpy.app.tempdir or "/tmp", "di_quality")
    os.makedirs(out, exist_ok=True)
    rows = []

    def row(name, value, unit, bound=None):
        rows.append({"figure": name, "value": float(value), "unit": unit, "test_bound": bound})
        print(f"{name:<64} {value:10.4g} {unit}", flush=True)

    world = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    for name in ("sunrise", "sunset", "city", "forest"):
        img = em.load(os.path.join(world, name + ".exr"))
        for mode, count in (("luminance", 300), ("per_channel", 100)):
            row(f"irradiance error, {name}.exr, {count} lights ({mode})",
                100 * em.irradiance_error(img, em.extract_lights(img, count, mode)), "% RMS")
        clean = em.validate(img)[0]
        share = em.map_energy(em.split_concentrated(clean)[0]) @ em.LUMA / (em.map_energy(clean) @ em.LUMA)
        row(f"concentrated share of the energy, {name}.exr", 100 * share, "%")

    # Skies from Blender's sky model (4-degree sun, as the tests bake them).
    for k, (el, az) in enumerate([(30, 50), (12, 190), (55, -80)]):
        truth = direction(el, az)
        lights = em.extract_lights(em.load(sky_bake.bake_sky(truth, os.path.join(out, f"s{k}.exr"))), 64)
        row(f"sun found in a baked sky (elevation {el}, azimuth {az})", angle_deg(em.dominant_direction(lights), truth), "deg")
    d0, d1 = direction(20, -30), direction(20, 60)
    held = Sphere().geodesic(d0[None], d1[None], 0.5)[0]
    keys = [em.extract_lights(em.load(sky_bake.bake_sky(d, os.path.join(out, f"k{k}.exr"))), 64) for k, d in enumerate((d0, d1))]
    truth = em.dominant_direction(em.extract_lights(em.load(sky_bake.bake_sky(held, os.path.join(out, "mid.exr"))), 64))
    row("interpolated sun vs a held-out sky baked half-way", angle_deg(em.dominant_direction(em.interpolate_lights(*keys).at(0.5)), truth), "deg")

    # The visible sun half-way between two skies with the real sun size.
    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    suns = [direction(20, 30), direction(35, 100)]
    skies = [sky_bake.bake_sky(d, os.path.join(out, f"real{k}.exr"), width=1024, sun_size_deg=sky_bake.SUN_DIAMETER_DEG)
             for k, d in enumerate(suns)]
    midpoint = Sphere().geodesic(suns[0][None], suns[1][None], 0.5)[0]
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Pano", bpy.data.cameras.new("Pano"))
    sky_bake.equirect_camera(cam.data, cam)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine, scene.cycles.samples, scene.cycles.use_denoising = "CYCLES", 16, False
    scene.render.resolution_x, scene.render.resolution_y = 720, 360
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    for view in ("SUN_DISCS", "CROSSFADE"):
        scene.di_settings.envmaps.clear()
        for path, frame in zip(skies, (1, 21)):
            bpy.ops.di.list_add(target="MAPS", filepath=path, frame=frame)
        bpy.ops.di.animate_envmaps(count=16, visible_sky=view)
        scene.frame_set(11)
        scene.render.filepath = os.path.join(out, f"world_{view}.exr")
        bpy.ops.render.render(write_still=True)
        lum = sky_bake.read_pixels(scene.render.filepath) @ em.LUMA
        dirs = em.pixel_directions(*lum.shape)
        top = np.unravel_index(np.argmax(lum), lum.shape)
        second = lum[dirs @ dirs[top] < math.cos(math.radians(5))].max() / lum[top]
        label = "moving sun" if view == "SUN_DISCS" else "cross-fade"
        if view == "SUN_DISCS":
            row("visible sun half-way: peak from the great-circle midpoint", angle_deg(dirs[top], midpoint), "deg", 2.0)
        row(f"visible sky half-way ({label}): second peak / first", 100 * second, "%", 5.0 if view == "SUN_DISCS" else None)

    # Lamps against the map itself, rendered (the setup of tests/test_addon_hybrid.py).
    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=8)
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0.6))
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.6, location=(1.6, 0.8, 0.6))
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location, cam.rotation_euler = (6, -6, 4.5), (1.0, 0, 0.785)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine, scene.cycles.samples, scene.cycles.seed = "CYCLES", 64, 3
    scene.cycles.use_light_tree = False
    scene.render.film_transparent = True
    scene.render.resolution_x, scene.render.resolution_y = 64, 40
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    maps = [os.path.join(world, "sunrise.exr"), os.path.join(world, "sunset.exr")]

    def render(name):
        scene.render.filepath = os.path.join(out, name + ".exr")
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(scene.render.filepath)
        px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        return px.reshape(-1, 4)

    ref_world = bpy.data.worlds.new("Reference")
    if bpy.app.version < (5, 0, 0):
        ref_world.use_nodes = True
    tex = ref_world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(maps[0], check_existing=True)
    bg = next(n for n in ref_world.node_tree.nodes if n.type == "BACKGROUND")
    ref_world.node_tree.links.new(tex.outputs["Color"], bg.inputs["Color"])
    scene.world = ref_world
    scene.frame_set(1)
    ref = render("map")
    geometry = ref[:, 3] > 0.99
    mean = ref[geometry, :3].mean()
    for name, kw in (("64 lamps", dict(count=64)), ("hybrid, 16 lamps + residual world", dict(count=16, hybrid=True))):
        scene.di_settings.envmaps.clear()
        for path, frame in zip(maps, (1, 21)):
            bpy.ops.di.list_add(target="MAPS", filepath=path, frame=frame)
        bpy.ops.di.animate_envmaps(**kw)
        scene.frame_set(1)
        got = render(name.split(",")[0].replace(" ", "_"))
        row(f"render against the map itself (sunrise.exr): {name}",
            100 * np.abs(got[geometry, :3] - ref[geometry, :3]).mean() / mean, "% mean", 5.0)
    scene.frame_set(21)
    other = render("control")
    row("render control: the sunset lamps against the sunrise map",
        100 * np.abs(other[geometry, :3] - ref[geometry, :3]).mean() / mean, "% mean")

    # The 1-D special case: the RBF route against the inverse CDF (as tests/test_interpolate.py).
    x = np.linspace(0, 1, 200)
    f, g = np.exp(-0.5 * ((x - 0.3) / 0.04) ** 2), 2.0 * np.exp(-0.5 * ((x - 0.7) / 0.06) ** 2)
    rbf = DisplacementInterpolation(x, f, x, g, neighbor=10)
    cdf = DisplacementInterpolation(x, f, x, g, method="inverse_cdf")
    q = np.linspace(0, 1, 4001)
    worst = 0.0
    for t in (0.25, 0.5, 0.75):
        a, b = rbf.evaluate(t, q), cdf.evaluate(t, q)
        u = np.linspace(0.001, 0.999, 999)
        qa, qb = np.interp(u, np.cumsum(a) / a.sum(), q), np.interp(u, np.cumsum(b) / b.sum(), q)
        worst = max(worst, float(np.sqrt(np.mean((qa - qb) ** 2))))
    row("1-D: W2 between the RBF route and the inverse CDF (support 1)", worst, "", 1e-3)
    write_json("quality", {"runs": 1, "rows": rows})
    di.unregister()


if __name__ == "__main__":
    main()
