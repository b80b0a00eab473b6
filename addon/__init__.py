"""Blender side: operators, panels, properties and keyframing over ``core``."""


def register():
    pass


def unregister():
    pass
