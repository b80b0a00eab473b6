"""Sidebar tab "Displacement" in the 3D View (and the map controls in World properties):
the lists, the settings the operators use, the buttons, and what was built last."""
import bpy

from . import jobs, scene_data


def draw_key_list(layout, st, target, collection, index):
    row = layout.row()
    row.template_list("DI_UL_keys", target, st, collection, st, index, rows=3)
    side = row.column(align=True)
    side.operator("di.list_add", icon="ADD", text="").target = target
    side.operator("di.list_remove", icon="REMOVE", text="").target = target
    side.separator()
    up = side.operator("di.list_move", icon="TRIA_UP", text="")
    up.target, up.direction = target, "UP"
    down = side.operator("di.list_move", icon="TRIA_DOWN", text="")
    down.target, down.direction = target, "DOWN"
    layout.operator("di.list_distribute", icon="TIME").target = target


def draw_result(layout, scene, role):
    """What the operator of this role built last, with a button to select it."""
    coll = scene_data.find_owned_collection(scene, role)
    if coll is None:
        return
    box = layout.box()
    row = box.row()
    row.label(text=f"{scene_data.ROLE_LABELS[role]}: {coll.get(scene_data.SUMMARY_KEY, '')}", icon="OUTLINER_COLLECTION")
    row.operator("di.select_result", text="", icon="RESTRICT_SELECT_OFF").role = role


def draw_active_button(layout, items, index, idname, icon):
    """The button that works on the list's active file (greyed out without one)."""
    active = items[index] if 0 <= index < len(items) else None
    row = layout.row()
    row.enabled = active is not None and bool(active.filepath)
    op = row.operator(idname, icon=icon)
    if active is not None:
        op.filepath = active.filepath


def draw_envmap(layout, scene):
    st = scene.di_settings
    col = layout.column()
    jobs.draw_progress(col)
    draw_key_list(col, st, "MAPS", "envmaps", "envmap_index")
    col.prop(st, "light_count")
    col.prop(st, "light_mode")
    col.prop(st, "set_world")
    if st.set_world or st.hybrid:
        col.prop(st, "visible_sky")
    col.prop(st, "hybrid")
    if st.hybrid:
        col.prop(st, "hybrid_solid_angle")
    draw_active_button(col, st.envmaps, st.envmap_index, "di.envmap_to_lights", "LIGHT_SUN")
    col.operator("di.animate_envmaps", icon="ANIM")
    draw_result(col, scene, scene_data.ROLE_MAP_LIGHTS)
    draw_result(col, scene, scene_data.ROLE_LAMPS)


def draw_stipples(layout, scene):
    st = scene.di_settings
    col = layout.column()
    jobs.draw_progress(col)
    draw_key_list(col, st, "IMAGES", "stipple_images", "stipple_index")
    for name in ("stipple_count", "stipple_iterations", "seed", "size_variation", "shape"):
        col.prop(st, name)
    draw_active_button(col, st.stipple_images, st.stipple_index, "di.image_to_stipples", "PARTICLES")
    col.operator("di.animate_stipple_warp", icon="ANIM")
    draw_result(col, scene, scene_data.ROLE_STIPPLES)
    draw_result(col, scene, scene_data.ROLE_WARP)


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


class DI_PT_stipples_view3d(bpy.types.Panel):
    bl_label = "Stipples"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Displacement"

    def draw(self, context):
        draw_stipples(self.layout, context.scene)


CLASSES = [DI_PT_envmap_view3d, DI_PT_envmap_world, DI_PT_stipples_view3d]
