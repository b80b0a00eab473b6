"""Hybrid lighting and lamps-vs-map renders: the lamps (all or only the concentrated part)
must light a scene like the environment map itself does."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers import blender_pixels, fill_list, render_pixels  # noqa: E402
from displacement_interpolation.addon import scene_data  # noqa: E402
from displacement_interpolation.core import envmap as em  # noqa: E402

WORLD = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
MAPS = [os.path.join(WORLD, "sunrise.exr"), os.path.join(WORLD, "sunset.exr")]

# Mean absolute pixel error on the lit geometry, relative to its mean brightness, of a
# 64 x 40 Cycles render at 64 spp (noise included), against the same scene lit by the map.
# Linear EXR, Standard view. Measured on bpy 5.3: 1.9 % for 64 lamps, 2.1 % for hybrid
# (16 lamps + residual world); the sunset lamps against the sunrise map: 35 %.
RENDER_ERROR_ALL_LAMPS = 0.05
RENDER_ERROR_HYBRID = 0.05


pytestmark = pytest.mark.usefixtures("fresh_addon")


def animate(count, **kw):
    fill_list("MAPS", zip(MAPS, (1, 21)))
    return bpy.ops.di.animate_envmaps(count=count, **kw)


def test_hybrid_splits_energy_exactly_between_lamps_and_residual_world():
    scene = bpy.context.scene
    assert animate(16, hybrid=True, hybrid_solid_angle=0.02) == {"FINISHED"}
    coll = scene_data.find_owned_collection(scene, scene_data.ROLE_LAMPS)
    lamps = [o for o in coll.objects if o.type == "LIGHT"]
    maps = [blender_pixels(p) for p in MAPS]
    splits = [em.split_concentrated(m, 0.02) for m in maps]
    conc = [em.map_energy(c) @ em.LUMA for c, _, _ in splits]
    resid = [em.map_energy(r) @ em.LUMA for _, r, _ in splits]
    full = [em.map_energy(em.validate(m)[0]) @ em.LUMA for m in maps]  # as lights see it (no negatives)
    for k in range(2):
        assert conc[k] + resid[k] == pytest.approx(full[k], rel=1e-9)
    assert conc[0] > 0.5 * full[0]  # sunrise: most of the light is the sun
    for frame in (1, 6, 11, 21):
        scene.frame_set(frame)
        t = (frame - 1) / 20
        total = sum(ob.data.energy for ob in lamps)
        assert total == pytest.approx((1 - t) * conc[0] + t * conc[1], rel=1e-6)
    # The world's lighting branch shows the maps themselves, each pixel's luminance capped at
    # its map's tau in the shader: that is the residual exactly, and no image is written.
    assert capped_taus(scene.world) == pytest.approx(sorted(t for _, _, t in splits), rel=1e-6)  # float32 sockets
    for m, (_, r, tau) in zip(maps, splits):
        assert np.allclose(em.capped(em.validate(m)[0], tau), r, rtol=1e-12, atol=0)
    assert not [img for img in bpy.data.images if scene_data.owned(img, scene_data.ROLE_RESIDUAL)]
    textures = sorted(n.image.filepath for n in scene.world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")
    assert [os.path.basename(p) for p in textures] == ["sunrise.exr", "sunset.exr"]  # camera and lighting share them
    # A re-run reuses the map images instead of piling them up.
    images = len(bpy.data.images)
    assert animate(16, hybrid=True) == {"FINISHED"}
    assert len(bpy.data.images) == images


def capped_taus(world):
    """The caps of the world's residual-sky nodes (tau / luminance, clamped at 1)."""
    return sorted({n.inputs[0].default_value for n in world.node_tree.nodes
                   if n.type == "MATH" and n.operation == "DIVIDE"})


def _scene_for_render():
    scene = bpy.context.scene
    if "Ground" not in bpy.data.objects:
        bpy.ops.mesh.primitive_plane_add(size=8)
        bpy.context.object.name = "Ground"
        bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0.6))
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.6, location=(1.6, 0.8, 0.6))
        cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
        cam.location = (6, -6, 4.5)
        cam.rotation_euler = (1.0, 0, 0.785)
        scene.collection.objects.link(cam)
        scene.camera = cam
    scene.render.engine = "CYCLES"
    scene.cycles.samples = 64
    scene.cycles.seed = 3
    scene.cycles.use_light_tree = False
    scene.render.film_transparent = True
    scene.render.resolution_x, scene.render.resolution_y = 64, 40
    # Compare linear radiance: no tone mapping, no 8-bit clipping.
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    return scene


def _render(scene, path):
    return render_pixels(scene, path).reshape(-1, 4)


def test_lamps_render_like_the_map(tmp_path):
    scene = _scene_for_render()
    scene.frame_set(1)
    # Reference: the sunrise map itself lights the scene.
    ref_world = bpy.data.worlds.new("Reference")
    if bpy.app.version < (5, 0, 0):
        ref_world.use_nodes = True
    nt = ref_world.node_tree
    tex = nt.nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(MAPS[0], check_existing=True)
    bg = nt.nodes["Background"]
    nt.links.new(tex.outputs["Color"], bg.inputs["Color"])
    lamp_coll = scene_data.find_owned_collection(scene, scene_data.ROLE_LAMPS)
    if lamp_coll is not None:
        lamp_coll.hide_render = True
    scene.world = ref_world
    ref = _render(scene, str(tmp_path / "map.exr"))
    geometry = ref[:, 3] > 0.99
    assert geometry.mean() > 0.3
    mean = ref[geometry, :3].mean()
    errors = {}
    for name, kw in (("all lamps", dict(count=64)), ("hybrid", dict(count=16, hybrid=True))):
        assert animate(**kw) == {"FINISHED"}
        scene.frame_set(1)
        got = _render(scene, str(tmp_path / f"{name}.exr"))
        errors[name] = float(np.abs(got[geometry, :3] - ref[geometry, :3]).mean() / mean)
    # Control: the other key's lighting (sunset) is far from the sunrise reference.
    scene.frame_set(21)
    other = _render(scene, str(tmp_path / "sunset.exr"))
    errors["control: sunset lamps"] = float(np.abs(other[geometry, :3] - ref[geometry, :3]).mean() / mean)
    print("relative mean error vs the map:", errors)
    assert errors["control: sunset lamps"] > 5 * RENDER_ERROR_HYBRID
    assert errors["all lamps"] <= RENDER_ERROR_ALL_LAMPS
    assert errors["hybrid"] <= RENDER_ERROR_HYBRID
