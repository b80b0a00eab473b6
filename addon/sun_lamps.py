"""Sun lamps and world nodes from core.envmap results (bpy only, no numerics)."""
import os

import bpy
import numpy as np

from ..core import envmap
from . import keys, scene_data

ROLE_LAMPS = "sun_lamps"
ROLE_WORLD = "world"


def read_map(path):
    """Pixels of a map file through Blender's own image loader, top row first, float RGB."""
    path = bpy.path.abspath(path)
    if not os.path.isfile(path):
        raise envmap.EnvmapError(f"environment map not found: {path}")
    try:
        img = bpy.data.images.load(path, check_existing=True)
    except RuntimeError as exc:
        raise envmap.EnvmapError(f"{path}: Blender cannot read this image ({exc})") from exc
    w, h = img.size
    if w == 0 or h == 0:
        raise envmap.EnvmapError(f"{path}: the image is empty or corrupt")
    buf = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(buf)
    return img, buf.reshape(h, w, img.channels)[::-1, :, :3].copy()


def build_static_lamps(scene, lights, name="DI Sun Lamps"):
    """One sun lamp per light, no animation."""
    paths = envmap.LightPaths(lights.directions[None], *_strength_color(lights), lights.angle[None], lights.channel)
    return _build(scene, paths, None, name)


def _strength_color(lights):
    s, c = envmap.strength_and_color(lights)
    return s[None], c[None]


def build_animated_lamps(scene, paths, frames, name="DI Sun Lamps"):
    if len(frames) != paths.directions.shape[0]:
        raise ValueError(f"{len(frames)} frames for {paths.directions.shape[0]} keys")
    if any(b <= a for a, b in zip(frames, frames[1:])):
        raise ValueError(f"key frames must increase strictly, got {list(frames)}")
    return _build(scene, paths, list(frames), name)


def _build(scene, paths, frames, name):
    if frames is None:
        pivot_q = envmap.quat_between_z(paths.directions[0])[None]
        axes = np.tile(np.array([0.0, 0.0, 1.0]), (1, paths.lamps, 1))
        angles = np.zeros((1, paths.lamps))
    else:
        pivot_q, axes, angles = envmap.sun_rotation_keys(paths.directions)

    def lamps(coll):
        seg_frames = frames[:-1] if frames else None
        for l in range(paths.lamps):
            label = f"DI Sun {l:04d}"
            pivot = scene_data.tag(bpy.data.objects.new(label + " pivot", None), ROLE_LAMPS)
            pivot.empty_display_size = 0.1
            pivot.rotation_mode = "QUATERNION"
            pivot.rotation_quaternion = pivot_q[0, l]
            light = scene_data.tag(bpy.data.lights.new(label, "SUN"), ROLE_LAMPS)
            light.energy = float(paths.strength[0, l])
            light.color = paths.color[0, l]
            light.angle = float(paths.angle[0, l])
            ob = scene_data.tag(bpy.data.objects.new(label, light), ROLE_LAMPS)
            ob.parent = pivot
            ob.rotation_mode = "AXIS_ANGLE"
            ob.rotation_axis_angle = (float(angles[0, l]), *axes[0, l])
            coll.objects.link(pivot)
            coll.objects.link(ob)
            if frames is None:
                continue
            many = len(seg_frames) > 1
            if many:  # the pivot and the axis change only where a new segment starts
                for c in range(4):
                    keys.set_keys(pivot, "rotation_quaternion", c, seg_frames, pivot_q[:, l, c], "CONSTANT")
                for c in range(3):
                    keys.set_keys(ob, "rotation_axis_angle", c + 1, seg_frames, axes[:, l, c], "CONSTANT")
            keys.set_keys(ob, "rotation_axis_angle", 0, frames, angles[:, l])
            keys.set_keys(light, "energy", 0, frames, paths.strength[:, l])
            for c in range(3):
                keys.set_keys(light, "color", c, frames, paths.color[:, l, c])
            keys.set_keys(light, "angle", 0, frames, paths.angle[:, l])
            for idb in (pivot, ob, light):
                if idb.animation_data and idb.animation_data.action:
                    scene_data.tag(idb.animation_data.action, ROLE_LAMPS)

    lamps.collection_name = name
    return scene_data.replace_collection(scene, ROLE_LAMPS, lamps)


ROLE_RESIDUAL = "residual"


def residual_image(name, pixels):
    """A float image holding a residual map (top row first), packed into the .blend as EXR
    so a render farm without the add-on or the source files renders it the same."""
    h, w = pixels.shape[:2]
    img = scene_data.tag(bpy.data.images.new(name, w, h, alpha=False, float_buffer=True), ROLE_RESIDUAL)
    rgba = np.ones((h, w, 4), np.float32)
    rgba[..., :3] = pixels[::-1]  # Blender rows are bottom-up
    img.pixels.foreach_set(rgba.ravel())
    img.file_format = "OPEN_EXR"
    img.pack()
    return img


def _crossfade(nt, coord, images, frames, action):
    """Background shaders of each image, mixed over the key frames; returns the shader socket."""
    current = None
    for k, img in enumerate(images):
        tex = nt.nodes.new("ShaderNodeTexEnvironment")
        tex.image = img
        nt.links.new(coord.outputs["Generated"], tex.inputs["Vector"])
        bg = nt.nodes.new("ShaderNodeBackground")
        nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
        if current is None:
            current = bg.outputs["Background"]
            continue
        mix = nt.nodes.new("ShaderNodeMixShader")
        nt.links.new(current, mix.inputs[1])
        nt.links.new(bg.outputs["Background"], mix.inputs[2])
        mix.inputs[0].default_value = 0.0
        if frames is not None:
            keys.set_keys(nt, f'nodes["{mix.name}"].inputs[0].default_value', 0,
                          [frames[k - 1], frames[k]], [0.0, 1.0], action_name=action)
        current = mix.outputs["Shader"]
    return current


def build_world(scene, images, frames, lamps_light_the_scene=True, lighting_images=None):
    """A world of our own: the camera sees the maps cross-faded over the key frames. When the
    lamps carry the lighting, all other rays see black (so light is not counted twice), or
    with ``lighting_images`` (hybrid lighting) the residual maps, cross-faded the same way."""
    world = scene_data.tag(bpy.data.worlds.new("DI World"), ROLE_WORLD)
    try:
        world.use_nodes = True
        nt = world.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputWorld")
        coord = nt.nodes.new("ShaderNodeTexCoord")
        current = _crossfade(nt, coord, images, frames, "DI World fade")
        if lamps_light_the_scene or lighting_images:
            if lighting_images:
                other = _crossfade(nt, coord, lighting_images, frames, "DI World fade")
            else:
                black = nt.nodes.new("ShaderNodeBackground")
                black.inputs["Strength"].default_value = 0.0
                other = black.outputs["Background"]
            path = nt.nodes.new("ShaderNodeLightPath")
            gate = nt.nodes.new("ShaderNodeMixShader")
            nt.links.new(path.outputs["Is Camera Ray"], gate.inputs[0])
            nt.links.new(other, gate.inputs[1])
            nt.links.new(current, gate.inputs[2])
            current = gate.outputs["Shader"]
        nt.links.new(current, out.inputs["Surface"])
        if nt.animation_data and nt.animation_data.action:
            scene_data.tag(nt.animation_data.action, ROLE_WORLD)
    except BaseException:
        bpy.data.worlds.remove(world)
        raise
    old = scene.world
    scene.world = world
    if old is not None and scene_data.owned(old, ROLE_WORLD) and old.users == 0:
        bpy.data.worlds.remove(old)
    # Residual images of earlier runs that nothing uses any more.
    for img in list(bpy.data.images):
        if scene_data.owned(img, ROLE_RESIDUAL) and img.users == 0:
            bpy.data.images.remove(img)
    return world
