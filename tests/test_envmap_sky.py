"""Real inputs: skies baked from Blender's own sky model (Nishita on 4.5, multiple scattering
on 5.x) through an equirectangular camera, at known sun positions."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import sky_bake  # noqa: E402  (example_scenes/, on the path from conftest)
from displacement_interpolation.core import envmap as em  # noqa: E402
from displacement_interpolation.core.manifold import Sphere  # noqa: E402


def sun_direction(elevation, rotation):
    az = math.pi / 2 - rotation  # Blender's sun_rotation r is azimuth 90 deg - r
    return np.array([math.cos(elevation) * math.cos(az), math.cos(elevation) * math.sin(az), math.sin(elevation)])


def bake_sky(direction, path):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    return em.load(sky_bake.bake_sky(direction, path))


dominant = em.dominant_direction


def angle_deg(a, b):
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def test_baked_sky_sun_is_found(tmp_path):
    for k, (el, rot) in enumerate([(30, 40), (12, -100), (55, 170)]):
        truth = sun_direction(math.radians(el), math.radians(rot))
        lights = em.extract_lights(bake_sky(truth, tmp_path / f"s{k}.exr"), 64)
        # Measured 0.01-0.06 degrees on bpy 4.5 and 5.3 (a 4-degree sun on a 256 x 128 bake).
        assert angle_deg(dominant(lights), truth) < 0.2


def test_interpolated_sun_matches_a_held_out_sky(tmp_path):
    """Keys at two sun positions 60 degrees apart; at t = 0.5 the lamps' sun must sit where a
    sky baked at the in-between position (never given to the interpolation) has its sun."""
    d0 = sun_direction(math.radians(20), math.radians(-30))
    d1 = Sphere().geodesic(d0[None], sun_direction(math.radians(20), math.radians(60))[None], 1.0)[0]
    held_out = Sphere().geodesic(d0[None], d1[None], 0.5)[0]
    keys = [em.extract_lights(bake_sky(d, tmp_path / f"k{k}.exr"), 64) for k, d in enumerate((d0, d1))]
    truth = dominant(em.extract_lights(bake_sky(held_out, tmp_path / "mid.exr"), 64))
    mid = em.interpolate_lights(*keys).at(0.5)
    assert angle_deg(dominant(mid), truth) <= 0.18  # measured 0.055 (bpy 4.5) and 0.059 degrees (5.3)


def test_a_lamp_budget_keeps_the_sun_on_its_path(tmp_path):
    """"Lights: 64" is the scene's lamp count: for two and for three keys the chained paths
    number at most 64, and half way between two baked skies the lamps' sun is within 2
    degrees of the great-circle midpoint (measured 0.05-0.1 degrees)."""
    suns = [sun_direction(math.radians(el), math.radians(rot)) for el, rot in ((20, -30), (35, 40), (15, 120))]
    keys = [em.summarize(bake_sky(d, tmp_path / f"b{k}.exr")) for k, d in enumerate(suns)]
    for count in (2, 3):
        paths, per_map = em.interpolate_within(lambda n: [em.extract_lights(k, n) for k in keys[:count]], 64, count)
        assert paths.lamps <= 64 and per_map >= 64 // count
        for k in range(count - 1):
            midpoint = Sphere().geodesic(suns[k][None], suns[k + 1][None], 0.5)[0]
            assert angle_deg(dominant(paths.at(k + 0.5)), midpoint) <= 2.0
