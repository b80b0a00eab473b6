"""Sun lamps and world nodes from core.envmap results (bpy only, no numerics)."""
import bpy
import numpy as np

from ..core import envmap
from ..core.errors import InputError
from . import keys, scene_data


def build_lamps(scene, paths, frames, role, name, summary="", glossy=True):
    """One sun lamp per path, in a collection of the given role (replacing that role's
    previous collection). ``frames`` None: still lamps at the first key. Otherwise one frame
    per key: each lamp turns on its great circle at constant speed (pivot + axis-angle keys,
    exact), its strength (luminance, linear in the RGB power) is keyed linearly at the keys,
    and its colour at every frame, so energy x colour is the linearly interpolated RGB power
    at every frame (the paper's Eq. 5 per channel). ``glossy`` False hides the lamps from
    glossy rays (when the world shows the sun to them instead)."""
    if frames is not None:
        if len(frames) != paths.keys:
            raise InputError(f"{len(frames)} frames for {paths.keys} keys")
        if any(b <= a for a, b in zip(frames, frames[1:])):
            raise InputError(f"key frames must increase strictly, got {list(frames)}")
        frames = [int(f) for f in frames]
        pivot_q, axes, angles = envmap.sun_rotation_keys(paths.directions)
        every = np.arange(frames[0], frames[-1] + 1)
        t = np.interp(every, frames, np.arange(paths.keys))
        color_frames = [paths.at(float(tt)) for tt in t]
        _, colors = envmap.strength_and_color(np.stack([c.rgb_power for c in color_frames]), paths.channel)
    else:
        pivot_q = envmap.quat_between_z(paths.directions[0])[None]
        axes = np.tile(np.array([0.0, 0.0, 1.0]), (1, paths.lamps, 1))
        angles = np.zeros((1, paths.lamps))
    strength, color0 = envmap.strength_and_color(paths.rgb_power, paths.channel)

    def lamps(coll):
        seg_frames = frames[:-1] if frames else None
        for l in range(paths.lamps):
            label = f"DI Sun {l:04d}"
            pivot = scene_data.tag(bpy.data.objects.new(label + " pivot", None), role)
            pivot.empty_display_size = 0.1
            pivot.rotation_mode = "QUATERNION"
            pivot.rotation_quaternion = pivot_q[0, l]
            light = scene_data.tag(bpy.data.lights.new(label, "SUN"), role)
            light.energy = float(strength[0, l])
            light.color = color0[0, l]
            light.angle = float(paths.angle[0, l])
            ob = scene_data.tag(bpy.data.objects.new(label, light), role)
            ob.visible_glossy = glossy
            ob.parent = pivot
            ob.rotation_mode = "AXIS_ANGLE"
            ob.rotation_axis_angle = (float(angles[0, l]), *axes[0, l])
            coll.objects.link(pivot)
            coll.objects.link(ob)
            if frames is None:
                continue
            if len(seg_frames) > 1:  # the pivot and the axis change only where a new segment starts
                for c in range(4):
                    keys.set_keys(pivot, "rotation_quaternion", c, seg_frames, pivot_q[:, l, c], "CONSTANT")
                for c in range(3):
                    keys.set_keys(ob, "rotation_axis_angle", c + 1, seg_frames, axes[:, l, c], "CONSTANT")
            keys.set_keys(ob, "rotation_axis_angle", 0, frames, angles[:, l])
            keys.set_keys(light, "energy", 0, frames, strength[:, l])
            if paths.channel[l] < 0:
                for c in range(3):
                    keys.set_keys(light, "color", c, every, colors[:, l, c])
            keys.set_keys(light, "angle", 0, frames, paths.angle[:, l])
            for idb in (pivot, ob, light):
                if idb.animation_data and idb.animation_data.action:
                    scene_data.tag(idb.animation_data.action, role)

    return scene_data.replace_collection(scene, role, name, lamps, summary)


def _capped(nt, color, tau):
    """The residual sky of a map from the map itself: its colour times min(1, tau / its
    luminance) (envmap.capped; Blender's Divide gives 0 for a black pixel, whose colour is 0)."""
    lum = nt.nodes.new("ShaderNodeVectorMath")
    lum.operation = "DOT_PRODUCT"
    nt.links.new(color, lum.inputs[0])
    lum.inputs[1].default_value = tuple(float(c) for c in envmap.LUMA)
    ratio = nt.nodes.new("ShaderNodeMath")
    ratio.operation = "DIVIDE"
    ratio.inputs[0].default_value = float(tau)
    nt.links.new(lum.outputs["Value"], ratio.inputs[1])
    scale = nt.nodes.new("ShaderNodeMath")
    scale.operation = "MINIMUM"
    nt.links.new(ratio.outputs[0], scale.inputs[0])
    scale.inputs[1].default_value = 1.0
    out = nt.nodes.new("ShaderNodeVectorMath")
    out.operation = "SCALE"
    out.name = out.label = "DI Residual sky"
    nt.links.new(color, out.inputs[0])
    nt.links.new(scale.outputs[0], out.inputs["Scale"])
    return out.outputs["Vector"]


def _textures(nt, coord, images):
    """An Environment Texture per map, its colour clamped at 0 (negative, NaN pixels: black)."""
    out = []
    for img in images:
        tex = nt.nodes.new("ShaderNodeTexEnvironment")
        tex.image = img
        nt.links.new(coord.outputs["Generated"], tex.inputs["Vector"])
        positive = nt.nodes.new("ShaderNodeVectorMath")
        positive.operation = "MAXIMUM"
        nt.links.new(tex.outputs["Color"], positive.inputs[0])
        positive.inputs[1].default_value = (0.0, 0.0, 0.0)
        out.append(positive.outputs["Vector"])
    return out


def _sky_colour(nt, colours, frames, taus=None, motion=None, action="DI World keys"):
    """The maps cross-faded over the key frames (each capped at its tau where ``taus`` is
    given: the residual sky), plus the ``motion`` layer, clamped at 0: sum_k w_k(t) map_k +
    M(t), with w_k keyed 1 at its own key frame and 0 at the others. At a key frame that is
    the map itself, exactly (x 1, + 0 x the others, + a zero layer)."""
    total = None
    for k, colour in enumerate(colours):
        if taus is not None:
            colour = _capped(nt, colour, taus[k])
        if len(colours) > 1:
            weighted = nt.nodes.new("ShaderNodeVectorMath")
            weighted.operation = "SCALE"
            weighted.name = weighted.label = f"DI Sky weight {k}"
            nt.links.new(colour, weighted.inputs[0])
            weights = np.zeros(len(frames))
            weights[k] = 1.0
            keys.set_keys(nt, f'nodes["{weighted.name}"].inputs[3].default_value', 0, frames, weights, action_name=action)
            colour = weighted.outputs["Vector"]
        if total is None:
            total = colour
            continue
        add = nt.nodes.new("ShaderNodeVectorMath")
        add.operation = "ADD"
        nt.links.new(total, add.inputs[0])
        nt.links.new(colour, add.inputs[1])
        total = add.outputs["Vector"]
    if motion is not None:
        add = nt.nodes.new("ShaderNodeVectorMath")
        add.operation = "ADD"
        add.name = add.label = "DI Sky motion"
        nt.links.new(total, add.inputs[0])
        nt.links.new(motion, add.inputs[1])
        clamp = nt.nodes.new("ShaderNodeVectorMath")
        clamp.operation = "MAXIMUM"
        clamp.name = clamp.label = "DI Sky clamp"
        nt.links.new(add.outputs["Vector"], clamp.inputs[0])
        clamp.inputs[1].default_value = (0.0, 0.0, 0.0)
        total = clamp.outputs["Vector"]
    return total


def _every_frame(frames):
    every = np.arange(frames[0], frames[-1] + 1)
    return every, np.interp(every, frames, np.arange(len(frames)))


def _key_socket(nt, node, socket, index, frames, values, interpolation="LINEAR", action="DI World keys"):
    keys.set_keys(nt, f'nodes["{node.name}"].inputs[{socket}].default_value', index, frames, values, interpolation,
                  action_name=action)


def disc_solid_angle(sharpness):
    """Integral over the sphere of exp(-(1 - cos theta) k), k = 1 / s^2 (closed form)."""
    k = np.asarray(sharpness, float)
    return 2.0 * np.pi / k * (1.0 - np.exp(-2.0 * k))


def _sun_discs(nt, direction, discs, frames):
    """The discs' radiance towards the view direction, as an RGB vector socket. Each disc
    turns on its great circle (Vector Rotate of a held base vector about a held axis by a
    linearly keyed cumulative angle: the lamps' rig) and shines with the profile
    exp(-(1 - cos theta) k) about its centre, k = 1 / s^2 with s a quarter of the lamp's
    angular size (a dot for the sun, a soft glow for its aureole); colour x strength x the
    profile's solid angle is the disc's RGB power, all keyed at every frame."""
    base, axes, angles = envmap.disc_rotation_keys(discs.directions)
    every, t = _every_frame(frames)
    seg_frames = frames[:-1]
    now = [discs.at(float(tt)) for tt in t]
    rgb = np.stack([n.rgb_power for n in now])             # (frames, discs, 3)
    spread = 0.25 * np.stack([n.angle for n in now])        # s
    # Keyed as float32 sockets hold it, and the strength from that same value.
    sharpness = (1.0 / spread ** 2).astype(np.float32).astype(float)
    strength, color = envmap.strength_and_color(rgb / disc_solid_angle(sharpness)[..., None], discs.channel)
    total = None
    for l in range(discs.lamps):
        rot = nt.nodes.new("ShaderNodeVectorRotate")
        rot.name = rot.label = f"DI Sun Disc {l} direction"
        rot.rotation_type = "AXIS_ANGLE"
        rot.inputs["Vector"].default_value = base[0, l]
        rot.inputs["Axis"].default_value = axes[0, l]
        rot.inputs["Angle"].default_value = angles[0, l]
        if len(seg_frames) > 1:  # a new segment, a new base and axis
            for c in range(3):
                _key_socket(nt, rot, 0, c, seg_frames, base[:, l, c], "CONSTANT")
                _key_socket(nt, rot, 2, c, seg_frames, axes[:, l, c], "CONSTANT")
        _key_socket(nt, rot, 3, 0, frames, angles[:, l])
        dot = nt.nodes.new("ShaderNodeVectorMath")
        dot.operation = "DOT_PRODUCT"
        nt.links.new(direction, dot.inputs[0])
        nt.links.new(rot.outputs["Vector"], dot.inputs[1])
        exponent = nt.nodes.new("ShaderNodeMath")  # (cos - 1) k
        exponent.name = f"DI Sun Disc {l} sharpness"
        exponent.operation = "MULTIPLY_ADD"
        nt.links.new(dot.outputs["Value"], exponent.inputs[0])
        _key_socket(nt, exponent, 1, 0, every, sharpness[:, l])
        _key_socket(nt, exponent, 2, 0, every, -sharpness[:, l])
        profile = nt.nodes.new("ShaderNodeMath")
        profile.operation = "EXPONENT"
        nt.links.new(exponent.outputs[0], profile.inputs[0])
        weight = nt.nodes.new("ShaderNodeMath")
        weight.name = f"DI Sun Disc {l} strength"
        weight.operation = "MULTIPLY"
        nt.links.new(profile.outputs[0], weight.inputs[0])
        _key_socket(nt, weight, 1, 0, every, strength[:, l])
        scaled = nt.nodes.new("ShaderNodeVectorMath")
        scaled.name = f"DI Sun Disc {l} colour"
        scaled.operation = "SCALE"
        for c in range(3):
            _key_socket(nt, scaled, 0, c, every, color[:, l, c])
        nt.links.new(weight.outputs[0], scaled.inputs["Scale"])
        if total is None:
            total = scaled.outputs["Vector"]
            continue
        add = nt.nodes.new("ShaderNodeVectorMath")
        add.operation = "ADD"
        nt.links.new(total, add.inputs[0])
        nt.links.new(scaled.outputs["Vector"], add.inputs[1])
        total = add.outputs["Vector"]
    return total


def sky_sequence(first_file, frames):
    """An image sequence (the moving sky's motion layers, one EXR per frame named by its
    frame number, the first at frames[0]), referenced relative to the .blend."""
    img = scene_data.tag(bpy.data.images.load(first_file), scene_data.ROLE_RESIDUAL)
    img.source = "SEQUENCE"
    img.filepath = bpy.path.relpath(first_file)
    img.colorspace_settings.is_data = True   # signed radiance, not a picture: no colour transform
    return img


def _sequence(nt, coord, img, frames):
    """The motion layer of the current frame, as a colour socket (bilinear lookups: a cubic
    one would overshoot the bound that keeps the sky non-negative)."""
    tex = nt.nodes.new("ShaderNodeTexEnvironment")
    tex.image = img
    tex.interpolation = "Linear"
    tex.name = tex.label = "DI Sky motion layer"
    user = tex.image_user
    user.frame_start = frames[0]            # scene frame of the first file ...
    user.frame_offset = frames[0] - 1       # ... whose number is that frame
    user.frame_duration = frames[-1] - frames[0] + 1
    user.use_auto_refresh = True
    nt.links.new(coord.outputs["Generated"], tex.inputs["Vector"])
    return tex.outputs["Color"]


def build_world(scene, frames, maps, camera_taus=None, lighting_taus=None, discs=None, motion_sequence=None):
    """A world of our own over the user's ``maps`` (Blender images, one per key). Camera rays
    see the maps cross-faded over the key frames, each capped at its ``camera_taus`` (the
    residual sky; None: the maps as they are), plus ``motion_sequence`` (the moving sky's
    motion layers, an image sequence) and, with ``discs`` (envmap.LightPaths of the maps'
    concentrated light), the moving sun discs on top; glossy rays then see the same (the
    lamps are hidden from them). All other rays see black, so the lamps alone light the
    scene, or with ``lighting_taus`` (hybrid lighting) the residual maps, cross-faded and
    moving the same way."""
    world = scene_data.tag(bpy.data.worlds.new("DI World"), scene_data.ROLE_WORLD)
    try:
        nt = keys.ensure_nodes(world)
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputWorld")
        coord = nt.nodes.new("ShaderNodeTexCoord")
        colours = _textures(nt, coord, maps)
        motion = _sequence(nt, coord, motion_sequence, frames) if motion_sequence is not None else None
        sky = nt.nodes.new("ShaderNodeBackground")
        camera_colour = _sky_colour(nt, colours, frames, camera_taus, motion)
        nt.links.new(camera_colour, sky.inputs["Color"])
        current = sky.outputs["Background"]
        if discs is not None:
            direction = nt.nodes.new("ShaderNodeVectorMath")
            direction.operation = "NORMALIZE"
            nt.links.new(coord.outputs["Generated"], direction.inputs[0])
            sun = nt.nodes.new("ShaderNodeBackground")
            nt.links.new(_sun_discs(nt, direction.outputs["Vector"], discs, frames), sun.inputs["Color"])
            add = nt.nodes.new("ShaderNodeAddShader")
            nt.links.new(current, add.inputs[0])
            nt.links.new(sun.outputs["Background"], add.inputs[1])
            current = add.outputs["Shader"]
        if lighting_taus is not None:
            light = nt.nodes.new("ShaderNodeBackground")
            same = camera_taus is not None and list(lighting_taus) == list(camera_taus)
            nt.links.new(camera_colour if same else _sky_colour(nt, colours, frames, lighting_taus, motion),
                         light.inputs["Color"])
            other = light.outputs["Background"]
        else:
            black = nt.nodes.new("ShaderNodeBackground")
            black.inputs["Strength"].default_value = 0.0
            other = black.outputs["Background"]
        path = nt.nodes.new("ShaderNodeLightPath")
        gate = nt.nodes.new("ShaderNodeMixShader")
        if discs is not None:  # camera or glossy rays see the sky and its sun
            either = nt.nodes.new("ShaderNodeMath")
            either.operation = "MAXIMUM"
            nt.links.new(path.outputs["Is Camera Ray"], either.inputs[0])
            nt.links.new(path.outputs["Is Glossy Ray"], either.inputs[1])
            nt.links.new(either.outputs[0], gate.inputs[0])
        else:
            nt.links.new(path.outputs["Is Camera Ray"], gate.inputs[0])
        nt.links.new(other, gate.inputs[1])
        nt.links.new(current, gate.inputs[2])
        nt.links.new(gate.outputs["Shader"], out.inputs["Surface"])
        if nt.animation_data and nt.animation_data.action:
            scene_data.tag(nt.animation_data.action, scene_data.ROLE_WORLD)
    except BaseException:
        bpy.data.worlds.remove(world)
        raise
    old = scene.world
    scene.world = world
    if old is not None and scene_data.owned(old, scene_data.ROLE_WORLD) and old.users == 0:
        if old.node_tree and old.node_tree.animation_data and old.node_tree.animation_data.action:
            action = old.node_tree.animation_data.action
            if scene_data.owned(action):
                bpy.data.actions.remove(action)
        bpy.data.worlds.remove(old)
    scene_data.restore_names([world, nt])
    # Sky sequences of earlier runs that nothing uses any more; the new one gets its name.
    for img in list(bpy.data.images):
        if scene_data.owned(img, scene_data.ROLE_RESIDUAL) and img.users == 0:
            bpy.data.images.remove(img)
    if motion_sequence is not None:
        scene_data.restore_names([motion_sequence])
    return world
