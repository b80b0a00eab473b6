"""The environment-map operators inside bpy, driven through the panel's lists: lamps, keys,
exact directions, results that never delete each other, nothing lost on failure."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers import blender_pixels, fill_list  # noqa: E402
from displacement_interpolation.addon import scene_data  # noqa: E402
from displacement_interpolation.core import envmap as em  # noqa: E402

WORLD = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
MAPS = [os.path.join(WORLD, "sunrise.exr"), os.path.join(WORLD, "sunset.exr")]


pytestmark = pytest.mark.usefixtures("fresh_addon")


def run_animate(frames=(1, 41), count=32, maps=MAPS, **kw):
    fill_list("MAPS", zip(maps, frames))
    return bpy.ops.di.animate_envmaps(count=count, **kw)


def datablock_names():
    return {attr: sorted(x.name for x in getattr(bpy.data, attr))
            for attr in ("objects", "lights", "collections", "actions", "worlds", "meshes", "images")}


def lamps_of(role):
    coll = scene_data.find_owned_collection(bpy.context.scene, role)
    return sorted((o for o in coll.objects if o.type == "LIGHT"), key=lambda o: o.name)


def keyed_lights(maps, count):
    return [em.extract_lights(em.validate(blender_pixels(p))[0], count) for p in maps]


def lamps_for(maps, count):
    """The lamps the operator keys for a "Lights" count: at most that many in the scene, with
    as many lights a map as fit (and the light sets they came from)."""
    paths, per_map = em.interpolate_within(lambda n: keyed_lights(maps, n), count, len(maps))
    assert paths.lamps <= count
    return paths, keyed_lights(maps, per_map)


def test_animated_lamps_follow_core_geodesics_and_power_exactly():
    scene = bpy.context.scene
    user = bpy.data.objects.new("User Cube", bpy.data.meshes.new("User Mesh"))
    scene.collection.objects.link(user)
    assert run_animate() == {"FINISHED"}
    lamps = lamps_of(scene_data.ROLE_LAMPS)
    paths, sets = lamps_for(MAPS, 32)
    assert len(lamps) == paths.lamps and 24 <= len(lamps) <= 32
    assert lamps[0].rotation_mode == "AXIS_ANGLE" and lamps[0].animation_data.action is not None
    totals = [s.total_power() for s in sets]
    for frame in (1, 7, 20, 33, 41):
        scene.frame_set(frame)
        t = (frame - 1) / 40
        want = paths.at(t)
        got = np.array([np.array(o.matrix_world.to_3x3().col[2]) for o in lamps])
        err = np.degrees(np.arctan2(np.linalg.norm(np.cross(got, want.directions), axis=1),
                                    np.sum(got * want.directions, axis=1)))
        assert err.max() < 0.01, f"frame {frame}: {err.max()} degrees"
        # Energy x colour, per channel, is the linear blend of the keys' power (Eq. 5): the
        # strength is keyed at the keys (luminance is linear), the colour at every frame.
        rgb = sum(np.array(o.data.color) * o.data.energy for o in lamps)
        assert np.allclose(rgb, (1 - t) * totals[0] + t * totals[1], rtol=2e-6), frame
        assert np.allclose([np.array(o.data.color) * o.data.energy for o in lamps], want.rgb_power, rtol=1e-5,
                           atol=1e-6 * want.rgb_power.max())
    assert scene.world is not None and scene_data.owned(scene.world)
    assert "User Cube" in bpy.data.objects and user.users_collection[0] == scene.collection


def test_three_maps_from_the_panels_own_data():
    """The bar: list operators (as the + button and the file browser would call them, three
    files at once) and the panel's button with no arguments key lamps through three maps."""
    st = bpy.context.scene.di_settings
    st.envmaps.clear()
    bpy.context.scene.frame_start, bpy.context.scene.frame_end = 1, 61
    names = ["sunrise.exr", "sunset.exr", "city.exr"]
    assert bpy.ops.di.list_add(target="MAPS", directory=WORLD, files=[{"name": n} for n in names]) == {"FINISHED"}
    assert [os.path.basename(i.filepath) for i in st.envmaps] == names
    assert [i.frame for i in st.envmaps] == [1, 31, 61]  # spread over the scene's range
    st.light_count = 12
    assert bpy.ops.di.animate_envmaps() == {"FINISHED"}
    lamps = lamps_of(scene_data.ROLE_LAMPS)
    paths, sets = lamps_for([os.path.join(WORLD, n) for n in names], 12)
    assert len(lamps) == paths.lamps and 8 <= len(lamps) <= 12  # "Lights: 12" is the scene's lamp count
    for frame, k in ((1, 0), (31, 1), (61, 2)):
        bpy.context.scene.frame_set(frame)
        assert sum(o.data.energy for o in lamps) == pytest.approx(sets[k].total_power() @ em.LUMA, rel=1e-5)


def test_list_operators_reorder_remove_and_distribute():
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 10, 40
    fill_list("MAPS", [(MAPS[0], 10), (MAPS[1], 20), (os.path.join(WORLD, "city.exr"), 30)])
    st = scene.di_settings
    st.envmap_index = 2
    assert bpy.ops.di.list_move(target="MAPS", direction="UP") == {"FINISHED"}
    # city now plays second, at the frame the sunset had; frames stay in place.
    assert [(os.path.basename(i.filepath), i.frame) for i in st.envmaps] == \
        [("sunrise.exr", 10), ("city.exr", 20), ("sunset.exr", 30)]
    assert st.envmap_index == 1
    assert bpy.ops.di.list_move(target="MAPS", direction="DOWN") == {"FINISHED"} and st.envmap_index == 2
    assert bpy.ops.di.list_distribute(target="MAPS") == {"FINISHED"}
    assert [i.frame for i in st.envmaps] == [10, 25, 40]
    assert bpy.ops.di.list_remove(target="MAPS") == {"FINISHED"}
    assert len(st.envmaps) == 2 and st.envmap_index == 1
    # Later additions continue the list's spacing.
    assert bpy.ops.di.list_add(target="MAPS", filepath=os.path.join(WORLD, "forest.exr")) == {"FINISHED"}
    assert st.envmaps[-1].frame == 40
    with pytest.raises(RuntimeError, match="not a supported file type"):
        bpy.ops.di.list_add(target="MAPS", filepath="/somewhere/picture.png")
    # An image dropped (AUTO) goes to the stipple list, a map to the map list.
    n_images = len(st.stipple_images)
    assert bpy.ops.di.list_add(filepath="/somewhere/picture.png") == {"FINISHED"}
    assert len(st.stipple_images) == n_images + 1 and len(st.envmaps) == 3


def test_poll_says_why_the_button_is_disabled():
    st = bpy.context.scene.di_settings
    st.envmaps.clear()
    assert not bpy.ops.di.animate_envmaps.poll()
    with pytest.raises(RuntimeError, match="at least two environment maps"):
        bpy.ops.di.animate_envmaps()
    fill_list("MAPS", [(MAPS[0], 1)])
    assert not bpy.ops.di.animate_envmaps.poll()
    fill_list("MAPS", [(MAPS[0], 1), (MAPS[1], 9)])
    assert bpy.ops.di.animate_envmaps.poll()
    from displacement_interpolation.addon import jobs
    jobs.RUNNING.update(label="Image to Stipples", stage="stippling", fraction=0.5, message="")
    try:
        assert not bpy.ops.di.animate_envmaps.poll()
        with pytest.raises(RuntimeError, match="Wait for 'Image to Stipples'"):
            bpy.ops.di.envmap_to_lights(filepath=MAPS[0])
    finally:
        jobs.RUNNING.clear()


def test_each_operator_keeps_its_own_result():
    """Environment Map to Lights and Animate Between Environment Maps never remove each
    other's lamps; a rerun replaces only its own (names kept)."""
    assert bpy.ops.di.envmap_to_lights(filepath=MAPS[0], count=6) == {"FINISHED"}
    still = {o.name for o in scene_data.find_owned_collection(bpy.context.scene, scene_data.ROLE_MAP_LIGHTS).objects}
    assert run_animate(count=8) == {"FINISHED"}
    moving = {o.name for o in scene_data.find_owned_collection(bpy.context.scene, scene_data.ROLE_LAMPS).objects}
    assert {o.name for o in scene_data.find_owned_collection(bpy.context.scene, scene_data.ROLE_MAP_LIGHTS).objects} == still
    assert still.isdisjoint(moving)
    before = datablock_names()
    assert bpy.ops.di.envmap_to_lights(filepath=MAPS[0], count=6) == {"FINISHED"}
    assert run_animate(count=8) == {"FINISHED"}
    assert datablock_names() == before
    assert len(lamps_of(scene_data.ROLE_MAP_LIGHTS)) == 6


def test_user_objects_in_our_collection_are_kept():
    assert run_animate(count=4) == {"FINISHED"}
    coll = scene_data.find_owned_collection(bpy.context.scene, scene_data.ROLE_LAMPS)
    mine = bpy.data.objects.new("My Reflector", bpy.data.meshes.new("My Reflector"))
    coll.objects.link(mine)  # the user put an object of theirs into our collection
    child = bpy.data.collections.new("My Props")
    coll.children.link(child)
    assert run_animate(count=4) == {"FINISHED"}
    assert "My Reflector" in bpy.data.objects and mine.users_collection == (bpy.context.scene.collection,)
    assert child.name in bpy.context.scene.collection.children


def test_failures_change_nothing_and_leave_no_images():
    run_animate()
    snapshot = datablock_names()
    with pytest.raises(RuntimeError, match="not found"):
        run_animate(maps=[MAPS[0], "/nonexistent/map.exr"])
    assert datablock_names() == snapshot
    with pytest.raises(RuntimeError, match="share frame 5"):
        run_animate(frames=(5, 5))
    assert datablock_names() == snapshot


def test_static_lamps_carry_the_map_energy_and_release_the_image():
    path = os.path.join(WORLD, "forest.exr")
    images = {i.name for i in bpy.data.images}
    assert bpy.ops.di.envmap_to_lights(filepath=path, count=50) == {"FINISHED"}
    lamps = lamps_of(scene_data.ROLE_MAP_LIGHTS)
    assert len(lamps) == 50
    rgb = sum(np.array(o.data.color) * o.data.energy for o in lamps)
    assert np.allclose(rgb, em.map_energy(em.validate(blender_pixels(path))[0]), rtol=1e-5)
    assert {i.name for i in bpy.data.images} == images  # read for its pixels only


def test_bad_map_files_through_blenders_loader_name_the_file(tmp_path):
    """A corrupt EXR, a truncated one, a map that is not 2:1 and a black map each give an
    error naming the file, change nothing, and leave no image behind."""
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
        assert datablock_names() == before, path.name


def test_cleaned_pixels_are_counted_in_the_report(tmp_path, capfd):
    """NaN, infinite and negative pixels are set to 0 (documented choice) and the report
    says how many, with the file name."""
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
    loaded = blender_pixels(path)  # bpy 4.5 may store inf as the largest half float
    bad = int((~np.isfinite(loaded) | (loaded < 0)).any(axis=-1).sum())
    assert bad >= 2
    capfd.readouterr()
    assert bpy.ops.di.envmap_to_lights(filepath=str(path), count=4) == {"FINISHED"}
    out = capfd.readouterr()
    assert f"{bad} NaN/infinite/negative pixels set to 0" in out.out + out.err
    assert "holes.exr" in out.out + out.err
