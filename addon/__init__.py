"""Blender side: operators, panels, properties and keyframing over ``core``."""
import bpy

from . import operators, panels, props


def register():
    props.register()
    for cls in operators.CLASSES + panels.CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(operators.CLASSES + panels.CLASSES):
        bpy.utils.unregister_class(cls)
    props.unregister()
