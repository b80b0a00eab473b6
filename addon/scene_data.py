"""Bookkeeping for what this add-on owns: everything it creates is tagged with the role of
the operator that made it, and only data of that role is ever replaced or removed. The
user's own objects are never deleted: one found in a collection we replace is moved to the
scene's collection first."""
import os
import re

import bpy
import numpy as np

OWNER_KEY = "displacement_interpolation"
SUMMARY_KEY = OWNER_KEY + "_summary"

# One role per operator, so no operator's rerun touches another's result.
ROLE_MAP_LIGHTS = "map_lights"      # Environment Map to Lights
ROLE_LAMPS = "sun_lamps"            # Animate Between Environment Maps
ROLE_WORLD = "world"                # ... and its world
ROLE_RESIDUAL = "residual"          # ... and its residual images (hybrid lighting)
ROLE_STIPPLES = "stipples"          # Image to Stipples
ROLE_WARP = "stipple_warp"          # Animate Stipple Warp
ROLE_SHARED = "shared"              # node group and material both stipple operators use
ROLE_COLOURS = "colour_transfer"    # Transfer Colours (its images)

ROLE_LABELS = {ROLE_MAP_LIGHTS: "Map Lights", ROLE_LAMPS: "Animated Lamps", ROLE_STIPPLES: "Stipples",
               ROLE_WARP: "Stipple Warp"}


def tag(id_data, role):
    id_data[OWNER_KEY] = role
    # The name it gets back after a rebuild (without Blender's ".001" for a taken name).
    id_data[OWNER_KEY + "_name"] = re.sub(r"\.\d{3}$", "", id_data.name)
    return id_data


def owned(id_data, role=None):
    value = id_data.get(OWNER_KEY) if id_data is not None else None
    return value is not None and (role is None or value == role)


def remove_collection_tree(scene, coll):
    """Delete an owned collection with its owned objects, their data and actions. Objects
    and child collections that are the user's are kept: linked to the scene's collection
    when this was their only place."""
    for child in list(coll.children):
        if not owned(child):
            if len(child.users_collection if hasattr(child, "users_collection") else ()) <= 1:
                scene.collection.children.link(child)
            coll.children.unlink(child)
    for ob in list(coll.objects):
        if not owned(ob):
            if len(ob.users_collection) == 1:
                scene.collection.objects.link(ob)
            coll.objects.unlink(ob)
            continue
        data = ob.data
        for idb in (ob, data, getattr(data, "shape_keys", None)):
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


def replace_collection(scene, role, name, build, summary=""):
    """Build a new owned collection with `build(coll)`; only when that succeeds, link it and
    remove the previous one of the same role. A failure leaves the scene as it was.
    ``summary`` is what the panels show about the result."""
    coll = tag(bpy.data.collections.new(name), role)
    try:
        build(coll)
    except BaseException:
        remove_collection_tree(scene, coll)
        raise
    old = find_owned_collection(scene, role)
    if old is not None:
        remove_collection_tree(scene, old)
    scene.collection.children.link(coll)
    coll[SUMMARY_KEY] = summary
    restore_names([coll, *coll.objects, *(o.data for o in coll.objects if o.data is not None)])
    return coll


def restore_names(ids):
    """The rebuilt data (and its actions) was created while the old names were taken: give
    them back, now that the old data is gone."""
    for idb in ids:
        for target in (idb, getattr(getattr(idb, "animation_data", None), "action", None),
                       getattr(getattr(getattr(idb, "shape_keys", None), "animation_data", None), "action", None)):
            if target is None or not owned(target):
                continue
            want = target.get(OWNER_KEY + "_name")
            if want and target.name != want:
                target.name = want


# Colour spaces Blender reads a file's values in unchanged (scene-linear Rec.709, or data).
LINEAR_SPACES = {"Linear Rec.709", "Linear", "Non-Color", "Raw"}


def reads_linear(img):
    """True when Blender uses the image's file values as they are (no colour conversion)."""
    settings = img.colorspace_settings
    return settings.name in LINEAR_SPACES or bool(getattr(settings, "is_data", False))


class LoadedImages:
    """Images an operator loads to read pixels: the ones it created (not the user's, not
    already loaded) are removed again unless kept, and all of them on a failure."""

    def __init__(self):
        self.created = []

    def datablock(self, path, error):
        """Blender's image of a file, for a world or material to use: its pixels are not
        read (Blender decodes them when it renders). ``error`` is the exception class for a
        missing or unreadable file (it names the file)."""
        path = bpy.path.abspath(path)
        if not os.path.isfile(path):
            raise error(f"file not found: {path}")
        before = set(bpy.data.images)
        try:
            img = bpy.data.images.load(path, check_existing=True)
        except RuntimeError as exc:
            raise error(f"{path}: Blender cannot read this image ({exc})") from exc
        if img not in before:
            self.created.append(img)
        return img

    def load(self, path, error):
        """Blender's own loader: (image, float RGBA pixels top row first)."""
        img = self.datablock(path, error)
        w, h = img.size
        if w == 0 or h == 0:
            raise error(f"{bpy.path.abspath(path)}: the image is empty or corrupt")
        buf = np.empty(w * h * img.channels, np.float32)
        img.pixels.foreach_get(buf)
        px = buf.reshape(h, w, img.channels)[::-1]
        if img.channels < 4:
            rgb = px[..., :3] if img.channels >= 3 else np.repeat(px[..., :1], 3, -1)
            px = np.concatenate([rgb, np.ones((h, w, 1), np.float32)], axis=-1)
        return img, np.ascontiguousarray(px)

    def release(self, keep=()):
        """Remove what we created, except images in ``keep``."""
        for img in self.created:
            if img not in keep and img.name in bpy.data.images and bpy.data.images[img.name] == img:
                bpy.data.images.remove(img)
        self.created = [img for img in self.created if img in keep]
