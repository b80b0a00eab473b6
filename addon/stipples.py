"""Stipple objects: one vertex per stipple, dots (a point cloud) or line strokes made by
geometry nodes, and warps as absolute shape keys keyed on eval_time (plain data, no handlers)."""
import bpy
import numpy as np

from ..core.errors import InputError
from . import keys, scene_data

NODE_GROUP = "DI Stipple Dots"
MIX_SOCKET = "Radius Mix"  # modifier input, keyed 0 -> 1 with the warp: radius -> radius_b
LINES_SOCKET = "Lines"     # modifier input: instance short lines along the "angle" attribute


def to_plane(points, size):
    """Pixel coordinates (x right, y down) to a plane 2 units across its longer side."""
    w, h = size
    s = 2.0 / max(w, h)
    p = np.asarray(points, float)
    return np.column_stack([(p[:, 0] - 0.5 * w) * s, (0.5 * h - p[:, 1]) * s, np.zeros(len(p))])


def dot_group():
    ng = bpy.data.node_groups.get(NODE_GROUP)
    if ng is not None and scene_data.owned(ng):
        return ng
    ng = scene_data.tag(bpy.data.node_groups.new(NODE_GROUP, "GeometryNodeTree"), scene_data.ROLE_SHARED)
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    mix_socket = ng.interface.new_socket(name=MIX_SOCKET, in_out="INPUT", socket_type="NodeSocketFloat")
    mix_socket.default_value, mix_socket.min_value, mix_socket.max_value = 0.0, 0.0, 1.0
    ng.interface.new_socket(name=LINES_SOCKET, in_out="INPUT", socket_type="NodeSocketBool")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n = ng.nodes
    gin, gout = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    line = n.new("GeometryNodeMeshGrid")  # a stroke 3 radii long, 0.5 wide
    line.inputs["Size X"].default_value = 3.0
    line.inputs["Size Y"].default_value = 0.5
    line.inputs["Vertices X"].default_value = 2
    line.inputs["Vertices Y"].default_value = 2
    # Per stipple, an attribute blended towards its "_b" twin (the partner's value in a warp)
    # by the keyed modifier input: the stroke angle (unwrapped to within a quarter turn) and
    # the dot radius.
    def blended(name):
        mix = n.new("ShaderNodeMix")
        mix.data_type = "FLOAT"
        ng.links.new(gin.outputs[MIX_SOCKET], mix.inputs["Factor"])
        for socket, attr_name in (("A", name), ("B", name + "_b")):
            attr = n.new("GeometryNodeInputNamedAttribute")
            attr.data_type = "FLOAT"
            attr.inputs["Name"].default_value = attr_name
            ng.links.new(attr.outputs["Attribute"], mix.inputs[socket])
        return mix

    euler = n.new("ShaderNodeCombineXYZ")
    ng.links.new(blended("angle").outputs["Result"], euler.inputs["Z"])
    mix = blended("radius")
    store = n.new("GeometryNodeStoreNamedAttribute")  # the blended radius, readable on the mesh
    store.data_type = "FLOAT"
    store.domain = "POINT"
    store.inputs["Name"].default_value = "radius_now"
    ng.links.new(gin.outputs[0], store.inputs["Geometry"])
    ng.links.new(mix.outputs["Result"], store.inputs["Value"])
    # Dots are a point cloud (Cycles and EEVEE draw each point as a sphere of its radius): a
    # 100k-stipple frame evaluates in ~1.5 ms, against ~4.5 ms for instanced disc meshes.
    # Lines are instanced strokes turned by the "angle" attribute. The switch is lazy: only
    # the chosen branch is evaluated.
    dots = n.new("GeometryNodeMeshToPoints")
    ng.links.new(store.outputs[0], dots.inputs["Mesh"])
    ng.links.new(mix.outputs["Result"], dots.inputs["Radius"])
    inst = n.new("GeometryNodeInstanceOnPoints")
    ng.links.new(store.outputs[0], inst.inputs["Points"])
    ng.links.new(line.outputs["Mesh"], inst.inputs["Instance"])
    ng.links.new(euler.outputs["Vector"], inst.inputs["Rotation"])
    ng.links.new(mix.outputs["Result"], inst.inputs["Scale"])
    shape = n.new("GeometryNodeSwitch")
    shape.input_type = "GEOMETRY"
    ng.links.new(gin.outputs[LINES_SOCKET], shape.inputs["Switch"])
    ng.links.new(dots.outputs["Points"], shape.inputs["False"])
    ng.links.new(inst.outputs["Instances"], shape.inputs["True"])
    join = n.new("GeometryNodeJoinGeometry")
    mat = n.new("GeometryNodeSetMaterial")
    mat.inputs["Material"].default_value = dot_material()
    ng.links.new(shape.outputs[0], mat.inputs["Geometry"])
    # The stipple vertices stay in the output too, so the evaluated mesh holds them.
    ng.links.new(mat.outputs["Geometry"], join.inputs[0])
    ng.links.new(store.outputs[0], join.inputs[0])
    ng.links.new(join.outputs[0], gout.inputs[0])
    return ng


def _socket_id(group, name):
    return next(i.identifier for i in group.interface.items_tree
                if getattr(i, "name", None) == name and i.in_out == "INPUT")


# Geometry-nodes modifier inputs: Blender 5.x exposes them as RNA
# (mod.properties.inputs.<identifier>.value), 4.x as ID properties (mod[<identifier>]).
def _new_input_api(mod):
    return hasattr(getattr(mod, "properties", None), "inputs")


def modifier_input_path(mod, name):
    """Data path, from the object, of the modifier input called `name` (for F-curves)."""
    ident = _socket_id(mod.node_group, name)
    if _new_input_api(mod):
        return f'modifiers["{mod.name}"].properties.inputs.{ident}.value'
    return f'modifiers["{mod.name}"]["{ident}"]'


def modifier_input(mod, name):
    ident = _socket_id(mod.node_group, name)
    return getattr(mod.properties.inputs, ident).value if _new_input_api(mod) else mod[ident]


def set_modifier_input(mod, name, value):
    ident = _socket_id(mod.node_group, name)
    if _new_input_api(mod):
        getattr(mod.properties.inputs, ident).value = value
    else:
        mod[ident] = value


def dot_material():
    mat = bpy.data.materials.get("DI Stipple Ink")
    if mat is None or not scene_data.owned(mat):
        mat = scene_data.tag(bpy.data.materials.new("DI Stipple Ink"), scene_data.ROLE_SHARED)
        mat.diffuse_color = (0.02, 0.02, 0.02, 1.0)
        bsdf = keys.ensure_nodes(mat).nodes.get("Principled BSDF")
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (0.02, 0.02, 0.02, 1.0)
    return mat


def build(scene, role, name, points_a, size, radius, points_b=None, frames=None, radius_b=None, angles=None,
          angles_b=None, summary=""):
    """One object: vertices at points_a; with points_b (one array, or a list for a sequence),
    absolute shape keys move each vertex on straight lines through its positions at
    frames[0], frames[1], ... ``radius`` (pixels) is one value or one per stipple;
    ``radius_b`` the partners' radii at frames[1] (two-key warps only), reached through the
    keyed modifier input. With ``angles`` (radians, in the plane) the stipples are drawn as
    short lines along them; ``angles_b`` are the partners' (two-key warps), reached the same way."""
    verts_a = to_plane(points_a, size)
    targets = [] if points_b is None else ([points_b] if isinstance(points_b, np.ndarray) else list(points_b))
    if targets and len(frames) != len(targets) + 1:
        raise InputError(f"{len(targets) + 1} stipple keys need as many frames, got {list(frames)}")
    if (radius_b is not None or angles_b is not None) and len(targets) != 1:
        raise InputError("dot sizes and stroke angles blend between two keys only")
    verts_b = [to_plane(t, size) for t in targets] or None
    px_to_plane = 2.0 / max(size)
    dot = np.broadcast_to(np.asarray(radius, float) * px_to_plane, (len(verts_a),))
    dot_b = dot if radius_b is None else np.broadcast_to(np.asarray(radius_b, float) * px_to_plane, (len(verts_a),))

    def stipples(coll):
        mesh = scene_data.tag(bpy.data.meshes.new(name), role)
        mesh.vertices.add(len(verts_a))
        mesh.vertices.foreach_set("co", verts_a.astype(np.float32).ravel())
        for attr_name, values in (("radius", dot), ("radius_b", dot_b)):
            attr = mesh.attributes.new(attr_name, "FLOAT", "POINT")
            attr.data.foreach_set("value", np.ascontiguousarray(values, np.float32))
        mesh.update()
        ob = scene_data.tag(bpy.data.objects.new(name, mesh), role)
        coll.objects.link(ob)
        mod = ob.modifiers.new("Stipple Dots", "NODES")
        mod.node_group = dot_group()
        if angles is not None:
            start = np.asarray(angles, float)
            # Lines have no direction: turn the short way, by at most a quarter turn.
            end = start if angles_b is None else start + (np.asarray(angles_b, float) - start + np.pi / 2) % np.pi - np.pi / 2
            for attr_name, values in (("angle", start), ("angle_b", end)):
                attr = mesh.attributes.new(attr_name, "FLOAT", "POINT")
                attr.data.foreach_set("value", np.ascontiguousarray(values, np.float32))
            set_modifier_input(mod, LINES_SOCKET, True)
        if verts_b is None:
            return
        if radius_b is not None or angles_b is not None:
            keys.set_keys(ob, modifier_input_path(mod, MIX_SOCKET), 0, frames, [0.0, 1.0])
            scene_data.tag(ob.animation_data.action, role)
        ob.shape_key_add(name="Source", from_mix=False)
        for k, verts in enumerate(verts_b):
            target = ob.shape_key_add(name="Target" if len(verts_b) == 1 else f"Key {k + 1}", from_mix=False)
            target.data.foreach_set("co", verts.astype(np.float32).ravel())
        key = mesh.shape_keys
        scene_data.tag(key, role)
        key.use_relative = False
        for kb in key.key_blocks:
            kb.interpolation = "KEY_LINEAR"
        # Absolute keys sit at eval_time 0, 10, 20...: key eval_time through them linearly.
        keys.set_keys(key, "eval_time", 0, frames, [kb.frame for kb in key.key_blocks])
        scene_data.tag(key.animation_data.action, role)

    return scene_data.replace_collection(scene, role, name, stipples, summary)
