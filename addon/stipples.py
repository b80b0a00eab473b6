"""Stipple objects: one vertex per stipple, dots instanced by geometry nodes, and warps as
absolute shape keys keyed on eval_time (plain data, no handlers)."""
import os

import bpy
import numpy as np

from ..core.stipple import StippleError
from . import keys, scene_data

ROLE_STIPPLES = "stipples"
NODE_GROUP = "DI Stipple Dots"


def read_image(path):
    """RGBA pixels, top row first, through Blender's image loader."""
    path = bpy.path.abspath(path)
    if not os.path.isfile(path):
        raise StippleError(f"image not found: {path}")
    try:
        img = bpy.data.images.load(path, check_existing=True)
    except RuntimeError as exc:
        raise StippleError(f"{path}: Blender cannot read this image ({exc})") from exc
    w, h = img.size
    if w == 0 or h == 0:
        raise StippleError(f"{path}: the image is empty or corrupt")
    px = np.empty(w * h * img.channels, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(h, w, img.channels)[::-1]
    if img.channels < 4:
        px = np.concatenate([px[..., :3] if img.channels >= 3 else np.repeat(px[..., :1], 3, -1),
                             np.ones((h, w, 1), np.float32)], axis=-1)
    return px.copy()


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
    ng = scene_data.tag(bpy.data.node_groups.new(NODE_GROUP, "GeometryNodeTree"), ROLE_STIPPLES)
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n = ng.nodes
    gin, gout = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    circle = n.new("GeometryNodeMeshCircle")
    circle.fill_type = "NGON"
    circle.inputs["Vertices"].default_value = 12
    circle.inputs["Radius"].default_value = 1.0
    radius = n.new("GeometryNodeInputNamedAttribute")
    radius.data_type = "FLOAT"
    radius.inputs["Name"].default_value = "radius"
    inst = n.new("GeometryNodeInstanceOnPoints")
    join = n.new("GeometryNodeJoinGeometry")
    mat = n.new("GeometryNodeSetMaterial")
    mat.inputs["Material"].default_value = dot_material()
    ng.links.new(gin.outputs[0], inst.inputs["Points"])
    ng.links.new(circle.outputs["Mesh"], inst.inputs["Instance"])
    ng.links.new(radius.outputs["Attribute"], inst.inputs["Scale"])
    ng.links.new(inst.outputs["Instances"], mat.inputs["Geometry"])
    # The stipple vertices stay in the output too, so the evaluated mesh holds them.
    ng.links.new(mat.outputs["Geometry"], join.inputs[0])
    ng.links.new(gin.outputs[0], join.inputs[0])
    ng.links.new(join.outputs[0], gout.inputs[0])
    return ng


def dot_material():
    mat = bpy.data.materials.get("DI Stipple Ink")
    if mat is None or not scene_data.owned(mat):
        mat = scene_data.tag(bpy.data.materials.new("DI Stipple Ink"), ROLE_STIPPLES)
        mat.diffuse_color = (0.02, 0.02, 0.02, 1.0)
        mat.use_nodes = True
        bsdf = mat.node_tree.nodes.get("Principled BSDF")
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (0.02, 0.02, 0.02, 1.0)
    return mat


def build(scene, name, points_a, size, radius, points_b=None, frames=None):
    """One object: vertices at points_a; with points_b, an absolute shape key moves each
    vertex on its straight line to points_b between frames[0] and frames[1]."""
    verts_a = to_plane(points_a, size)
    verts_b = None if points_b is None else to_plane(points_b, size)
    dot = radius * 2.0 / max(size)

    def stipples(coll):
        mesh = scene_data.tag(bpy.data.meshes.new(name), ROLE_STIPPLES)
        mesh.vertices.add(len(verts_a))
        mesh.vertices.foreach_set("co", verts_a.astype(np.float32).ravel())
        attr = mesh.attributes.new("radius", "FLOAT", "POINT")
        attr.data.foreach_set("value", np.full(len(verts_a), dot, np.float32))
        mesh.update()
        ob = scene_data.tag(bpy.data.objects.new(name, mesh), ROLE_STIPPLES)
        coll.objects.link(ob)
        mod = ob.modifiers.new("Stipple Dots", "NODES")
        mod.node_group = dot_group()
        if verts_b is None:
            return
        ob.shape_key_add(name="Source", from_mix=False)
        target = ob.shape_key_add(name="Target", from_mix=False)
        target.data.foreach_set("co", verts_b.astype(np.float32).ravel())
        key = mesh.shape_keys
        scene_data.tag(key, ROLE_STIPPLES)
        key.use_relative = False
        for kb in key.key_blocks:
            kb.interpolation = "KEY_LINEAR"
        # Absolute keys sit at eval_time 0, 10, 20...; key eval_time linearly from 0 to 10.
        last = key.key_blocks[-1].frame
        keys.set_keys(key, "eval_time", 0, frames, [0.0, last])
        scene_data.tag(key.animation_data.action, ROLE_STIPPLES)

    stipples.collection_name = name
    return scene_data.replace_collection(scene, ROLE_STIPPLES, stipples)
