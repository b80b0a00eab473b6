"""The add-on's settings, each declared once: the scene's panel values (DI_Settings) and the
operators' properties are made by the same functions below, so their names, ranges and
tooltips cannot drift apart. The two lists (maps, images) are what the animate operators work
on, from the panel's button and from scripts alike; an operator property its caller did not
set takes the scene's value (SHARED maps one to the other)."""
import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty,
                       PointerProperty, StringProperty)

from ..core import defaults

LIGHT_MODES = [
    ("luminance", "Luminance", "Transport by luminance; each lamp keeps and blends its colour"),
    ("per_channel", "Per Channel", "R, G and B transported separately (the paper); pure-colour lamps"),
]

VISIBLE_SKY = [
    ("SUN_DISCS", "Moving Sun", "The camera and reflections see each map without its concentrated light, "
                                "cross-faded, and that light (the sun) as discs that move with the lamps"),
    ("MOVING_SKY", "Moving Sky", "As Moving Sun, and the rest of the sky moves too (clouds, the glow round the sun): "
                                 "the maps at their own resolution plus a small motion layer a frame (displacement "
                                 "interpolation), written as EXR files next to the saved .blend (a render farm needs "
                                 "that folder)"),
    ("CROSSFADE", "Cross-fade", "The camera sees the maps cross-faded: half way, two half-bright suns"),
]

STIPPLE_SHAPES = [
    ("DOTS", "Dots", "Round dots"),
    ("LINES", "Lines", "Short strokes along the image's structure (structure tensor); in a two-image warp "
                       "they turn to their partner's angle"),
]

MAP_EXTENSIONS = (".exr", ".hdr")
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp", ".exr", ".hdr")


# --- each setting, once ------------------------------------------------------------------

def light_count():
    return IntProperty(name="Lights", default=defaults.LIGHT_COUNT, min=1, max=5000,
                       description="Sun lamps in the scene, at most: one map gives this many; between maps, as many "
                                   "lights a map as keep the moving lamps within it")


def light_mode():
    return EnumProperty(name="Mode", items=LIGHT_MODES, default="luminance",
                        description="What the lights are balanced and paired by")


def set_world():
    return BoolProperty(name="Camera Sees Maps", default=True,
                        description="The world shows the maps to the camera; the lamps do the lighting")


def visible_sky():
    return EnumProperty(name="Visible Sky", items=VISIBLE_SKY, default="SUN_DISCS",
                        description="What the camera sees of the sky between the maps")


def hybrid():
    return BoolProperty(name="Hybrid", default=False,
                        description="Only the concentrated light (sun, bright sources) becomes moving lamps; the rest "
                                    "of each map lights the scene from the world (renders close to a single-sun scene)")


def hybrid_solid_angle():
    return FloatProperty(name="Concentrated Solid Angle", default=defaults.CONCENTRATED_SOLID_ANGLE, min=1e-5, max=12.0,
                         description="Solid angle in steradians covered by the brightest pixels that define the "
                                     "concentrated part (0.02 sr: a cap of about 4.5 degrees)")


def stipple_count():
    return IntProperty(name="Stipples", default=defaults.STIPPLE_COUNT, min=1, max=100000,
                       description="Stipples per image")


def stipple_iterations():
    return IntProperty(name="Lloyd Iterations", default=defaults.LLOYD_ITERATIONS, min=0, max=500,
                       description="Lloyd iterations of weighted Voronoi stippling (more: more even spacing)")


def seed():
    return IntProperty(name="Seed", default=0, min=0, description="The same seed gives the same stipples")


def size_variation():
    return FloatProperty(name="Size Variation", default=0.0, min=0.0, max=1.0,
                         description="Dots grow with the local darkness (0: all dots equal); in a warp they blend to "
                                     "their partner's size (two images only)")


def shape():
    return EnumProperty(name="Shape", default="DOTS", items=STIPPLE_SHAPES, description="What each stipple is drawn as")


def colour_factor():
    return FloatProperty(name="Factor", default=1.0, min=0.0, max=1.0, subtype="FACTOR",
                         description="How far the source's colours move towards the reference's distribution "
                                     "(0: the source unchanged, 1: the reference's colour histogram)")


def colour_clusters():
    return IntProperty(name="Clusters", default=defaults.COLOUR_CLUSTERS, min=1, max=65536,
                       description="Colour clusters per image; more clusters follow the reference's palette more "
                                   "closely (the paper used 16,000)")


def colour_sequence():
    return BoolProperty(name="Sequence", default=False,
                        description="Write an image sequence from the source's colours to the reference's over the "
                                    "frame range (files next to the saved .blend), loaded as one image sequence a "
                                    "material or the compositor can play")


def colour_frame_start():
    return IntProperty(name="Frame Start", default=1, description="The sequence's first frame (the source's colours)")


def colour_frame_end():
    return IntProperty(name="Frame End", default=48, description="The sequence's last frame (the reference's colours)")


# Operator property -> the scene setting it defaults to (the operators' names are the
# scripting API: count=, mode= ...).
LIGHT_SETTINGS = {"count": "light_count", "mode": "light_mode", "set_world": "set_world", "hybrid": "hybrid",
                  "hybrid_solid_angle": "hybrid_solid_angle", "visible_sky": "visible_sky"}
COLOUR_SETTINGS = {"factor": "colour_factor", "clusters": "colour_clusters", "sequence": "colour_sequence",
                   "frame_start": "colour_frame_start", "frame_end": "colour_frame_end"}
STIPPLE_SETTINGS = {"count": "stipple_count", "iterations": "stipple_iterations", "seed": "seed",
                    "size_variation": "size_variation", "shape": "shape"}


class DI_ListItem(bpy.types.PropertyGroup):
    filepath: StringProperty(name="File", subtype="FILE_PATH", description="The map or image of this key")
    frame: IntProperty(name="Frame", default=1, description="Frame at which the animation shows this file exactly")


class DI_Settings(bpy.types.PropertyGroup):
    envmaps: CollectionProperty(type=DI_ListItem, name="Environment Maps",
                                description="The maps the animation passes through, each at its frame")
    envmap_index: IntProperty(name="Active Map", default=0, min=0, description="The map the list has selected")
    light_count: light_count()
    light_mode: light_mode()
    set_world: set_world()
    visible_sky: visible_sky()
    hybrid: hybrid()
    hybrid_solid_angle: hybrid_solid_angle()
    stipple_images: CollectionProperty(type=DI_ListItem, name="Stipple Images",
                                       description="The images the warp passes through, each at its frame")
    stipple_index: IntProperty(name="Active Image", default=0, min=0, description="The image the list has selected")
    stipple_count: stipple_count()
    stipple_iterations: stipple_iterations()
    seed: seed()
    size_variation: size_variation()
    shape: shape()
    colour_source: PointerProperty(type=bpy.types.Image, name="Source",
                                   description="The image whose colours move (it is never changed)")
    colour_reference: PointerProperty(type=bpy.types.Image, name="Reference",
                                      description="The image whose colour distribution the source takes on")
    colour_factor: colour_factor()
    colour_clusters: colour_clusters()
    colour_sequence: colour_sequence()
    colour_frame_start: colour_frame_start()
    colour_frame_end: colour_frame_end()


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
