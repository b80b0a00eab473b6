"""Properties of displacement interpolation from the paper (section 3)."""
import numpy as np
import pytest

from displacement_interpolation.core import transport
from displacement_interpolation.core.errors import InterpolationError
from displacement_interpolation.core.interpolate import DisplacementInterpolation, kernel_values
from displacement_interpolation.core.manifold import Sphere, Torus


def gauss(x, mu, s):
    return np.exp(-0.5 * ((x - mu) / s) ** 2)


@pytest.fixture(scope="module")
def two_bumps():
    x = np.linspace(0, 1, 200)
    f, g = gauss(x, 0.3, 0.04), 2.0 * gauss(x, 0.7, 0.06)
    return x, f, g, DisplacementInterpolation(x, f, x, g, neighbor=10)


def test_integral_interpolates_linearly(two_bumps):
    x, f, g, di = two_bumps
    q = np.linspace(-0.5, 1.5, 20001)
    dx = q[1] - q[0]
    # Kernels cut at 8 sigma: a Riemann sum over a kernel cut where it is still 3e-4 of its
    # peak (the fit's 4 sigma) carries a position-dependent edge error of ~1e-8.
    ends = [di.evaluate(t, q, cutoff=8.0).sum() * dx for t in (0.0, 1.0)]
    for t in (0.25, 0.5, 0.8):
        got = di.evaluate(t, q, cutoff=8.0).sum() * dx
        assert got == pytest.approx((1 - t) * ends[0] + t * ends[1], rel=1e-9)
    # ... and the fits reproduce the inputs' integrals closely (RBF residual ~ 1e-3).
    assert ends[0] == pytest.approx(np.trapezoid(f, x) if hasattr(np, "trapezoid") else np.trapz(f, x), rel=1e-2)


def test_bump_translates_and_mean_moves_linearly(two_bumps):
    x, f, g, di = two_bumps
    q = np.linspace(0, 1, 2001)
    means = []
    for t in np.linspace(0, 1, 5):
        h = di.evaluate(t, q)
        means.append((h * q).sum() / h.sum())
        peaks = np.flatnonzero((h[1:-1] > h[:-2]) & (h[1:-1] > h[2:]) & (h[1:-1] > 0.05 * h.max()))
        assert len(peaks) == 1, f"t={t}: displacement interpolation keeps one bump"
        assert q[peaks[0] + 1] == pytest.approx(0.3 + 0.4 * t, abs=0.01)
    assert np.allclose(np.diff(means), np.diff(means)[0], atol=1e-3)
    blend = 0.5 * f + 0.5 * g
    peaks = np.flatnonzero((blend[1:-1] > blend[:-2]) & (blend[1:-1] > blend[2:]))
    assert len(peaks) == 2, "linear blending gives two bumps"


def test_w2_is_interpolated(two_bumps):
    _, _, _, di = two_bumps
    p0, p1 = di.particles(0.0), di.particles(1.0)
    w0, w1 = p0.mass / p0.mass.sum(), p1.mass / p1.mass.sum()
    full = np.sqrt(transport.solve(w0, w1, p0.centers, p1.centers).cost)
    for t in (0.3, 0.6):
        pt = di.particles(t)
        wt = pt.mass / pt.mass.sum()
        assert np.sqrt(transport.solve(w0, wt, p0.centers, pt.centers).cost) == pytest.approx(t * full, rel=1e-6)
        assert np.sqrt(transport.solve(wt, w1, pt.centers, p1.centers).cost) == pytest.approx((1 - t) * full, rel=1e-6)


# The bound: W2(DI, inverse CDF) <= 1e-3 of the support (measured ~4.5e-4 here).
W2_1D_BOUND = 1e-3


def test_1d_matches_inverse_cdf(two_bumps):
    x, f, g, di = two_bumps
    cdf = DisplacementInterpolation(x, f, x, g, method="inverse_cdf")
    q = np.linspace(0, 1, 4001)
    for t in (0.25, 0.5, 0.75):
        a, b = di.evaluate(t, q), cdf.evaluate(t, q)
        u = np.linspace(0.001, 0.999, 999)
        qa = np.interp(u, np.cumsum(a) / a.sum(), q)
        qb = np.interp(u, np.cumsum(b) / b.sum(), q)
        assert np.sqrt(np.mean((qa - qb) ** 2)) <= W2_1D_BOUND * (q[-1] - q[0])


def _peaks(h, q, floor):
    inner = (q > 0.1) & (q < 0.9)
    hi, qi = h[inner], q[inner]
    k = np.flatnonzero((hi[1:-1] > hi[:-2]) & (hi[1:-1] >= hi[2:]) & (hi[1:-1] > floor))
    return qi[k + 1]


def test_constant_offset_needs_bands():
    """Figure 5: a bump on a constant. One band moves the constant's mass and the result
    blends; with 2 or 3 bands the bump itself translates to the middle."""
    x = np.linspace(0, 1, 300)
    f = 1.0 + gauss(x, 0.3, 0.04)
    g = 1.0 + gauss(x, 0.7, 0.04)
    q = np.linspace(0, 1, 1001)
    one = DisplacementInterpolation(x, f, x, g, neighbor=6, bands=1).evaluate(0.5, q)
    peaks = _peaks(one, q, 1.1)
    assert len(peaks) == 2 and peaks[0] < 0.4 and peaks[1] > 0.6, f"1 band should blend, peaks {peaks}"
    assert one[np.argmin(np.abs(q - 0.5))] < 1.1
    for bands in (2, 3):
        h = DisplacementInterpolation(x, f, x, g, neighbor=6, bands=bands).evaluate(0.5, q)
        assert q[np.argmax(h)] == pytest.approx(0.5, abs=0.015), f"{bands} bands"
        assert h.max() > 1.5, "the bump keeps most of its height"
        for ghost in (0.3, 0.7):
            assert h[np.argmin(np.abs(q - ghost))] < 1.1, f"{bands} bands leave no bump at {ghost}"
        mass = h.sum() * (q[1] - q[0])
        assert mass == pytest.approx(0.5 * (f.sum() + g.sum()) * (x[1] - x[0]), rel=2e-2)


def test_signed_function_parts_move_separately():
    x = np.linspace(0, 1, 300)
    f = gauss(x, 0.25, 0.04) - 0.5 * gauss(x, 0.55, 0.04)
    g = gauss(x, 0.45, 0.04) - 0.5 * gauss(x, 0.75, 0.04)
    di = DisplacementInterpolation(x, f, x, g, neighbor=6)
    q = np.linspace(0, 1, 2001)
    for t in (0.25, 0.5, 0.75):
        h = di.evaluate(t, q)
        assert q[np.argmax(h)] == pytest.approx(0.25 + 0.2 * t, abs=0.01)
        assert q[np.argmin(h)] == pytest.approx(0.55 + 0.2 * t, abs=0.01)
        assert h.max() > 0.9 and h.min() < -0.45


def test_sphere_bump_follows_great_circle():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1500, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    c0, c1 = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    f = np.exp(-Sphere().distance(pts, c0) ** 2 / (2 * 0.2 ** 2))
    g = np.exp(-Sphere().distance(pts, c1) ** 2 / (2 * 0.2 ** 2))
    di = DisplacementInterpolation(pts, f, pts, g, manifold="sphere", neighbor=8)
    part = di.particles(0.5)
    centre = part.mass @ part.centers
    centre /= np.linalg.norm(centre)
    mid = Sphere().geodesic(c0[None], c1[None], 0.5)[0]
    assert np.degrees(np.arccos(centre @ mid)) < 3.0


def test_torus_bump_moves_the_short_way():
    x = np.linspace(0, 1, 200, endpoint=False)[:, None]
    torus = Torus([1.0])
    f = np.exp(-torus.distance(x, np.array([0.1])) ** 2 / (2 * 0.03 ** 2))
    g = np.exp(-torus.distance(x, np.array([0.9])) ** 2 / (2 * 0.03 ** 2))
    di = DisplacementInterpolation(x, f, x, g, manifold="torus", periods=[1.0], neighbor=6)
    h = di.evaluate(0.5, x)
    peak = float(x[np.argmax(h), 0])
    assert min(peak, 1 - peak) < 0.02, f"peak at {peak}: should cross the border at 0/1"
    assert h[np.abs(x[:, 0] - 0.5) < 0.1].max() < 1e-3 * h.max()


def test_rbf_fit_residual_2d():
    g = np.linspace(0, 1, 60)
    X, Y = np.meshgrid(g, g)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    f = gauss(X, 0.3, 0.08).ravel() * gauss(Y, 0.4, 0.05).ravel()
    gg = gauss(X, 0.7, 0.06).ravel() * gauss(Y, 0.6, 0.06).ravel()
    di = DisplacementInterpolation(pts, f, pts, gg, neighbor=10)
    for _, _, rf, rg in di.fit_residuals:
        assert rf <= 0.01 and rg <= 0.01
    h = di.evaluate(0.5, pts).reshape(60, 60)
    r, c = np.unravel_index(np.argmax(h), h.shape)
    assert g[c] == pytest.approx(0.5, abs=0.04) and g[r] == pytest.approx(0.5, abs=0.04)


def test_bad_interpolation_inputs():
    x = np.linspace(0, 1, 10)
    with pytest.raises(ValueError, match="values_f has 9 values for 10 samples"):
        DisplacementInterpolation(x, np.ones(9), x, np.ones(10))
    with pytest.raises(ValueError, match="t must be in"):
        DisplacementInterpolation(x, np.ones(10), x, np.ones(10)).evaluate(1.5, x)
    with pytest.raises(ValueError, match="manifold must be"):
        DisplacementInterpolation(x, np.ones(10), x, np.ones(10), manifold="hyperbolic")


def test_rbf_fit_residual_on_figure7_inputs():
    """The paper reports ~1 % residuals; our sparse NNLS must reach <= 1 % on every input."""
    import os
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "example_scenes"))
    from figures import figure7_inputs, grid_points
    from displacement_interpolation.core.interpolate import fit_rbf, kernel_values
    from displacement_interpolation.core.manifold import make_manifold
    plane = make_manifold("euclidean")
    pts = grid_points(140)
    for name, f, g, neighbor in figure7_inputs(140):
        for img in (f, g):
            fit = fit_rbf(plane, pts, img.ravel(), neighbor=neighbor)
            assert fit.residual <= 0.01, f"{name}: residual {fit.residual:.4f}"
            # The residual is what it says: recompute it from the weights.
            approx = kernel_values(plane, fit.centers, fit.sigma, pts, 4.0) @ fit.weights
            assert np.linalg.norm(approx - img.ravel()) / np.linalg.norm(img) == pytest.approx(fit.residual, abs=1e-6)


@pytest.mark.parametrize("manifold", ["euclidean", "sphere"])
def test_fast_evaluation_equals_the_direct_sum(manifold, rng):
    """evaluate() visits only the query points within each kernel's reach; it must equal the
    O(N K) sum of the same truncated Gaussians over all particles and points."""
    if manifold == "sphere":
        x = rng.normal(size=(300, 3))
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        f, g = np.exp(4 * x[:, 2]), np.exp(4 * x[:, 0])
        q = rng.normal(size=(700, 3))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
    else:
        x = rng.random((300, 2))
        f, g = np.exp(-20 * ((x - 0.3) ** 2).sum(1)), np.exp(-20 * ((x - 0.7) ** 2).sum(1))
        q = rng.random((700, 2)) * 1.2 - 0.1
    di = DisplacementInterpolation(x, f, x, g, manifold=manifold, neighbor=6)
    M = Sphere() if manifold == "sphere" else None
    for t in (0.0, 0.4, 1.0):
        part = di.particles(t)
        if M is None:
            d = np.linalg.norm(q[:, None, :] - part.centers[None], axis=-1)
        else:
            d = M.distance(q[:, None, :], part.centers[None])
        norm = di.manifold.kernel_normalization(part.sigma, q.shape[1])
        K = np.where(d <= di.cutoff * part.sigma, norm * np.exp(-0.5 * (d / part.sigma) ** 2), 0.0)
        direct = K @ (part.mass * part.sign)
        assert np.abs(di.evaluate(t, q) - direct).max() <= 1e-12 * np.abs(direct).max()
    # At the keys, h is the fitted function exactly as the fit saw it (same truncation).
    from displacement_interpolation.core.interpolate import kernel_values
    for t, side in ((0.0, "fit_f"), (1.0, "fit_g")):
        fitted = sum(pr.sign * (kernel_values(di.manifold, getattr(pr, side).centers, getattr(pr, side).sigma, q,
                                              di.cutoff) @ getattr(pr, side).weights) for pr in di.pairs)
        assert np.abs(di.evaluate(t, q) - fitted).max() <= 1e-12 * np.abs(fitted).max()


@pytest.mark.parametrize("dim", [1, 2, 3, 5])
@pytest.mark.parametrize("offset", [0.0, 1e6])
def test_native_gaussian_sum_equals_the_direct_sum(dim, offset, rng):
    """The native sum walks cell rows trimmed to each ball and uses its own exp: on scattered
    and lattice points, widths spread over 30x, points exactly at the cutoff distance (kept,
    as the direct formula keeps them) and coordinates far from the origin, it must equal
    the O(N K) sum to 1e-13, whatever the thread count (thread t of T sums kernels t, t + T,
    ... into its own accumulator)."""
    from displacement_interpolation.core import _native
    side = {1: 400, 2: 24, 3: 8, 5: 3}[dim]
    lattice = np.stack(np.meshgrid(*[np.arange(side, dtype=float)] * dim), -1).reshape(-1, dim)
    q = np.vstack([lattice, rng.random((300, dim)) * side]) + offset
    centers = np.vstack([lattice[rng.choice(len(lattice), 40)], rng.random((60, dim)) * side]) + offset
    sigma = np.where(rng.random(100) < 0.5, 1.0, np.exp(rng.uniform(np.log(0.1), np.log(3.0), 100)))
    weight = rng.normal(size=100)
    cutoff = 2.0  # integer centres, sigma 1: lattice points at distance exactly 2
    d = np.linalg.norm(q[:, None, :] - centers[None], axis=-1)
    direct = np.where(d <= cutoff * sigma, np.exp(-0.5 * (d / sigma) ** 2), 0.0) @ weight
    for threads in (1, 2, 3, 7):
        out = _native.gaussian_sum(centers, sigma, weight, q, cutoff, "euclidean", threads=threads)
        assert np.abs(out - direct).max() <= 1e-13 * np.abs(weight).sum(), threads
    on_edge = np.isclose(d, cutoff * sigma, rtol=0, atol=0).any()
    assert on_edge or offset  # the lattice really puts points on the boundary (exact at offset 0)


@pytest.mark.parametrize("widths", ["sky", "mixed", "wide"])
def test_native_gaussian_sum_on_the_sphere_equals_the_direct_sum(widths, rng):
    """On the sphere the native sum takes the angle from the squared chord by a power series
    (its loops vectorise) up to 100-degree reach, and atan2 beyond: either way it must equal
    the O(N K) sum over exact great-circle angles, for three channels at once, to 1e-12."""
    from displacement_interpolation.core import _native
    from displacement_interpolation.core.envmap import fibonacci_sphere
    q = fibonacci_sphere(3000)
    centers = rng.normal(size=(120, 3))
    centers /= np.linalg.norm(centers, axis=1, keepdims=True)
    sigma = {"sky": np.full(120, 0.04), "mixed": np.exp(rng.uniform(np.log(0.01), np.log(0.5), 120)),
             "wide": np.full(120, 0.9)}[widths]
    weight = rng.normal(size=(120, 3))
    cutoff = 3.0
    angle = 2 * np.arctan2(np.linalg.norm(q[:, None] - centers[None], axis=-1), np.linalg.norm(q[:, None] + centers[None], axis=-1))
    direct = np.where(angle <= cutoff * sigma, np.exp(-0.5 * (angle / sigma) ** 2), 0.0) @ weight
    out = _native.gaussian_sum(centers, sigma, weight, q, cutoff, "sphere")
    assert out.shape == (3000, 3)
    assert np.abs(out - direct).max() <= 1e-12 * np.abs(weight).sum(0).max()
    one = _native.gaussian_sum(centers, sigma, weight[:, 1], q, cutoff, "sphere")
    assert np.array_equal(one, out[:, 1])


def test_colour_channels_share_one_plan_and_keep_their_colours(rng):
    """Multi-channel values: one plan (on the weighted channels) moves every channel, so a
    red bump and a blue bump keep their colours on the way, each channel's integral is
    linear in t, and the keys are each channel's fit."""
    x = rng.random((900, 2))
    red, blue = np.array([1.0, 0.2, 0.1]), np.array([0.1, 0.3, 1.0])
    bump = lambda c: np.exp(-0.5 * (((x - c) ** 2).sum(1)) / 0.05 ** 2)[:, None]
    f = bump([0.25, 0.3]) * red + bump([0.3, 0.75]) * blue
    g = bump([0.75, 0.35]) * red + bump([0.7, 0.8]) * blue
    di = DisplacementInterpolation(x, f, x, g, neighbor=6, channel_weights=[0.2126, 0.7152, 0.0722])
    q = np.stack(np.meshgrid(np.linspace(-0.2, 1.2, 141), np.linspace(-0.2, 1.2, 141)), -1).reshape(-1, 2)
    dq = (1.4 / 140) ** 2
    ends = [di.evaluate(t, q, cutoff=8.0).sum(0) * dq for t in (0.0, 1.0)]
    for t in (0.3, 0.5):
        h = di.evaluate(t, q)
        assert h.shape == (q.shape[0], 3)
        assert np.allclose(di.evaluate(t, q, cutoff=8.0).sum(0) * dq, (1 - t) * ends[0] + t * ends[1], rtol=1e-6)
        for colour, (p0, p1) in ((red, ([0.25, 0.3], [0.75, 0.35])), (blue, ([0.3, 0.75], [0.7, 0.8]))):
            mid = (1 - t) * np.array(p0) + t * np.array(p1)
            k = np.argmin(((q - mid) ** 2).sum(1))
            assert np.allclose(h[k] / h[k].sum(), colour / colour.sum(), atol=0.02)   # no colour drift
    fitted = [kernel_values(di.manifold, di.pairs[0].fit_f.centers, di.pairs[0].fit_f.sigma, q, di.cutoff)
              @ di.pairs[0].channels_f[:, c] for c in range(3)]
    assert np.abs(di.evaluate(0.0, q) - np.stack(fitted, 1)).max() <= 1e-12 * np.abs(fitted).max()
    signed = DisplacementInterpolation(x, f - 0.5 * g, x, g - 0.5 * f, neighbor=6)  # both parts of each channel
    assert {p.sign for p in signed.pairs} == {1.0, -1.0}
    both, want = signed.evaluate(0.0, x), f - 0.5 * g
    assert np.linalg.norm(both - want) <= 0.1 * np.linalg.norm(want) and both.min() < 0.5 * want.min()


def test_colour_bands_move_a_feature_over_a_constant(rng):
    """The paper's section 3.4 in colour: a red bump over a constant grey moves with two
    bands (the constant is the blended band) and is half-bright at both ends with one;
    every channel's integral stays linear in t."""
    x = rng.random((1600, 2))
    grey, red = np.array([0.5, 0.5, 0.5]), np.array([1.0, 0.1, 0.05])
    bump = lambda c: np.exp(-0.5 * (((x - c) ** 2).sum(1)) / 0.05 ** 2)[:, None]  # noqa: E731
    f, g = grey + bump([0.3, 0.5]) * red, grey + bump([0.7, 0.5]) * red
    q = np.stack(np.meshgrid(np.linspace(0.05, 0.95, 91), np.linspace(0.05, 0.95, 91)), -1).reshape(-1, 2)
    mid = np.argmin(((q - [0.5, 0.5]) ** 2).sum(1))
    ends = np.argmin(((q - [0.3, 0.5]) ** 2).sum(1))
    results = {}
    for bands in (1, 2):
        di = DisplacementInterpolation(x, f, x, g, neighbor=6, bands=bands, channel_weights=[0.2126, 0.7152, 0.0722])
        h = di.evaluate(0.5, q)
        results[bands] = (h[mid, 0] - h[mid, 1], h[ends, 0] - h[ends, 1])  # red above grey: the bump
        wide = np.stack(np.meshgrid(np.linspace(-0.3, 1.3, 161), np.linspace(-0.3, 1.3, 161)), -1).reshape(-1, 2)
        whole = [di.evaluate(t, wide, cutoff=8.0).sum(0) for t in (0.0, 0.5, 1.0)]
        assert np.allclose(whole[1], 0.5 * (whole[0] + whole[2]), rtol=1e-6)
    at_mid, at_end = results[2]
    assert at_mid > 0.6 and at_end < 0.15  # two bands: the bump is half way, and has left its start
    assert results[1][0] < 0.5 * at_mid  # one band: the bump does not arrive half way
