"""Displacement Interpolation: animate between environment maps or stipple images by
moving mass (Bonneel et al. 2011). Blender extension root; ``core`` is the bpy-free library.

This module stays lazy: importing it pulls in neither bpy nor numpy, so the library and its
tests can import the package outside Blender.
"""


def register():
    from .addon import register as _register

    _register()


def unregister():
    from .addon import unregister as _unregister

    _unregister()
