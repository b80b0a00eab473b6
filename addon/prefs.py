"""Add-on preferences: a bound on the time of every operator run."""
import bpy
from bpy.props import FloatProperty

# The add-on's module name: "displacement_interpolation" installed as a package, or
# "bl_ext.<repo>.displacement_interpolation" as an extension.
ADDON_ID = __package__.rsplit(".", 1)[0]


class DI_Preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    solver_time_limit: FloatProperty(name="Time Limit", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                                     description="Seconds an operator's work (reading maps, stippling, fitting, "
                                                 "transport, sky frames) may take before it stops with an error and "
                                                 "leaves the scene as it was (0: no limit)")

    def draw(self, context):
        self.layout.prop(self, "solver_time_limit")


def time_limit(context):
    """Seconds from the preferences, or None (no limit, also when the add-on is not enabled
    by name, e.g. registered directly by a script)."""
    addon = context.preferences.addons.get(ADDON_ID)
    seconds = float(addon.preferences.solver_time_limit) if addon is not None and addon.preferences else 0.0
    return seconds if seconds > 0 else None
