"""Value function interpolation (the paper's §5.3): an oriented particle's optimal value
function for a target and an obstacle, computed for two placements of them, interpolated.

The state is 4-D: position (x, y) in the unit square, heading theta, and turn rate omega; the
particle moves at constant speed and controls its angular acceleration (left, none, right).
A reward is +1 per step inside the target square and -1 inside the obstacle square; the
value function (the discounted cost-to-go, maximised) comes from value iteration on a grid
with multilinear interpolation between its nodes. Displacement interpolation between two
value functions (signed: the positive hill round the target and the negative dip at the
obstacle move separately) gives a value function for a placement in between, without solving
for it; the baseline is linear reward interpolation, whose optimal policy heads for either of
two half-targets. A particle's score is the reference value (of the in-between placement)
summed along its path, as a percentage of what the reference policy scores (Fig. 12).
"""
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from . import checks
from .errors import InterpolationError
from .interpolate import DisplacementInterpolation

__all__ = ["ParticleWorld", "Placement", "interpolate_value_functions", "validation", "PLACEMENTS"]

# The two placements of the example (Fig. 11): the target above, the obstacle in the way,
# on the left and on the right; particles start at the bottom centre.
PLACEMENTS = ((0.2, 0.85), (0.3, 0.5)), ((0.8, 0.85), (0.7, 0.5))


@dataclass
class Placement:
    """Centres of the target and the obstacle squares (in the unit square)."""
    target: tuple
    obstacle: tuple

    def between(self, other, t):
        lerp = lambda a, b: tuple((1 - t) * np.asarray(a) + t * np.asarray(b))  # noqa: E731
        return Placement(lerp(self.target, other.target), lerp(self.obstacle, other.obstacle))


class ParticleWorld:
    """The grid, the dynamics and the rewards.

    Parameters
    ----------
    size : int
        Grid nodes along x and y (headings: ``headings``, turn rates: ``turn_rates``).
    speed, dt, max_turn, gamma, half_width
        Particle speed (units / s), time step, largest turn rate (rad / s), discount per
        step, half the side of the target and obstacle squares.
    """

    ACTIONS = (-1.0, 0.0, 1.0)

    def __init__(self, size=12, headings=8, turn_rates=3, speed=0.6, dt=0.08, max_turn=5.0, gamma=0.9,
                 half_width=0.09):
        self.size = checks.integer(size, "size", InterpolationError, low=4, high=64)
        self.headings = checks.integer(headings, "headings", InterpolationError, low=4, high=64)
        self.turn_rates = checks.integer(turn_rates, "turn_rates", InterpolationError, low=3, high=33)
        self.speed, self.dt, self.max_turn, self.gamma, self.half_width = speed, dt, max_turn, gamma, half_width
        xs = np.linspace(0, 1, self.size)
        th = np.arange(self.headings) * 2 * np.pi / self.headings
        om = np.linspace(-max_turn, max_turn, self.turn_rates)
        self.axes = (xs, xs, th, om)
        grids = np.meshgrid(*self.axes, indexing="ij")
        self.states = np.stack([g.ravel() for g in grids], axis=1)  # (N, 4) physical states
        self.shape = tuple(len(a) for a in self.axes)

    # --- the grid in index units (each axis' spacing 1), where interpolation works ---
    def index_points(self):
        """The grid nodes in index units (x, y, heading, turn rate), spacing 1 on every axis."""
        grids = np.meshgrid(*(np.arange(n, dtype=float) for n in self.shape), indexing="ij")
        return np.stack([g.ravel() for g in grids], axis=1)

    def periods(self):
        """Torus periods in index units: headings wrap; the other axes get twice their span
        so that they never do."""
        return np.array([2.0 * self.size, 2.0 * self.size, float(self.headings), 2.0 * self.turn_rates])

    def step(self, states, action):
        x, y, th, om = states.T
        om = np.clip(om + action * self.max_turn * self.dt * 4.0, -self.max_turn, self.max_turn)
        th = np.mod(th + om * self.dt, 2 * np.pi)
        x = np.clip(x + self.speed * self.dt * np.cos(th), 0, 1)
        y = np.clip(y + self.speed * self.dt * np.sin(th), 0, 1)
        return np.column_stack([x, y, th, om])

    def reward(self, states, placement):
        x, y = states[:, 0], states[:, 1]
        inside = lambda c: (np.abs(x - c[0]) <= self.half_width) & (np.abs(y - c[1]) <= self.half_width)  # noqa
        return inside(placement.target).astype(float) - inside(placement.obstacle).astype(float)

    def lookup(self, values, states):
        """Multilinear interpolation of grid values at physical states (heading wraps)."""
        grid = values.reshape(self.shape)
        idx = np.stack([states[:, 0] * (self.size - 1), states[:, 1] * (self.size - 1),
                        states[:, 2] / (2 * np.pi) * self.headings,
                        (states[:, 3] + self.max_turn) / (2 * self.max_turn) * (self.turn_rates - 1)])
        # wrap the heading by padding one slice
        padded = np.concatenate([grid, grid[:, :, :1]], axis=2)
        return ndimage.map_coordinates(padded, idx, order=1, mode="nearest")

    def value_function(self, reward_fn, iterations=200, tol=1e-6):
        """Value iteration: V = max_a r(s) + gamma V(step(s, a)) at the grid nodes."""
        r = reward_fn(self.states)
        nexts = [self.step(self.states, a) for a in self.ACTIONS]
        v = np.zeros(len(self.states))
        for _ in range(iterations):
            new = r + self.gamma * np.max([self.lookup(v, s) for s in nexts], axis=0)
            if np.abs(new - v).max() < tol:
                return new
            v = new
        return v

    def rollout(self, values, starts, steps=90):
        """Paths of particles following the greedy policy of a value function."""
        path = [starts]
        s = starts
        for _ in range(steps):
            candidates = [self.step(s, a) for a in self.ACTIONS]
            best = np.argmax([self.lookup(values, c) for c in candidates], axis=0)
            s = np.stack(candidates)[best, np.arange(len(s))]
            path.append(s)
        return np.stack(path)  # (steps + 1, particles, 4)

    def score(self, path, reference_values):
        """The reference value summed along each path (one number per particle)."""
        return np.array([self.lookup(reference_values, path[:, k]).sum() for k in range(path.shape[1])])


def interpolate_value_functions(world, values_a, values_b, *, neighbor=6, bands=2, progress=None, cancel=None,
                                max_seconds=None):
    """Displacement interpolation between two value functions on the world's grid (index
    units, headings periodic, signed parts separately); returns the interpolation, whose
    ``evaluate(t, world.index_points())`` is the value function at t."""
    pts = world.index_points()
    return DisplacementInterpolation(pts, values_a, pts, values_b, manifold="torus", periods=world.periods(),
                                     neighbor=neighbor, bands=bands, progress=progress, cancel=cancel,
                                     max_seconds=max_seconds)


def validation(times=(0.25, 0.5, 0.75), particles=40, seed=0, world=None, steps=90):
    """The paper's Fig. 11 and 12: value functions for the two placements, interpolated;
    at each t the particles' score (the reference value summed along their paths, as a
    percentage of the reference policy's) under our interpolated value function and under
    the value function of the linearly interpolated reward.

    Returns a dict: ``world``, ``placements``, ``values`` (A and B), ``interpolation``,
    ``starts``, and per t a row with the two scores and the paths."""
    world = world or ParticleWorld()
    a, b = (Placement(*p) for p in PLACEMENTS)
    va = world.value_function(lambda s: world.reward(s, a))
    vb = world.value_function(lambda s: world.reward(s, b))
    di = interpolate_value_functions(world, va, vb)
    rng = np.random.default_rng(seed)
    starts = np.column_stack([rng.uniform(0.35, 0.65, particles), rng.uniform(0.05, 0.2, particles),
                              rng.uniform(0, 2 * np.pi, particles), np.zeros(particles)])
    pts = world.index_points()
    rows = []
    for t in times:
        between = a.between(b, t)
        reference = world.value_function(lambda s: world.reward(s, between))
        linear = world.value_function(lambda s: (1 - t) * world.reward(s, a) + t * world.reward(s, b))
        ours = di.evaluate(t, pts)
        paths = {name: world.rollout(v, starts, steps) for name, v in
                 (("reference", reference), ("ours", ours), ("linear reward", linear))}
        best = world.score(paths["reference"], reference).mean()
        rows.append({"t": t, "placement": between,
                     "ours": float(100 * world.score(paths["ours"], reference).mean() / best),
                     "linear_reward": float(100 * world.score(paths["linear reward"], reference).mean() / best),
                     "paths": paths})
    return {"world": world, "placements": (a, b), "values": (va, vb), "interpolation": di, "starts": starts,
            "rows": rows}
