"""The environment-map operators inside bpy: lamps, keys, exact directions, nothing lost."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from displacement_interpolation.addon import scene_data, sun_lamps  # noqa: E402
from displacement_interpolation.core import envmap as em  # noqa: E402

WORLD = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
MAPS = [os.path.join(WORLD, "sunrise.exr"), os.path.join(WORLD, "sunset.exr")]


pytestmark = pytest.mark.usefixtures("fresh_addon")


def run_animate(frames=(1, 41), count=32, maps=MAPS):
    items = [{"name": str(k), "filepath": p, "frame": f} for k, (p, f) in enumerate(zip(maps, frames))]
    return bpy.ops.di.animate_envmaps(maps=items, count=count)


def datablock_names():
    return {attr: sorted(x.name for x in getattr(bpy.data, attr))
            for attr in ("objects", "lights", "collections", "actions", "worlds", "meshes")}


def test_animated_lamps_follow_core_geodesics_exactly():
    scene = bpy.context.scene
    user = bpy.data.objects.new("User Cube", bpy.data.meshes.new("User Mesh"))
    scene.collection.objects.link(user)
    assert run_animate() == {"FINISHED"}
    coll = scene_data.find_owned_collection(scene, sun_lamps.ROLE_LAMPS)
    lamps = sorted((o for o in coll.objects if o.type == "LIGHT"), key=lambda o: o.name)
    sets = [em.extract_lights(sun_lamps.read_map(p)[1], 32) for p in MAPS]
    paths = em.interpolate_lights(*sets)
    assert len(lamps) == paths.lamps
    fc = lamps[0].animation_data.action
    assert lamps[0].rotation_mode == "AXIS_ANGLE" and fc is not None
    totals = [s.total_power() @ em.LUMA for s in sets]
    for frame in (1, 7, 20, 33, 41):
        scene.frame_set(frame)
        t = (frame - 1) / 40
        want = paths.at(t)
        got = np.array([np.array(o.matrix_world.to_3x3().col[2]) for o in lamps])
        err = np.degrees(np.arctan2(np.linalg.norm(np.cross(got, want.directions), axis=1),
                                    np.sum(got * want.directions, axis=1)))
        assert err.max() < 0.01, f"frame {frame}: {err.max()} degrees"
        strength = sum(o.data.energy for o in lamps)
        assert strength == pytest.approx((1 - t) * totals[0] + t * totals[1], rel=1e-5)
    assert scene.world is not None and scene_data.owned(scene.world)
    assert "User Cube" in bpy.data.objects and user.users_collection[0] == scene.collection


def test_rerun_replaces_only_own_collection_and_failure_changes_nothing():
    scene = bpy.context.scene
    run_animate()
    before = datablock_names()
    assert run_animate() == {"FINISHED"}
    after = datablock_names()
    assert after["objects"] == before["objects"] and after["collections"] == before["collections"]
    snapshot = datablock_names()
    with pytest.raises(RuntimeError, match="not found"):
        run_animate(maps=[MAPS[0], "/nonexistent/map.exr"])
    assert datablock_names()["objects"] == snapshot["objects"]
    assert datablock_names()["collections"] == snapshot["collections"]
    with pytest.raises(RuntimeError, match="share a frame"):
        run_animate(frames=(5, 5))


def test_static_lamps_carry_the_map_energy():
    path = MAPS[0]
    assert bpy.ops.di.envmap_to_lights(filepath=path, count=50) == {"FINISHED"}
    coll = scene_data.find_owned_collection(bpy.context.scene, sun_lamps.ROLE_LAMPS)
    lamps = [o for o in coll.objects if o.type == "LIGHT"]
    assert len(lamps) == 50
    rgb = sum(np.array(o.data.color) * o.data.energy for o in lamps)
    assert np.allclose(rgb, em.map_energy(sun_lamps.read_map(path)[1]), rtol=1e-5)


def test_panel_settings_drive_the_invoke_path():
    """INVOKE_DEFAULT (what the panel button calls) reads the scene settings; without a window
    (bpy module, --background) it runs synchronously."""
    st = bpy.context.scene.di_settings
    st.envmaps.clear()
    for path, frame in zip(MAPS, (10, 30)):
        item = st.envmaps.add()
        item.filepath, item.frame = path, frame
    st.light_count = 12
    assert bpy.ops.di.animate_envmaps("INVOKE_DEFAULT") == {"FINISHED"}
    coll = scene_data.find_owned_collection(bpy.context.scene, sun_lamps.ROLE_LAMPS)
    lamps = [o for o in coll.objects if o.type == "LIGHT"]
    sets = [em.extract_lights(sun_lamps.read_map(p)[1], 12) for p in MAPS]
    assert len(lamps) == em.interpolate_lights(*sets).lamps
    fc = lamps[0].animation_data.action
    assert fc is not None
    bpy.context.scene.frame_set(10)
    assert sum(o.data.energy for o in lamps) == pytest.approx(sets[0].total_power() @ em.LUMA, rel=1e-5)


def test_bad_map_files_through_blenders_loader_name_the_file(tmp_path):
    """The add-on reads maps with Blender's own loader: a corrupt EXR, a truncated one, a map
    that is not 2:1 and a black map each give an error naming the file, and change nothing."""
    corrupt = tmp_path / "corrupt.exr"
    corrupt.write_bytes(b"not an exr at all")
    real = open(MAPS[0], "rb").read()
    truncated = tmp_path / "truncated.exr"
    truncated.write_bytes(real[: len(real) // 50])
    square = tmp_path / "square.exr"
    img = bpy.data.images.new("sq", 64, 64, float_buffer=True)
    img.filepath_raw, img.file_format = str(square), "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    black = tmp_path / "black.exr"
    img = bpy.data.images.new("bk", 64, 32, float_buffer=True)
    img.pixels.foreach_set(np.tile([0.0, 0.0, 0.0, 1.0], 64 * 32).astype(np.float32))
    img.filepath_raw, img.file_format = str(black), "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    before = datablock_names()
    for path, what in ((corrupt, "cannot read|empty or corrupt"), (truncated, "cannot read|empty or corrupt"),
                       (square, "2:1, this one is 64x64"), (black, "black")):
        with pytest.raises(RuntimeError, match=f"{path.name}.*({what})|({what}).*{path.name}"):
            bpy.ops.di.envmap_to_lights(filepath=str(path), count=8)
        with pytest.raises(RuntimeError, match=path.name):
            run_animate(maps=[MAPS[0], str(path)])
    after = datablock_names()
    for key in ("objects", "lights", "collections", "worlds"):
        assert after[key] == before[key]


def test_cleaned_pixels_are_counted_in_the_report(tmp_path, capfd):
    """NaN, infinite and negative pixels are set to 0 (documented choice) and the report
    says how many."""
    path = tmp_path / "holes.exr"
    img = bpy.data.images.new("holes", 64, 32, float_buffer=True)
    px = np.ones((32, 64, 4), np.float32)
    px[3, 5, 0] = np.nan
    px[7, 9, 1] = -2.0
    px[8, 9, 2] = np.inf
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw, img.file_format = str(path), "OPEN_EXR"
    img.save()
    bpy.data.images.remove(img)
    # What Blender's loader gives back (bpy 4.5 may store inf as the largest half float).
    loaded = sun_lamps.read_map(str(path))[1]
    bad = int((~np.isfinite(loaded) | (loaded < 0)).any(axis=-1).sum())
    assert bad >= 2
    capfd.readouterr()
    assert bpy.ops.di.envmap_to_lights(filepath=str(path), count=4) == {"FINISHED"}
    out = capfd.readouterr()
    assert f"{bad} NaN/infinite/negative pixels set to 0" in out.out + out.err
    assert "holes.exr" in out.out + out.err
