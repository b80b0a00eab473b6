"""Add-on preferences: defaults for new operator runs and a bound on solver time."""
import bpy
from bpy.props import FloatProperty, IntProperty

# The add-on's module name: "displacement_interpolation" installed as a package, or
# "bl_ext.<repo>.displacement_interpolation" as an extension.
ADDON_ID = __package__.rsplit(".", 1)[0]


class DI_Preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    light_count: IntProperty(name="Default Lights", default=64, min=1, max=5000,
                             description="Lights per map when an operator is run without a count")
    stipple_count: IntProperty(name="Default Stipples", default=4000, min=1, max=100000,
                               description="Stipples per image when an operator is run without a count")
    solver_time_limit: FloatProperty(name="Solver Time Limit", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                                     description="Seconds a transport solve may take before it stops with an "
                                                 "error (0: no limit)")

    def draw(self, context):
        col = self.layout.column()
        col.prop(self, "light_count")
        col.prop(self, "stipple_count")
        col.prop(self, "solver_time_limit")


class _Defaults:
    light_count, stipple_count, solver_time_limit = 64, 4000, 0.0


def get(context):
    """The preferences, or the built-in defaults when the add-on is not registered by name."""
    addon = context.preferences.addons.get(ADDON_ID)
    return addon.preferences if addon is not None and addon.preferences is not None else _Defaults


def time_limit(context):
    seconds = float(get(context).solver_time_limit)
    return seconds if seconds > 0 else None
