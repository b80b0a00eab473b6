"""Blender side: operators, panels, properties and keyframing over ``core``."""
import atexit

import bpy

from . import operators, panels, prefs, props

_registered = False


def register():
    global _registered
    props.register()
    for cls in [prefs.DI_Preferences] + operators.CLASSES + panels.CLASSES:
        bpy.utils.register_class(cls)
    _registered = True
    if not bpy.app.binary_path:
        # The bpy module (no Blender binary) hangs at interpreter exit on 4.5 while our
        # classes are still registered; Blender itself unregisters add-ons on quit.
        atexit.register(_unregister_at_exit)


def unregister():
    global _registered
    for cls in reversed([prefs.DI_Preferences] + operators.CLASSES + panels.CLASSES):
        bpy.utils.unregister_class(cls)
    props.unregister()
    _registered = False


def _unregister_at_exit():
    if _registered:
        unregister()
