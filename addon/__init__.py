"""Blender side: operators, panels, properties and keyframing over ``core``."""
import atexit

import bpy

from . import lists, operators, panels, prefs, props


def _classes():
    return [prefs.DI_Preferences] + lists.CLASSES + operators.CLASSES + panels.CLASSES


def register():
    props.register()
    for cls in _classes():
        if not cls.is_registered:
            bpy.utils.register_class(cls)
    if not bpy.app.binary_path:
        # The bpy module (no Blender binary) hangs at interpreter exit on 4.5 while our
        # classes are still registered; Blender itself unregisters add-ons on quit.
        atexit.unregister(unregister)
        atexit.register(unregister)


def unregister():
    """Safe to call more than once (Blender's disable and the at-exit hook may both run)."""
    for cls in reversed(_classes()):
        if cls.is_registered:
            bpy.utils.unregister_class(cls)
    props.unregister()
