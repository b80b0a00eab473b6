"""Transfer Colours inside bpy, driven as a click would (the panel's images, the button with
no arguments): a new packed image with the source's size and alpha, the source at factor 0,
the reference's mean colour at factor 1, the two inputs untouched, reruns replacing only
their own image, an image sequence over a frame range, and errors that leave nothing."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import displacement_interpolation as di  # noqa: E402
from displacement_interpolation.addon import scene_data  # noqa: E402
from displacement_interpolation.core import colour  # noqa: E402


def pixels(img):
    w, h = img.size
    buf = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)[::-1]


def make_image(name, px, float_buffer):
    h, w = px.shape[:2]
    img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=float_buffer)
    img.pixels.foreach_set(np.ascontiguousarray(px[::-1], dtype=np.float32).ravel())
    return img


@pytest.fixture()
def scene_images():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    yy, xx = np.mgrid[0:48, 0:64] / np.array([48.0, 64.0])[:, None, None]
    src = np.stack([xx, yy, 0.5 + 0.4 * np.sin(6 * xx), 0.3 + 0.6 * xx], -1)
    ref = np.stack([0.9 - 0.5 * yy, 0.2 + 0.3 * xx * yy, 0.1 + 0.2 * xx, np.ones_like(xx)], -1)[:40, :50]
    a = make_image("Photo", src, float_buffer=False)
    b = make_image("Palette", ref, float_buffer=False)
    st = bpy.context.scene.di_settings
    st.colour_source, st.colour_reference, st.colour_clusters = a, b, 800
    yield a, b
    di.unregister()


def test_the_panels_button_makes_a_packed_image_with_the_references_colours(scene_images):
    a, b = scene_images
    before_a, before_b = pixels(a).copy(), pixels(b).copy()
    assert bpy.ops.di.transfer_colours() == {"FINISHED"}
    out = bpy.data.images["Photo to Palette"]
    assert scene_data.owned(out, scene_data.ROLE_COLOURS) and out.packed_file is not None
    got = pixels(out)
    assert got.shape == before_a.shape
    assert np.abs(got[..., 3] - before_a[..., 3]).max() <= 0.5 / 255 + 1e-6  # alpha kept
    # factor 1: the reference's colour distribution (its mean, to byte rounding and clipping)
    assert np.abs(got[..., :3].reshape(-1, 3).mean(0) - before_b[..., :3].reshape(-1, 3).mean(0)).max() < 0.01
    assert np.abs(got[..., :3] - before_a[..., :3]).max() > 0.2
    # the library's result, byte for byte
    lib = colour.ColourTransfer(before_a, before_b, 800).at(1.0)
    assert np.abs(got - np.rint(lib * 255) / 255).max() <= 1.0 / 255 + 1e-6
    assert np.array_equal(pixels(a), before_a) and np.array_equal(pixels(b), before_b)  # inputs untouched


def test_factor_0_gives_the_source_and_reruns_replace_only_their_own_image(scene_images):
    a, _ = scene_images
    bpy.context.scene.di_settings.colour_factor = 0.0
    assert bpy.ops.di.transfer_colours() == {"FINISHED"}
    assert np.abs(pixels(bpy.data.images["Photo to Palette"]) - pixels(a)).max() <= 0.5 / 255 + 1e-6
    count = len(bpy.data.images)
    assert bpy.ops.di.transfer_colours(factor=0.5) == {"FINISHED"}
    assert len(bpy.data.images) == count  # the same image, updated
    # a user's own image of that name is never overwritten
    mine = bpy.data.images["Photo to Palette"]
    del mine[scene_data.OWNER_KEY]
    kept = pixels(mine).copy()
    assert bpy.ops.di.transfer_colours(factor=1.0) == {"FINISHED"}
    assert np.array_equal(pixels(mine), kept) and len(bpy.data.images) == count + 1


def test_a_float_source_and_a_byte_reference_are_compared_in_one_encoding(scene_images):
    _, b = scene_images
    yy, xx = np.mgrid[0:32, 0:32] / 32.0
    lin = make_image("Render", np.stack([xx ** 2.2, yy ** 2.2, 0.2 * np.ones_like(xx), np.ones_like(xx)], -1), True)
    assert bpy.ops.di.transfer_colours(source=lin.name) == {"FINISHED"}
    out = bpy.data.images["Render to Palette"]
    assert out.is_float
    ref_linear = pixels(b)[..., :3]
    ref_linear = np.where(ref_linear <= 0.04045, ref_linear / 12.92, ((ref_linear + 0.055) / 1.055) ** 2.4)
    assert np.abs(pixels(out)[..., :3].reshape(-1, 3).mean(0) - ref_linear.reshape(-1, 3).mean(0)).max() < 0.01


def test_a_sequence_is_written_next_to_the_blend_and_plays_from_source_to_reference(scene_images, tmp_path):
    a, _ = scene_images
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))
    assert bpy.ops.di.transfer_colours(sequence=True, frame_start=3, frame_end=7) == {"FINISHED"}
    folder = tmp_path / "shot_di_colours"
    files = sorted(os.listdir(folder))
    assert files == [f"Photo_to_Palette_{f:04d}.png" for f in range(3, 8)]
    seq = [img for img in bpy.data.images if img.source == "SEQUENCE"]
    assert len(seq) == 1 and scene_data.owned(seq[0], scene_data.ROLE_COLOURS)
    first = bpy.data.images.load(str(folder / files[0]))
    assert np.abs(pixels(first) - pixels(a)).max() <= 0.5 / 255 + 1e-6
    last = bpy.data.images.load(str(folder / files[-1]))
    assert np.abs(pixels(last) - pixels(a)).max() > 0.2


@pytest.mark.parametrize("kwargs, message", [
    ({"source": "Nothing"}, "no image named 'Nothing'"),
    ({"sequence": True, "frame_start": 5, "frame_end": 5}, "Frame End after Frame Start"),
    ({"sequence": True}, "save the .blend first"),
])
def test_bad_requests_are_refused_and_leave_nothing(scene_images, kwargs, message, capsys):
    count = len(bpy.data.images)
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.di.transfer_colours(**kwargs)
    assert len(bpy.data.images) == count


def test_without_a_chosen_source_the_operator_asks_for_one(scene_images):
    bpy.context.scene.di_settings.colour_source = None
    with pytest.raises(RuntimeError, match="choose a source image"):
        bpy.ops.di.transfer_colours()


def test_the_saved_blend_holds_the_latest_result(scene_images, tmp_path):
    a, _ = scene_images
    assert bpy.ops.di.transfer_colours(factor=1.0) == {"FINISHED"}
    assert bpy.ops.di.transfer_colours(factor=0.0) == {"FINISHED"}  # the same image, updated and repacked
    src = pixels(a).copy()
    path = str(tmp_path / "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    out = bpy.data.images["Photo to Palette"]
    assert out.packed_file is not None
    assert np.abs(pixels(out) - src).max() <= 0.5 / 255 + 1e-6
