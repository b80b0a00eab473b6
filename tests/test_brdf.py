"""BRDF interpolation (the paper's §5.2): the Ashikhmin-Shirley model's own properties, and
on its two brushed metals (anisotropy 0 and 60 degrees) displacement interpolation lands
closer to the model at the in-between angle than linear blending, with W2 to the inputs
linear in t and energy never above the blend's (the log remap's guarantee)."""
import numpy as np
import pytest

from displacement_interpolation.core import brdf
from displacement_interpolation.core.errors import InterpolationError


def test_the_model_is_reciprocal_and_reflects_less_than_it_receives():
    dirs = brdf.hemisphere(3000)
    rng = np.random.default_rng(0)
    wi = dirs[rng.integers(0, len(dirs), 50)]
    wo = dirs[rng.integers(0, len(dirs), 50)]
    forward = brdf.ashikhmin_shirley(wi, wo, 400, 20, 0.9, angle_deg=30)
    backward = brdf.ashikhmin_shirley(wo, wi, 400, 20, 0.9, angle_deg=30)
    assert np.allclose(forward, backward, rtol=1e-12)
    for elevation in (20, 45, 80):
        albedo = (brdf.ashikhmin_shirley(brdf.direction(elevation), dirs, 400, 20, 0.9) * dirs[:, 2]).sum() \
            * 2 * np.pi / len(dirs)
        assert 0 < albedo < 1
    # the highlight is where the mirror direction is
    wi = brdf.direction(45, 0)
    peak = dirs[np.argmax(brdf.ashikhmin_shirley(wi, dirs, 400, 20, 0.9))]
    assert np.degrees(np.arccos(np.clip(peak @ brdf.direction(45, 180), -1, 1))) < 5


@pytest.fixture(scope="module")
def validation():
    return brdf.anisotropic_validation(times=(0.25, 0.5, 0.75), samples=2000)


def test_ours_is_closer_to_the_reference_than_linear_blending(validation):
    for row in validation["rows"]:
        assert row["w2_ours"] < row["w2_linear"]
        assert row["ratio"] > 1.5, row  # the paper: up to 1.8x


def test_w2_to_the_inputs_is_linear_in_t(validation):
    for row in validation["rows"]:
        assert abs(row["log_to_a"] - row["t"]) < 0.02, row
        assert abs(row["log_to_b"] - (1 - row["t"])) < 0.02, row


def test_energy_never_above_the_inputs_blend(validation):
    si = validation["slices"]
    ends = si.at(0.0).sum(), si.at(1.0).sum()  # the inputs as fitted
    for row in validation["rows"]:
        t = row["t"]
        assert si.at(t).sum() <= (1 - t) * ends[0] + t * ends[1], row  # the concave remap's guarantee
        assert row["energy"] > 0.85, row  # and what it costs (the paper: 0.1-2 % on its BRDFs)


def test_the_ends_are_the_inputs_fits(validation):
    si, dirs = validation["slices"], validation["directions"]
    a = validation["model"](0.0, dirs)
    b = validation["model"](60.0, dirs)
    for t, ref in ((0.0, a), (1.0, b)):
        got = si.remapped(t)
        fit = si.di.pairs[0].fit_f if t == 0 else si.di.pairs[0].fit_g
        assert np.linalg.norm(got - np.log1p(ref)) <= 1.05 * fit.residual * np.linalg.norm(np.log1p(ref)) + 1e-9


def test_bad_slices_are_refused():
    dirs = brdf.hemisphere(50)
    with pytest.raises(InterpolationError, match=">= 0"):
        brdf.SliceInterpolation(dirs, -np.ones(50), np.ones(50))
    with pytest.raises(InterpolationError, match=r"\(n, 3\)"):
        brdf.SliceInterpolation(dirs[:, :2], np.ones(50), np.ones(50))
    with pytest.raises(InterpolationError, match="positive mass"):
        brdf.w2(dirs, np.zeros(50), np.ones(50))
