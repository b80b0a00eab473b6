"""Every panel's draw() against a recording stand-in for the layout, with a real scene: an
empty list, one map, two maps (and images), a built result, a running job. The test reads
off which operators (with which properties) and which settings each panel shows."""
import os
from types import SimpleNamespace

import pytest

bpy = pytest.importorskip("bpy")

from helpers import fill_list  # noqa: E402
from displacement_interpolation.addon import jobs, panels  # noqa: E402

WORLD = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
MAPS = [os.path.join(WORLD, "sunrise.exr"), os.path.join(WORLD, "sunset.exr")]

pytestmark = pytest.mark.usefixtures("fresh_addon")


class OperatorProps:
    def __init__(self, idname, record):
        object.__setattr__(self, "_values", record["props"])

    def __setattr__(self, name, value):
        self._values[name] = value


class Layout:
    """Records what a panel draws; nested layouts share one list, with the enabled state
    of the row they were drawn in."""

    def __init__(self, log, enabled=True):
        self.log, self.enabled, self.alert = log, enabled, False

    def __setattr__(self, name, value):
        object.__setattr__(self, name, value)

    def _child(self):
        child = Layout(self.log)
        child.enabled = self.enabled
        return child

    def column(self, **kw):
        return self._child()

    row = box = split = column

    def operator(self, idname, text=None, icon=None, **kw):
        record = {"kind": "operator", "id": idname, "text": text, "props": {}, "layout": self}
        self.log.append(record)
        return OperatorProps(idname, record)

    def prop(self, data, name, text=None, **kw):
        self.log.append({"kind": "prop", "data": data, "name": name})

    def template_list(self, list_type, list_id, data, collection, active_data, active_property, **kw):
        self.log.append({"kind": "list", "type": list_type, "collection": collection, "active": active_property})

    def label(self, text="", icon=None):
        self.log.append({"kind": "label", "text": text})

    def progress(self, factor=0.0, type="BAR", text=""):
        self.log.append({"kind": "progress", "factor": factor, "text": text})

    def separator(self, **kw):
        pass


def draw(panel_cls):
    """A panel and its settings sub-panel (bl_parent_id), drawn in order into one log."""
    log = []
    children = [c for c in panels.CLASSES if getattr(c, "bl_parent_id", None) == panel_cls.__name__]
    for cls in (panel_cls, *children):
        panel = SimpleNamespace(layout=Layout(log))
        panel.split_layout = lambda panel=panel, cls=cls: cls.split_layout(panel)
        assert cls.poll(SimpleNamespace(scene=bpy.context.scene))
        cls.draw(panel, SimpleNamespace(scene=bpy.context.scene))
    return log


def operators(log):
    return [(r["id"], r["props"], r["layout"].enabled) for r in log if r["kind"] == "operator"]


def props(log):
    return [r["name"] for r in log if r["kind"] == "prop"]


ENVMAP_PANELS = (panels.DI_PT_envmap_view3d, panels.DI_PT_envmap_world)


@pytest.mark.parametrize("panel", ENVMAP_PANELS)
def test_envmap_panel_with_an_empty_list(panel):
    bpy.context.scene.di_settings.envmaps.clear()
    log = draw(panel)
    assert [r for r in log if r["kind"] == "list"] == [
        {"kind": "list", "type": "DI_UL_keys", "collection": "envmaps", "active": "envmap_index"}]
    ops = operators(log)
    ids = [o[0] for o in ops]
    assert ids == ["di.list_add", "di.list_remove", "di.list_move", "di.list_move", "di.list_distribute",
                   "di.envmap_to_lights", "di.animate_envmaps"]
    assert all(c.bl_category == "Displacement" for c in panels.CLASSES if c.bl_space_type == "VIEW_3D")
    assert all(o[1].get("target") == "MAPS" for o in ops[:5])
    assert [o[1].get("direction") for o in ops[2:4]] == ["UP", "DOWN"]
    to_lights = ops[5]
    assert to_lights[2] is False and "filepath" not in to_lights[1]  # nothing to convert yet
    assert props(log) == ["light_count", "light_mode", "set_world", "visible_sky", "hybrid"]
    assert not [r for r in log if r["kind"] in ("progress", "label")]  # no job, no result yet
    st = bpy.context.scene.di_settings
    st.set_world = False
    assert "visible_sky" not in props(draw(panel))  # only when the world shows the maps
    st.set_world = True


@pytest.mark.parametrize("panel", ENVMAP_PANELS)
def test_envmap_panel_with_one_and_two_maps(panel):
    fill_list("MAPS", [(MAPS[0], 1)])
    bpy.context.scene.di_settings.hybrid = True
    log = draw(panel)
    to_lights = [o for o in operators(log) if o[0] == "di.envmap_to_lights"][0]
    assert to_lights[2] is True and to_lights[1]["filepath"] == MAPS[0]  # the active row
    assert "hybrid_solid_angle" in props(log)
    assert not bpy.ops.di.animate_envmaps.poll()  # the button greys out, with poll's message
    fill_list("MAPS", [(MAPS[0], 1), (MAPS[1], 30)])
    bpy.context.scene.di_settings.envmap_index = 0
    log = draw(panel)
    assert [o for o in operators(log) if o[0] == "di.envmap_to_lights"][0][1]["filepath"] == MAPS[0]
    assert bpy.ops.di.animate_envmaps.poll()
    bpy.context.scene.di_settings.hybrid = False


def test_panels_show_what_was_built_and_a_running_job():
    fill_list("MAPS", [(MAPS[0], 1), (MAPS[1], 30)])
    assert bpy.ops.di.animate_envmaps(count=6) == {"FINISHED"}
    log = draw(panels.DI_PT_envmap_view3d)
    labels = [r["text"] for r in log if r["kind"] == "label"]
    assert any(t.startswith("Animated Lamps:") and "2 maps, frames 1-30" in t for t in labels), labels
    select = [o for o in operators(log) if o[0] == "di.select_result"]
    assert [o[1]["role"] for o in select] == ["sun_lamps"]
    jobs.RUNNING.update(label="Animate Between Environment Maps", stage="transport", fraction=0.25, message="x")
    try:
        for panel in (*ENVMAP_PANELS, panels.DI_PT_stipples_view3d):
            bars = [r for r in draw(panel) if r["kind"] == "progress"]
            assert len(bars) == 1 and bars[0]["factor"] == 0.25 and "Esc cancels" in bars[0]["text"]
    finally:
        jobs.RUNNING.clear()


def test_stipple_panel(tmp_path):
    st = bpy.context.scene.di_settings
    st.stipple_images.clear()
    log = draw(panels.DI_PT_stipples_view3d)
    assert [r["collection"] for r in log if r["kind"] == "list"] == ["stipple_images"]
    assert props(log) == ["stipple_count", "stipple_iterations", "seed", "size_variation", "shape"]
    ids = [o[0] for o in operators(log)]
    assert ids[-2:] == ["di.image_to_stipples", "di.animate_stipple_warp"]
    assert all(o[1].get("target") == "IMAGES" for o in operators(log)[:5])
    fill_list("IMAGES", [("/images/a.png", 1), ("/images/b.png", 9)])
    st.stipple_index = 1
    stipples = [o for o in operators(draw(panels.DI_PT_stipples_view3d)) if o[0] == "di.image_to_stipples"][0]
    assert stipples[1]["filepath"] == "/images/b.png" and stipples[2] is True


@pytest.mark.parametrize("panel", [panels.DI_PT_colours_view3d, panels.DI_PT_colours_image])
def test_colour_panel_shows_the_images_the_settings_and_the_button(panel):
    st = bpy.context.scene.di_settings
    st.colour_sequence = False
    log = draw(panel)
    assert props(log) == ["colour_source", "colour_reference", "colour_clusters", "colour_sequence", "colour_factor"]
    assert [o[0] for o in operators(log)] == ["di.transfer_colours"]
    assert operators(log)[0][1] == {}  # the button runs on the panel's values
    st.colour_sequence = True
    assert props(draw(panel))[-2:] == ["colour_frame_start", "colour_frame_end"]
    st.colour_sequence = False
    assert panels.DI_PT_colours_image.bl_space_type == "IMAGE_EDITOR"
    # what the operator made is listed
    img = bpy.data.images.new("made", 4, 4)
    from displacement_interpolation.addon import scene_data
    scene_data.tag(img, scene_data.ROLE_COLOURS)
    labels = [r["text"] for r in draw(panel) if r["kind"] == "label"]
    assert "Colour transfers: 1" in labels and "made" in labels
    bpy.data.images.remove(img)


def test_every_operator_that_changes_data_is_one_undo_step():
    """Blender pushes one undo step per operator run with the UNDO flag. The bpy module has
    no undo stack to exercise (ed.undo's poll fails without a window), so the flag is what
    can be checked here."""
    from displacement_interpolation.addon import lists, operators
    for cls in lists.CLASSES + operators.CLASSES:
        if issubclass(cls, bpy.types.Operator):
            assert {"REGISTER", "UNDO"} <= set(cls.bl_options), cls.bl_idname
    assert not bpy.ops.ed.undo.poll()  # as said: nothing more to test headless


def test_maps_and_images_can_be_dropped_on_the_3d_view_and_the_properties():
    from displacement_interpolation.addon import lists
    handler = lists.DI_FH_drop
    assert handler.bl_import_operator == "di.list_add" and handler.is_registered
    assert {".exr", ".hdr", ".png", ".jpg"} <= set(handler.bl_file_extensions.split(";"))
    for area, ok in (("VIEW_3D", True), ("PROPERTIES", True), ("IMAGE_EDITOR", False)):
        assert handler.poll_drop(SimpleNamespace(area=SimpleNamespace(type=area))) is ok
    assert handler.poll_drop(SimpleNamespace(area=None)) is False
    jobs.RUNNING.update(label="x", stage="y", fraction=None, message="")
    try:
        assert handler.poll_drop(SimpleNamespace(area=SimpleNamespace(type="VIEW_3D"))) is False
    finally:
        jobs.RUNNING.clear()
