"""Domains of displacement interpolation: R^n, the unit sphere S^n and the flat torus.

Each manifold gives the geodesic distance, the ground cost d^p and the geodesic point
gamma(t) between paired points. Points are rows of (n, d) arrays.
"""
import numpy as np
from scipy.spatial import cKDTree
from scipy.special import dawsn

from . import checks
from .errors import InterpolationError


class Euclidean:
    name = "euclidean"

    def distance(self, x, y):
        return np.linalg.norm(np.asarray(y, float) - np.asarray(x, float), axis=-1)

    def geodesic(self, x, y, t):
        x, y = np.asarray(x, float), np.asarray(y, float)
        return (1.0 - t) * x + t * y

    def transport_args(self, p=2):
        return {"metric": "sqeuclidean"} if p == 2 else {"metric": "euclidean", "p": p}

    def kernel_normalization(self, sigma, dim):
        return (2.0 * np.pi * np.asarray(sigma, float) ** 2) ** (-dim / 2.0)

    # Neighbour search: a KD-tree in coordinates where a geodesic ball is a Euclidean ball.
    def tree(self, points):
        return cKDTree(points)

    def tree_coords(self, points):
        return np.asarray(points, float)

    def search_radius(self, r):
        return r


class Sphere:
    """Unit sphere S^(d-1) in R^d with the great-circle distance."""

    name = "sphere"

    def distance(self, x, y):
        x, y = np.asarray(x, float), np.asarray(y, float)
        # atan2 form: accurate for nearby and for nearly antipodal points alike.
        return 2.0 * np.arctan2(np.linalg.norm(x - y, axis=-1), np.linalg.norm(x + y, axis=-1))

    def geodesic(self, x, y, t):
        """Slerp at constant speed. Antipodal pairs have no unique great circle; we take the
        one through the coordinate axis least aligned with x (deterministic, documented)."""
        x, y = np.atleast_2d(np.asarray(x, float)), np.atleast_2d(np.asarray(y, float))
        x, y = np.broadcast_arrays(x, y)
        theta = self.distance(x, y)
        # Tangent direction at x towards y.
        tangent = y - np.sum(x * y, axis=-1, keepdims=True) * x
        norm = np.linalg.norm(tangent, axis=-1, keepdims=True)
        degenerate = norm[:, 0] < 1e-12
        if degenerate.any():
            xd = x[degenerate]
            axis = np.eye(x.shape[1])[np.argmin(np.abs(xd), axis=1)]
            tangent[degenerate] = axis - np.sum(xd * axis, axis=-1, keepdims=True) * xd
            norm[degenerate] = np.linalg.norm(tangent[degenerate], axis=-1, keepdims=True)
        tangent = tangent / np.maximum(norm, 1e-300)
        ang = (np.asarray(t, float) * theta)[..., None]
        out = np.cos(ang) * x + np.sin(ang) * tangent
        same = theta < 1e-15
        out[same] = x[same]
        return out / np.linalg.norm(out, axis=-1, keepdims=True)

    def transport_args(self, p=2):
        return {"metric": "sphere", "p": p}

    def kernel_normalization(self, sigma, dim):
        """1 / integral of exp(-theta^2 / 2 sigma^2) over S^2, so every kernel carries unit mass
        on the sphere itself. Up to sigma = 0.35 the integral over [0, pi] is the one over
        [0, inf) to 1e-16, sqrt(2) sigma D(sigma / sqrt(2)) (D: Dawson's integral, exact and
        fast); wider kernels by 400-node Gauss-Legendre quadrature (1e-14)."""
        if dim != 3:
            return (2.0 * np.pi * np.asarray(sigma, float) ** 2) ** (-(dim - 1) / 2.0)
        sigma = np.atleast_1d(np.asarray(sigma, float))
        integral = np.sqrt(2.0) * sigma * dawsn(sigma / np.sqrt(2.0))
        wide = sigma > 0.35
        if wide.any():
            nodes, weights = np.polynomial.legendre.leggauss(400)
            theta = 0.5 * np.pi * (nodes + 1.0)
            vals = np.exp(-theta[None, :] ** 2 / (2.0 * sigma[wide, None] ** 2)) * np.sin(theta)[None, :]
            integral[wide] = 0.5 * np.pi * (vals @ weights)
        return 1.0 / (2.0 * np.pi * integral)

    def tree(self, points):
        return cKDTree(points)

    def tree_coords(self, points):
        return np.asarray(points, float)

    def search_radius(self, r):
        """Chord length of a geodesic radius r."""
        return 2.0 * np.sin(0.5 * np.minimum(r, np.pi)) * (1 + 1e-12) + 1e-15


class Torus:
    """Flat torus R^d / (periods Z^d); every coordinate wraps the short way round."""

    name = "torus"

    def __init__(self, periods):
        self.periods = checks.array(periods, "periods", InterpolationError, ndims=(0, 1)).reshape(-1)
        if self.periods.size == 0 or not (self.periods > 0).all():
            raise InterpolationError(f"torus periods must be positive numbers, got {periods!r}")

    def wrap(self, x):
        return np.mod(x, self.periods)

    def offset(self, x, y):
        """Shortest displacement from x to y (ties at half a period round to even)."""
        d = np.asarray(y, float) - np.asarray(x, float)
        return d - self.periods * np.round(d / self.periods)

    def distance(self, x, y):
        return np.linalg.norm(self.offset(x, y), axis=-1)

    def geodesic(self, x, y, t):
        return self.wrap(np.asarray(x, float) + t * self.offset(x, y))

    def transport_args(self, p=2):
        return {"metric": "torus", "p": p, "periods": self.periods}

    def kernel_normalization(self, sigma, dim):
        return (2.0 * np.pi * np.asarray(sigma, float) ** 2) ** (-dim / 2.0)

    def tree(self, points):
        return cKDTree(self.wrap(points), boxsize=self.periods)

    def tree_coords(self, points):
        return self.wrap(points)

    def search_radius(self, r):
        return np.minimum(r, 0.5 * self.periods.min() * (1 - 1e-12))


def make_manifold(name, periods=None):
    if name == "euclidean":
        return Euclidean()
    if name == "sphere":
        return Sphere()
    if name == "torus":
        if periods is None:
            raise InterpolationError("manifold='torus' needs periods")
        return Torus(periods)
    raise InterpolationError(f"manifold must be 'euclidean', 'sphere' or 'torus', got {name!r}")
