"""Sidebar tab "Displacement" in the 3D View, and the same controls in World properties."""
import bpy


def draw_envmap(layout, scene):
    st = scene.di_settings
    col = layout.column()
    for item in st.envmaps:
        row = col.row(align=True)
        row.prop(item, "filepath", text="")
        row.prop(item, "frame", text="")
    col.prop(st, "light_count")
    col.prop(st, "light_mode")
    col.prop(st, "set_world")
    op = col.operator("di.envmap_to_lights")
    if st.envmaps:
        op.filepath = st.envmaps[0].filepath
        op.count, op.mode = st.light_count, st.light_mode
    col.operator("di.animate_envmaps")


class DI_PT_envmap_view3d(bpy.types.Panel):
    bl_label = "Environment Maps"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Displacement"

    def draw(self, context):
        draw_envmap(self.layout, context.scene)


class DI_PT_envmap_world(bpy.types.Panel):
    bl_label = "Displacement Interpolation"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "world"

    def draw(self, context):
        draw_envmap(self.layout, context.scene)


CLASSES = [DI_PT_envmap_view3d, DI_PT_envmap_world]
