"""Shared test helpers. Tests import the installed package `displacement_interpolation`."""
import numpy as np
import pytest


def bpy_available():
    try:
        import bpy  # noqa: F401
    except Exception:
        return False
    return True


def check_certificate(res, C, a, b, rtol=1e-9):
    """Independent optimality check, in numpy: primal feasibility, dual feasibility over all
    pairs, complementary slackness on the plan, zero duality gap, basis size."""
    n, m = C.shape
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    assert res.status == "optimal"
    assert len(res.source) <= n + m - 1, "more plan entries than a basis has"
    assert (res.mass > 0).all()
    total = a.sum()
    row = np.bincount(res.source, weights=res.mass, minlength=n)
    col = np.bincount(res.target, weights=res.mass, minlength=m)
    assert np.abs(row - a).max() <= 1e-12 * total
    assert np.abs(col - b).max() <= 1e-12 * total
    # Rounding allowance: relative to the magnitudes in each constraint, plus a floor of
    # 1e-13 of the largest cost (the duals of |x-y|^2 are sums of terms of that size).
    scale = np.abs(C) + np.abs(res.u)[:, None] + np.abs(res.v)[None, :] + 1e-4 * np.abs(C).max()
    slack = C - res.u[:, None] - res.v[None, :]
    assert (slack >= -rtol * scale).all(), f"dual infeasible by {slack.min()}"
    on_plan = slack[res.source, res.target]
    assert (np.abs(on_plan) <= rtol * scale[res.source, res.target]).all(), "complementary slackness fails"
    primal = float(np.sum(res.mass * C[res.source, res.target]))
    dual = float(a @ res.u + b @ res.v)
    assert abs(primal - res.cost) <= 1e-12 * max(abs(primal), 1e-300) + 1e-300
    gap_scale = float(np.sum(res.mass * scale[res.source, res.target])) + 1e-300
    assert abs(primal - dual) <= rtol * gap_scale, f"duality gap {primal - dual}"


@pytest.fixture(scope="module")
def fresh_addon():
    """An empty Blender scene with the add-on registered, for one test module."""
    import bpy

    import displacement_interpolation as di

    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    yield
    di.unregister()


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
