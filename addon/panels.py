"""Sidebar tab "Displacement" in the 3D View, and the same controls in World properties."""
import bpy

from . import jobs


def draw_envmap(layout, scene):
    st = scene.di_settings
    col = layout.column()
    jobs.draw_progress(col)
    for item in st.envmaps:
        row = col.row(align=True)
        row.prop(item, "filepath", text="")
        row.prop(item, "frame", text="")
    col.prop(st, "light_count")
    col.prop(st, "light_mode")
    col.prop(st, "set_world")
    col.prop(st, "hybrid")
    if st.hybrid:
        col.prop(st, "hybrid_solid_angle")
    op = col.operator("di.envmap_to_lights")
    if st.envmaps:
        op.filepath = st.envmaps[0].filepath
        op.count, op.mode = st.light_count, st.light_mode
    col.operator("di.animate_envmaps")


class EnvmapPanel:
    """The same environment-map controls, shown in two places."""

    def draw(self, context):
        draw_envmap(self.layout, context.scene)


class DI_PT_envmap_view3d(EnvmapPanel, bpy.types.Panel):
    bl_label = "Environment Maps"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Displacement"


class DI_PT_envmap_world(EnvmapPanel, bpy.types.Panel):
    bl_label = "Displacement Interpolation"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "world"


class DI_PT_stipples_view3d(bpy.types.Panel):
    bl_label = "Stipples"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Displacement"

    def draw(self, context):
        st = context.scene.di_settings
        col = self.layout.column()
        jobs.draw_progress(col)
        for name in ("stipple_image_a", "stipple_image_b", "stipple_count", "stipple_iterations", "seed",
                     "frame_start", "frame_end"):
            col.prop(st, name)
        op = col.operator("di.image_to_stipples")
        op.filepath, op.count, op.iterations, op.seed = st.stipple_image_a, st.stipple_count, st.stipple_iterations, st.seed
        op = col.operator("di.animate_stipple_warp")
        op.image_a, op.image_b = st.stipple_image_a, st.stipple_image_b
        op.count, op.iterations, op.seed = st.stipple_count, st.stipple_iterations, st.seed
        op.frame_start, op.frame_end = st.frame_start, st.frame_end


CLASSES = [DI_PT_envmap_view3d, DI_PT_envmap_world, DI_PT_stipples_view3d]
