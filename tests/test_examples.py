"""The example scenes (what `make demo` runs) at a tiny size: they build, animate, render
and write their labelled sheets and playable animations."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers import ROOT  # noqa: E402


def movie_frames(path):
    clip = bpy.data.movieclips.load(path)
    try:
        return clip.frame_duration, tuple(clip.size)
    finally:
        bpy.data.movieclips.remove(clip)


def sheet(path):
    img = bpy.data.images.load(path)
    try:
        px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(px)
        return tuple(img.size), px.reshape(img.size[1], img.size[0], 4)
    finally:
        bpy.data.images.remove(img)


def test_demo_runs_and_writes_its_sheets_and_animations(tmp_path):
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "example_scenes", "run_all.py"), "--out", str(tmp_path),
                           "--quick"], capture_output=True, text=True, timeout=1200, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    sun = tmp_path / "sun_motion"
    # Day: three rows (ours, cross-fade, sky model) of three shots, 64 x 36 renders.
    size, px = sheet(str(sun / "day_comparison.png"))
    assert size[0] > 3 * 64 and size[1] > 3 * 36
    assert px[..., :3].std() > 0.05  # renders and labels, not a blank sheet
    assert movie_frames(str(sun / "day_animation.mp4"))[0] == 5  # --quick: five frames, ours | cross-fade
    assert (sun / "bundled_comparison.png").is_file()
    size, px = sheet(str(sun / "moving_sky.png"))  # two rows (Moving Sky, cross-fade) of three 64 x 36 renders
    assert size[0] > 3 * 64 and size[1] > 2 * 36 and px[..., :3].std() > 0.05
    assert movie_frames(str(sun / "moving_sky.mp4"))[0] == 5
    assert len(list((sun / "moving_sky_di_sky").glob("sky_*.exr"))) == 5  # the motion layers, next to the .blend
    assert "held-out sky" in proc.stdout and "sun error" in proc.stdout
    warp = tmp_path / "stipple_warp"
    assert movie_frames(str(warp / "animation.mp4"))[0] == 4
    size, px = sheet(str(warp / "contact_sheet.png"))
    assert size[0] > 3 * 64 and px[..., :3].min() < 0.3  # dark stipples on the white card
    for name in ("fig2_two_gaussians", "fig5_bands", "fig7_translation", "fig7_sharp"):
        assert (tmp_path / "figures" / f"{name}.png").is_file()
    # the paper's other applications: the BRDF slices (three rows of five) and value functions
    size, px = sheet(str(tmp_path / "brdf" / "fig8_slices.png"))
    assert size[0] > 5 * 48 and size[1] > 3 * 48 and px[..., :3].std() > 0.1
    w2 = json.load(open(tmp_path / "brdf" / "fig9.json"))["rows"]
    assert all(r["w2_ours"] < r["w2_linear"] for r in w2)
    assert (tmp_path / "brdf" / "fig9_w2.png").is_file()
    scores = json.load(open(tmp_path / "value_functions" / "fig12.json"))
    half = [r for r in scores if r["t"] == 0.5][0]
    assert half["ours"] > half["linear_reward"]
    size, _ = sheet(str(tmp_path / "value_functions" / "fig11_paths.png"))
    assert size[0] > 5 * 170
