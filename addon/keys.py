"""Plain F-curve keys written in bulk (foreach_set), through the slotted-action API that
Blender 4.4+ and 5.x share. The .blend then animates without this add-on."""
import numpy as np

INTERPOLATION = {"CONSTANT": 0, "LINEAR": 1}


def action_for(id_data, name):
    ad = id_data.animation_data or id_data.animation_data_create()
    if ad.action is None:
        import bpy

        ad.action = bpy.data.actions.new(name)
    return ad.action


def set_keys(id_data, data_path, index, frames, values, interpolation="LINEAR", action_name=None):
    """Replace the F-curve (data_path, index) of id_data with keys at frames/values."""
    action = action_for(id_data, action_name or f"{id_data.name} Keys")
    fc = action.fcurve_ensure_for_datablock(id_data, data_path, index=index)
    fc.keyframe_points.clear()
    frames = np.asarray(frames, np.float32)
    values = np.asarray(values, np.float32)
    fc.keyframe_points.add(len(frames))
    fc.keyframe_points.foreach_set("co", np.column_stack([frames, values]).ravel())
    fc.keyframe_points.foreach_set("interpolation", np.full(len(frames), INTERPOLATION[interpolation], np.int32))
    fc.update()
    return fc


def ensure_nodes(id_data):
    """A world's or material's node tree (Blender 5 always has one; 4.x needs use_nodes)."""
    import bpy

    if bpy.app.version < (5, 0, 0):
        id_data.use_nodes = True
    return id_data.node_tree
