"""Stipple operators inside bpy: exact straight-line shape-key motion, attributes, renders."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import displacement_interpolation as di  # noqa: E402
from helpers import fill_list, render_pixels  # noqa: E402
from displacement_interpolation.addon import scene_data  # noqa: E402


def warp(entries, **kw):
    """The stipple list set to (path, frame) entries, then the panel's warp button."""
    fill_list("IMAGES", entries)
    return bpy.ops.di.animate_stipple_warp(**kw)


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    d = tmp_path_factory.mktemp("img")
    yy, xx = np.mgrid[0:96, 0:96]
    shapes = {"a": ((xx - 48) ** 2 + (yy - 48) ** 2) < 30 ** 2, "b": (abs(xx - 30) < 20) & (abs(yy - 48) < 40),
              "wide": np.zeros((96, 192), bool)}
    paths = {}
    for name, mask in shapes.items():
        h, w = mask.shape
        img = bpy.data.images.new(name, w, h)
        px = np.ones((h, w, 4), np.float32)
        px[mask[::-1], :3] = 0.1
        img.pixels.foreach_set(px.ravel())
        img.filepath_raw = str(d / f"{name}.png")
        img.file_format = "PNG"
        img.save()
        paths[name] = str(d / f"{name}.png")
    yield paths
    di.unregister()


def test_warp_moves_every_stipple_on_its_straight_line(images):
    scene = bpy.context.scene
    res = warp([(images["a"], 1), (images["b"], 31)], count=600, iterations=8)
    assert res == {"FINISHED"}
    ob = bpy.data.objects["DI Stipple Warp"]
    key = ob.data.shape_keys
    assert not key.use_relative and len(ob.data.vertices) == 600
    src = np.array([v.co[:] for v in key.key_blocks[0].data])
    dst = np.array([v.co[:] for v in key.key_blocks[1].data])
    assert np.abs(src - dst).max() > 0.1
    radius = np.empty(600, np.float32)
    ob.data.attributes["radius"].data.foreach_get("value", radius)
    assert (radius > 0).all()
    for frame in (1, 4, 16, 23, 31):
        scene.frame_set(frame)
        me = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        t = (frame - 1) / 30
        assert np.abs(co.reshape(-1, 3)[:600] - ((1 - t) * src + t * dst)).max() < 1e-5


def test_rendered_frame_shows_dots(images, tmp_path):
    scene = bpy.context.scene
    bpy.ops.di.image_to_stipples(filepath=images["a"], count=400, iterations=5)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 2.2
    cam.location = (0, 0, 4)
    scene.collection.objects.link(cam)
    scene.camera = cam
    world = bpy.data.worlds.new("W")
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 2.0
    scene.world = world
    scene.view_settings.view_transform = "Standard"
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 4
    scene.render.resolution_x = scene.render.resolution_y = 64
    grey = render_pixels(scene, tmp_path / "f.png")[::-1, :, :3].mean(-1)  # rows bottom-up, as before
    # Dark dots on a bright background, only inside the disc.
    assert grey.max() > 0.9 and grey.min() < 0.6
    centre, corner = grey[24:40, 24:40].mean(), grey[:8, :8].mean()
    assert centre < corner - 0.1


def test_bad_stipple_operator_inputs(images):
    images_before = {i.name for i in bpy.data.images}
    with pytest.raises(RuntimeError, match="differ in aspect: a.png is 96x96, wide.png is 192x96"):
        warp([(images["a"], 1), (images["wide"], 20)], count=10)
    with pytest.raises(RuntimeError, match="share frame 5"):
        warp([(images["a"], 5), (images["b"], 5)], count=10)
    with pytest.raises(RuntimeError, match="not found"):
        bpy.ops.di.image_to_stipples(filepath="/nonexistent.png", count=10)
    fill_list("IMAGES", [(images["a"], 1)])
    assert not bpy.ops.di.animate_stipple_warp.poll()
    with pytest.raises(RuntimeError, match="at least two images"):
        bpy.ops.di.animate_stipple_warp(count=10)
    assert {i.name for i in bpy.data.images} == images_before  # nothing loaded is left behind


def test_panel_settings_and_preferences(images):
    """A count the caller does not give comes from the panel's settings; the real add-on
    preferences (the add-on enabled by name) bound the solver time."""
    import addon_utils
    st = bpy.context.scene.di_settings
    st.stipple_count, st.stipple_iterations = 123, 2
    assert bpy.ops.di.image_to_stipples(filepath=images["a"]) == {"FINISHED"}
    assert len(bpy.data.objects["DI Stipples"].data.vertices) == 123
    assert bpy.ops.di.image_to_stipples(filepath=images["a"], count=50) == {"FINISHED"}  # an explicit count wins
    assert len(bpy.data.objects["DI Stipples"].data.vertices) == 50
    di.unregister()
    addon_utils.enable("displacement_interpolation", default_set=True)
    try:
        prefs = bpy.context.preferences.addons["displacement_interpolation"].preferences
        prefs.solver_time_limit = 1e-9
        before = {ob.name for ob in bpy.data.objects}
        with pytest.raises(RuntimeError, match="time limit"):
            warp([(images["a"], 1), (images["b"], 11)], count=3000, iterations=1)
        assert {ob.name for ob in bpy.data.objects} == before
        prefs.solver_time_limit = 0.0
    finally:
        addon_utils.disable("displacement_interpolation", default_set=True)
        di.register()
    # Operators offer presets in the redo panel.
    assert "PRESET" in bpy.types.DI_OT_animate_stipple_warp.bl_options


def test_stipples_and_warp_keep_each_others_results(images):
    assert bpy.ops.di.image_to_stipples(filepath=images["a"], count=80, iterations=2) == {"FINISHED"}
    assert warp([(images["a"], 1), (images["b"], 11)], count=90, iterations=2) == {"FINISHED"}
    assert bpy.ops.di.image_to_stipples(filepath=images["b"], count=70, iterations=2) == {"FINISHED"}
    assert len(bpy.data.objects["DI Stipple Warp"].data.vertices) == 90
    assert len(bpy.data.objects["DI Stipples"].data.vertices) == 70
    for role in (scene_data.ROLE_STIPPLES, scene_data.ROLE_WARP):
        assert scene_data.find_owned_collection(bpy.context.scene, role) is not None


def _gradient_png(path):
    h, w = 96, 96
    img = bpy.data.images.new("gradient", w, h)
    px = np.ones((h, w, 4), np.float32)
    px[..., :3] = np.linspace(0.0, 0.9, w)[None, :, None]  # dark on the left, light on the right
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)
    return path


def test_dot_sizes_follow_darkness_and_blend_in_a_warp(images, tmp_path):
    grad = _gradient_png(str(tmp_path / "gradient.png"))
    assert bpy.ops.di.image_to_stipples(filepath=grad, count=300, iterations=4, size_variation=1.0) == {"FINISHED"}
    ob = bpy.data.objects["DI Stipples"]
    r = np.empty(300, np.float32)
    ob.data.attributes["radius"].data.foreach_get("value", r)
    co = np.empty(900, np.float32)
    ob.data.vertices.foreach_get("co", co)
    x = co.reshape(-1, 3)[:, 0]
    assert np.corrcoef(x, r)[0, 1] < -0.9, "dots are larger where the image is darker"
    assert warp([(grad, 1), (images["a"], 21)], count=300, iterations=4, size_variation=1.0) == {"FINISHED"}
    warp_ob = bpy.data.objects["DI Stipple Warp"]
    ra, rb = np.empty(300, np.float32), np.empty(300, np.float32)
    warp_ob.data.attributes["radius"].data.foreach_get("value", ra)
    warp_ob.data.attributes["radius_b"].data.foreach_get("value", rb)
    assert np.abs(ra - rb).max() > 1e-3  # the disc's dots are all equal, the gradient's are not
    for frame in (1, 6, 21):
        bpy.context.scene.frame_set(frame)
        me = warp_ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        now = np.empty(len(me.vertices), np.float32)
        me.attributes["radius_now"].data.foreach_get("value", now)
        t = (frame - 1) / 20
        assert np.abs(now[:300] - ((1 - t) * ra + t * rb)).max() < 1e-6


def test_line_stipples_lie_along_the_structure(images, tmp_path):
    grad = _gradient_png(str(tmp_path / "gradient.png"))  # varies along x: lines run vertically
    assert bpy.ops.di.image_to_stipples(filepath=grad, count=200, iterations=3, shape="LINES") == {"FINISHED"}
    ob = bpy.data.objects["DI Stipples"]
    ang = np.empty(200, np.float32)
    ob.data.attributes["angle"].data.foreach_get("value", ang)
    assert np.all(np.abs(np.cos(ang)) < 0.05)
    from displacement_interpolation.addon import stipples as blender_stipples
    assert bool(blender_stipples.modifier_input(ob.modifiers["Stipple Dots"], "Lines")) is True
    # Geometry nodes instance one 4-vertex stroke per stipple, turned by its angle.
    dg = bpy.context.evaluated_depsgraph_get()
    strokes = [(inst.matrix_world.copy(), len(inst.object.data.vertices)) for inst in dg.object_instances
               if inst.is_instance and inst.parent is not None and inst.parent.original == ob]
    assert len(strokes) == 200 and all(nv == 4 for _, nv in strokes)
    turned = np.array([m.to_3x3().col[0].normalized()[:2] for m, _ in strokes])  # the stroke's long axis
    assert np.all(np.abs(turned[:, 0]) < 0.05)


def test_sequence_of_three_images_chains_optimal_straight_segments(images, tmp_path):
    from displacement_interpolation.core import transport
    grad = _gradient_png(str(tmp_path / "gradient.png"))
    seq = [(images["a"], 1), (images["b"], 11), (grad, 31)]
    assert warp(seq, count=400, iterations=4) == {"FINISHED"}
    ob = bpy.data.objects["DI Stipple Warp"]
    blocks = ob.data.shape_keys.key_blocks
    assert len(blocks) == 3 and not ob.data.shape_keys.use_relative
    pos = [np.array([v.co[:] for v in kb.data]) for kb in blocks]
    # Every segment is the optimal assignment between consecutive stipple sets.
    for p, q in zip(pos, pos[1:]):
        ours = float(((p - q) ** 2).sum())
        best = transport.assign(p[:, :2], q[:, :2]).cost
        assert ours == pytest.approx(best, rel=1e-5)
    # The evaluated mesh is piecewise linear through the keys.
    for frame, (k, t) in {1: (0, 0.0), 6: (0, 0.5), 11: (1, 0.0), 16: (1, 0.25), 31: (1, 1.0)}.items():
        bpy.context.scene.frame_set(frame)
        me = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        want = (1 - t) * pos[k] + t * pos[k + 1]
        assert np.abs(co.reshape(-1, 3)[:400] - want).max() < 1e-5, f"frame {frame}"
    with pytest.raises(RuntimeError, match="two images"):
        warp(seq, count=50, iterations=1, size_variation=0.5)


def test_line_stipples_turn_to_their_partners_angle_the_short_way(images, tmp_path):
    """Vertical strokes (horizontal gradient) warp into horizontal ones (vertical gradient)."""
    grad = _gradient_png(str(tmp_path / "gradient.png"))
    h, w = 96, 96
    img = bpy.data.images.new("vgrad", w, h)
    px = np.ones((h, w, 4), np.float32)
    px[..., :3] = np.linspace(0.0, 0.9, h)[:, None, None]
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw, img.file_format = str(tmp_path / "vgrad.png"), "PNG"
    img.save()
    bpy.data.images.remove(img)
    assert warp([(grad, 1), (str(tmp_path / "vgrad.png"), 21)], count=200, iterations=3, shape="LINES") == {"FINISHED"}
    ob = bpy.data.objects["DI Stipple Warp"]
    a, b = np.empty(200, np.float32), np.empty(200, np.float32)
    ob.data.attributes["angle"].data.foreach_get("value", a)
    ob.data.attributes["angle_b"].data.foreach_get("value", b)
    assert np.all(np.abs(np.cos(a)) < 0.05) and np.all(np.abs(np.sin(b)) < 0.05)
    assert np.all(np.abs(b - a) <= np.pi / 2 + 1e-6), "turn by at most a quarter turn"
    dg = bpy.context.evaluated_depsgraph_get()
    bpy.context.scene.frame_set(11)
    dg = bpy.context.evaluated_depsgraph_get()
    axes = np.array([inst.matrix_world.to_3x3().col[0].normalized()[:2] for inst in dg.object_instances
                     if inst.is_instance and inst.parent is not None and inst.parent.original == ob])
    assert len(axes) == 200
    # Half way, every stroke has turned by half its angle: 45 degrees from both ends.
    assert np.allclose(np.abs(axes[:, 0]), np.sqrt(0.5), atol=0.05) and np.allclose(np.abs(axes[:, 1]), np.sqrt(0.5), atol=0.05)
