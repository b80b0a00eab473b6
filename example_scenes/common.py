"""Helpers shared by the example scenes: argument parsing after '--', a small scene,
Cycles settings, rendering to PNG and contact sheets. Runs in Blender or with the bpy module."""
import argparse
import os
import sys

import bpy
import numpy as np


def parse(description, add_args):
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default="out")
    ap.add_argument("--size", default="192x108", help="render size WxH")
    ap.add_argument("--samples", type=int, default=16)
    add_args(ap)
    return ap.parse_args(argv)


def enable_addon():
    """Use the installed extension when Blender has it, else this checkout's package."""
    import addon_utils

    for mod in addon_utils.modules():
        if mod.__name__.endswith("displacement_interpolation"):
            addon_utils.enable(mod.__name__, default_set=False)
            return sys.modules[mod.__name__]
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        import displacement_interpolation as pkg
    except ImportError:
        sys.path.insert(0, os.path.dirname(here))
        pkg = __import__(os.path.basename(here))
    if not hasattr(bpy.types.Scene, "di_settings"):
        pkg.register()
    return pkg


def new_scene(args, camera_location, look_at):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    w, h = (int(v) for v in args.size.lower().split("x"))
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = args.samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "AgX"
    scene.view_settings.exposure = -1.5
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = camera_location
    direction = np.array(look_at, float) - np.array(camera_location, float)
    import mathutils

    cam.rotation_euler = mathutils.Vector(direction).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene


def render_frame(scene, frame, path):
    scene.frame_set(frame)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return read_png(path)


def read_png(path):
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)


def write_png(path, rgba):
    h, w = rgba.shape[:2]
    img = bpy.data.images.new("sheet", w, h, alpha=True)
    img.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).ravel())
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)


def contact_sheet(rows, gap=4):
    """rows: list of lists of (h, w, 4) images, first row on top."""
    h, w = rows[0][0].shape[:2]
    cols = max(len(r) for r in rows)
    sheet = np.ones(((h + gap) * len(rows) - gap, (w + gap) * cols - gap, 4), np.float32)
    for r, row in enumerate(rows):
        for c, img in enumerate(row):
            top = (len(rows) - 1 - r) * (h + gap)  # Blender images are bottom-up
            sheet[top:top + h, c * (w + gap):c * (w + gap) + w] = img
    return sheet
