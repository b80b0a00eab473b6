"""Blender's own sky model with a known sun: as a world, and baked into an equirectangular
EXR through a panoramic camera in a scene of its own (the user's scenes are untouched).
Test and demo material: real skies whose sun direction is known."""
import math

import bpy
import numpy as np

SUN_DIAMETER_DEG = 0.545  # the real sun, as Blender's sky texture defaults to


def sky_world(direction, name="DI Sky", sun_size_deg=SUN_DIAMETER_DEG):
    """A world showing Blender's physical sky (Nishita on 4.x, multiple scattering on 5.x)
    with its sun at the unit vector `direction` (Blender world frame)."""
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    world = bpy.data.worlds.new(name)
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    nt = world.node_tree
    sky = nt.nodes.new("ShaderNodeTexSky")
    sky.sky_type = "NISHITA" if bpy.app.version < (5, 0, 0) else "MULTIPLE_SCATTERING"
    sky.sun_size = math.radians(sun_size_deg)
    sky.sun_elevation = math.asin(d[2])
    sky.sun_rotation = math.pi / 2 - math.atan2(d[1], d[0])  # rotation r is azimuth 90 deg - r
    background = next(n for n in nt.nodes if n.type == "BACKGROUND")
    nt.links.new(sky.outputs["Color"], background.inputs["Color"])
    return world


def equirect_camera(cam_data, cam):
    """Make `cam` an equirectangular panorama that renders exactly Blender's world mapping
    (the layout of an environment map: envmap.pixel_directions)."""
    cam_data.type = "PANO"
    if hasattr(cam_data, "panorama_type"):
        cam_data.panorama_type = "EQUIRECTANGULAR"
    else:
        cam_data.cycles.panorama_type = "EQUIRECTANGULAR"
    cam.rotation_euler = (math.pi / 2, 0.0, -math.pi / 2)
    return cam


def read_pixels(path):
    """RGB float pixels of an image file through Blender's loader, top row first (as maps
    are); the image is not kept."""
    img = bpy.data.images.load(str(path))
    w, h = img.size
    px = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(px)
    channels = img.channels
    bpy.data.images.remove(img)
    return px.reshape(h, w, channels)[::-1, :, :3].copy()


def bake_sky(direction, path, width=256, samples=16, sun_size_deg=4.0):
    """Render the sky whose sun is at unit vector `direction` to an EXR at `path`. Tests use
    a sun widened to a few pixels so that every bake samples it; the demo the real size."""
    scene = bpy.data.scenes.new("DI Sky Bake")
    world = sky_world(direction, "DI Sky Bake", sun_size_deg)
    cam_data = bpy.data.cameras.new("DI Sky Bake")
    cam = bpy.data.objects.new("DI Sky Bake", cam_data)
    try:
        scene.render.engine = "CYCLES"
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False
        scene.render.resolution_x, scene.render.resolution_y = width, width // 2
        scene.render.resolution_percentage = 100
        scene.world = world
        equirect_camera(cam_data, cam)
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
