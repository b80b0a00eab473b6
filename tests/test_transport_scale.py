"""Exact transport at scale: k-d tree pricing must still give certified optima.

The certificate is checked by transport.verify, independently of the solver, over all n*m
pairs in row chunks (never a full n x m matrix in memory).
"""
import numpy as np
import ot
import pytest

from helpers import certified, random_masses
from displacement_interpolation.core import _native, transport as tr


def test_20k_uniform_assignment_certified(rng):
    n = 20000
    x, y = rng.random((n, 2)), rng.random((n, 2))
    a = np.full(n, 1.0 / n)
    res = tr.solve(a, a, x, y)
    certified(res, a, a, x, y)
    # An assignment: every source goes whole to one target.
    assert len(res.source) == n and np.unique(res.target).size == n


def test_20k_two_different_shapes_certified(rng):
    """Structured: a ring against two blobs (the optimal map is far from the identity)."""
    n = 20000
    t = rng.random(n) * 2 * np.pi
    x = np.c_[np.cos(t), np.sin(t)] * (1 + 0.05 * rng.normal(size=(n, 1)))
    y = np.r_[rng.normal(size=(n // 2, 2)) * 0.2 + [-1.5, 0.3], rng.normal(size=(n - n // 2, 2)) * 0.3 + [1.2, -0.4]]
    a = np.full(n, 1.0 / n)
    res = tr.solve(a, a, x, y)
    certified(res, a, a, x, y)


def test_random_masses_match_pot_and_certify(rng):
    n, m = 3000, 3700
    x, y, a, b = random_masses(rng, n, m, 0.01)
    res = tr.solve(a, b, x, y)
    certified(res, a, b, x, y)
    pot = ot.emd2(a, b, ot.dist(x, y), numItermax=10**8)
    assert abs(res.cost - pot) <= 1e-9 * pot


ADVERSARIAL = ["lattice ties", "duplicates", "one heavy source", "far clusters", "collinear"]


@pytest.mark.parametrize("case", ADVERSARIAL)
def test_adversarial_structure(case, rng):
    n = 2500
    x, y = rng.random((n, 2)), rng.random((n, 2))
    a = np.full(n, 1.0 / n)
    b = a.copy()
    if case == "lattice ties":
        # Integer grid points: huge numbers of equal costs, many coincident points.
        x, y = np.floor(x * 12), np.floor(y * 12)
    elif case == "duplicates":
        x = np.repeat(x[: n // 10], 10, axis=0)
        y[: n // 2] = y[0]
    elif case == "one heavy source":
        a = rng.random(n) * 1e-3
        a[17] = 1.0
        a /= a.sum()
    elif case == "far clusters":
        x[: n // 3] += 1e4
        y[-n // 4:] -= [3e3, 7e3]
    elif case == "collinear":
        x[:, 1] = 0.0
        y[:, 1] = 0.0
    res = tr.solve(a, b, x, y)
    certified(res, a, b, x, y)
    pot = ot.emd2(a, b, ot.dist(x, y), numItermax=10**8)
    assert abs(res.cost - pot) <= 1e-9 * max(pot, 1e-300)


def test_sphere_5k_certified(rng):
    n = 5000
    x = rng.normal(size=(n, 3))
    y = rng.normal(size=(n, 3)) + [0.0, 0.0, 1.5]
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    a = np.full(n, 1.0 / n)
    res = tr.solve(a, a, x, y, metric="sphere")
    certified(res, a, a, x, y, metric="sphere")


@pytest.mark.parametrize("p", [1.0, 1.5, 2.0])
def test_torus_with_unwrapped_coordinates(p, rng):
    """Coordinates far outside one period: the tree works on wrapped copies, costs on the raw."""
    n, m = 1500, 1800
    periods = np.array([2.0, 5.0])
    x = rng.random((n, 2)) * 40 - 20
    y = rng.random((m, 2)) * 40 - 20
    a, b = rng.random(n) + 0.1, rng.random(m) + 0.1
    a, b = a / a.sum(), b / b.sum()
    res = tr.solve(a, b, x, y, metric="torus", periods=periods, p=p)
    certified(res, a, b, x, y, metric="torus", periods=periods, p=p)
    C = tr.cost_matrix(x, y, metric="torus", periods=periods, p=p)
    pot = ot.emd2(a, b, C, numItermax=10**8)
    assert abs(res.cost - pot) <= 1e-9 * pot


@pytest.mark.parametrize("p", [1.0, 1.5])
def test_euclidean_power_tree_pricing(p, rng):
    n = 3000
    x, y = rng.random((n, 3)), rng.random((n, 3)) * [2.0, 1.0, 0.5]
    a = np.full(n, 1.0 / n)
    res = tr.solve(a, a, x, y, metric="euclidean", p=p)
    certified(res, a, a, x, y, metric="euclidean", p=p)
    pot = ot.emd2(a, a, tr.cost_matrix(x, y, metric="euclidean", p=p), numItermax=10**8)
    assert abs(res.cost - pot) <= 1e-9 * pot


def test_multiscale_start_is_used_and_cuts_pivots(rng):
    """Non-uniform masses: the refined coarse optimum is the starting basis (a cold start
    would need several times the pivots); the certificate is the same."""
    n = 6000
    x, y, a, b = random_masses(rng, n, n, 0.01)
    warm = tr.solve(a, b, x, y)
    cold = tr.solve(a, b, x, y, multiscale=False)
    assert warm.warm_started and not cold.warm_started
    assert warm.cost == pytest.approx(cold.cost, rel=1e-12)
    assert warm.iterations < 0.5 * cold.iterations, (warm.iterations, cold.iterations)
    certified(warm, a, b, x, y)


def _median_split_cells(pts, size):
    """The multiscale cells by the rule, in numpy (the oracle): every round, each cell of
    more than `size` points is ordered stably along its widest extent and split at
    floor(count / 2), moved to the nearest boundary between different values there (the
    lower when both are as near), unless the whole cell has the median's value."""
    n = pts.shape[0]
    order, group = np.arange(n), np.zeros(n, np.intp)
    for _ in range(max(0, int(np.ceil(np.log2(n / size))))):
        pos = pts[order]
        starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
        sizes = np.diff(np.r_[starts, n])
        cell = np.repeat(np.arange(starts.size), sizes)
        widest = np.argmax(np.maximum.reduceat(pos, starts, axis=0) - np.minimum.reduceat(pos, starts, axis=0), axis=1)
        by = np.lexsort((pos[np.arange(n), widest[cell]], cell))
        order, key = order[by], pos[by, widest[cell]]
        half = sizes // 2
        at = key[starts + half]
        below = np.add.reduceat((key < at[cell]).astype(np.intp), starts)
        upto = np.add.reduceat((key <= at[cell]).astype(np.intp), starts)
        lower = (below > 0) & ((half - below <= upto - half) | (upto == sizes))
        cut = np.where((below == 0) & (upto == sizes), half, np.where(lower, below, upto))
        cut[sizes <= size] = 0  # left whole
        group = 2 * cell + (np.arange(n) - np.repeat(starts, sizes) >= np.repeat(cut, sizes))
    labels = np.empty(n, np.intp)
    labels[order] = np.unique(group, return_inverse=True)[1]
    return labels


def _north_west_by_fractions(cell_a, key_a, mass_a, cell_b, key_b, mass_b, cells):
    """The north-west corner rule in every cell at once, in numpy (the oracle): both lists
    as positions cell + fraction of the cell's mass, pieces between the merged breakpoints."""
    tot = np.bincount(cell_a, weights=mass_a, minlength=cells)
    tot_b = np.bincount(cell_b, weights=mass_b, minlength=cells)
    mass_b = mass_b * (tot[cell_b] / np.where(tot_b[cell_b] > 0, tot_b[cell_b], 1.0))
    ends = []
    for cell, key, mass in ((cell_a, key_a, mass_a), (cell_b, key_b, mass_b)):
        order = np.lexsort((key, cell))
        c, m = cell[order], mass[order]
        cum = np.cumsum(m)
        first = np.r_[True, c[1:] != c[:-1]]
        base = np.maximum.accumulate(np.where(first, cum - m, 0.0))
        # Positions on one line: cell index + the fraction of its mass, so both lists end
        # each cell exactly at cell + 1 and no piece straddles two cells.
        frac = np.minimum((cum - base) / np.maximum(tot[c], 1e-300), 1.0)
        last = np.r_[c[1:] != c[:-1], True]
        frac[last] = 1.0
        ends.append((order, c + frac))
    (oa, ea), (ob, eb) = ends
    bp = np.union1d(ea, eb)
    piece_cell = np.ceil(bp).astype(np.intp) - 1          # a piece ending at bp lies in (c, c + 1]
    lo = np.maximum(np.r_[-1.0, bp[:-1]], piece_cell)     # and starts no earlier than its cell
    mid = 0.5 * (lo + bp)
    ia = np.minimum(np.searchsorted(ea, mid), ea.size - 1)
    ib = np.minimum(np.searchsorted(eb, mid), eb.size - 1)
    mass = (bp - lo) * tot[np.clip(piece_cell, 0, cells - 1)]
    keep = (mass > 0) & (piece_cell >= 0) & (piece_cell < cells)
    return oa[ia[keep]], ob[ib[keep]], mass[keep]


@pytest.mark.parametrize("ties", [False, True])
def test_north_west_rule_in_cells_matches_the_fraction_form(ties, rng):
    """The native rule's plan equals the numpy rule's (pieces summed per pair) to rounding,
    keeps A's masses and B's rescaled ones, and each cell's pieces form a staircase."""
    cells, na, nb = 300, 2000, 1500
    cell_a, cell_b = rng.integers(0, cells, na), rng.integers(0, cells, nb)
    cell_b[:cells] = np.arange(cells)  # every cell has both sides
    cell_a[:cells] = np.arange(cells)
    key_a, key_b = rng.random(na), rng.random(nb)
    if ties:
        key_a, key_b = np.round(key_a * 4), np.round(key_b * 4)
    mass_a, mass_b = rng.random(na) + 0.01, rng.random(nb) * 3 + 0.01
    ia, ib, m = _native.north_west(cell_a, key_a, mass_a, cell_b, key_b, mass_b, cells)
    ja, jb, w = _north_west_by_fractions(cell_a, key_a, mass_a, cell_b, key_b, mass_b, cells)
    plan, oracle = np.zeros((na, nb)), np.zeros((na, nb))
    np.add.at(plan, (ia, ib), m)
    np.add.at(oracle, (ja, jb), w)
    assert np.abs(plan - oracle).max() <= 1e-12 * mass_a.sum()
    assert (m > 0).all() and (cell_a[ia] == cell_b[ib]).all()
    np.testing.assert_allclose(plan.sum(1), mass_a, rtol=1e-12)
    tot_a, tot_b = np.bincount(cell_a, mass_a, cells), np.bincount(cell_b, mass_b, cells)
    np.testing.assert_allclose(plan.sum(0), mass_b * tot_a[cell_b] / tot_b[cell_b], rtol=1e-12)
    # A staircase: within a cell, the pieces in A's order never step back in B's order.
    rank_a = np.empty(na, np.intp)
    rank_a[np.lexsort((key_a, cell_a))] = np.arange(na)
    rank_b = np.empty(nb, np.intp)
    rank_b[np.lexsort((key_b, cell_b))] = np.arange(nb)
    order = np.lexsort((rank_b[ib], rank_a[ia]))
    assert (np.diff(rank_b[ib][order])[np.diff(cell_a[ia][order]) == 0] >= 0).all()


@pytest.mark.parametrize("kind", ["random", "lattice", "coincident", "3d", "3d lattice"])
def test_kd_cells_follow_the_median_split_rule(kind, rng):
    """The native cells of a multiscale level equal the rule's, tie handling included (a
    lattice ties whole rows; a 3-D lattice ties points on two coordinates at once). Points
    without ties get cells of size/2 to size points; a lattice whose sides are no power of
    two, cells of whole rows: each a box of the lattice."""
    if kind == "random":
        pts = rng.random((3001, 2))
    elif kind == "lattice":
        pts = np.stack(np.meshgrid(np.arange(37.0), np.arange(50.0), indexing="ij"), -1).reshape(-1, 2)
    elif kind == "3d lattice":
        pts = np.stack(np.meshgrid(np.arange(9.0), np.arange(11.0), np.arange(7.0), indexing="ij"), -1).reshape(-1, 3)
    elif kind == "coincident":
        pts = np.repeat(rng.random((40, 2)), 25, axis=0)
    else:
        pts = rng.normal(size=(2500, 3)) * [1.0, 3.0, 0.5]
    for size in (2, 4):
        labels = tr.kd_clusters(pts, size)
        assert np.array_equal(labels, _median_split_cells(pts, size))
        counts = np.bincount(labels)
        assert counts.min() >= 1
        if kind in ("random", "3d"):
            assert size // 2 <= counts.min() and counts.max() <= size
        if "lattice" in kind:
            values = [np.unique(np.stack([labels, pts[:, d]], 1), axis=0)[:, 0].astype(np.intp) for d in range(pts.shape[1])]
            box = np.prod([np.bincount(v, minlength=counts.size) for v in values], axis=0)
            assert np.array_equal(box, counts)


def test_warm_start_from_the_optimum_needs_no_pivot_and_any_support_is_safe(rng):
    n, m = 700, 900
    x, y, a, b = random_masses(rng, n, m, 0.1)
    opt = tr.solve(a, b, x, y, multiscale=False)
    again = tr.solve(a, b, x, y, warm=(opt.source, opt.target, opt.mass))
    assert again.warm_started and again.iterations == 0 and again.cost == pytest.approx(opt.cost, rel=1e-14)
    # A support with a cycle (two sources sharing two targets) and masses that do not fit
    # the marginals: a spanning tree of it is taken, arcs that cannot carry positive flow
    # are cut, and the optimum is the same.
    src, tgt, mass = np.r_[opt.source, 0, 1, 0, 1], np.r_[opt.target, 0, 0, 1, 1], np.r_[opt.mass, [1e-3] * 4]
    odd = tr.solve(a, b, x, y, warm=(src, tgt, mass))
    assert odd.cost == pytest.approx(opt.cost, rel=1e-12)
    certified(odd, a, b, x, y)
    scrambled = tr.solve(a, b, x, y, warm=(opt.source, rng.permutation(opt.target), opt.mass))
    assert scrambled.cost == pytest.approx(opt.cost, rel=1e-12)
    with pytest.raises(tr.TransportInputError, match="warm start arcs"):
        tr.solve(a, b, x, y, warm=(np.array([n + 5]), np.array([0]), np.array([1.0])))
