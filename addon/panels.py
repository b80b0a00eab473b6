"""Sidebar tab "Displacement" in the 3D View (and the map controls in World properties): each
list with its buttons and what was built last, and a sub-panel of the settings the operators
use, laid out with property split as Blender's own panels are."""
import bpy

from . import jobs, props, scene_data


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


class Panel:
    """What every panel of the add-on shares: the sidebar tab, and layouts with property split."""
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Displacement"

    @classmethod
    def poll(cls, context):
        return getattr(context.scene, "di_settings", None) is not None

    def split_layout(self):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        return layout.column()


class WorldPanel(Panel):
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "world"


def draw_list_panel(layout, scene, target, still, animate, icon):
    """A list panel: the running job's progress, the list and its buttons, the operator on
    the active file (``still``, a role), the one on the whole list (``animate``), and what
    each built last."""
    name, index, _ = props.LISTS[target]
    st = scene.di_settings
    col = layout.column()
    jobs.draw_progress(col)
    draw_key_list(col, st, target, name, index)
    draw_active_button(col, getattr(st, name), getattr(st, index), still[0], icon)
    col.operator(animate[0], icon="ANIM")
    draw_result(col, scene, still[1])
    draw_result(col, scene, animate[1])


class EnvmapPanel:
    """The maps, their buttons and what they built."""
    bl_label = "Environment Maps"

    def draw(self, context):
        draw_list_panel(self.layout, context.scene, "MAPS", ("di.envmap_to_lights", scene_data.ROLE_MAP_LIGHTS),
                        ("di.animate_envmaps", scene_data.ROLE_LAMPS), "LIGHT_SUN")


class EnvmapSettings:
    """The settings of the map operators (a property a call does not set takes these)."""
    bl_label = "Lights and Sky"

    def draw(self, context):
        st = context.scene.di_settings
        col = self.split_layout()
        col.prop(st, "light_count")
        col.prop(st, "light_mode")
        col.prop(st, "set_world")
        if st.set_world or st.hybrid:
            col.prop(st, "visible_sky")
        col.prop(st, "hybrid")
        if st.hybrid:
            col.prop(st, "hybrid_solid_angle")


class DI_PT_envmap_view3d(EnvmapPanel, Panel, bpy.types.Panel):
    pass


class DI_PT_envmap_view3d_settings(EnvmapSettings, Panel, bpy.types.Panel):
    bl_parent_id = "DI_PT_envmap_view3d"


class DI_PT_envmap_world(EnvmapPanel, WorldPanel, bpy.types.Panel):
    bl_label = "Displacement Interpolation"


class DI_PT_envmap_world_settings(EnvmapSettings, WorldPanel, bpy.types.Panel):
    bl_parent_id = "DI_PT_envmap_world"


class DI_PT_stipples_view3d(Panel, bpy.types.Panel):
    bl_label = "Stipples"

    def draw(self, context):
        draw_list_panel(self.layout, context.scene, "IMAGES", ("di.image_to_stipples", scene_data.ROLE_STIPPLES),
                        ("di.animate_stipple_warp", scene_data.ROLE_WARP), "PARTICLES")


class DI_PT_stipples_view3d_settings(Panel, bpy.types.Panel):
    bl_label = "Stipple Settings"
    bl_parent_id = "DI_PT_stipples_view3d"

    def draw(self, context):
        st = context.scene.di_settings
        col = self.split_layout()
        for name in ("stipple_count", "stipple_iterations", "seed", "size_variation", "shape"):
            col.prop(st, name)


class ColoursPanel:
    """Transfer Colours: the two images, the settings, the button."""
    bl_label = "Transfer Colours"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        st = context.scene.di_settings
        jobs.draw_progress(self.layout)
        col = self.split_layout()
        col.prop(st, "colour_source")
        col.prop(st, "colour_reference")
        col.prop(st, "colour_clusters")
        col.prop(st, "colour_sequence")
        if st.colour_sequence:
            sub = col.column(align=True)
            sub.prop(st, "colour_frame_start", text="Frame Start")
            sub.prop(st, "colour_frame_end", text="End")
        else:
            col.prop(st, "colour_factor")
        self.layout.operator("di.transfer_colours", icon="COLOR")
        draw_owned_images(self.layout, "Colour transfers")


def draw_owned_images(layout, label):
    """The images Transfer Colours made (newest last)."""
    made = [img for img in bpy.data.images if scene_data.owned(img, scene_data.ROLE_COLOURS)]
    if made:
        box = layout.box()
        box.label(text=f"{label}: {len(made)}", icon="IMAGE_DATA")
        for img in made[-3:]:
            box.label(text=img.name)


class DI_PT_colours_view3d(ColoursPanel, Panel, bpy.types.Panel):
    pass


class DI_PT_colours_image(ColoursPanel, Panel, bpy.types.Panel):
    bl_space_type = "IMAGE_EDITOR"


CLASSES = [DI_PT_envmap_view3d, DI_PT_envmap_view3d_settings, DI_PT_envmap_world, DI_PT_envmap_world_settings,
           DI_PT_stipples_view3d, DI_PT_stipples_view3d_settings, DI_PT_colours_view3d, DI_PT_colours_image]
