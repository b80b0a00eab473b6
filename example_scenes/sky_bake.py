"""Bake Blender's sky texture (a real sky model with a known sun) into an equirectangular
EXR through a panoramic camera, in a scene of its own (the user's scenes are untouched)."""
import math

import bpy
import numpy as np


def bake_sky(direction, path, width=256, samples=16, sun_size_deg=4.0):
    """Render the sky whose sun is at unit vector `direction` (Blender world frame) to `path`.
    The sun disc is widened to a few pixels so that every bake samples it."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    scene = bpy.data.scenes.new("DI Sky Bake")
    world = bpy.data.worlds.new("DI Sky Bake")
    cam_data = bpy.data.cameras.new("DI Sky Bake")
    cam = bpy.data.objects.new("DI Sky Bake", cam_data)
    try:
        scene.render.engine = "CYCLES"
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False
        scene.render.resolution_x, scene.render.resolution_y = width, width // 2
        scene.render.resolution_percentage = 100
        world.use_nodes = True
        sky = world.node_tree.nodes.new("ShaderNodeTexSky")
        sky.sky_type = "NISHITA" if bpy.app.version < (5, 0, 0) else "MULTIPLE_SCATTERING"
        sky.sun_size = math.radians(sun_size_deg)
        sky.sun_elevation = math.asin(d[2])
        sky.sun_rotation = math.pi / 2 - math.atan2(d[1], d[0])  # rotation r is azimuth 90 deg - r
        world.node_tree.links.new(sky.outputs["Color"], world.node_tree.nodes["Background"].inputs["Color"])
        scene.world = world
        cam_data.type = "PANO"
        cam_data.panorama_type = "EQUIRECTANGULAR"
        cam.rotation_euler = (math.pi / 2, 0.0, -math.pi / 2)  # renders exactly Blender's world mapping
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.view_settings.view_transform = "Standard"
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.image_settings.color_depth = "32"
        scene.render.filepath = str(path)
        bpy.ops.render.render(write_still=True, scene=scene.name)
    finally:
        bpy.data.objects.remove(cam)
        bpy.data.cameras.remove(cam_data)
        bpy.data.scenes.remove(scene)
        bpy.data.worlds.remove(world)
    return str(path)

