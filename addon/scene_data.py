"""Bookkeeping for what this add-on owns: everything it creates is tagged, and only
tagged data is ever replaced or removed (the user's own objects are never touched)."""
import re

import bpy

OWNER_KEY = "displacement_interpolation"


def tag(id_data, role):
    id_data[OWNER_KEY] = role
    # The name it gets back after a rebuild (without Blender's ".001" for a taken name).
    id_data[OWNER_KEY + "_name"] = re.sub(r"\.\d{3}$", "", id_data.name)
    return id_data


def owned(id_data, role=None):
    value = id_data.get(OWNER_KEY) if id_data is not None else None
    return value is not None and (role is None or value == role)


def new_collection(scene, name, role):
    coll = tag(bpy.data.collections.new(name), role)
    return coll


def remove_collection_tree(coll):
    """Delete an owned collection with its objects, their data and actions."""
    for ob in list(coll.objects):
        if not owned(ob):
            continue
        data = ob.data
        for idb in (ob, data):
            ad = getattr(idb, "animation_data", None)
            if ad and ad.action and owned(ad.action):
                bpy.data.actions.remove(ad.action)
        bpy.data.objects.remove(ob)
        if data is not None and data.users == 0:
            for pool in (bpy.data.lights, bpy.data.meshes):
                if data.name in pool and pool[data.name] == data:
                    pool.remove(data)
                    break
    bpy.data.collections.remove(coll)


def find_owned_collection(scene, role):
    for coll in scene.collection.children_recursive:
        if owned(coll, role):
            return coll
    return None


def replace_collection(scene, role, build):
    """Build a new owned collection with `build(coll)`; only when that succeeds, link it and
    remove the previous one of the same role. A failure leaves the scene as it was."""
    coll = new_collection(scene, getattr(build, "collection_name", build.__name__), role)
    try:
        build(coll)
    except BaseException:
        remove_collection_tree(coll)
        raise
    old = find_owned_collection(scene, role)
    if old is not None:
        remove_collection_tree(old)
    scene.collection.children.link(coll)
    # The rebuilt data was created while the old names were taken: give them back.
    for idb in [coll, *coll.objects, *(o.data for o in coll.objects if o.data is not None)]:
        want = idb.get(OWNER_KEY + "_name")
        if want and idb.name != want:
            idb.name = want
    return coll
