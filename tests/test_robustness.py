"""Whatever a user brings: degenerate geometry, coordinates far from the origin or of
extreme size, arguments at their edges, callbacks that raise, Ctrl-C, too little memory.
Each defect found by trying (issue 25) is here as a test: nothing may crash the process,
outlive its caller, or answer wrong without an error."""
import ctypes
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import warnings

import numpy as np
import ot
import pytest

from helpers import ROOT
from displacement_interpolation.core import _native, envmap as em, errors, stipple
from displacement_interpolation.core import transport as tr
from displacement_interpolation.core.interpolate import DisplacementInterpolation


def pot_cost(a, b, x, y, **kw):
    return float(ot.emd2(a / a.sum(), b / b.sum(), tr.cost_matrix(x, y, **kw), numItermax=10**9)) * a.sum()


def certified(res, a, b, x, y, **kw):
    cert = tr.verify(res, a, b, x, y, **kw)
    assert cert.ok, cert
    return cert


# --- degenerate geometry -----------------------------------------------------------


@pytest.mark.parametrize("case", ["one point", "few points", "lattice", "both sides", "one target", "zero mass"])
def test_coincident_points_solve_exactly(case, rng):
    n = 400
    y = rng.random((n, 2))
    if case == "one point":
        x = np.zeros((n, 2))
    elif case == "few points":
        x = np.repeat(rng.random((7, 2)), [100, 80, 60, 60, 50, 30, 20], axis=0)
    elif case == "lattice":
        x = rng.integers(0, 4, (n, 2)).astype(float)
    elif case == "both sides":
        x = rng.integers(0, 5, (n, 2)).astype(float)
        y = rng.integers(0, 3, (n, 2)).astype(float) + 0.5
    elif case == "one target":
        x, y = y, np.full((n, 2), 0.25)
    else:
        x = rng.integers(0, 3, (n, 2)).astype(float)
    a, b = rng.random(n) + 0.1, rng.random(n) + 0.1
    if case == "zero mass":
        a[::3] = 0.0  # groups with members of no mass
    a, b = a / a.sum(), b / b.sum()
    res = tr.solve(a, b, x, y)
    cert = certified(res, a, b, x, y)
    assert cert.entries <= 2 * n - 1
    assert res.cost == pytest.approx(pot_cost(a, b, x, y), rel=1e-9, abs=1e-15)
    # Coincident points are interchangeable: they carry one dual.
    for pts, duals in ((x, res.u), (y, res.v)):
        same = (pts[:, None, :] == pts[None, :, :]).all(-1)
        assert np.allclose(duals[:, None] * same, duals[None, :] * same, rtol=0, atol=1e-12)


def test_coincident_points_keep_an_assignment_whole(rng):
    x = np.repeat(rng.random((50, 2)), 20, axis=0)
    y = np.repeat(rng.random((40, 2)), 25, axis=0)
    res = tr.assign(x, y)
    assert np.array_equal(np.sort(res.perm), np.arange(1000))
    assert res.cost == pytest.approx(pot_cost(np.ones(1000), np.ones(1000), x, y), rel=1e-9)


@pytest.mark.parametrize("metric", ["sphere", "torus", "euclidean"])
def test_coincident_points_on_every_geometry(metric, rng):
    pts = rng.random((60, 2))
    x, y = np.repeat(pts[:20], 10, axis=0), pts[rng.integers(0, 60, 200)]
    kw = {"metric": metric}
    if metric == "sphere":
        x = np.c_[x, np.ones(200)] / np.linalg.norm(np.c_[x, np.ones(200)], axis=1, keepdims=True)
        y = np.c_[y, np.ones(200)] / np.linalg.norm(np.c_[y, np.ones(200)], axis=1, keepdims=True)
    elif metric == "torus":
        kw["periods"] = [1.0, 1.0]
    else:
        kw["p"] = 1.5
    a = np.full(200, 1 / 200)
    res = tr.solve(a, a, x, y, **kw)
    certified(res, a, a, x, y, **kw)
    assert res.cost == pytest.approx(pot_cost(a, a, x, y, **kw), rel=1e-9)


def test_few_sources_against_many_targets_start_from_coarse_targets(rng):
    """16 sources against 20k targets: the targets' side alone is coarsened (it took 2,000
    pricing rounds cold at 200k); the optimum is certified over all pairs."""
    x, y = rng.random((16, 2)), rng.random((20000, 2))
    a = rng.random(16) + 0.5
    a, b = a / a.sum(), np.full(20000, 1 / 20000)
    res = tr.solve(a, b, x, y)
    assert res.warm_started and res.rounds <= 40
    cert = tr.verify(res, a, b, x, y)
    assert cert.ok, cert
    cold = tr.solve(a, b, x, y, multiscale=False)
    assert res.cost == pytest.approx(cold.cost, rel=1e-12)


@pytest.mark.parametrize("far", [None, 10.0, 1e4])
def test_sources_on_a_line_solve_as_the_line_problem(far, rng):
    """Sources on a tilted segment against targets that fill the square: the cost splits into
    the targets' squared distance to the line (a term of each target alone) and a 1-D
    problem along it, whose optimum with equal masses is the sorted matching. The two sets'
    spreads differ by direction, so the solve maps x -> A x, y -> A^-T y first (30k such
    sources took 25-31 s before); the optimum and the certificate of the caller's costs must
    not move, massless points far off the line (which limit A) included."""
    n = 4000
    origin, along = np.array([0.2, 0.1]), np.array([np.cos(0.4), np.sin(0.4)])
    t, y = rng.random(n), rng.random((n, 2))
    x = origin + t[:, None] * along
    a, b = np.full(n, 1 / n), np.full(n, 1 / n)
    ty = (y - origin) @ along
    oracle = float(np.mean(((y - origin - ty[:, None] * along) ** 2).sum(1)) + np.mean((np.sort(t) - np.sort(ty)) ** 2))
    if far is not None:  # massless points off the line, on both sides
        x = np.r_[x, origin + far * np.array([[-along[1], along[0]]])]
        y = np.r_[y, [[0.5, 0.5 + far]]]
        a, b = np.r_[a, 0.0], np.r_[b, 0.0]
    res = tr.solve(a, b, x, y)
    assert res.cost == pytest.approx(oracle, rel=1e-12)
    cert = certified(res, a, b, x, y)
    assert cert.dual_violation <= 1e-12, cert


@pytest.mark.parametrize("far", [3.0, 10.0, 1e4])
def test_the_balancing_map_changes_costs_by_terms_of_one_point(far, rng):
    """x -> A x, y -> A^-T y changes |x - y|^2 by a term of each point alone (the duals'
    map back), to rounding over all pairs, and carries no point, massless ones too, more
    than 16 extents out (their costs' rounding would be the certificate's noise)."""
    n = 800
    x = np.stack([np.zeros(n), rng.random(n)], 1)
    y = rng.random((n, 2))
    x[-1], y[-1] = (far, 0.3), (0.5, -far)
    a, b = np.r_[np.full(n - 1, 1.0), 0.0], np.r_[np.full(n - 1, 1.0), 0.0]
    xb, yb, back = tr._aligned(tr._Problem(a=a, b=b, metric="euclidean", p=2.0, x=x, y=y))
    assert np.ptp(yb[:-1], 0).min() < 0.25 * np.ptp(y[:-1], 0).min()  # A^-T squeezed y across the line
    extent = max(np.abs(x - x.mean(0)).max(), np.abs(y - y.mean(0)).max())
    assert np.abs(xb).max() <= 16.5 * extent and np.abs(yb).max() <= 16.5 * extent
    alpha, beta = back(np.zeros(n), np.zeros(n))
    moved = ((xb[:, None, :] - yb[None, :, :]) ** 2).sum(2) + alpha[:, None] + beta[None, :]
    original = ((x[:, None, :] - y[None, :, :]) ** 2).sum(2)
    assert np.abs(moved - original).max() <= 1e-12 * original.max()


@pytest.mark.parametrize("case", ["plane in 3-D", "band and one far source", "line against a line"])
def test_sets_of_unlike_spreads_keep_the_optimum(case, rng):
    """Sets whose spreads differ by direction, against POT's optimum: a tilted plane of
    sources in a cube of targets, a thin band with one far source with mass (the spread
    is measured without it, and it limits A), and two crossing lines."""
    n = 1500
    if case == "plane in 3-D":
        u = rng.random((n, 2))
        x = np.stack([u[:, 0], u[:, 1], 0.3 * u[:, 0] + 0.6 * u[:, 1]], 1)
        y = rng.random((n, 3))
    elif case == "band and one far source":
        x = np.stack([0.01 * rng.random(n), rng.random(n)], 1)
        x[0] = (6.0, 0.5)
        y = rng.random((n, 2))
    else:
        x = np.stack([rng.random(n), np.zeros(n)], 1)
        y = np.stack([np.full(n, 0.5), rng.random(n) - 0.5], 1) + 1e-3 * rng.random((n, 2))
    a, b = rng.random(n) + 0.5, rng.random(n) + 0.5
    a, b = a / a.sum(), b / b.sum()
    res = tr.solve(a, b, x, y)
    assert res.cost == pytest.approx(pot_cost(a, b, x, y), rel=1e-9)
    cert = certified(res, a, b, x, y)
    assert cert.dual_violation <= 1e-12, cert


@pytest.mark.parametrize("curve", ["circle", "sine", "great circle"])
def test_sources_on_a_curve_keep_the_optimum(curve, rng):
    """Sources on a curve against targets that fill the square (or the sphere): the
    targets' k-d cells are far wider than the sources', so the multiscale start keeps the
    targets' points while it coarsens the sources (30k on a circle took 14-16 s, 3.4M
    pivots, before); the optimum against POT's and the certificate must not move."""
    n = 1500
    t = rng.random(n)
    kw = {}
    if curve == "circle":
        x = np.stack([0.5 + 0.5 * np.cos(2 * np.pi * t), 0.5 + 0.5 * np.sin(2 * np.pi * t)], 1)
        y = rng.random((n, 2))
    elif curve == "sine":
        x = np.stack([t, 0.5 + 0.3 * np.sin(6 * t)], 1)
        y = rng.random((n, 2))
    else:
        kw["metric"] = "sphere"
        x = np.stack([np.cos(2 * np.pi * t), np.sin(2 * np.pi * t), np.zeros(n)], 1)
        y = rng.normal(size=(n, 3))
        y /= np.linalg.norm(y, axis=1, keepdims=True)
    a, b = rng.random(n) + 0.5, rng.random(n) + 0.5
    a, b = a / a.sum(), b / b.sum()
    res = tr.solve(a, b, x, y, **kw)
    assert res.cost == pytest.approx(pot_cost(a, b, x, y, **kw), rel=1e-9)
    certified(res, a, b, x, y, **kw)


def test_the_multiscale_start_keeps_the_points_of_the_wider_side(monkeypatch, rng):
    """The side whose k-d cells are more than KEEP_WIDER_SIDE x wider keeps its points in the
    coarse problem; two sets that fill the square alike are both coarsened."""
    sizes = []
    solve = tr._solve

    def recording(prob, budget, opts, warm=None):
        sizes.append((prob.n, prob.m))
        return solve(prob, budget, opts, warm)

    monkeypatch.setattr(tr, "_solve", recording)
    n = 4000
    t = rng.random(n)
    circle = np.stack([0.5 + 0.5 * np.cos(2 * np.pi * t), 0.5 + 0.5 * np.sin(2 * np.pi * t)], 1)
    a = np.full(n, 1 / n)
    tr.solve(a, a, circle, rng.random((n, 2)))
    assert sizes[1][1] == n and sizes[1][0] < n / 2  # the targets kept, the sources' cells
    sizes.clear()
    tr.solve(a, a, rng.random((n, 2)), circle)  # the curve as targets: the sources kept
    assert sizes[1][0] == n and sizes[1][1] < n / 2
    sizes.clear()
    tr.solve(a, a, rng.random((n, 2)), rng.random((n, 2)))
    assert sizes[1][0] < n / 2 and sizes[1][1] < n / 2


@pytest.mark.parametrize("metric", ["sphere", "sqeuclidean", "torus"])
def test_points_without_mass_get_duals_that_certify(metric, rng):
    """Two thirds of the points carry no mass (as RBF weights do): their duals come from a
    k-d search over the other side with the duals as heights, not a scan of every pair; the
    certificate over all pairs must hold."""
    n = 6000
    x, y = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    kw = {"metric": metric}
    if metric == "sphere":
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        y /= np.linalg.norm(y, axis=1, keepdims=True)
    elif metric == "torus":
        kw["periods"] = [2.0, 2.0, 2.0]
    a, b = rng.random(n) * (rng.random(n) < 0.33), rng.random(n) * (rng.random(n) < 0.33)
    a, b = a / a.sum(), b / b.sum()
    res = tr.solve(a, b, x, y, **kw)
    cert = tr.verify(res, a, b, x, y, **kw)
    assert cert.ok and cert.dual_violation <= 1e-12, cert


# --- scale and translation -------------------------------------------------------------


@pytest.mark.parametrize("offset", [1e6, 1e8])
@pytest.mark.parametrize("metric", ["sqeuclidean", "euclidean", "torus"])
def test_certificate_does_not_depend_on_where_the_points_are(offset, metric, rng):
    n = 600
    x, y = rng.random((n, 2)), rng.random((n, 2)) + [0.3, 0.0]
    a, b = rng.random(n) + 0.2, rng.random(n) + 0.2
    a, b = a / a.sum(), b / b.sum()
    kw = {"metric": metric, **({"p": 1.0} if metric == "euclidean" else {}),
          **({"periods": [1.0, 1.0]} if metric == "torus" else {})}
    near = tr.solve(a, b, x, y, **kw)
    far = tr.solve(a, b, x + offset, y + offset, **kw)
    cert = tr.verify(far, a, b, x + offset, y + offset, **kw)
    assert cert.ok and cert.dual_violation <= 1e-12, cert
    # The duals are on the costs' own scale (they broke u + v <= c by 24 at 1e8 before).
    assert np.abs(far.u).max() < 10 and np.abs(far.v).max() < 10
    tol = 1e-9 if metric != "torus" else 1e-6  # the torus wraps coordinates of 1e8: ~1e-8 of a period
    assert far.cost == pytest.approx(near.cost, rel=tol)


def test_dense_costs_near_the_largest_double():
    rng = np.random.default_rng(3)
    C = rng.random((30, 40))
    a, b = np.full(30, 1 / 30), np.full(40, 1 / 40)
    ref = tr.solve(a, b, cost=C)
    big = tr.solve(a, b, cost=C * 1e307)
    assert big.cost == pytest.approx(ref.cost * 1e307, rel=1e-12)
    cert = tr.verify(big, a, b, cost=C * 1e307)
    assert cert.ok, cert
    tiny = tr.solve(a, b, cost=C * 1e-310)  # subnormal costs: scaled up, not flushed
    assert tiny.cost == pytest.approx(ref.cost * 1e-310, rel=1e-6)


def test_extreme_coordinates_solve_or_say_why(rng):
    x, y = rng.random((300, 2)), rng.random((300, 2))
    w = np.full(300, 1 / 300)
    ref = tr.solve(w, w, x, y, metric="euclidean", p=1)
    far = tr.solve(w, w, x * 1e200, y * 1e200, metric="euclidean", p=1)
    assert far.cost == pytest.approx(ref.cost * 1e200, rel=1e-9)
    certified(far, w, w, x * 1e200, y * 1e200, metric="euclidean", p=1)
    with pytest.raises(tr.TransportInputError, match="overflow float64"):
        tr.solve(w, w, x * 1e200, y * 1e200)
    with pytest.raises(tr.TransportInputError, match="underflow float64"):
        tr.solve(w, w, x * 1e-200, y * 1e-200)
    small = tr.solve(w, w, x * 1e-100, y * 1e-100)
    assert small.cost == pytest.approx(tr.solve(w, w, x, y).cost * 1e-200, rel=1e-9)


# --- arguments at their edges ----------------------------------------------------------------


@pytest.mark.parametrize("kwargs, match", [
    (dict(mass_rtol=float("nan")), "mass_rtol must be finite"),
    (dict(mass_rtol=1.0), r"mass_rtol must be in \[0, 0.001\]"),
    (dict(max_seconds=0), "max_seconds must be > 0"),
    (dict(max_iterations=2.5), "max_iterations must be a whole number"),
    (dict(threads=-1), "threads must be from 0 to 1024"),
    (dict(multiscale="yes"), "multiscale must be True or False"),
    (dict(periods=[1.0, 1.0, 1.0], metric="torus"), "periods has 3 entries for 2-D points"),
    (dict(progress=5), "progress must be a callable"),
    (dict(cancel=object()), "cancel must have an is_set"),
])
def test_solve_refuses_bad_options_by_name(kwargs, match):
    with pytest.raises(tr.TransportInputError, match=match):
        tr.solve([0.5, 0.5], [0.5, 0.5], [[0.0, 0.0], [1.0, 0.0]], [[0.0, 1.0], [1.0, 1.0]], **kwargs)


def test_ragged_and_wrongly_typed_masses_are_named():
    with pytest.raises(tr.TransportInputError, match="a must be an array of numbers"):
        tr.solve([[0.5], [0.25, 0.25]], [1.0], [[0.0], [1.0]], [[0.0]])
    with pytest.raises(tr.TransportInputError, match="b must be an array of numbers"):
        tr.solve([1.0], ["x"], [[0.0]], [[0.0]])
    with pytest.raises(tr.TransportInputError, match="total masses differ"):
        tr.solve([1.0], [2.0], [[0.0]], [[0.0]], mass_rtol=1e-3)


@pytest.mark.parametrize("kwargs, match", [
    (dict(bands=2, band_scale=0.0), "band_scale must be > 0"),
    (dict(bands=2.7), "bands must be a whole number"),
    (dict(neighbor=float("nan")), "neighbor must be a whole number"),
    (dict(cutoff=0.0), r"cutoff must be in \(0, 1000\]"),
    (dict(cutoff=-1.0), "cutoff must be in"),
    (dict(p=0.5), r"p must be in \[1, 64\]"),
    (dict(manifold="torus", periods=[1.0, 1.0, 1.0]), "periods has 3 entries for 2-D"),
    (dict(manifold="klein"), "manifold must be one of"),
    (dict(method="fast"), "method must be one of"),
])
def test_interpolation_refuses_bad_parameters_by_name(kwargs, match, rng):
    x = rng.random((50, 2))
    with pytest.raises(errors.InterpolationError, match=match):
        DisplacementInterpolation(x, rng.random(50), x, rng.random(50), **kwargs)


def test_interpolation_refuses_bad_arguments_of_evaluate(rng):
    x = rng.random((60, 2))
    di = DisplacementInterpolation(x, rng.random(60), x, rng.random(60))
    with pytest.raises(errors.InterpolationError, match="t must be a number"):
        di.evaluate(None, x)
    with pytest.raises(errors.InterpolationError, match="t must be finite"):
        di.evaluate(float("nan"), x)
    with pytest.raises(errors.InterpolationError, match=r"t must be in \[0, 1\]"):
        di.evaluate(1.5, x)
    with pytest.raises(errors.InterpolationError, match="points are 3-D but the samples are 2-D"):
        di.evaluate(0.5, rng.random((10, 3)))
    with pytest.raises(errors.InterpolationError, match="samples_f has coordinates up to 9.7.e\\+199: squared distances would overflow"):
        DisplacementInterpolation(x * 1e200, rng.random(60), x, rng.random(60))
    with pytest.raises(errors.InterpolationError, match="values_f must be an array of numbers"):
        DisplacementInterpolation(x, [[1.0]] * 30 + [[1.0, 2.0]] * 30, x, rng.random(60))


def test_queries_of_the_wrong_dimension_do_not_crash_the_process():
    """It was a segfault: 400 samples in 8-D, queries of 1 column; the native sum strode
    the queries by the samples' dimension and read past the array."""
    script = textwrap.dedent("""
        import numpy as np
        from displacement_interpolation.core.interpolate import DisplacementInterpolation
        from displacement_interpolation.core.errors import InterpolationError
        rng = np.random.default_rng(0)
        x = rng.random((400, 8))
        di = DisplacementInterpolation(x, rng.random(400), x, rng.random(400), neighbor=3, cutoff=2.0)
        for q in (rng.random((200000, 1)), rng.random((1000, 9))):
            try:
                di.evaluate(0.5, q)
            except InterpolationError as exc:
                print("refused:", exc)
    """)
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.count("refused: points are") == 2, run.stdout


def test_gaussian_sum_c_api_refuses_a_query_dimension_it_was_not_given():
    lib = _native.library()
    centers, q = np.random.default_rng(1).random((40, 8)), np.random.default_rng(2).random((100, 1))
    sigma, weight, out = np.full(40, 0.3), np.ones(40), np.zeros(100)
    err = ctypes.create_string_buffer(256)
    p = lambda arr: arr.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # noqa: E731
    req = _native._GaussRequest(8, 1, 40, 100, p(centers), p(sigma), p(weight), p(q), 1, 4.0, 1, 1)
    assert lib.di_gaussian_sum(ctypes.byref(req), p(out), err, 256) == -1
    assert b"dimension differs" in err.value
    assert lib.di_gaussian_sum(None, p(out), err, 256) == -1  # no request at all


# --- limits, callbacks and interrupts -------------------------------------------------------


def test_limits_reach_every_level_of_a_solve(rng, monkeypatch):
    """The coarse levels of the multiscale start get what is left of the same budget: with
    max_iterations the sum of pivots over all levels stays within it."""
    x, y = rng.random((20000, 2)), rng.random((20000, 2))
    w = np.full(20000, 1 / 20000)
    seen = []
    real = _native.solve

    def recording(*args, **kwargs):
        budget = args[11]
        seen.append((args[0].shape[0], budget.iterations_left, budget.remaining()))
        return real(*args, **kwargs)

    monkeypatch.setattr(_native, "solve", recording)
    full = tr.solve(w, w, x, y)
    levels = len(seen)
    assert levels >= 3  # a coarse level per halving down to 500 points, then the fine one
    seen.clear()
    with pytest.raises(tr.SolverLimitReached, match="iteration limit"):
        tr.solve(w, w, x, y, max_iterations=full.iterations // 2, max_seconds=600)
    sizes, left, remaining = zip(*seen)
    assert sizes[0] < 1000 and all(a < b for a, b in zip(sizes, sizes[1:]))  # coarsest first
    assert all(l2 <= l1 for l1, l2 in zip(left, left[1:])) and left[0] == full.iterations // 2
    assert all(0 < r <= 600 for r in remaining)


def test_time_limit_ends_a_large_solve(rng):
    x, y = rng.random((150000, 2)), rng.random((150000, 2))
    a, b = rng.random(150000) + 0.1, rng.random(150000) + 0.1
    t0 = time.perf_counter()
    with pytest.raises(tr.SolverLimitReached, match="time limit"):
        tr.solve(a / a.sum(), b / b.sum(), x, y, max_seconds=1.0)
    assert time.perf_counter() - t0 < 4.0  # a solve of ~10 s; the deadline is checked every 50 ms
    assert not [t for t in threading.enumerate() if t.name == "di-transport"]


def test_a_raising_progress_callback_stops_the_solver(rng):
    x, y = rng.random((100000, 2)), rng.random((100000, 2))
    w = np.full(100000, 1 / 100000)
    calls = []

    def progress(stage, fraction, message):
        calls.append(stage)
        if stage == "transport":
            raise KeyError("the caller's own bug")

    t0 = time.perf_counter()
    with pytest.raises(KeyError, match="the caller's own bug"):
        tr.solve(w, w, x, y, progress=progress)
    assert time.perf_counter() - t0 < 3.0  # the solve alone takes ~5 s
    assert not [t for t in threading.enumerate() if t.name == "di-transport"]


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.15])
def test_a_cancel_while_the_first_lists_fill_stops_every_thread(rng, delay):
    """On two threads a large solve fills its first lists beside the first round's pivots
    (a helper thread, `FirstPassBeside`, ~0.2 s here): a cancel that reaches the solve while
    it fills (the first polls, 50 and 100 ms in) or just after it ends the solve at once and
    leaves no native thread running."""
    from displacement_interpolation.core.progress import Budget

    n = 100000
    x, y = rng.random((n, 2)), rng.random((n, 2))
    a, b = rng.random(n) + 0.1, rng.random(n) + 0.1
    a, b = a / a.sum(), b / b.sum()
    threads_before = len(os.listdir("/proc/self/task"))
    token = threading.Event()
    timer = threading.Timer(delay, token.set)
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(errors.SolverCancelled):
        # The fine problem alone (no coarse levels before it): ~0.3 s of filling on two threads.
        _native.solve(a, b, "euclidean", x, y, None, None, 2.0, 2, 0, 0.0, Budget(cancel=token))
    assert time.perf_counter() - t0 < delay + 1.0
    timer.join()
    # Python's join returns a moment before its thread's task is gone (longer under ASan);
    # a native thread left running would stay.
    deadline = time.perf_counter() + 5.0
    while len(os.listdir("/proc/self/task")) > threads_before and time.perf_counter() < deadline:
        time.sleep(0.01)
    assert len(os.listdir("/proc/self/task")) == threads_before


def test_ctrl_c_cancels_the_native_thread():
    script = textwrap.dedent("""
        import signal, sys, threading, time, numpy as np
        # A user's Python starts with the default Ctrl-C handler. This child inherits the
        # test process's SIGINT disposition and mask, which the full suite leaves ignored or
        # blocked (the solve then ran to its end, untouched by the signal): restore them.
        status = {l.split(":")[0]: l.split()[1] for l in open("/proc/self/status") if l.startswith(("SigBlk", "SigIgn"))}
        print("inherited", status, signal.getsignal(signal.SIGINT), file=sys.stderr, flush=True)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [signal.SIGINT])
        signal.signal(signal.SIGINT, signal.default_int_handler)
        from displacement_interpolation.core import transport as tr
        rng = np.random.default_rng(0)
        n = 200000
        x, y = rng.random((n, 2)), rng.random((n, 2))
        w = np.full(n, 1 / n)
        print("solving", flush=True)
        try:
            tr.solve(w, w, x, y)
        except KeyboardInterrupt:
            start = time.process_time()
            time.sleep(1.0)
            alive = [t.name for t in threading.enumerate() if t.name == "di-transport"]
            print("interrupted; solver threads alive:", len(alive), "cpu in 1 s:",
                  round(time.process_time() - start, 2), flush=True)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "solving"
    time.sleep(3.0)  # well inside the solve (~15 s)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err[-2000:]
    assert "solver threads alive: 0" in out, (out, err[-2000:])
    cpu = float(out.rsplit("cpu in 1 s:", 1)[1])
    assert cpu < 0.3, out  # nothing keeps burning a core after the interrupt


# --- maps, stipples and other inputs ------------------------------------------------------


def test_a_radiance_header_larger_than_its_file_is_refused(tmp_path):
    path = tmp_path / "huge.hdr"
    path.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n" + bytes(100))
    with pytest.raises(errors.EnvmapError, match="claims 100000 x 100000 pixels, but the file holds only 100 bytes"):
        em.load(path)
    path.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000000000000000000 +X 4\n" + bytes(100))
    with pytest.raises(errors.EnvmapError, match="claims 4 x 100000000000000000000"):
        em.load(path)


def test_memory_is_estimated_before_work_starts(monkeypatch, rng, tmp_path):
    """With 10 MB available, each large step refuses up front with its estimate."""
    import displacement_interpolation.core.envmap.reading as reading
    import displacement_interpolation.core.envmap.summary as summary
    import displacement_interpolation.core.interpolate as interpolate
    for module in (tr, reading, summary, interpolate, stipple):
        monkeypatch.setattr(module, "available_memory", lambda: 10 << 20)
    with pytest.raises(errors.ResourceError, match=r"needs about .* GiB"):
        tr.solve(np.full(30000, 1 / 30000), np.full(30000, 1 / 30000), rng.random((30000, 2)), rng.random((30000, 2)))
    with pytest.raises(errors.ResourceError, match="summarising a 2048x1024 map needs about"):
        em.summarize(np.ones((1024, 2048, 3), np.float32))
    with pytest.raises(errors.ResourceError, match="stippling a 1000x1000 image"):
        stipple.stipple(np.zeros((1000, 1000)), 10)
    x = rng.random((5000, 3))
    with pytest.raises(errors.ResourceError, match="kernel matrices"):
        DisplacementInterpolation(x, rng.random(5000), x, rng.random(5000))
    hdr = tmp_path / "big.hdr"
    hdr.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2048 +X 4096\n" + bytes(4 * 2048))
    with pytest.raises(errors.ResourceError, match="needs about"):
        em.load(hdr)


@pytest.mark.parametrize("kwargs, match", [
    (dict(supersample=0), "supersample must be from 1 to 8"),
    (dict(count=0), "count must be from 1 to 1000000"),
    (dict(iterations=-1), "iterations must be from 0 to 10000"),
    (dict(gamma=0.0), "gamma must be > 0"),
    (dict(tolerance=float("nan")), "tolerance must be finite"),
])
def test_stipple_refuses_bad_parameters_by_name(kwargs, match):
    img = np.zeros((16, 16))
    args = {"count": 10, **kwargs}
    with pytest.raises(errors.StippleError, match=match):
        stipple.stipple(img, **args)


def test_motion_frames_refuse_keys_that_share_a_frame():
    sky = np.ones((8, 16, 3))
    with pytest.raises(errors.EnvmapError, match="key frames must increase strictly: map 1 at 5, map 2 at 5"):
        list(em.motion_frames([sky, sky], [5, 5]))
    with pytest.raises(errors.EnvmapError, match="give at least two maps"):
        list(em.motion_frames([sky], [1]))


def test_save_exr_names_a_folder_that_does_not_exist(tmp_path):
    with pytest.raises(errors.EnvmapError, match="the folder .* does not exist"):
        em.save_exr(tmp_path / "no" / "such" / "sky.exr", np.ones((4, 8, 3)))


def test_a_library_caller_is_told_about_cleaned_pixels():
    sky = np.ones((16, 32, 3))
    sky[3, 4, 0] = np.nan
    sky[5, 6, 2] = -1.0
    with pytest.warns(errors.InputWarning, match="2 NaN/infinite/negative pixels set to 0"):
        em.extract_lights(sky, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        em.extract_lights(np.ones((16, 32, 3)), 4)  # a clean map: no warning


def test_errors_the_addon_reports_are_all_ours():
    """The add-on shows a DisplacementError as a message, anything else as a traceback:
    a missing native library and a native bug are ours, and core raises no bare
    RuntimeError, ValueError or TypeError of its own."""
    assert issubclass(errors.NativeUnavailable, errors.DisplacementError)
    assert issubclass(errors.NativeError, errors.DisplacementError)
    assert issubclass(errors.SolverLimitReached, errors.LimitReached)
    bare = []
    for folder, _, files in os.walk(os.path.join(ROOT, "core")):
        for name in files:
            if name.endswith(".py") and name != "system.py":  # system.py's are caught where raised
                text = open(os.path.join(folder, name)).read()
                for kind in ("RuntimeError", "ValueError", "TypeError"):
                    if f"raise {kind}(" in text:
                        bare.append(f"{name}: raise {kind}")
    assert not bare, bare


# --- a production map read in strips ------------------------------------------------------------


def test_summary_of_a_large_map_keeps_energy_centroids_and_the_sun_exact(rng):
    """A 2048 x 1024 map is cut on cells of 2 x 2 pixels: every light's energy, centroid and
    spread must still be its pixels' own, and the concentrated split the full sort's."""
    h = 1024
    dirs = em.pixel_directions(h, 2 * h)
    sky = 0.5 + rng.random((h, 2 * h, 3)) * 0.2
    sun = np.array([0.5, -0.6, 0.62])
    sun /= np.linalg.norm(sun)
    sky[dirs @ sun > np.cos(np.radians(0.3))] = [40000.0, 36000.0, 30000.0]
    summary = em.summarize(sky.astype(np.float32))
    img = sky.astype(np.float32).astype(np.float64)
    omega = em.pixel_solid_angles(h, 2 * h)
    assert summary.grid.shape == (512, 1024)
    assert summary.grid.solid.sum() == pytest.approx(4 * np.pi, rel=1e-12)
    assert np.allclose(summary.energy(), em.map_energy(img), rtol=1e-12)
    lights = em.extract_lights(summary, 64)
    energy = img * omega[..., None]
    weight = energy @ em.LUMA
    grid = summary.grid
    regions = []
    for r0, r1, c0, c1 in _regions_of(lights, grid):
        rows = slice(grid.row_edges[r0], grid.row_edges[r1])
        cols = slice(grid.col_edges[c0], grid.col_edges[c1])
        regions.append((energy[rows, cols].sum(axis=(0, 1)),
                        (weight[rows, cols, None] * dirs[rows, cols]).sum(axis=(0, 1))))
    rgb = np.array([r[0] for r in regions])
    centroid = np.array([r[1] / np.linalg.norm(r[1]) for r in regions])
    assert np.allclose(lights.rgb_power, rgb, rtol=1e-10)
    assert np.allclose(lights.directions, centroid, atol=1e-12)
    # The concentrated split equals the full sort of every pixel's luminance.
    lum = img @ em.LUMA
    order = np.argsort(lum, axis=None)[::-1]
    covered = np.cumsum(np.broadcast_to(omega, (h, 2 * h)).ravel()[order])
    tau = float(lum.ravel()[order][int(np.searchsorted(covered, 0.02))])
    assert summary.concentrated.tau == pytest.approx(tau, rel=1e-15)
    assert np.array_equal(np.sort(summary.concentrated.rows * 2 * h + summary.concentrated.cols),
                          np.flatnonzero(lum.ravel() > tau))


def _regions_of(lights, grid):
    """The median-cut rectangles (cells) behind a set of lights, recomputed as the library does."""
    from displacement_interpolation.core.envmap import lights as lights_mod
    from displacement_interpolation.core.progress import Budget

    mid_rows = 0.5 * (grid.row_edges[:-1] + grid.row_edges[1:])
    cos_row = np.cos((0.5 - mid_rows / grid.height) * np.pi)
    return lights_mod._median_cut(grid.energy @ em.LUMA, lights.count, cos_row, Budget())


@pytest.mark.parametrize("when", ["before the solve", "between multiscale levels"])
def test_a_cancel_seen_between_stages_is_a_solver_cancel(rng, monkeypatch, when):
    # Whether the native solver or the multiscale start between its levels sees the token,
    # the caller gets the same error class.
    n = 6000
    x, y = rng.random((n, 2)), rng.random((n, 2))
    w = np.full(n, 1.0 / n)
    token = threading.Event()
    if when == "before the solve":
        token.set()
    else:
        levels = []
        native_solve = tr._native_solve

        def cancel_after_the_first_level(*args, **kwargs):
            out = native_solve(*args, **kwargs)
            levels.append(1)
            token.set()
            return out

        monkeypatch.setattr(tr, "_native_solve", cancel_after_the_first_level)
    with pytest.raises(tr.SolverCancelled):
        tr.solve(w, w, x, y, cancel=token)
    assert when == "before the solve" or levels == [1]
