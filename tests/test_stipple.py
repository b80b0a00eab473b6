"""Stippling, optimal pairing and the collision-free property."""
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from displacement_interpolation.core import _native, stipple as st


def shapes(n=256):
    yy, xx = np.mgrid[0:n, 0:n]
    a = np.ones((n, n))
    a[((xx - 0.35 * n) ** 2 + (yy - 0.5 * n) ** 2) < (0.25 * n) ** 2] = 0.1
    a[((xx - 0.7 * n) ** 2 + (yy - 0.3 * n) ** 2) < (0.12 * n) ** 2] = 0.5
    b = np.ones((n, n))
    b[(abs(xx - 0.6 * n) < 0.3 * n) & (abs(yy - 0.6 * n) < 0.15 * n)] = 0.2
    b[(abs(xx - 0.3 * n) < 0.08 * n) & (abs(yy - 0.2 * n) < 0.15 * n)] = 0.0
    return a, b


def test_stipples_count_inside_denser_where_darker_and_deterministic():
    a, _ = shapes()
    energies = []
    pts = st.stipple(a, 2000, iterations=15, seed=4, energies=energies)
    assert pts.shape == (2000, 2)
    assert (pts >= 0).all() and (pts[:, 0] <= 256).all() and (pts[:, 1] <= 256).all()
    # Local counts follow the density: correlate counts per 16x16 cell with mean darkness.
    cells = np.zeros((16, 16))
    np.add.at(cells, (np.minimum(pts[:, 1] // 16, 15).astype(int), np.minimum(pts[:, 0] // 16, 15).astype(int)), 1)
    dark = st.density(a).reshape(16, 16, 16, 16).mean(axis=(1, 3))
    assert np.corrcoef(cells.ravel(), dark.ravel())[0, 1] > 0.9
    # Lloyd's energy never increases.
    assert all(e1 <= e0 * (1 + 1e-9) for e0, e1 in zip(energies, energies[1:]))
    assert energies[-1] < energies[0]
    assert np.array_equal(pts, st.stipple(a, 2000, iterations=15, seed=4))
    assert not np.array_equal(pts, st.stipple(a, 2000, iterations=15, seed=5))


def lloyd_oracle(rho, s, pts):
    """The Lloyd step the slow way: every sample listed, its nearest point from a k-d tree."""
    h, w = rho.shape
    ys, xs = np.mgrid[0:h * s, 0:w * s]
    px = np.column_stack([(xs.ravel() + 0.5) / s, (ys.ravel() + 0.5) / s])
    weight = np.repeat(np.repeat(rho, s, 0), s, 1).ravel()
    px, weight = px[weight > 0], weight[weight > 0]
    dist, owner = cKDTree(pts).query(px)
    n = len(pts)
    return (np.bincount(owner, weight, n), np.bincount(owner, weight * px[:, 0], n),
            np.bincount(owner, weight * px[:, 1], n), float(np.sum(weight * dist ** 2)))


def test_lloyd_step_is_the_exact_nearest_point_partition(rng):
    """The native step against listing every sample: random images with empty regions,
    supersampling 1-3, points inside, outside the image and in a 0.01-px cluster; the same
    sums to the last bits whatever the thread count."""
    for trial in range(24):
        h, w = (int(v) for v in rng.integers(1, 70, 2))
        s, n = int(rng.integers(1, 4)), int(rng.integers(1, 300))
        rho = rng.random((h, w)) * (rng.random((h, w)) > rng.random())
        rho[rng.integers(h), rng.integers(w)] = 1.0
        kind = trial % 3
        pts = (rng.random((n, 2)) * [w, h] if kind == 0 else
               rng.random((n, 2)) * [3 * w, 3 * h] - [w, h] if kind == 1 else
               rng.random((n, 2)) * 0.01 + [0.1 * w, 0.9 * h])
        got = _native.lloyd_sums(rho, s, pts, threads=1)
        want = lloyd_oracle(rho, s, pts)
        for g, r in zip(got[:3], want[:3]):
            np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-9)
        assert got[3] == pytest.approx(want[3], rel=1e-10)
        for threads in (2, 3):
            again = _native.lloyd_sums(rho, s, pts, threads=threads)
            assert all(np.array_equal(x, y) for x, y in zip(got, again))


def test_lloyd_step_gives_ties_to_the_lowest_index():
    """A lattice of points with every sample on cell borders tied, and repeated points: each
    sample goes to the lowest-indexed nearest point (as argmin over all points), a repeat owns
    nothing, and the masses add up to the image's."""
    pts = np.array([[x, y] for y in range(0, 41, 4) for x in range(0, 41, 4)], float)
    pts = np.concatenate([pts[::-1], pts[:20]])
    mass, _, _, _ = _native.lloyd_sums(np.ones((40, 40)), 2, pts)
    ys, xs = np.mgrid[0:80, 0:80]
    samples = np.column_stack([(xs.ravel() + 0.5) / 2, (ys.ravel() + 0.5) / 2])
    owner = (((samples[:, None, :] - pts[None]) ** 2).sum(-1)).argmin(1)
    assert np.array_equal(mass, np.bincount(owner, minlength=len(pts)).astype(float))
    assert (mass[-20:] == 0).all() and mass.sum() == 80 * 80
    # Samples exactly half way between two points (x = 2.5 between 2 and 3 at s = 1).
    mass, _, _, _ = _native.lloyd_sums(np.ones((1, 5)), 1, np.array([[3.0, 0.5], [2.0, 0.5]]))
    assert mass.tolist() == [3.0, 2.0]  # the tied sample at 2.5 goes to point 0


def test_pairing_is_optimal_and_collision_free_greedy_is_not():
    a, b = shapes()
    pa = st.stipple(a, 1500, iterations=10, seed=1)
    pb = st.stipple(b, 1500, iterations=10, seed=2)
    perm = st.pair(pa, pb)
    C = ((pa[:, None] - pb[None]) ** 2).sum(-1)
    r, c = linear_sum_assignment(C)
    assert C[np.arange(1500), perm].sum() == pytest.approx(C[r, c].sum(), rel=1e-9)
    sep, hits = st.min_separation(pa, pb[perm], radius=0.5)
    assert sep > 0 and hits == 0
    greedy = st.greedy_pair(pa, pb)
    gsep, ghits = st.min_separation(pa, pb[greedy], radius=0.5)
    assert ghits > 0
    assert st.kinetic_energy(pa, pb[greedy]) / st.kinetic_energy(pa, pb[perm]) >= 1.5


def test_min_separation_is_exact_against_brute_force(rng):
    a = rng.random((60, 2)) * 10
    b = rng.random((60, 2)) * 10
    sep, _ = st.min_separation(a, b, radius=0.1)
    t = np.linspace(0, 1, 20001)
    best = np.inf
    for i in range(60):
        for j in range(i + 1, 60):
            r = (a[i] - a[j])[None] + t[:, None] * ((b[i] - a[i]) - (b[j] - a[j]))[None]
            best = min(best, np.linalg.norm(r, axis=1).min())
    # Sampling t can only overestimate, by at most (relative speed) * dt / 2.
    vmax = np.linalg.norm(b - a, axis=1).max() * 2
    assert best - vmax / 20000 / 2 - 1e-12 <= sep <= best + 1e-12


def test_bad_stipple_inputs():
    with pytest.raises(st.StippleError, match="blank"):
        st.stipple(np.ones((32, 32)), 10)
    with pytest.raises(st.StippleError, match="count must be"):
        st.stipple(np.zeros((32, 32)), 0)
    with pytest.raises(st.StippleError, match="equal counts: 3 and 4"):
        st.pair(np.zeros((3, 2)), np.zeros((4, 2)))
    with pytest.raises(st.StippleError, match=r"image must be a 2-D or 3-D array, got shape \(2, 2, 2, 2\)"):
        st.density(np.zeros((2, 2, 2, 2)))
    with pytest.raises(st.StippleError, match=r"expected a 2-D greyscale or \(H, W, 3/4\) image"):
        st.density(np.zeros((2, 2, 5)))


def test_20k_warp_between_different_images_is_collision_free():
    """The paper's claim at the size users want: an optimal 20k-stipple warp has positive
    minimum separation over all t (0.04 px measured; stipple spacing ~3.6 px); the greedy
    nearest-neighbour warp of the same stipples collides (separation exactly 0 for
    thousands of pairs) and costs at least 1.5x the kinetic energy. Collision radius 0.01 px."""
    a, b = shapes(512)
    pa = st.stipple(a, 20000, iterations=6, seed=1)
    pb = st.stipple(b, 20000, iterations=6, seed=2)
    perm = st.pair(pa, pb)
    assert np.unique(perm).size == 20000
    sep, hits = st.min_separation(pa, pb[perm], radius=0.01)
    assert sep > 0 and hits == 0, f"optimal warp: separation {sep}, {hits} collisions"
    greedy = st.greedy_pair(pa, pb)
    gsep, ghits = st.min_separation(pa, pb[greedy], radius=0.01)
    assert ghits > 0 and gsep < sep
    assert st.kinetic_energy(pa, pb[greedy]) / st.kinetic_energy(pa, pb[perm]) >= 1.5


def test_line_orientations_follow_stripes():
    """Line stipples lie along the image's structure: vertical stripes give vertical lines,
    diagonal stripes diagonal ones."""
    yy, xx = np.mgrid[0:128, 0:128].astype(float)
    pts = np.column_stack([np.linspace(20, 108, 50), np.linspace(30, 100, 50)])
    vertical = 0.5 + 0.5 * np.sin(xx / 3.0)            # varies along x: stripes run along y
    ang = st.orientations(vertical, pts)
    assert np.all(np.abs(np.cos(ang)) < 0.05)            # lines point up/down
    diagonal = 0.5 + 0.5 * np.sin((xx + yy) / 3.0)
    ang = st.orientations(diagonal, pts)
    # In the y-up plane the stripes of sin(x + y_down) run along (1, 1) / sqrt(2).
    d = np.column_stack([np.cos(ang), np.sin(ang)])
    assert np.all(np.abs(np.abs(d @ np.array([1.0, 1.0])) / np.sqrt(2) - 1.0) < 0.01)
