"""Colour transfer (core.colour, the paper's §5.4): the source back at t = 0, the reference's
cluster histogram at t = 1, straight-line colour paths in between, the optimal cost against
POT where every colour is its own cluster, and clear errors for what it cannot use."""
import numpy as np
import ot
import pytest

from helpers import certified
from displacement_interpolation.core import colour


def gradient_pair(h=96, w=128, alpha=True):
    yy, xx = np.mgrid[0:h, 0:w] / np.array([h, w])[:, None, None]
    src = np.stack([xx, yy, 0.5 + 0.5 * np.sin(6 * xx)], -1)
    ref = np.stack([0.2 + 0.6 * yy ** 2, 0.8 * xx * yy, 1 - xx], -1)[: h // 2]  # another size
    if alpha:
        src = np.concatenate([src, 0.25 + 0.5 * xx[..., None]], -1)
    return src.astype(np.float32), ref.astype(np.float32)


def test_t0_is_the_source_and_size_dtype_and_alpha_are_kept():
    src, ref = gradient_pair()
    ct = colour.ColourTransfer(src, ref, clusters=500)
    assert np.array_equal(ct.at(0), src)
    out = ct.at(1)
    assert out.shape == src.shape and out.dtype == src.dtype
    assert np.array_equal(out[..., 3], src[..., 3])
    assert not np.allclose(out[..., :3], src[..., :3], atol=0.05)
    # 8-bit images stay 8-bit
    src8 = np.rint(src[..., :3] * 255).astype(np.uint8)
    ct8 = colour.ColourTransfer(src8, np.rint(ref * 255).astype(np.uint8), clusters=300)
    assert np.array_equal(ct8.at(0), src8) and ct8.at(1).dtype == np.uint8


def test_t1_hands_every_reference_cluster_its_share_and_the_pairing_is_certified():
    src, ref = gradient_pair()
    ct = colour.ColourTransfer(src, ref, clusters=2000)
    assert len(ct.source_counts) == 2000 and len(ct.reference_counts) == 2000
    n_src, n_ref = src.shape[0] * src.shape[1], ref.shape[0] * ref.shape[1]
    got = ct.assigned_counts()
    assert got.sum() == n_src
    want = ct.reference_counts * n_src / n_ref
    # each plan entry rounds its pixel share once: at most one pixel per entry of a cluster
    entries = np.bincount(ct.pairing.target, minlength=len(want))
    assert np.all(np.abs(got - want) <= entries), np.abs(got - want).max()
    certified(ct.pairing, ct.source_counts / n_src, ct.reference_counts / n_ref,
              ct.source_centroids, ct.reference_centroids)


def test_colours_move_on_straight_lines_and_the_mean_becomes_the_reference_mean():
    # values above 1 (an HDR image): nothing is clipped, so the paths are exact
    src, ref = gradient_pair(alpha=False)
    src, ref = 3.0 * src.astype(np.float64), 2.0 * ref.astype(np.float64) + 0.5
    ct = colour.ColourTransfer(src, ref, clusters=1000)
    assert not ct.display_range
    a, h, b = ct.at(0.0), ct.at(0.5), ct.at(1.0)
    assert np.allclose(h, 0.5 * (a + b), atol=1e-12)
    assert np.allclose(b.reshape(-1, 3).mean(0), ref.reshape(-1, 3).mean(0), rtol=1e-9)


def test_few_colours_move_at_the_optimal_cost_of_pot():
    # Eight colours a side, each its own cluster: the mean squared colour displacement at
    # t = 1 is the optimal transport cost between the two colour histograms.
    rng = np.random.default_rng(4)
    cs, cr = rng.random((8, 3)), rng.random((8, 3))
    src = cs[rng.integers(0, 8, size=(60, 70))]
    ref = cr[rng.choice(8, size=(50, 40), p=rng.dirichlet(np.ones(8)))]
    ct = colour.ColourTransfer(src, ref, clusters=64)
    moved = ((ct.at(1) - src) ** 2).sum(axis=2).mean()
    hs = np.array([(src.reshape(-1, 3) == c).all(1).mean() for c in cs])
    hr = np.array([(ref.reshape(-1, 3) == c).all(1).mean() for c in cr])
    pot = ot.emd2(hs, hr, ot.dist(cs, cr))
    # pixels are whole: each plan entry's share rounds by at most one pixel
    assert moved == pytest.approx(pot, rel=2e-3, abs=1e-4)


def test_more_clusters_follow_the_reference_more_closely():
    src, ref = gradient_pair(alpha=False)
    src = src + np.random.default_rng(1).normal(0, 0.02, src.shape).astype(np.float32)
    err = []
    for k in (30, 3000):
        out = colour.ColourTransfer(src, ref, clusters=k).at(1)
        # sliced W2 between the output's and the reference's colours
        rng = np.random.default_rng(0)
        dirs = rng.normal(size=(32, 3))
        dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        po, pr = out.reshape(-1, 3) @ dirs.T, ref.reshape(-1, 3) @ dirs.T
        q = np.linspace(0.005, 0.995, 199)
        err.append(np.sqrt(np.mean((np.quantile(po, q, axis=0) - np.quantile(pr, q, axis=0)) ** 2)))
    assert err[1] < 0.5 * err[0], err


@pytest.mark.parametrize("bad, match", [
    (np.zeros((4, 4, 2)), r"shape \(height, width, 3 or 4\)"),
    (np.zeros((0, 4, 3)), "shape"),
    (np.full((4, 4, 3), np.nan), "NaN or infinite"),
    (np.array([["a"]]), "real numbers"),
])
def test_bad_images_are_refused_by_name(bad, match):
    src, ref = gradient_pair()
    with pytest.raises(colour.ColourError, match=match):
        colour.ColourTransfer(bad, ref)
    with pytest.raises(colour.ColourError, match="reference image"):
        colour.ColourTransfer(src, bad)


@pytest.mark.parametrize("clusters", [0, -3, 1.5, np.nan, 10 ** 6])
def test_bad_cluster_counts_are_refused(clusters):
    src, ref = gradient_pair()
    with pytest.raises(colour.ColourError, match="clusters"):
        colour.ColourTransfer(src, ref, clusters=clusters)


@pytest.mark.parametrize("t", [-0.1, 1.5, np.nan])
def test_t_outside_0_1_is_refused(t):
    src, ref = gradient_pair()
    ct = colour.ColourTransfer(src, ref, clusters=50)
    with pytest.raises(colour.ColourError, match="t"):
        ct.at(t)


def test_a_one_colour_image_spreads_over_the_reference_clusters():
    src = np.full((10, 12, 3), 0.3)
    ref = np.random.default_rng(2).random((8, 8, 3))
    ct = colour.ColourTransfer(src, ref, clusters=100)
    assert len(ct.source_counts) == 1
    out = ct.at(1).reshape(-1, 3)
    # every pixel lands exactly on a reference cluster, each receiving its share
    nearest = np.abs(out[:, None, :] - ct.reference_centroids[None]).max(axis=2).min(axis=1)
    assert nearest.max() < 1e-12
    assert np.allclose(out.mean(0), ref.reshape(-1, 3).mean(0), atol=0.02)


def test_images_larger_than_available_memory_are_refused(monkeypatch):
    src, ref = gradient_pair()
    need = (src.shape[0] * src.shape[1] + ref.shape[0] * ref.shape[1]) * colour.BYTES_PER_PIXEL
    monkeypatch.setattr(colour, "available_memory", lambda: need // 2)
    with pytest.raises(colour.ResourceError, match=r"of 18432 pixels needs about .* GiB, but only .* GiB"):
        colour.ColourTransfer(src, ref, clusters=50)
    monkeypatch.setattr(colour, "available_memory", lambda: need)
    assert colour.ColourTransfer(src, ref, clusters=50).at(0).shape == src.shape
