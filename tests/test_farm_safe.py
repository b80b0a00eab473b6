"""A saved animated scene renders the same pixels in a fresh process without the add-on:
the .blend holds plain keyframes, shape keys and node trees, no handlers or Python drivers."""
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("bpy")

BUILD = textwrap.dedent(r"""
    import os, sys, bpy
    import displacement_interpolation as di
    out = sys.argv[1]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    world = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    maps = [{"name": str(k), "filepath": os.path.join(world, n), "frame": f}
            for k, (n, f) in enumerate([("sunrise.exr", 1), ("sunset.exr", 21)])]
    assert bpy.ops.di.animate_envmaps(maps=maps, count=16) == {"FINISHED"}
    bpy.ops.mesh.primitive_plane_add(size=6)
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0.5))
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (5, -5, 4)
    cam.rotation_euler = (1.0, 0, 0.785)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 4
    scene.cycles.seed = 7
    scene.render.resolution_x, scene.render.resolution_y = 48, 32
    assert not bpy.app.handlers.frame_change_pre and not bpy.app.handlers.frame_change_post
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "scene.blend"))
    scene.frame_set(11)
    scene.render.filepath = os.path.join(out, "with_addon.png")
    bpy.ops.render.render(write_still=True)
""")

RENDER = textwrap.dedent(r"""
    import os, sys, bpy
    out = sys.argv[1]
    bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "scene.blend"))
    assert not hasattr(bpy.types.Scene, "di_settings"), "the add-on must not be loaded here"
    scene = bpy.context.scene
    scene.frame_set(11)
    scene.render.filepath = os.path.join(out, "farm.png")
    bpy.ops.render.render(write_still=True)
""")


def pixels(path):
    import bpy

    img = bpy.data.images.load(path)
    px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px


def test_saved_scene_renders_identically_without_the_addon(tmp_path):
    for code in (BUILD, RENDER):
        script = tmp_path / "s.py"
        script.write_text(code)
        proc = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = pixels(str(tmp_path / "with_addon.png")), pixels(str(tmp_path / "farm.png"))
    assert a.std() > 0.01  # a real picture, not a blank frame
    assert np.array_equal(a, b)
