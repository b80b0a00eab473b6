"""Radiance .hdr files written by Blender itself (run-length encoded) read by the core's own
reader exactly as Blender's loader reads them, in both vertical orientations."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers import blender_pixels  # noqa: E402
from displacement_interpolation.core import envmap as em  # noqa: E402


def blender_hdr(path, w=256, h=128):
    rng = np.random.default_rng(7)
    px = np.ones((h, w, 4), np.float32)
    px[..., :3] = rng.random((h, w, 3)) * 20
    px[40:80, 10:200, :3] = [3.0, 2.0, 0.5]       # long runs for the encoder
    px[20:23, 50:53, :3] = 30000.0                # a sun
    img = bpy.data.images.new("hdr", w, h, float_buffer=True)
    img.pixels.foreach_set(px.ravel())
    img.filepath_raw, img.file_format = str(path), "HDR"
    img.save()
    bpy.data.images.remove(img)
    return path


def test_blender_written_hdr_matches_blenders_loader(tmp_path):
    path = blender_hdr(tmp_path / "blender.hdr")
    data = path.read_bytes()
    head_end = data.index(b"\n\n") + 2
    body_start = data.index(b"\n", head_end) + 1
    assert data[head_end:body_start].startswith(b"-Y 128 +X 256")
    assert data[body_start:body_start + 2] == b"\x02\x02", "Blender writes run-length encoded scanlines"
    ours = em.load(path)
    theirs = blender_pixels(path)
    assert ours.shape == theirs.shape == (128, 256, 3)
    assert np.allclose(ours, theirs, rtol=1e-6, atol=0), np.abs(ours - theirs).max()
    # The same scanlines stored bottom-up ("+Y"), as other writers do.
    lines, pos = [], body_start
    for _ in range(128):  # split the RLE stream into its scanlines by decoding run lengths
        start, pos = pos, pos + 4
        for _c in range(4):
            x = 0
            while x < 256:
                count = data[pos]
                pos += 1
                if count > 128:
                    x, pos = x + count - 128, pos + 1
                else:
                    x, pos = x + count, pos + count
        lines.append(data[start:pos])
    assert pos == len(data)
    flipped = tmp_path / "bottom_up.hdr"
    flipped.write_bytes(data[:head_end] + b"+Y 128 +X 256\n" + b"".join(reversed(lines)))
    assert np.array_equal(em.load(flipped), ours)
