"""Scene settings shown in the panels (operators also take them as arguments)."""
import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)

LIGHT_MODES = [
    ("luminance", "Luminance", "Transport by luminance; each lamp keeps and blends its colour"),
    ("per_channel", "Per Channel", "R, G and B transported separately (the paper); pure-colour lamps"),
]


HYBRID_HELP = ("Only the concentrated light (sun, bright sources) becomes moving lamps; the rest of each map "
               "stays in the world as a residual image, cross-faded (renders close to a single-sun scene)")
HYBRID_ANGLE_HELP = ("Solid angle in steradians covered by the brightest pixels that define the concentrated "
                     "part (0.02 sr: a cap of about 4.5 degrees)")


STIPPLE_SHAPES = [
    ("DOTS", "Dots", "Round dots"),
    ("LINES", "Lines", "Short strokes along the image's structure (structure tensor); in a two-image warp "
                       "they turn to their partner's angle"),
]


class DI_EnvmapKey(bpy.types.PropertyGroup):
    filepath: StringProperty(name="Map", subtype="FILE_PATH", description="Equirectangular .exr or .hdr map")
    frame: IntProperty(name="Frame", default=1, description="Frame at which the lighting equals this map")


class DI_StippleKey(bpy.types.PropertyGroup):
    filepath: StringProperty(name="Image", subtype="FILE_PATH", description="Image to stipple")
    frame: IntProperty(name="Frame", default=1, description="Frame at which the stipples form this image")


class DI_Settings(bpy.types.PropertyGroup):
    envmaps: CollectionProperty(type=DI_EnvmapKey)
    light_count: IntProperty(name="Lights", default=64, min=1, max=5000,
                             description="Lights per map (per channel in Per Channel mode)")
    light_mode: EnumProperty(name="Mode", items=LIGHT_MODES, default="luminance")
    set_world: BoolProperty(name="Camera Sees Maps", default=True,
                            description="World shows the cross-faded maps to the camera; lamps do the lighting")
    hybrid: BoolProperty(name="Hybrid", default=False, description=HYBRID_HELP)
    hybrid_solid_angle: FloatProperty(name="Concentrated Solid Angle", default=0.02, min=1e-5, max=12.0,
                                      description=HYBRID_ANGLE_HELP)
    stipple_image_a: StringProperty(name="Image A", subtype="FILE_PATH")
    stipple_image_b: StringProperty(name="Image B", subtype="FILE_PATH")
    stipple_count: IntProperty(name="Stipples", default=4000, min=1, max=100000)
    stipple_iterations: IntProperty(name="Lloyd Iterations", default=30, min=0, max=500)
    seed: IntProperty(name="Seed", default=0, min=0)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=100)


CLASSES = (DI_EnvmapKey, DI_StippleKey, DI_Settings)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.Scene.di_settings = PointerProperty(type=DI_Settings)


def unregister():
    del bpy.types.Scene.di_settings
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
