"""Saved animated scenes render the same pixels in a fresh process without the add-on: the
.blend holds plain keyframes, shape keys, node trees and packed images, no handlers or Python
drivers. Four scenes: keyed sun lamps under the moving sun discs, hybrid lighting (residual
maps packed in the world), a stipple warp (absolute shape keys, a point cloud / instanced
strokes from geometry nodes, keyed modifier inputs blending sizes and angles), and the moving
sky (an EXR sequence next to the .blend, found by its relative path)."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("bpy")

from helpers import blender_pixels  # noqa: E402

SCENES = ("lamps", "hybrid", "stipples", "moving_sky")

BUILD = textwrap.dedent(r"""
    import os, sys, bpy
    import numpy as np
    import displacement_interpolation as di
    out = sys.argv[1]
    world = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")

    def stage(ortho=False):
        scene = bpy.context.scene
        cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
        if ortho:
            cam.data.type, cam.data.ortho_scale = "ORTHO", 2.2
            cam.location = (0, 0, 4)
        else:
            cam.location, cam.rotation_euler = (5, -5, 4), (1.0, 0, 0.785)
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.render.engine = "CYCLES"
        scene.cycles.samples = 4
        scene.cycles.seed = 7
        scene.cycles.use_light_tree = False
        scene.render.resolution_x, scene.render.resolution_y = 48, 32
        return scene

    def small_sky(path, sun, cloud):
        from displacement_interpolation.core import envmap as em
        dirs = em.pixel_directions(32, 64)
        px = np.full((32, 64, 3), 0.3)
        px += 20.0 * np.exp(-0.5 * ((dirs @ np.array(cloud) - 1.0) / 0.03) ** 2)[..., None]
        px[dirs @ np.array(sun) > 0.997] = 3000.0
        img = bpy.data.images.new(os.path.basename(path), 64, 32, float_buffer=True)
        rgba = np.ones((32, 64, 4), np.float32)
        rgba[..., :3] = px[::-1]
        img.pixels.foreach_set(rgba.ravel())
        img.filepath_raw, img.file_format = path, "OPEN_EXR"
        img.save()
        bpy.data.images.remove(img)
        return path

    def maps(kind):
        st = bpy.context.scene.di_settings
        st.envmaps.clear()
        if kind == "moving_sky":  # frames next to the .blend: it is saved first
            files = [small_sky(os.path.join(out, "sky_a.exr"), (0.6, 0.6, 0.53), (0.9, 0.2, 0.39)),
                     small_sky(os.path.join(out, "sky_b.exr"), (-0.5, 0.7, 0.51), (-0.2, 0.95, 0.24))]
            bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, kind + ".blend"))
        else:
            files = [os.path.join(world, name) for name in ("sunrise.exr", "sunset.exr")]
        for path, frame in zip(files, (1, 21)):
            bpy.ops.di.list_add(target="MAPS", filepath=path, frame=frame)
        if kind == "lamps":
            assert bpy.ops.di.animate_envmaps(count=16) == {"FINISHED"}
        elif kind == "moving_sky":
            assert bpy.ops.di.animate_envmaps(count=8, visible_sky="MOVING_SKY") == {"FINISHED"}
        else:
            assert bpy.ops.di.animate_envmaps(count=8, hybrid=True) == {"FINISHED"}
        bpy.ops.mesh.primitive_plane_add(size=6)
        bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0.5))

    def stipples():
        paths = []
        for name, fill in (("a", lambda yy, xx: (xx - 32) ** 2 + (yy - 32) ** 2 < 20 ** 2),
                           ("b", lambda yy, xx: abs(xx - 20) < 12)):
            img = bpy.data.images.new(name, 64, 64)
            yy, xx = np.mgrid[0:64, 0:64]
            px = np.ones((64, 64, 4), np.float32)
            px[..., :3] = np.where(fill(yy, xx), 0.1, 1.0)[::-1, :, None] * np.linspace(0.6, 1, 64)[None, :, None]
            img.pixels.foreach_set(px.ravel())
            img.filepath_raw, img.file_format = os.path.join(out, name + ".png"), "PNG"
            img.save()
            bpy.data.images.remove(img)
            paths.append(os.path.join(out, name + ".png"))
        st = bpy.context.scene.di_settings
        for path, frame in zip(paths, (1, 21)):
            bpy.ops.di.list_add(target="IMAGES", filepath=path, frame=frame)
        assert bpy.ops.di.animate_stipple_warp(count=300, iterations=3, size_variation=0.8,
                                               shape="LINES") == {"FINISHED"}
        w = bpy.data.worlds.new("White")
        w.color = (1, 1, 1)
        bpy.context.scene.world = w

    for kind in %(scenes)r:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        di.register()
        scene = stage(ortho=kind == "stipples")
        stipples() if kind == "stipples" else maps(kind)
        assert not bpy.app.handlers.frame_change_pre and not bpy.app.handlers.frame_change_post
        bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, kind + ".blend"))
        scene.frame_set(11)
        scene.render.filepath = os.path.join(out, kind + "_with_addon.png")
        bpy.ops.render.render(write_still=True)
        di.unregister()
""") % {"scenes": SCENES}

RENDER = textwrap.dedent(r"""
    import importlib.util, os, sys
    # A farm node: this project's package is not importable at all.
    sys.path[:] = [p for p in sys.path if "devpath" not in p and not os.path.isfile(os.path.join(p, "blender_manifest.toml"))]
    assert importlib.util.find_spec("displacement_interpolation") is None
    import bpy
    out = sys.argv[1]
    for kind in %(scenes)r:
        bpy.ops.wm.open_mainfile(filepath=os.path.join(out, kind + ".blend"))
        assert not hasattr(bpy.types.Scene, "di_settings"), "the add-on must not be loaded here"
        scene = bpy.context.scene
        scene.frame_set(11)
        scene.render.filepath = os.path.join(out, kind + "_farm.png")
        bpy.ops.render.render(write_still=True)
""") % {"scenes": SCENES}


def test_saved_scenes_render_identically_without_the_addon(tmp_path):
    for code in (BUILD, RENDER):
        script = tmp_path / "s.py"
        script.write_text(code)
        proc = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True,
                              timeout=900, cwd=str(tmp_path))
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    for kind in SCENES:
        a = blender_pixels(str(tmp_path / f"{kind}_with_addon.png"))
        b = blender_pixels(str(tmp_path / f"{kind}_farm.png"))
        assert a.std() > 0.01, f"{kind}: a real picture, not a blank frame"
        assert np.array_equal(a, b), kind
