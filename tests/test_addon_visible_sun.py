"""What the camera sees between maps: the residual sky cross-faded and the concentrated
light (the sun) as discs that move with the lamps. Rendered through an equirectangular
camera half-way between two skies baked from Blender's sky model (real sun size): one
sun, at the great-circle midpoint; the cross-fade control shows two."""
import math
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import sky_bake  # noqa: E402  (example_scenes/, on the path from conftest)
from helpers import blender_pixels, fill_list, render_pixels  # noqa: E402
from displacement_interpolation.addon import scene_data  # noqa: E402
from displacement_interpolation.core import envmap as em  # noqa: E402
from displacement_interpolation.core.manifold import Sphere  # noqa: E402

pytestmark = pytest.mark.usefixtures("fresh_addon")

SUNS = [(20.0, 30.0), (35.0, 100.0)]  # (elevation, azimuth) in degrees


def direction(el, az):
    el, az = math.radians(el), math.radians(az)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


@pytest.fixture(scope="module")
def skies(tmp_path_factory):
    out = tmp_path_factory.mktemp("skies")
    return [sky_bake.bake_sky(direction(*s), out / f"sky{k}.exr", width=1024, samples=16,
                              sun_size_deg=sky_bake.SUN_DIAMETER_DEG) for k, s in enumerate(SUNS)]


def animate(skies, **kw):
    fill_list("MAPS", [(skies[0], 1), (skies[1], 21)])
    assert bpy.ops.di.animate_envmaps(count=16, **kw) == {"FINISHED"}


def disc_sockets(world):
    nt = world.node_tree
    count = len([n for n in nt.nodes if n.name.endswith(" direction") and n.name.startswith("DI Sun Disc")])
    out = []
    for l in range(count):
        sharpness = nt.nodes[f"DI Sun Disc {l} sharpness"].inputs[1].default_value
        assert nt.nodes[f"DI Sun Disc {l} sharpness"].inputs[2].default_value == -sharpness
        strength = nt.nodes[f"DI Sun Disc {l} strength"].inputs[1].default_value
        color = np.array(nt.nodes[f"DI Sun Disc {l} colour"].inputs[0].default_value)
        out.append((sharpness, strength, color))
    return out


def test_disc_energy_is_the_concentrated_energy_and_linear(skies):
    animate(skies)
    world = bpy.context.scene.world
    maps = [em.validate(blender_pixels(p))[0] for p in skies]
    conc = [em.map_energy(em.split_concentrated(m)[0]) for m in maps]
    for frame in (1, 6, 11, 17, 21):
        bpy.context.scene.frame_set(frame)
        discs = disc_sockets(world)
        assert len(discs) == 1  # one sun in each sky (its aureole merged into it): one disc
        # radiance x the integral of the profile exp(-(1 - cos) k) over the sphere, 2 pi / k
        # (1 - exp(-2 k)), summed over the discs: W/m^2 per channel
        energy = sum(strength * color * 2 * np.pi / k * (1 - np.exp(-2 * k)) for k, strength, color in discs)
        t = (frame - 1) / 20
        assert np.allclose(energy, (1 - t) * conc[0] + t * conc[1], rtol=1e-6, atol=0), frame  # float32 sockets
    # The lamps hide from glossy rays (the world shows the sun there); in the cross-fade view they do not.
    lamps = [o for o in scene_data.find_owned_collection(bpy.context.scene, scene_data.ROLE_LAMPS).objects
             if o.type == "LIGHT"]
    assert lamps and not any(o.visible_glossy for o in lamps)
    # The camera sees each map capped at its tau (the residual sky, formed in the shader).
    taus = sorted(em.split_concentrated(m)[2] for m in maps)
    caps = sorted(n.inputs[0].default_value for n in world.node_tree.nodes if n.type == "MATH" and n.operation == "DIVIDE")
    assert caps == pytest.approx(taus, rel=1e-6)
    assert not [i for i in bpy.data.images if scene_data.owned(i, scene_data.ROLE_RESIDUAL)]
    animate(skies, visible_sky="CROSSFADE")
    lamps = [o for o in scene_data.find_owned_collection(bpy.context.scene, scene_data.ROLE_LAMPS).objects
             if o.type == "LIGHT"]
    assert all(o.visible_glossy for o in lamps)
    assert not [n for n in bpy.context.scene.world.node_tree.nodes if n.type == "MATH" and n.operation == "DIVIDE"]


def equirect_render(path, frame, size, samples=16):
    """The world alone, as an equirectangular map (Blender's own mapping), linear EXR, read
    back as RGB top row first."""
    scene = bpy.context.scene
    cam = bpy.data.objects.get("Pano") or bpy.data.objects.new("Pano", bpy.data.cameras.new("Pano"))
    if cam.name not in scene.collection.objects:
        scene.collection.objects.link(cam)
    scene.camera = sky_bake.equirect_camera(cam.data, cam)
    scene.render.engine = "CYCLES"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    return render_pixels(scene, path, frame)[..., :3]


def render_world(tmp_path, frame, name):
    return equirect_render(tmp_path / f"{name}.exr", frame, (720, 360)) @ em.LUMA


def render_layered(tmp_path, frame):
    """The world's sky alone (the sun discs unlinked), rendered at 128 x 64 with a box filter."""
    nt = bpy.context.scene.world.node_tree
    bpy.context.scene.cycles.pixel_filter_type = "BOX"
    add = next(n for n in nt.nodes if n.type == "ADD_SHADER")  # sky + discs: keep the sky only
    target = add.outputs[0].links[0].to_socket
    nt.links.new(add.inputs[0].links[0].from_socket, target)
    try:
        return equirect_render(tmp_path / f"layered_{frame}.exr", frame, (128, 64))
    finally:
        nt.links.new(add.outputs[0], target)
        bpy.context.scene.cycles.pixel_filter_type = "BLACKMAN_HARRIS"


def peaks(lum):
    """The brightest direction, and the brightest outside 5 degrees of it (relative)."""
    dirs = em.pixel_directions(*lum.shape)
    top = np.unravel_index(np.argmax(lum), lum.shape)
    d = dirs[top]
    away = dirs @ d < math.cos(math.radians(5.0))
    return d, float(lum[away].max() / lum[top])


def test_the_camera_sees_one_sun_half_way(skies, tmp_path):
    midpoint = Sphere().geodesic(direction(*SUNS[0])[None], direction(*SUNS[1])[None], 0.5)[0]
    animate(skies)
    d, second = peaks(render_world(tmp_path, 11, "moving"))
    err = math.degrees(math.acos(min(1.0, float(d @ midpoint))))
    print(f"moving sun: peak {err:.2f} degrees from the midpoint, second peak {100 * second:.1f} %")
    assert err <= 2.0 and second <= 0.05
    animate(skies, visible_sky="CROSSFADE")
    _, second = peaks(render_world(tmp_path, 11, "crossfade"))
    print(f"cross-fade: second peak {100 * second:.1f} % of the first")
    assert second >= 0.5  # two half-bright suns


def small_sky(path, sun, cloud):
    """A 64 x 32 sky with a sun (its concentrated light) and a bright cloud, saved as EXR."""
    dirs = em.pixel_directions(32, 64)
    px = np.full((32, 64, 3), 0.3)
    px += 20.0 * np.exp(-0.5 * (np.degrees(np.arccos(np.clip(dirs @ cloud, -1, 1))) / 15.0) ** 2)[..., None]
    px[np.degrees(np.arccos(np.clip(dirs @ sun, -1, 1))) < 4.0] = 3000.0
    img = bpy.data.images.new(os.path.basename(str(path)), 64, 32, float_buffer=True)
    rgba = np.ones((32, 64, 4), np.float32)
    rgba[..., :3] = px[::-1]
    img.pixels.foreach_set(rgba.ravel())
    img.filepath_raw, img.file_format = str(path), "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    return str(path)


def test_moving_sky_writes_frames_next_to_the_blend_and_the_world_plays_them(tmp_path, monkeypatch):
    maps = [small_sky(tmp_path / "a.exr", direction(20, 0), direction(10, 60)),
            small_sky(tmp_path / "b.exr", direction(40, 50), direction(15, 150))]
    fill_list("MAPS", [(maps[0], 1), (maps[1], 5)])
    if bpy.data.filepath:  # the module's scene may have been saved by an earlier test
        pytest.skip("needs an unsaved file first")
    with pytest.raises(RuntimeError, match="save the .blend first"):
        bpy.ops.di.animate_envmaps(count=8, visible_sky="MOVING_SKY")
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))
    assert bpy.ops.di.animate_envmaps(count=8, visible_sky="MOVING_SKY") == {"FINISHED"}
    folder = tmp_path / "shot_di_sky"
    assert sorted(p.name for p in folder.glob("*.exr")) == [f"sky_{f:04d}.exr" for f in range(1, 6)]
    assert not (tmp_path / "shot_di_sky.partial").exists()
    nodes = bpy.context.scene.world.node_tree.nodes
    seq = [n for n in nodes if n.type == "TEX_ENVIRONMENT" and n.image.source == "SEQUENCE"]
    assert len(seq) == 1 and seq[0].interpolation == "Linear"
    assert sorted(n.image.filepath for n in nodes if n.type == "TEX_ENVIRONMENT" and n.image.source != "SEQUENCE") == maps
    assert seq[0].image.filepath.startswith("//shot_di_sky" + os.sep) or seq[0].image.filepath.startswith("//shot_di_sky/")
    assert seq[0].image_user.frame_duration == 5 and seq[0].image_user.use_auto_refresh
    # The world is max(0, (1 - t) residual_a + t residual_b + motion(t)): the motion layers
    # are zero at the keys, never push the sum below zero, and keep each channel's energy the
    # linear blend of the residual skies'.
    residual = [em.split_concentrated(em.validate(blender_pixels(p))[0])[1] for p in maps]
    energy = [em.map_energy(r) for r in residual]
    for frame in (1, 2, 3, 4, 5):
        t = (frame - 1) / 4
        layer = em.load(folder / f"sky_{frame:04d}.exr").astype(np.float64)
        if frame in (1, 5):
            assert not layer.any()
            continue
        sky = (1 - t) * residual[0] + t * residual[1] + em.sky.resize(layer, 32, 64)
        assert sky.min() >= -1e-5 * sky.max(), frame
        assert np.allclose(em.map_energy(sky), (1 - t) * energy[0] + t * energy[1], rtol=1e-5), frame  # float32 files
    # Cycles renders exactly that world: the camera branch at frame 3 (no discs there: the
    # sun is taken out of the residuals and shown as a disc, so compare away from it).
    rendered = render_layered(tmp_path, 3)
    t = 0.5
    layer = em.load(folder / "sky_0003.exr").astype(np.float64)
    want = np.maximum((1 - t) * em.sky.resize(residual[0], *rendered.shape[:2])
                      + t * em.sky.resize(residual[1], *rendered.shape[:2])
                      + em.sky.resize(layer, *rendered.shape[:2]), 0.0)
    dirs = em.pixel_directions(*rendered.shape[:2])
    away = np.ones(rendered.shape[:2], bool)
    for sun in (direction(20, 0), direction(40, 50)):
        away &= dirs @ sun < np.cos(np.radians(12))
    err = np.abs(rendered - want)[away].mean() / want[away].mean()
    print(f"layered world in Cycles against the numpy mix: {100 * err:.2f} % mean error")
    assert err < 0.03, err  # the world samples the textures between pixels: bilinear vs bilinear
    assert np.abs(rendered - want)[away].mean() < 0.2 * np.abs(em.sky.resize(layer, *rendered.shape[:2])[away]).mean() \
        or not layer.any()  # the motion layer is really in the render
    # A rerun replaces the folder; the sun discs are still there on top.
    assert bpy.ops.di.animate_envmaps(count=8, visible_sky="MOVING_SKY") == {"FINISHED"}
    assert len(list(folder.glob("*.exr"))) == 5
    assert any(n.name.startswith("DI Sun Disc") for n in bpy.context.scene.world.node_tree.nodes)
    # A cancel half way through the frames keeps the last result whole: its folder, its world.
    from displacement_interpolation.core import envmap as core_envmap
    from displacement_interpolation.core.errors import OperationCancelled
    real = core_envmap.motion_frames

    def cancelled_after_two(*args, **kwargs):
        for k, item in enumerate(real(*args, **kwargs)):
            if k == 2:
                raise OperationCancelled("cancelled")
            yield item

    monkeypatch.setattr(core_envmap, "motion_frames", cancelled_after_two)
    world, stamps = bpy.context.scene.world.name, {p.name: p.stat().st_mtime_ns for p in folder.glob("*.exr")}
    assert bpy.ops.di.animate_envmaps(count=8, visible_sky="MOVING_SKY") == {"CANCELLED"}
    assert not (tmp_path / "shot_di_sky.partial").exists()
    assert {p.name: p.stat().st_mtime_ns for p in folder.glob("*.exr")} == stamps
    assert bpy.context.scene.world.name == world
