"""Value function interpolation (the paper's §5.3): value iteration's fixed point, the
interpolated function at t = 0 and 1 equal to the inputs' fits, and particles driven by it
scoring above linear reward interpolation's at intermediate times (Fig. 12)."""
import numpy as np
import pytest

from displacement_interpolation.core import value_functions as vf


@pytest.fixture(scope="module")
def run():
    return vf.validation(times=(0.25, 0.5, 0.75), particles=24)


def test_value_iteration_reaches_the_bellman_fixed_point(run):
    world, (va, _) = run["world"], run["values"]
    a = run["placements"][0]
    backup = world.reward(world.states, a) + world.gamma * np.max(
        [world.lookup(va, world.step(world.states, act)) for act in world.ACTIONS], axis=0)
    assert np.abs(backup - va).max() < 1e-5
    # the best states are in the target, the worst in the obstacle
    assert world.reward(world.states[[np.argmax(va)]], a)[0] == 1.0
    assert world.reward(world.states[[np.argmin(va)]], a)[0] == -1.0


def test_the_ends_are_the_inputs_fits(run):
    world, di = run["world"], run["interpolation"]
    pts = world.index_points()
    for t, v in ((0.0, run["values"][0]), (1.0, run["values"][1])):
        # the fit of v alone: displacement interpolation from v to itself moves nothing
        alone = vf.interpolate_value_functions(world, v, v).evaluate(0.5, pts)
        got = di.evaluate(t, pts)
        assert np.allclose(got, alone, rtol=1e-9, atol=1e-9 * np.abs(v).max()), np.abs(got - alone).max()
        # and the fit is the input up to the Gaussians' resolution (sigma ~ one grid cell in 4-D)
        assert np.linalg.norm(got - v) < 0.3 * np.linalg.norm(v)


def test_particles_under_our_interpolation_score_above_linear_reward_interpolation(run):
    for row in run["rows"]:
        assert row["ours"] > row["linear_reward"], row
    half = [r for r in run["rows"] if r["t"] == 0.5][0]
    assert half["ours"] > 85 and half["ours"] - half["linear_reward"] > 15, half
