"""Scene settings shown in the panels. The two lists (maps, images) are what the animate
operators work on, from the panel's button and from scripts alike; the other settings are
the values an operator uses for a property its caller did not set."""
import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)

from ..core import defaults

LIGHT_MODES = [
    ("luminance", "Luminance", "Transport by luminance; each lamp keeps and blends its colour"),
    ("per_channel", "Per Channel", "R, G and B transported separately (the paper); pure-colour lamps"),
]

VISIBLE_SKY = [
    ("SUN_DISCS", "Moving Sun", "The camera and reflections see each map's residual sky cross-faded and its "
                                "concentrated light (the sun) as discs that move with the lamps"),
    ("MOVING_SKY", "Moving Sky", "As Moving Sun, and the rest of the sky moves too (clouds, the glow round the sun): "
                                 "the maps at their own resolution plus a small motion layer a frame (displacement "
                                 "interpolation), written as EXR files next to the saved .blend (a render farm needs "
                                 "that folder)"),
    ("CROSSFADE", "Cross-fade", "The camera sees the maps cross-faded: half way, two half-bright suns"),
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

MAP_EXTENSIONS = (".exr", ".hdr")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp", ".exr", ".hdr")


class DI_ListItem(bpy.types.PropertyGroup):
    filepath: StringProperty(name="File", subtype="FILE_PATH", description="The map or image of this key")
    frame: IntProperty(name="Frame", default=1, description="Frame at which the animation shows this file exactly")


class DI_Settings(bpy.types.PropertyGroup):
    envmaps: CollectionProperty(type=DI_ListItem, name="Environment Maps")
    envmap_index: IntProperty(name="Active Map", default=0, min=0)
    light_count: IntProperty(name="Lights", default=defaults.LIGHT_COUNT, min=1, max=5000,
                             description="Sun lamps in the scene, at most: one map gives this many; between maps, "
                                         "as many lights a map as keep the moving lamps within it")
    light_mode: EnumProperty(name="Mode", items=LIGHT_MODES, default="luminance")
    set_world: BoolProperty(name="Camera Sees Maps", default=True,
                            description="World shows the cross-faded maps to the camera; lamps do the lighting")
    visible_sky: EnumProperty(name="Visible Sky", items=VISIBLE_SKY, default="SUN_DISCS")
    hybrid: BoolProperty(name="Hybrid", default=False, description=HYBRID_HELP)
    hybrid_solid_angle: FloatProperty(name="Concentrated Solid Angle", default=defaults.CONCENTRATED_SOLID_ANGLE,
                                      min=1e-5, max=12.0, description=HYBRID_ANGLE_HELP)
    stipple_images: CollectionProperty(type=DI_ListItem, name="Stipple Images")
    stipple_index: IntProperty(name="Active Image", default=0, min=0)
    stipple_count: IntProperty(name="Stipples", default=defaults.STIPPLE_COUNT, min=1, max=100000)
    stipple_iterations: IntProperty(name="Lloyd Iterations", default=defaults.LLOYD_ITERATIONS, min=0, max=500)
    seed: IntProperty(name="Seed", default=0, min=0)
    size_variation: FloatProperty(name="Size Variation", default=0.0, min=0.0, max=1.0,
                                  description="Dots grow with the local darkness (0: all dots equal)")
    shape: EnumProperty(name="Shape", default="DOTS", items=STIPPLE_SHAPES)


# Which list of the settings a list operator works on.
LISTS = {"MAPS": ("envmaps", "envmap_index", MAP_EXTENSIONS),
         "IMAGES": ("stipple_images", "stipple_index", IMAGE_EXTENSIONS)}

CLASSES = (DI_ListItem, DI_Settings)


def register():
    for cls in CLASSES:
        if not cls.is_registered:
            bpy.utils.register_class(cls)
    bpy.types.Scene.di_settings = PointerProperty(type=DI_Settings)


def unregister():
    if hasattr(bpy.types.Scene, "di_settings"):
        del bpy.types.Scene.di_settings
    for cls in reversed(CLASSES):
        if cls.is_registered:
            bpy.utils.unregister_class(cls)
