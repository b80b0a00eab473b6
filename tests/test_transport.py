"""The native network simplex against POT and scipy, with independent certificates."""
import threading
import time

import numpy as np
import ot
import pytest
from scipy.optimize import linear_sum_assignment

from displacement_interpolation.core import transport as tr
from helpers import certified, random_masses


def unit_vectors(rng, n, d=3):
    v = rng.normal(size=(n, d))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def random_problem(rng, k):
    """A varied random problem: sizes 1..500, n != m, zero masses, duplicates, ties."""
    big = k % 25 == 0
    n = int(rng.integers(150, 501)) if big else int(rng.integers(1, 60))
    m = int(rng.integers(150, 501)) if big else int(rng.integers(1, 60))
    kind = ["sqeuclidean", "sphere", "torus", "dense", "euclidean"][k % 5]
    a = rng.random(n) + (k % 7 == 0)
    b = rng.random(m)
    if k % 3 == 0:
        a[rng.random(n) < 0.3] = 0.0
        b[rng.random(m) < 0.3] = 0.0
    if a.sum() == 0:
        a[0] = 1.0
    if b.sum() == 0:
        b[-1] = 1.0
    a /= a.sum()
    b /= b.sum()
    kwargs = {}
    if kind == "sphere":
        x, y = unit_vectors(rng, n), unit_vectors(rng, m)
    else:
        x, y = rng.random((n, 2)), rng.random((m, 2))
        if k % 4 == 1:  # lattice points: many equal costs and duplicated points
            x, y = np.round(x * 3) / 3, np.round(y * 3) / 3
    if kind == "torus":
        kwargs["periods"] = [1.0, 1.0]
    if kind == "euclidean":
        kwargs["p"] = 1.0 + (k % 3) * 0.5
    if kind == "dense":
        C = rng.random((n, m)) * 10.0 ** rng.integers(-3, 4)
        return a, b, dict(cost=C), C
    C = tr.cost_matrix(x, y, metric=kind, **kwargs)
    return a, b, dict(x=x, y=y, metric=kind, **kwargs), C


@pytest.mark.parametrize("block", range(6))
def test_random_problems_match_pot_and_certify(block):
    rng = np.random.default_rng(1000 + block)
    for k in range(block * 50, block * 50 + 50):
        a, b, kwargs, C = random_problem(rng, k)
        res = tr.solve(a, b, **kwargs)
        certified(res, a, b, cost=C)
        ref = ot.emd2(a, b, C, numItermax=10**8)
        assert res.cost == pytest.approx(ref, rel=1e-9, abs=1e-15), (k, kwargs.get("metric"))


def test_assignments_match_linear_sum_assignment(rng):
    for n in [1, 2, 3, 10, 57, 200, 500]:
        for trial in range(3):
            x, y = rng.random((n, 2)), rng.random((n, 2))
            if trial == 1:
                y[: n // 2] = x[: n // 2]  # duplicates across the sets: zero-cost ties
            res = tr.assign(x, y)
            C = tr.cost_matrix(x, y)
            rows, cols = linear_sum_assignment(C)
            assert C[np.arange(n), res.perm].sum() == pytest.approx(C[rows, cols].sum(), rel=1e-9, abs=1e-14)
            assert sorted(res.perm) == list(range(n))


def test_wide_dynamic_range_dense_costs(rng):
    """Costs spanning 1e-6 .. 1e6: the certificate holds and the assignment optimum matches
    scipy's exact Hungarian method (POT's float tolerances can miss it here)."""
    for n in [5, 30, 120]:
        C = 10.0 ** rng.uniform(-6, 6, size=(n, n))
        ones = np.full(n, 1.0 / n)
        res = tr.solve(ones, ones, cost=C)
        certified(res, ones, ones, cost=C)
        rows, cols = linear_sum_assignment(C)
        assert res.cost == pytest.approx(C[rows, cols].sum() / n, rel=1e-9)
        # POT never beats a certified optimum.
        assert res.cost <= ot.emd2(ones, ones, C, numItermax=10**8) * (1 + 1e-12)


def test_single_source_and_single_target(rng):
    b = rng.random(7)
    b /= b.sum()
    x, y = rng.random((1, 2)), rng.random((7, 2))
    res = tr.solve([1.0], b, x, y)
    C = tr.cost_matrix(x, y)
    certified(res, [1.0], b, cost=C)
    assert res.cost == pytest.approx(float(C[0] @ b), rel=1e-12)
    res = tr.solve(b, [1.0], y, x)
    certified(res, b, [1.0], cost=C.T)


def test_all_mass_on_one_point_and_zero_masses(rng):
    n, m = 40, 30
    x, y = rng.random((n, 2)), rng.random((m, 2))
    a = np.zeros(n)
    a[7] = 2.5
    b = rng.random(m)
    b[::3] = 0
    b *= 2.5 / b.sum()
    res = tr.solve(a, b, x, y)
    C = tr.cost_matrix(x, y)
    certified(res, a, b, cost=C)
    assert set(res.source.tolist()) == {7}
    assert res.cost == pytest.approx(float(C[7] @ b), rel=1e-12)


def test_sphere_antipodal_and_torus_wraparound():
    x = np.array([[0.0, 0.0, 1.0]])
    y = np.array([[0.0, 0.0, -1.0]])
    assert tr.solve([1.0], [1.0], x, y, metric="sphere").cost == pytest.approx(np.pi ** 2, rel=1e-12)
    # On a torus of period 1, 0.05 and 0.95 are 0.1 apart.
    res = tr.solve([1.0], [1.0], [[0.05]], [[0.95]], metric="torus", periods=[1.0])
    assert res.cost == pytest.approx(0.01, rel=1e-9)


@pytest.mark.parametrize("bad, match", [
    (dict(a=[np.nan, 1.0]), "a has 1 non-finite"),
    (dict(a=[np.inf, 1.0]), "non-finite"),
    (dict(a=[-0.5, 2.5]), "negative mass"),
    (dict(a=[1.0, 1.0]), "total masses differ"),
    (dict(x=np.zeros((3, 2))), "a has 2 masses but there are 3 points"),
    (dict(y=np.zeros((2, 3))), "different dimensions"),
    (dict(x=[[0.0, np.nan], [1.0, 1.0]]), r"x has 1 non-finite value\(s\), the first at index \(0, 1\)"),
    (dict(p=0.5, metric="euclidean"), r"p must be in \[1, 64\], got 0.5"),
    (dict(metric="sphere"), "not a unit vector"),
    (dict(metric="torus"), "needs periods"),
    (dict(metric="torus", periods=[1.0, -1.0]), "periods must be finite and > 0"),
    (dict(metric="manhattan"), "metric must be one of"),
    (dict(p=3.0), "use metric='euclidean'"),
])
def test_bad_inputs_name_the_problem(bad, match):
    args = dict(a=[0.5, 0.5], b=[0.25, 0.75], x=[[0.0, 0.0], [1.0, 0.0]], y=[[0.0, 1.0], [2.0, 2.0]])
    args.update(bad)
    a, b, x, y = args.pop("a"), args.pop("b"), args.pop("x"), args.pop("y")
    with pytest.raises(tr.TransportInputError, match=match):
        tr.solve(a, b, x, y, **args)


def test_bad_dense_cost_inputs():
    with pytest.raises(tr.TransportInputError, match=r"cost has 1 non-finite value\(s\), the first at index \(0, 0\)"):
        tr.solve([1.0], [1.0], cost=[[np.nan]])
    with pytest.raises(tr.TransportInputError, match="cost must be a 2-D array, got shape"):
        tr.solve([1.0], [1.0], cost=[1.0])
    with pytest.raises(tr.TransportInputError, match="not both"):
        tr.solve([1.0], [1.0], [[0.0]], [[0.0]], cost=[[1.0]])
    with pytest.raises(tr.TransportInputError, match="assign needs equal counts"):
        tr.assign(np.zeros((3, 2)), np.zeros((4, 2)))


def test_explicit_limits_raise_instead_of_returning_a_plan(rng):
    n = 3000
    x, y = rng.random((n, 2)), rng.random((n, 2))
    w = np.full(n, 1.0 / n)
    with pytest.raises(tr.SolverLimitReached, match="iteration limit"):
        tr.solve(w, w, x, y, max_iterations=50)


def test_cancel_from_another_thread_stops_promptly(rng):
    n = 40000
    x, y = rng.random((n, 2)), rng.random((n, 2))
    w = np.full(n, 1.0 / n)
    token = threading.Event()
    timer = threading.Timer(0.5, token.set)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(tr.SolverCancelled):
        tr.solve(w, w, x, y, cancel=token)
    assert time.perf_counter() - t0 < 5.0
    timer.join()


def test_progress_reports_pivots(rng):
    n = 6000
    x, y = rng.random((n, 2)), rng.random((n, 2))
    w = np.full(n, 1.0 / n)
    seen = []
    tr.solve(w, w, x, y, progress=lambda stage, frac, msg: seen.append((stage, msg)))
    assert seen and seen[0][0] == "transport"
    assert any("pivots" in msg and not msg.startswith("setup: 0") for _, msg in seen)


def test_refuses_problems_larger_than_available_memory(monkeypatch, rng):
    x = rng.random((3000, 2))
    need = tr.memory_estimate(3000, 3000, 2)
    monkeypatch.setattr(tr, "available_memory", lambda: need // 2)
    with pytest.raises(tr.ResourceError, match=r"3000 x 3000 points needs about .* GiB .* only .* GiB is available") as info:
        tr.solve(np.ones(3000), np.ones(3000), x, x)
    assert not isinstance(info.value, ValueError)  # a resource problem, not bad input
    monkeypatch.setattr(tr, "available_memory", lambda: need)
    assert tr.solve(np.ones(3000), np.ones(3000), x, x).cost == pytest.approx(0.0, abs=1e-12)


def monotone_coupling_cost(x, a, y, b):
    """The optimal |x - y|^2 cost on a line: the quantile (sorted north-west corner) coupling."""
    ox, oy = np.argsort(x), np.argsort(y)
    ca, cb = np.cumsum(a[ox]), np.cumsum(b[oy])
    cb *= ca[-1] / cb[-1]
    ends = np.union1d(ca, cb)
    starts = np.r_[0.0, ends[:-1]]
    mid = 0.5 * (starts + ends)
    i = np.minimum(np.searchsorted(ca, mid), x.size - 1)
    j = np.minimum(np.searchsorted(cb, mid), y.size - 1)
    return float(np.sum((ends - starts) * (x[ox][i] - y[oy][j]) ** 2))


def test_path_like_optimal_tree_on_a_line(rng):
    """Unequal masses on a line: the optimal plan is a staircase, so the basis is one long path
    and pivots re-root deep subtrees (the Euler tour's hardest case); the cost equals the
    closed-form monotone coupling and the duals certify it over all pairs."""
    x, y, a, b = random_masses(rng, 3000, 3700, 0.05)
    x, y = x[:, 0], y[:, 0] * 1.3 - 0.1
    res = tr.solve(a, b, x[:, None], y[:, None])
    assert res.warm_started
    assert res.cost == pytest.approx(monotone_coupling_cost(x, a, y, b), rel=1e-10)
    certified(res, a, b, cost=(x[:, None] - y[None, :]) ** 2)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_pricing_with_planes_under_the_potentials_stays_exact(dim, offset, rng):
    """Pricing bounds a k-d node through a plane under its target potentials (squared
    Euclidean only); the terms of that bound cancel, so it must stay a bound for points far
    from the origin as well: random masses in 2-D and 3-D, at the origin and shifted by 1e4,
    match POT and are certified over all pairs."""
    import ot
    n, m = 1600, 1900
    x, y = rng.random((n, dim)) + offset, rng.random((m, dim)) * 1.2 - 0.1 + offset
    a, b = rng.random(n) + 0.05, rng.random(m) + 0.05
    a, b = a / a.sum(), b / b.sum()
    res = tr.solve(a, b, x, y)
    assert res.warm_started
    C = ((x[:, None, :] - y[None, :, :]) ** 2).sum(-1)
    assert res.cost == pytest.approx(ot.emd2(a, b, C, numItermax=10**7), rel=1e-9)
    certified(res, a, b, cost=C)


@pytest.mark.parametrize("metric, dim", [("sqeuclidean", 2), ("sqeuclidean", 3), ("euclidean", 2), ("sphere", 3)])
def test_zero_mass_duals_are_the_largest_feasible(metric, dim):
    """A zero-mass point's dual is the least cost minus the other side's dual, over every point
    of the other side (targets first, against the sources with mass; then sources, against
    every target): the same values as a scan of the dense costs, on one thread and on two.
    Squared costs find them through planes under the duals, the others through the least
    dual of each k-d node."""
    rng = np.random.default_rng(11)
    n, m = 1500, 1800
    x, y = rng.standard_normal((n, dim)), rng.standard_normal((m, dim))
    if metric == "sphere":
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        y /= np.linalg.norm(y, axis=1, keepdims=True)
    a = rng.random(n) * (rng.random(n) < 0.1)
    b = rng.random(m) * (rng.random(m) < 0.2)
    b *= a.sum() / b.sum()
    p = 1 if metric == "euclidean" else 2
    res = tr.solve(a, b, x, y, metric=metric, p=p, threads=1)
    C = tr.cost_matrix(x, y, metric=metric, p=p)
    zs, zt = a == 0, b == 0
    want_v = (C[~zs][:, zt] - res.u[~zs, None]).min(axis=0)
    np.testing.assert_allclose(res.v[zt], want_v, rtol=0, atol=1e-12 * np.abs(C).max())
    want_u = (C[zs] - res.v[None, :]).min(axis=1)
    np.testing.assert_allclose(res.u[zs], want_u, rtol=0, atol=1e-12 * np.abs(C).max())
    two = tr.solve(a, b, x, y, metric=metric, p=p, threads=2)
    assert np.array_equal(two.u, res.u) and np.array_equal(two.v, res.v)
    certified(res, a, b, x, y, metric=metric, p=p)


def test_one_point_with_mass_among_many_without():
    """One dot on a 48² lattice against a random image: the dot gives every target its mass,
    and the other sources' duals (no mass) are the dense scan's minima, as for any zero-mass
    point; with no mass on either side the plan is empty and the duals still certify."""
    side = (np.arange(48) + 0.5) / 48
    pts = np.stack(np.meshgrid(side, side), -1).reshape(-1, 2)
    rng = np.random.default_rng(5)
    a, b = np.zeros(len(pts)), rng.random(len(pts))
    a[700], b[::5] = 1.0, 0.0
    b /= b.sum()
    C = tr.cost_matrix(pts, pts)
    for x, y, aa, bb, Cs in [(pts, pts, a, b, C), (pts, pts, b, a, C.T)]:
        res = tr.solve(aa, bb, x, y)
        certified(res, aa, bb, x, y)
        plan = np.zeros(C.shape)
        np.add.at(plan, (res.source, res.target), res.mass)
        dot_row = np.outer(aa, bb)
        np.testing.assert_allclose(plan, dot_row, rtol=0, atol=1e-15)
        assert res.cost == pytest.approx(float((Cs * dot_row).sum()), rel=1e-12)
        zs = aa == 0
        np.testing.assert_allclose(res.u[zs], (Cs[zs] - res.v[None, :]).min(axis=1), rtol=0, atol=1e-12)
    none = tr.solve(np.zeros(len(pts)), np.zeros(len(pts)), pts, pts)
    assert none.cost == 0.0 and none.mass.size == 0
    certified(none, np.zeros(len(pts)), np.zeros(len(pts)), pts, pts)
