"""Same inputs and seed give identical lamps, stipples and plans (bitwise)."""
import numpy as np

from displacement_interpolation.core import envmap as em, stipple as st, transport as tr


def test_transport_plans_are_identical_across_runs(rng):
    x, y = rng.random((3000, 2)), rng.random((2500, 2))
    a, b = rng.random(3000), rng.random(2500)
    a, b = a / a.sum(), b / b.sum()
    r1, r2 = tr.solve(a, b, x, y), tr.solve(a, b, x, y)
    for f in ("source", "target", "mass", "u", "v"):
        assert np.array_equal(getattr(r1, f), getattr(r2, f))
    assert r1.cost == r2.cost and r1.iterations == r2.iterations


def test_plans_are_identical_for_any_thread_count(rng):
    """Large enough (12k sources) that the block searches are shared with a second thread:
    the pivots, plan and duals are the one-thread solve's to the last bit."""
    x, y = rng.random((12000, 2)), rng.random((12000, 2))
    a, b = rng.random(12000), rng.random(12000)
    a, b = a / a.sum(), b / b.sum()
    one, two, three = (tr.solve(a, b, x, y, threads=t) for t in (1, 2, 3))
    for r in (two, three):
        for f in ("source", "target", "mass", "u", "v"):
            assert np.array_equal(getattr(one, f), getattr(r, f))
        assert (r.cost, r.iterations, r.rounds) == (one.cost, one.iterations, one.rounds)


def test_lights_and_their_paths_are_identical(rng):
    img = rng.random((64, 128, 3)) ** 8 * 50
    l1, l2 = em.extract_lights(img, 40), em.extract_lights(img, 40)
    assert np.array_equal(l1.directions, l2.directions) and np.array_equal(l1.rgb_power, l2.rgb_power)
    other = em.extract_lights(img[:, ::-1].copy(), 40)
    p1, p2 = em.interpolate_lights(l1, other), em.interpolate_lights(l2, other)
    assert np.array_equal(p1.directions, p2.directions) and np.array_equal(p1.rgb_power, p2.rgb_power)


def test_stipples_are_identical_for_a_seed(rng):
    img = rng.random((80, 80))
    assert np.array_equal(st.stipple(img, 500, iterations=5, seed=3), st.stipple(img, 500, iterations=5, seed=3))
