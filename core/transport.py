"""Exact optimal transport and assignment with the bundled native network simplex.

``solve`` returns the sparse optimal plan (at most n + m - 1 entries), its cost and dual
potentials ``u, v`` with ``u[i] + v[j] <= c[i, j]`` for every pair and equality on the
plan: a certificate of optimality anyone can check (:func:`verify` checks it).

Before the native solve, :func:`solve` reduces what would make it slow or inexact without
changing the optimum: coincident points merge (their costs are identical, so the merged
plan splits back exactly); a side with one point has its plan in closed form; coordinates
far from the origin or of extreme size are translated and scaled by a power of two (the
duals are mapped back, so they certify the caller's own costs at the caller's scale); for
|x - y|^2, sets whose spreads differ by direction (a line against a square) are mapped
x -> A x, y -> A^-T y, which keeps every <x, y> and so the optimum.
"""
from dataclasses import dataclass

import numpy as np

from . import _native, checks
from .certificate import Certificate, pair_costs, verify
from .errors import (NativeError, NativeUnavailable, ResourceError, SolverCancelled, SolverLimitReached, TransportInputError)
from .progress import Budget
from .system import available_memory

__all__ = ["solve", "assign", "verify", "Certificate", "TransportResult", "AssignmentResult",
           "TransportInputError", "ResourceError", "SolverCancelled", "SolverLimitReached", "NativeUnavailable",
           "cost_matrix", "memory_estimate"]

METRICS = ("sqeuclidean", "euclidean", "sphere", "torus")
# Largest relative gap between the two totals a caller may allow (larger is a user error:
# the masses describe different amounts, and the solver would rescale them silently).
MAX_MASS_RTOL = 1e-3
# Largest cost exponent: pi^64 x (n + m) stays far from overflow.
MAX_P = 64.0


@dataclass
class TransportResult:
    source: np.ndarray      # plan entry k moves mass[k] from source[k] ...
    target: np.ndarray      # ... to target[k]
    mass: np.ndarray
    cost: float             # sum of mass * c(source, target)
    u: np.ndarray           # dual potentials of the sources
    v: np.ndarray           # dual potentials of the targets
    status: str             # always "optimal" for a returned result
    iterations: int         # simplex pivots
    rounds: int = 0         # full pricing passes (the last one certified optimality)
    warm_started: bool = False  # the solve began from a refined coarse solution

    def dense_plan(self, n, m):
        plan = np.zeros((n, m))
        np.add.at(plan, (self.source, self.target), self.mass)
        return plan


@dataclass
class AssignmentResult:
    perm: np.ndarray        # y[perm[i]] is the partner of x[i]
    cost: float
    u: np.ndarray
    v: np.ndarray
    iterations: int


@dataclass
class _Problem:
    """A validated problem: metric 'dense', 'euclidean' (|x-y|^p), 'sphere' or 'torus'."""
    a: np.ndarray
    b: np.ndarray
    metric: str
    p: float
    x: np.ndarray = None
    y: np.ndarray = None
    cost: np.ndarray = None
    periods: np.ndarray = None

    @property
    def n(self):
        return self.a.shape[0]

    @property
    def m(self):
        return self.b.shape[0]

    def with_(self, **changes):
        fields = dict(a=self.a, b=self.b, metric=self.metric, p=self.p, x=self.x, y=self.y, cost=self.cost,
                      periods=self.periods)
        fields.update(changes)
        return _Problem(**fields)

    def costs(self, i, j):
        """c(i_k, j_k) for index arrays of equal length."""
        if self.cost is not None:
            return self.cost[i, j]
        return pair_costs(self.x[i], self.y[j], self.metric, self.p, self.periods)


@dataclass
class _Options:
    threads: int = 0
    shortlist: int = 0
    tolerance: float = 0.0
    multiscale: bool = True


def _as_masses(w, name, count=None):
    arr = checks.array(w, name, TransportInputError, ndims=(1,))
    if count is not None and arr.shape[0] != count:
        raise TransportInputError(f"{name} has {arr.shape[0]} masses but there are {count} points")
    if arr.shape[0] == 0:
        raise TransportInputError(f"{name} is empty")
    if arr.shape[0] >= 2**31 - 1:
        raise TransportInputError(f"{name} has {arr.shape[0]} entries; the solver takes fewer than 2^31 - 1")
    if (arr < 0).any():
        k = int(np.argmax(arr < 0))
        raise TransportInputError(f"{name} has negative mass {arr[k]!r} at index {k}")
    return arr


def _as_points(pts, name):
    arr = checks.array(pts, name, TransportInputError, ndims=(1, 2))
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise TransportInputError(f"{name} must be an (n, d) array of points, got shape {np.shape(pts)}")
    if arr.shape[1] > 4096:
        raise TransportInputError(f"{name} has {arr.shape[1]} dimensions; at most 4096 are supported")
    return np.ascontiguousarray(arr)


def _prepare(a, b, x, y, metric, p, periods, cost):
    """Validate everything; returns a _Problem."""
    if cost is not None:
        if x is not None or y is not None:
            raise TransportInputError("give either a cost matrix or points x and y, not both")
        c = checks.array(cost, "cost", TransportInputError, ndims=(2,))
        if c.size == 0:
            raise TransportInputError(f"cost must be a non-empty 2-D matrix, got shape {c.shape}")
        return _Problem(_as_masses(a, "a", c.shape[0]), _as_masses(b, "b", c.shape[1]), "dense", 1.0, cost=c)
    if x is None or y is None:
        raise TransportInputError("give points x and y (or a cost matrix)")
    metric = checks.choice(metric, "metric", TransportInputError, METRICS)
    x = _as_points(x, "x")
    y = _as_points(y, "y")
    if x.shape[1] != y.shape[1]:
        raise TransportInputError(f"x and y have different dimensions: {x.shape[1]} and {y.shape[1]}")
    p = checks.number(p, "p", TransportInputError, low=1.0, high=MAX_P)
    if metric == "sqeuclidean":
        if p != 2:
            raise TransportInputError("metric='sqeuclidean' is |x-y|^2; use metric='euclidean' with p for |x-y|^p")
        metric = "euclidean"
    periods_arr = None
    if metric == "sphere":
        if x.shape[1] < 2:
            raise TransportInputError("sphere points must be unit vectors in R^d, d >= 2")
        for name, pts in (("x", x), ("y", y)):
            err = np.abs(np.linalg.norm(pts, axis=1) - 1.0)
            if err.max() > 1e-6:
                k = int(np.argmax(err))
                raise TransportInputError(
                    f"{name}[{k}] is not a unit vector (norm {np.linalg.norm(pts[k]):.9g}); normalise sphere points")
    if metric == "torus":
        if periods is None:
            raise TransportInputError("metric='torus' needs periods (one per dimension)")
        per = checks.array(periods, "periods", TransportInputError, ndims=(0, 1))
        if per.ndim == 1 and per.shape[0] not in (1, x.shape[1]):
            raise TransportInputError(f"periods has {per.shape[0]} entries for {x.shape[1]}-D points "
                                      f"(give one per dimension, or one for all)")
        periods_arr = np.ascontiguousarray(np.broadcast_to(per, (x.shape[1],)), dtype=np.float64)
        if not (periods_arr > 0).all():
            raise TransportInputError(f"torus periods must be finite and > 0, got {periods_arr.tolist()}")
    elif periods is not None:
        raise TransportInputError("periods only apply to metric='torus'")
    a = _as_masses(a, "a", x.shape[0])
    b = _as_masses(b, "b", y.shape[0])
    return _Problem(a, b, metric, p, x=x, y=y, periods=periods_arr)


def memory_estimate(n, m, dim):
    """Bytes a solve of n x m points takes at its peak: the native solver's arrays (48
    candidate arcs of 12 B per source and their reverse index, ~256 B per source and ~192 B
    per target of spanning tree, Euler tour, pricing state and k-d trees, the tied arcs kept
    beside the lists, the point copies), the plan and duals in both worlds, and the coarse
    levels of the multiscale start, with a quarter to spare. Measured peaks of random-masses solves (bench/robustness.py,
    n = m): 160 MB at 100k, 519 MB at 300k, 1,696 MB at 1M, against 227, 616 and 1,977 MB here."""
    # ... and ~2 tied arcs a source on lattices (1.56-1.85 at DOTmark 256^2's fine level; none
    # on random points), met in a pass (16 B, copied once) and kept (12 B, the old and the new).
    per_source = 48 * 12 + 192 + 256 + 24 * dim + 2 * (2 * 16 + 2 * 12)
    per_target = 192 + 24 * dim
    plan = (n + m) * (4 + 4 + 8 + 8 + 8 + 3 * 8 * 3)
    return int((n * per_source + m * per_target + plan) * 5 / 4) + (32 << 20)


# Problems with at least this many points with mass on a side first solve a clustered copy of
# that side (measured on the DOTmark-style classes: 500 beat 2000 on every class, Shapes at
# 128^2 0.95 -> 0.58 s, whose ~1,500 non-zero bins were solved cold; 250 gained nothing
# more). A smaller side keeps its points: 16 sources against 200k targets took 51 s cold
# (2,045 pricing rounds), 1.8 s from the targets' coarse levels.
MULTISCALE_MIN = 500
# Points per k-d cell of the clustered copy: cells of 1-2 points make the refined coarse
# optimum close to the fine one (fewer pivots), at more levels of recursion. Assignments
# (equal masses) gain less from the start and pay for the levels: cells of 2-4 points
# (measured: uniform 100k 16 s with 2-4, 21 s with 1-2; random masses 32k 8 s with 1-2,
# 9 s with 2-4, 15 s with 4-8).
CLUSTER_SIZE = 2
CLUSTER_SIZE_EQUAL_MASSES = 4
# |x - y|^2 problems whose two sets' spreads differ by direction more than this (the
# balancing map's largest over least stretch) are given one covariance (``_aligned``).
BALANCE_MIN_ANISOTROPY = 2.5
# Points a side whose moments choose that map (a sample of them past this many).
MOMENT_SAMPLE = 8192
# A side of the multiscale start whose k-d cells are this much wider than the other side's
# keeps its points at that level (``_multiscale_start``).
KEEP_WIDER_SIDE = 3.0


def kd_clusters(pts, size=CLUSTER_SIZE):
    """Labels grouping points into k-d tree cells of about `size` points (median splits
    moved off ties, cells of at most `size` left whole; see di_kd_cells): size/2..size
    points where no coordinates tie, boxes of whole rows on a lattice."""
    n = pts.shape[0]
    return _native.kd_cells(pts, max(0, int(np.ceil(np.log2(n / size)))) if n else 0, size)


def _principal_axes(cell, pts, weight, cells):
    """Per cell, the principal axis of the weighted points in it (unit vectors, (cells, d));
    the first coordinate axis where a cell's points do not spread."""
    d = pts.shape[1]
    w = np.bincount(cell, weights=weight, minlength=cells)
    mean = np.stack([np.bincount(cell, weights=weight * pts[:, k], minlength=cells) for k in range(d)], 1)
    mean /= np.maximum(w, 1e-300)[:, None]
    dev = pts - mean[cell]
    cov = np.zeros((cells, d, d))
    for k in range(d):
        for l in range(k, d):
            cov[:, k, l] = cov[:, l, k] = np.bincount(cell, weights=weight * dev[:, k] * dev[:, l], minlength=cells)
    if d == 2:  # closed form: no LAPACK call, whose BLAS threads would then spin beside the solver
        p, q, r = cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]
        angle = 0.5 * np.arctan2(2.0 * q, p - r)
        axis = np.stack([np.cos(angle), np.sin(angle)], 1)
        flat = 0.5 * (p + r) + np.hypot(0.5 * (p - r), q) <= 1e-300
    else:
        vals, vecs = np.linalg.eigh(cov)
        axis = vecs[:, :, -1]
        flat = vals[:, -1] <= 1e-300
    axis[flat] = np.eye(d)[0]
    return axis


def _refine(x, a, lx, y, b, ly, coarse, emb_x, emb_y):
    """A feasible fine plan with forest support, near the coarse optimum: each source cell
    splits its sources' mass over its coarse arcs, and each target cell splits what arrives
    over its targets, both by the north-west corner rule along the cell's principal axis."""
    cells_x, cells_y = lx.max() + 1, ly.max() + 1
    src, tgt, mass = coarse.source, coarse.target, coarse.mass
    cy = np.stack([np.bincount(ly, weights=emb_y[:, k], minlength=cells_y) for k in range(emb_y.shape[1])], 1)
    cy /= np.maximum(np.bincount(ly, minlength=cells_y), 1)[:, None]
    # Stage 1, per source cell: its sources against its coarse arcs, ordered along the axis
    # of the cells those arcs lead to.
    axis = _principal_axes(src, cy[tgt], mass, cells_x)
    s_idx, arc, amount = _native.north_west(lx, (emb_x * axis[lx]).sum(1), a, src, (cy[tgt] * axis[src]).sum(1),
                                            mass, cells_x)
    # Stage 2, per target cell: the pieces arriving there against its targets, ordered
    # along the axis of where the pieces come from.
    cell = tgt[arc]
    axis = _principal_axes(cell, emb_x[s_idx], amount, cells_y)
    p_idx, t_idx, flow = _native.north_west(cell, (emb_x[s_idx] * axis[cell]).sum(1), amount, ly,
                                            (emb_y * axis[ly]).sum(1), b, cells_y)
    # Each (source, target) pair comes once: a source's stage-1 pieces lie on distinct
    # coarse arcs of its cell, so they reach distinct target cells (and a repeat would do no
    # harm: the warm tree's search from the supplies takes one arc per pair of nodes).
    return s_idx[p_idx], t_idx, flow


def _multiscale_start(prob, budget, opts):
    """The start of a large solve from the optimum of a clustered copy of the problem.

    A side with at least ``MULTISCALE_MIN`` points with mass is grouped into k-d cells of
    about two points (a smaller side keeps its points, and so does a side whose cells would be
    ``KEEP_WIDER_SIDE`` x wider than the other side's); the cells' transport problem is solved
    exactly (itself multiscale when large). Its plan, refined to the points (``_refine``),
    is the warm-start basis of the fine solve; minus its target duals, extrapolated to first
    order for |x-y|^2 (grad v(y) = 2 (y - T^-1(y))), choose each source's first candidate
    arcs. This only starts the solve: the fine optimum and its certificate over all pairs
    are the same. Returns (guide, warm arcs).
    """
    a, b, x, y, metric, periods = prob.a, prob.b, prob.x, prob.y, prob.metric, prob.periods
    # Points without mass take no part (RBF weights are often sparse): cells of the others.
    ia, ib = np.flatnonzero(a > 0), np.flatnonzero(b > 0)
    a_on, b_on, x_on, y_on = a[ia], b[ib], x[ia], y[ib]
    cell_points = CLUSTER_SIZE_EQUAL_MASSES if (a_on == a_on[0]).all() and (b_on == b_on[0]).all() else CLUSTER_SIZE

    def cells(pts, w, keep=False):
        emb = np.mod(pts, periods) if metric == "torus" else pts
        coarsen = len(pts) >= MULTISCALE_MIN and not keep
        labels = kd_clusters(emb, cell_points) if coarsen else np.arange(len(pts))
        count = labels.max() + 1
        mass = np.bincount(labels, weights=w, minlength=count)
        size = np.bincount(labels, minlength=count)
        centre = np.stack([np.bincount(labels, weights=emb[:, d], minlength=count) for d in range(emb.shape[1])], 1)
        centre /= size[:, None]
        if metric == "sphere":
            norm = np.linalg.norm(centre, axis=1, keepdims=True)
            centre = np.where(norm > 1e-12, centre / np.maximum(norm, 1e-300), pts[np.unique(labels, return_index=True)[1]])
        return labels, mass, centre, emb

    lx, ma, cx, ex = cells(x_on, a_on)
    ly, mb, cy, ey = cells(y_on, b_on)
    if len(x_on) >= MULTISCALE_MIN and len(y_on) >= MULTISCALE_MIN:
        # A side whose cells are already much wider than the other's keeps its points
        # (sources on a curve against targets that fill the square: halving both widens
        # the sources' cells by 2 a level and the targets' by sqrt 2, and each target cell
        # came to mix the optimal targets of ~sqrt(n) sources).
        width_x = np.sqrt(((ex - cx[lx]) ** 2).sum(1).mean())
        width_y = np.sqrt(((ey - cy[ly]) ** 2).sum(1).mean())
        if width_y > KEEP_WIDER_SIDE * width_x:
            ly, mb, cy, ey = cells(y_on, b_on, keep=True)
        elif width_x > KEEP_WIDER_SIDE * width_y:
            lx, ma, cx, ex = cells(x_on, a_on, keep=True)
    coarse = _solve(prob.with_(a=ma, b=mb, x=np.ascontiguousarray(cx), y=np.ascontiguousarray(cy)), budget, opts)
    guide_on = -coarse.v[ly]
    if metric == "euclidean" and prob.p == 2:
        inflow = np.bincount(coarse.target, weights=coarse.mass, minlength=cy.shape[0])
        back = np.stack([np.bincount(coarse.target, weights=coarse.mass * cx[coarse.source, d], minlength=cy.shape[0])
                         for d in range(cx.shape[1])], 1)
        pre = np.where(inflow[:, None] > 0, back / np.maximum(inflow, 1e-300)[:, None], cy)
        grad = 2.0 * (cy - pre)
        guide_on = guide_on - ((y_on - cy[ly]) * grad[ly]).sum(1)
    guide = np.zeros(b.shape[0])
    guide[ib] = guide_on  # targets without mass are not in the solve
    src, tgt, flow = _refine(x_on, a_on, lx, y_on, b_on, ly, coarse, ex, ey)
    return np.ascontiguousarray(guide), (ia[src], ib[tgt], flow)


def _groups(pts):
    """Exactly coincident rows: (label of each row, the first row of each group), groups
    numbered in the order of their first rows; None when every row is distinct."""
    n = pts.shape[0]
    if n < 2:
        return None
    order = np.lexsort(pts.T[::-1])              # stable: equal rows keep their order
    ordered = pts[order]
    new = np.empty(n, bool)
    new[0] = True
    np.any(ordered[1:] != ordered[:-1], axis=1, out=new[1:])
    if new.all():
        return None
    run = np.cumsum(new) - 1                     # group of each sorted row
    first = order[new]                           # each group's first row (original index)
    by_first = np.argsort(first, kind="stable")
    rank = np.empty(first.shape[0], np.intp)
    rank[by_first] = np.arange(first.shape[0])
    labels = np.empty(n, np.intp)
    labels[order] = rank[run]
    return labels, first[by_first]


def _merge_coincident(prob):
    """The problem with coincident points merged (their masses summed), and the labels of
    both sides; None when there is nothing to merge. Coincident points have identical cost
    rows, so the merged optimum splits into an optimum of the original (:func:`_split`)."""
    gx, gy = _groups(prob.x), _groups(prob.y)
    if gx is None and gy is None:
        return None

    def side(pts, w, g):
        if g is None:
            return pts, w, None
        labels, first = g
        return np.ascontiguousarray(pts[first]), np.bincount(labels, weights=w, minlength=first.shape[0]), labels

    x, a, lx = side(prob.x, prob.a, gx)
    y, b, ly = side(prob.y, prob.b, gy)
    return prob.with_(a=a, b=b, x=x, y=y), lx, ly


def _split(res, prob, lx, ly):
    """A merged problem's result for the original points: each merged source's plan entries
    split over its members (north-west corner rule), then each merged target's arrivals over
    its members. At most n + m - 1 entries; every member keeps its group's dual. Pieces of a
    few ulps (where a member's mass and an entry's differ in their last bits) are dropped,
    so unit masses stay whole."""
    src, tgt, mass = res.source, res.target, res.mass
    if lx is not None:
        k = np.arange(src.shape[0], dtype=np.float64)
        member, entry, mass = _native.north_west(lx, np.arange(prob.n, dtype=np.float64), prob.a, src, k, mass,
                                                 int(lx.max()) + 1)
        keep = mass > 1e-12 * prob.a[member]
        src, tgt, mass = member[keep].astype(np.intp), tgt[entry[keep]], mass[keep]
    if ly is not None:
        k = np.arange(src.shape[0], dtype=np.float64)
        piece, member, mass = _native.north_west(tgt, k, mass, ly, np.arange(prob.m, dtype=np.float64), prob.b,
                                                 int(ly.max()) + 1)
        keep = mass > 1e-12 * prob.b[member]
        src, tgt, mass = src[piece[keep]], member[keep].astype(np.intp), mass[keep]
    u = res.u if lx is None else res.u[lx]
    v = res.v if ly is None else res.v[ly]
    return TransportResult(src, tgt, mass, float(np.sum(mass * prob.costs(src, tgt))), u, v, res.status,
                           res.iterations, res.rounds, res.warm_started)


def _least_slack(prob, rows, v, budget, pairs=1 << 22):
    """min_j (c_ij - v_j) for each row i of ``rows`` (the largest feasible dual), in chunks."""
    out = np.empty(rows.shape[0])
    step = max(1, pairs // prob.m)
    for lo in range(0, rows.shape[0], step):
        budget.check("transport solve", SolverLimitReached, SolverCancelled)
        r = rows[lo:lo + step]
        C = prob.cost[r] if prob.cost is not None else \
            pair_costs(prob.x[r][:, None, :], prob.y[None, :, :], prob.metric, prob.p, prob.periods)
        out[lo:lo + step] = (C - v[None, :]).min(axis=1)
    return out


def _flipped(prob):
    """Sources and targets exchanged (every cost here is symmetric in its two points)."""
    return prob.with_(a=prob.b, b=prob.a, x=prob.y, y=prob.x,
                      cost=None if prob.cost is None else np.ascontiguousarray(prob.cost.T))


def _closed_form(prob, budget):
    """The plan when a side has at most one point with mass: that point gives to (or takes
    from) every point of the other side. Duals: 0 there, the costs to it on the other side,
    and for points without mass the largest values that keep u_i + v_j <= c_ij. None when
    both sides have two or more points with mass, and for geometric costs when that side
    has points without mass: their duals are k-d searches in the native solve, where a scan
    here costs every pair (a one-dot 128² image against a 128² image took 13 s)."""
    on_a, on_b = np.flatnonzero(prob.a > 0), np.flatnonzero(prob.b > 0)
    if prob.cost is None and ((on_a.shape[0] <= 1 and prob.n > 1) or (on_b.shape[0] <= 1 and prob.m > 1)):
        return None
    if on_a.shape[0] == 0:  # no mass at all (the totals agree): an empty plan
        v = _least_slack(_flipped(prob), np.arange(prob.m), np.zeros(prob.n), budget)
        return TransportResult(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0), 0.0, np.zeros(prob.n), v,
                               "optimal", 0, 0, False)
    if on_a.shape[0] == 1:
        i = int(on_a[0])
        src, tgt = np.full(on_b.shape[0], i, np.intp), on_b
        mass = prob.b[tgt] * (prob.a[i] / prob.b[tgt].sum())
        v = prob.costs(np.full(prob.m, i, np.intp), np.arange(prob.m))
        u = np.zeros(prob.n)
        others = np.flatnonzero(np.arange(prob.n) != i)
        u[others] = _least_slack(prob, others, v, budget)
    elif on_b.shape[0] == 1:
        j = int(on_b[0])
        src, tgt = on_a, np.full(on_a.shape[0], j, np.intp)
        mass = prob.a[src] * (prob.b[j] / prob.a[src].sum())
        u = prob.costs(np.arange(prob.n), np.full(prob.n, j, np.intp))
        v = np.zeros(prob.m)
        others = np.flatnonzero(np.arange(prob.m) != j)
        v[others] = _least_slack(_flipped(prob), others, u, budget)
    else:
        return None
    return TransportResult(src, tgt, mass, float(np.sum(mass * prob.costs(src, tgt))), u, v, "optimal", 0, 0, False)


def _normalised(prob):
    """The problem moved to the origin and scaled to unit size where its coordinates are far
    from the origin or of extreme size (costs are translation invariant, and scaling by a
    power of two is exact): (problem, e) with its costs 2^e times the original's, or (prob,
    None) when nothing was needed. Refuses costs that float64 cannot hold."""
    if prob.cost is not None:
        # Only as far as the solver needs: its potentials reach (n + m) x the largest cost,
        # and scaling down further would flush the smallest costs to zero.
        top = float(np.abs(prob.cost).max())
        room = 1000 - int(np.ceil(np.log2(8.0 * (prob.n + prob.m))))
        k = 0
        if top > 2.0 ** room:
            k = room - int(np.ceil(np.log2(top)))
        elif 0 < top < 2.0 ** -1000:
            k = -int(np.round(np.log2(top)))
        if k == 0:
            return prob, None
        return prob.with_(cost=np.ascontiguousarray(np.ldexp(prob.cost, k))), k
    if prob.metric == "sphere":
        return prob, None
    both = np.concatenate([prob.x.min(0)[None], prob.x.max(0)[None], prob.y.min(0)[None], prob.y.max(0)[None]])
    lo, hi = both.min(0), both.max(0)
    centre = 0.5 * (lo + hi)
    extent = float((hi - lo).max()) if prob.metric == "euclidean" else float(prob.periods.max())
    if not np.isfinite(extent):
        raise TransportInputError("the points' coordinates span more than float64 can hold; rescale them")
    dim = prob.x.shape[1]
    if extent > 0 and abs(prob.p * np.log10(extent * np.sqrt(dim))) + np.log10(prob.n + prob.m) > 300:
        raise TransportInputError(
            f"costs of points {extent:.3g} apart to the power p = {prob.p:g} {'over' if extent > 1 else 'under'}flow "
            f"float64; rescale the points")
    shift = prob.metric == "euclidean" and float(np.abs(centre).max()) > 64.0 * max(extent, 1e-300)
    k = 0
    if extent > 0 and not 2.0 ** -32 <= extent <= 2.0 ** 32:
        k = -int(np.round(np.log2(extent)))
    if not shift and k == 0:
        return prob, None
    x, y, periods = prob.x, prob.y, prob.periods
    if shift:
        x, y = x - centre, y - centre
    if k:
        x, y = np.ldexp(x, k), np.ldexp(y, k)
        periods = None if periods is None else np.ldexp(periods, k)
    return prob.with_(x=np.ascontiguousarray(x), y=np.ascontiguousarray(y), periods=periods), k * prob.p


def _weighted_moments(w, pts):
    """Mean and covariance of points under weights w (some > 0), then again without the
    points more than 4 standard deviations a dimension from the mean (one far point would
    hide that the rest lie on a line). Past MOMENT_SAMPLE points with mass, of that many
    drawn among them (with a fixed seed): the balancing map they choose need not be exact.
    Sums by einsum's own loops, not BLAS products: OpenBLAS's threads spin for a while
    after a product and take a core from the solver's second thread."""
    on = np.flatnonzero(w > 0)
    if on.shape[0] > MOMENT_SAMPLE:
        on = on[np.random.default_rng(0).integers(0, on.shape[0], MOMENT_SAMPLE)]
    w, pts = w[on], pts[on]
    dim = pts.shape[1]

    def moments(weight):
        total = float(weight.sum())
        mean = np.einsum("i,ij->j", weight, pts) / total
        centred = pts - mean
        return mean, centred, np.einsum("i,ij,ik->jk", weight, centred, centred) / total

    mean, centred, cov = moments(w)
    if dim > 1:
        var, axes = np.linalg.eigh(cov)
        var = np.maximum(var, max(float(var.max()), 1e-300) * 1e-12)
        far = (np.einsum("ij,jk->ik", centred, axes) ** 2 / var).sum(1) > 16.0 * dim
        if far.any() and (w * ~far).sum() > 0:
            mean, centred, cov = moments(np.where(far, 0.0, w))
    return mean, cov


def _symmetric_power(s, power, floor=0.0):
    """s^power for a symmetric positive semi-definite s, its eigenvalues raised to at least
    floor x the largest first."""
    w, vec = np.linalg.eigh(s)
    w = np.maximum(w, max(float(w.max()), 1e-300) * floor)
    return (vec * w ** power) @ vec.T


def _balancing_map(sx, sy):
    """(rotation V, stretches d) with A = diag(d) V^T giving x -> A x and y -> A^-T y one
    covariance (A^T A = M, the M with M sx M = sy). Variances below 1e-12 of a set's largest
    (a set on a line or a plane) are raised to that, so A stays finite; M need not be exact,
    as any invertible A keeps the optimum. (d x d products: too small to wake OpenBLAS's
    threads, which spin beside the solver after a large product; measured: no CPU time
    spent in the 0.3 s after an alignment, 0.1 s after a 600 x 600 product.)"""
    root_x, root_x_inv = _symmetric_power(sx, 0.5, 1e-12), _symmetric_power(sx, -0.5, 1e-12)
    m = root_x_inv @ _symmetric_power(root_x @ _symmetric_power(sy, 1.0, 1e-12) @ root_x, 0.5, 1e-12) @ root_x_inv
    w, vec = np.linalg.eigh(0.5 * (m + m.T))
    return vec, np.sqrt(np.maximum(w, float(w.max()) * 1e-12))


def _aligned(prob):
    """For |x - y|^2 the optimal plan depends only on <x_i, y_j>, which translating both sets
    and mapping x -> A x, y -> A^-T y for any invertible A leaves unchanged: the costs change
    by a term of each point alone, which the duals absorb. Returns (x', y', back) with
    back(u', v') the duals of the caller's costs, or None where the problem is not |x - y|^2.

    Matching y's mean and spread to x's makes each source's cheapest targets good candidates
    even when one set is a moved copy of the other. Where the two sets' spreads differ by
    direction (sources on a line, a plane or a thin band against targets that fill the
    square), A also gives both one covariance: otherwise the coarse cells of the wide set
    are too coarse along the one direction the thin set varies in, and the fine solve
    repairs their plan pivot by pivot (30k sources on a line against 30k uniform points
    took 25-31 s, 10.3M pivots). A stretch that would carry any point, massless ones too,
    more than 16 extents out is clipped to that; where the stretches left differ by less than
    BALANCE_MIN_ANISOTROPY, y alone is translated and uniformly scaled (a rotated lattice
    would lose its ties and rows).
    """
    a, b, x, y = prob.a, prob.b, prob.x, prob.y
    if prob.metric != "euclidean" or prob.p != 2 or not a.sum() > 0 or not b.sum() > 0:
        return None
    sa, sb = float(a.sum()), float(b.sum())
    mx, my = (a[:, None] * x).sum(0) / sa, (b[:, None] * y).sum(0) / sb
    vx = float((a * ((x - mx) ** 2).sum(1)).sum()) / sa
    vy = float((b * ((y - my) ** 2).sum(1)).sum()) / sb
    if x.shape[1] > 1 and vx > 0 and vy > 0:
        cx, sx = _weighted_moments(a, x)
        cy, sy = _weighted_moments(b, y)
        vec, stretch = _balancing_map(sx, sy)
        if stretch.max() > BALANCE_MIN_ANISOTROPY * stretch.min():
            px, py = x - cx, y - cy
            rx, ry = np.einsum("ij,jk->ik", px, vec), np.einsum("ij,jk->ik", py, vec)  # in A's axes
            # No point, massless ones too, is carried more than 16 extents out (its costs
            # would be 256 x the largest now, and their rounding the certificate's noise).
            reach = 16.0 * max(float(np.abs(px).max()), float(np.abs(py).max()))
            stretch = np.clip(stretch, np.abs(ry).max(0) / reach, reach / np.maximum(np.abs(rx).max(0), 1e-300))
            if stretch.max() > BALANCE_MIN_ANISOTROPY * stretch.min():
                # A = diag(d) V^T: its rotation and stretches are each exact to rounding, so
                # <A p, A^-T q> = <p, q> holds to rounding whatever A's condition.
                xb, yb = np.ascontiguousarray(rx * stretch), np.ascontiguousarray(ry / stretch)
                delta = cx - cy

                def back(u, v):
                    # |x - y|^2 = |A p - A^-T q|^2 + |p|^2 - |A p|^2 + 2 <p, d> + |d|^2
                    #           + |q|^2 - |A^-T q|^2 - 2 <q, d>, p = x - cx, q = y - cy, d = cx - cy.
                    alpha = (px ** 2).sum(1) - (xb ** 2).sum(1) + 2.0 * (px * delta).sum(1) + float((delta ** 2).sum())
                    beta = (py ** 2).sum(1) - (yb ** 2).sum(1) - 2.0 * (py * delta).sum(1)
                    return u + alpha, v + beta

                return xb, yb, back
    s = np.sqrt(vx / vy) if vx > 0 and vy > 0 else 1.0
    ys = np.ascontiguousarray(s * (y - my) + mx)

    def back(u, v):
        # |x - y|^2 = |x - y'|^2 / s + alpha_i + beta_j for y' = s (y - my) + mx.
        xx, yy, ya = (x ** 2).sum(1), (y ** 2).sum(1), (ys ** 2).sum(1)
        alpha = xx * (1.0 - 1.0 / s) - 2.0 * (x * my).sum(1) + 2.0 * (x * mx).sum(1) / s
        return u / s + alpha, v / s + (yy - ya / s)

    return x, ys, back


def _native_solve(prob, budget, opts, warm):
    """The native solve itself, |x - y|^2 problems aligned first (``_aligned``)."""
    a, b = prob.a, prob.b
    aligned = _aligned(prob)
    solving = prob if aligned is None else prob.with_(x=aligned[0], y=aligned[1])
    guide = None
    if (opts.multiscale and prob.cost is None and warm is None
            and max(np.count_nonzero(a), np.count_nonzero(b)) >= MULTISCALE_MIN):
        guide, warm = _multiscale_start(solving, budget, opts)
    budget.check("transport solve", SolverLimitReached, SolverCancelled)
    out = _native.solve(a, b, prob.metric, solving.x, solving.y, prob.cost, prob.periods, prob.p, opts.threads,
                        opts.shortlist, opts.tolerance, budget, guide, warm, input_error=TransportInputError)
    u, v, total = out["u"], out["v"], out["cost"]
    if aligned is not None:
        u, v = aligned[2](u, v)
        d = prob.x[out["source"]] - prob.y[out["target"]]
        total = float(np.sum(out["mass"] * (d * d).sum(1)))
    return TransportResult(out["source"], out["target"], out["mass"], total, u, v, "optimal", out["iterations"],
                           out["rounds"], out["warm_started"])


def _solve(prob, budget, opts, warm=None):
    """Solve a validated problem: merge coincident points, a closed form for a side of one
    point, normalise the coordinates, then the native solve (multiscale when large)."""
    budget.check("transport solve", SolverLimitReached, SolverCancelled)
    if prob.cost is None:
        merged = _merge_coincident(prob)
        if merged is not None:
            small, lx, ly = merged
            if warm is not None:
                warm = ((warm[0] if lx is None else lx[warm[0]]), (warm[1] if ly is None else ly[warm[1]]), warm[2])
            return _split(_solve(small, budget, opts, warm), prob, lx, ly)
    closed = _closed_form(prob, budget)
    if closed is not None:
        return closed
    scaled, exponent = _normalised(prob)
    if exponent is None:
        return _native_solve(prob, budget, opts, warm)
    res = _native_solve(scaled, budget, opts, warm)

    def back(duals):  # exact where the exponent is whole (every p = 1, 2, ...)
        return np.ldexp(duals, -int(exponent)) if float(exponent).is_integer() else duals * 2.0 ** -exponent

    return TransportResult(res.source, res.target, res.mass, float(np.sum(res.mass * prob.costs(res.source, res.target))),
                           back(res.u), back(res.v), res.status, res.iterations, res.rounds, res.warm_started)


def solve(a, b, x=None, y=None, *, metric="sqeuclidean", p=2, periods=None, cost=None,
          max_iterations=None, max_seconds=None, mass_rtol=1e-9, threads=0, shortlist=0,
          tolerance=0.0, multiscale=True, warm=None, progress=None, cancel=None):
    """Exact optimal transport between masses ``a`` (at x) and ``b`` (at y).

    The plan is found by the bundled network simplex and returned only once a pricing pass
    over all n * m pairs finds no violated dual constraint: the duals certify optimality.

    Parameters
    ----------
    a, b : array_like, shape (n,) and (m,)
        Non-negative, finite masses. Their totals must agree to ``mass_rtol`` (no silent
        rescaling); zero masses are allowed.
    x, y : array_like, shape (n, d) and (m, d), optional
        Points of the sources and targets (not given with ``cost``). Coincident points are
        allowed (they are merged for the solve and split again).
    metric : {'sqeuclidean', 'euclidean', 'sphere', 'torus'}
        Ground cost: |x-y|^2; |x-y|^p; great-circle distance^p between unit vectors of R^d;
        wrapped distance^p on the flat torus with the given ``periods``.
    p : float
        Exponent of the distance, from 1 to 64 (2 for 'sqeuclidean').
    periods : array_like, shape (d,) or scalar, optional
        Torus periods (``metric='torus'`` only).
    cost : array_like, shape (n, m), optional
        A dense cost matrix instead of points.
    max_iterations, max_seconds : int or float, optional
        Limits on the pivots and on the wall time of the whole solve (the coarse levels of
        the multiscale start included); reaching one raises :class:`SolverLimitReached`.
    mass_rtol : float
        Allowed relative difference of the two totals, from 0 to 1e-3.
    threads : int
        Pricing threads (0: all hardware threads).
    shortlist, tolerance : int, float
        Candidate targets per source (0: automatic) and the relative pricing tolerance
        (0: 1e-14); for experiments.
    multiscale : bool
        For point problems with at least ``MULTISCALE_MIN`` points on a side, first solve
        the problem between k-d cells of about two points of that side; its plan refined to the
        points is the starting basis and its duals choose the first candidate arcs (same
        optimum).
    warm : (source, target, mass) arrays, optional
        A feasible starting plan whose support is a forest (the solver rounds it to its
        fixed point and starts cold when it cannot use it). Replaces the multiscale start.
    progress : callable, optional
        ``progress(stage, fraction, message)``, called about every 50 ms.
    cancel : object with ``is_set()``, optional
        Set it from another thread to stop the solve (:class:`SolverCancelled`).

    Returns
    -------
    TransportResult
        ``source, target, mass`` (at most n + m - 1 entries), ``cost``, duals ``u, v``
        with u_i + v_j <= c_ij for every pair and equality on the plan, ``iterations``
        (pivots) and ``rounds`` (full pricing passes).

    Raises
    ------
    TransportInputError
        Malformed input; the message names the argument.
    ResourceError
        The problem would not fit in the available memory (estimate in the message).
    SolverLimitReached, SolverCancelled
        An explicit limit was reached, or the cancel token was set. A non-optimal plan is
        never returned, and the solver's thread has stopped when either is raised.
    """
    budget = Budget(progress, cancel, max_seconds, max_iterations, error=TransportInputError)
    prob = _prepare(a, b, x, y, metric, p, periods, cost)
    rtol = checks.number(mass_rtol, "mass_rtol", TransportInputError, low=0.0, high=MAX_MASS_RTOL)
    sa, sb = float(prob.a.sum()), float(prob.b.sum())
    if not (np.isfinite(sa) and np.isfinite(sb)):
        raise TransportInputError(f"the total masses overflow float64 (sum(a) = {sa!r}, sum(b) = {sb!r})")
    if abs(sa - sb) > rtol * max(sa, sb):
        raise TransportInputError(
            f"total masses differ: sum(a) = {sa!r}, sum(b) = {sb!r} (relative gap {abs(sa - sb) / max(sa, sb):.3g} "
            f"> mass_rtol = {rtol:g}); normalise them first")
    opts = _Options(checks.integer(threads, "threads", TransportInputError, low=0, high=1024),
                    checks.integer(shortlist, "shortlist", TransportInputError, low=0, high=1_000_000),
                    checks.number(tolerance, "tolerance", TransportInputError, low=0.0, high=1e-3, high_open=True),
                    checks.flag(multiscale, "multiscale", TransportInputError))
    if warm is not None:
        warm = _as_warm(warm, prob)
    need = memory_estimate(prob.n, prob.m, 0 if prob.x is None else prob.x.shape[1])
    have = available_memory()
    if have is not None and need > have:
        raise ResourceError(
            f"a transport problem of {prob.n} x {prob.m} points needs about {need / 2**30:.2f} GiB "
            f"of solver memory, but only {have / 2**30:.2f} GiB is available")
    return _solve(prob, budget, opts, warm)


def _as_warm(warm, prob):
    try:
        src, tgt, mass = warm
    except (TypeError, ValueError):
        raise TransportInputError("warm must be three arrays (source, target, mass)") from None
    src = checks.array(src, "warm source", TransportInputError, ndims=(1,))
    tgt = checks.array(tgt, "warm target", TransportInputError, ndims=(1,))
    mass = checks.array(mass, "warm mass", TransportInputError, ndims=(1,))
    if not src.shape == tgt.shape == mass.shape:
        raise TransportInputError(f"warm start arrays differ in length: {src.shape}, {tgt.shape}, {mass.shape}")
    if src.size and (src.min() < 0 or src.max() >= prob.n or tgt.min() < 0 or tgt.max() >= prob.m
                     or (src != np.round(src)).any() or (tgt != np.round(tgt)).any() or (mass < 0).any()):
        raise TransportInputError("warm start arcs must join a source and a target with a finite mass >= 0")
    return src.astype(np.intp), tgt.astype(np.intp), mass


def assign(x, y, *, metric="sqeuclidean", p=2, periods=None, **kwargs):
    """Exact optimal assignment between equal-size point sets (unit masses).

    Parameters
    ----------
    x, y : array_like, shape (n, d)
        The two point sets (equal counts).
    metric, p, periods
        As for :func:`solve`.
    **kwargs
        Further arguments of :func:`solve` (limits, progress, cancel).

    Returns
    -------
    AssignmentResult
        ``perm`` pairs x[i] with y[perm[i]]; ``cost`` (sum of c(x_i, y_perm[i])), duals
        ``u, v`` and ``iterations``.
    """
    x = _as_points(x, "x")
    y = _as_points(y, "y")
    if x.shape[0] != y.shape[0]:
        raise TransportInputError(f"assign needs equal counts, got {x.shape[0]} and {y.shape[0]} points")
    n = x.shape[0]
    ones = np.ones(n)
    res = solve(ones, ones, x, y, metric=metric, p=p, periods=periods, **kwargs)
    perm = _permutation(res, n)
    return AssignmentResult(perm, res.cost, res.u, res.v, res.iterations)


def _permutation(res, n):
    """The assignment of a unit-mass plan. Coincident points split their group's plan by the
    north-west rule, which keeps whole units; a fractional entry would be a bug."""
    perm = np.full(n, -1, dtype=np.intp)
    whole = np.abs(res.mass - np.round(res.mass)) <= 1e-9
    if not whole.all() or res.source.shape[0] != n:
        raise NativeError("the optimal assignment plan is not a permutation")
    perm[res.source] = res.target
    if (perm < 0).any() or np.unique(perm).shape[0] != n:
        raise NativeError("the optimal assignment plan is not a permutation")
    return perm


def cost_matrix(x, y, *, metric="sqeuclidean", p=2, periods=None):
    """Dense ground-cost matrix, in numpy, for small problems and checks."""
    x = _as_points(x, "x")
    y = _as_points(y, "y")
    metric = checks.choice(metric, "metric", TransportInputError, METRICS)
    if metric == "sqeuclidean":
        metric, p = "euclidean", 2
    per = None if periods is None else np.broadcast_to(np.asarray(periods, np.float64), (x.shape[1],))
    return pair_costs(x[:, None, :], y[None, :, :], metric, p, per)
