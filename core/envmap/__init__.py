"""Environment maps -> directional lights -> displacement-interpolated sun motion.

    img = envmap.load("sunrise.exr")                 # float32 (H, W, 3), top row first
    lights = envmap.extract_lights(img, 64)         # all of the map's energy in 64 lights
    paths = envmap.interpolate_sequence([lights_a, lights_b])
    paths.at(0.5).directions, paths.at(0.5).rgb_power

Modules: ``reading`` (EXR and Radiance files), ``geometry`` (pixel directions, solid
angles, validation), ``summary`` (one pass over a map's pixels in strips: the cells the
lights are cut from, and the concentrated light), ``lights`` (median cut, the concentrated
part, irradiance metrics),
``paths`` (transport between light sets, sequences), ``rig`` (lamp rotations for Blender),
``sky`` (displacement interpolation of whole skies: the motion layer a world adds to the
cross-faded maps).
"""
from ..errors import EnvmapError
from .geometry import LUMA, capped, direction_to_uv, map_energy, pixel_directions, pixel_solid_angles, validate
from .lights import (Lights, dominant_direction, extract_lights, fibonacci_sphere, irradiance, irradiance_error,
                     map_irradiance, merge_close, split_concentrated)
from .paths import (LightPaths, VisibleSun, interpolate_lights, interpolate_sequence, interpolate_within,
                    strength_and_color, visible_sun)
from .reading import load
from .sky import SkyMotion, motion_frames, save_exr
from .summary import CellGrid, MapSummary, summarize
from .rig import disc_rotation_keys, great_circle_keys, quat_between_z, sun_direction_from_keys, sun_rotation_keys

__all__ = ["EnvmapError", "LUMA", "Lights", "LightPaths", "direction_to_uv", "dominant_direction", "extract_lights",
           "fibonacci_sphere", "interpolate_lights", "interpolate_sequence", "irradiance", "irradiance_error", "load",
           "map_energy", "map_irradiance", "pixel_directions", "pixel_solid_angles", "quat_between_z",
           "split_concentrated", "strength_and_color", "sun_direction_from_keys", "sun_rotation_keys", "validate",
           "disc_rotation_keys", "great_circle_keys", "visible_sun", "VisibleSun", "merge_close",
           "SkyMotion", "motion_frames", "save_exr", "interpolate_within", "capped", "summarize", "MapSummary", "CellGrid"]
