"""Exact optimal transport and assignment with the bundled native network simplex.

``solve`` returns the sparse optimal plan (at most n + m - 1 entries), its cost and dual
potentials ``u, v`` with ``u[i] + v[j] <= c[i, j]`` for every pair and equality on the
plan: a certificate of optimality anyone can check.
"""
import threading
from dataclasses import dataclass

import numpy as np

from . import _native
from ._native import NativeUnavailable
from .errors import ResourceError, SolverCancelled, SolverLimitReached, TransportInputError
from .progress import report
from .system import available_memory

__all__ = ["solve", "assign", "TransportResult", "AssignmentResult", "TransportInputError", "ResourceError",
           "SolverCancelled", "SolverLimitReached", "NativeUnavailable", "cost_matrix"]

METRICS = ("sqeuclidean", "euclidean", "sphere", "torus")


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


def _as_masses(w, name, count=None):
    arr = np.ascontiguousarray(np.asarray(w, dtype=np.float64))
    if arr.ndim != 1:
        raise TransportInputError(f"{name} must be a 1-D array of masses, got shape {arr.shape}")
    if count is not None and arr.shape[0] != count:
        raise TransportInputError(f"{name} has {arr.shape[0]} masses but there are {count} points")
    if arr.shape[0] == 0:
        raise TransportInputError(f"{name} is empty")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise TransportInputError(f"{name} has {int(bad.sum())} non-finite value(s), first at index {int(np.argmax(bad))}")
    if (arr < 0).any():
        k = int(np.argmax(arr < 0))
        raise TransportInputError(f"{name} has negative mass {arr[k]!r} at index {k}")
    return arr


def _as_points(pts, name):
    arr = np.asarray(pts, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0 or arr.shape[1] == 0:
        raise TransportInputError(f"{name} must be an (n, d) array of points, got shape {np.shape(pts)}")
    if not np.isfinite(arr).all():
        raise TransportInputError(f"{name} has non-finite coordinates")
    return np.ascontiguousarray(arr)


def _prepare(a, b, x, y, metric, p, periods, cost):
    """Validate everything and return the native call's arguments."""
    periods_arr = None
    if cost is not None:
        if x is not None or y is not None:
            raise TransportInputError("give either a cost matrix or points x and y, not both")
        c = np.ascontiguousarray(np.asarray(cost, dtype=np.float64))
        if c.ndim != 2 or c.size == 0:
            raise TransportInputError(f"cost must be a non-empty 2-D matrix, got shape {np.shape(cost)}")
        if not np.isfinite(c).all():
            raise TransportInputError("cost has non-finite entries")
        a = _as_masses(a, "a", c.shape[0])
        b = _as_masses(b, "b", c.shape[1])
        return a, b, "dense", None, None, c, None, 1.0
    if x is None or y is None:
        raise TransportInputError("give points x and y (or a cost matrix)")
    if metric not in METRICS:
        raise TransportInputError(f"metric must be one of {METRICS}, got {metric!r}")
    x = _as_points(x, "x")
    y = _as_points(y, "y")
    if x.shape[1] != y.shape[1]:
        raise TransportInputError(f"x and y have different dimensions: {x.shape[1]} and {y.shape[1]}")
    p = float(p)
    if not np.isfinite(p) or p < 1:
        raise TransportInputError(f"p must be >= 1, got {p!r}")
    if metric == "sqeuclidean":
        if p != 2:
            raise TransportInputError("metric='sqeuclidean' is |x-y|^2; use metric='euclidean' with p for |x-y|^p")
        metric = "euclidean"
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
        periods_arr = np.ascontiguousarray(np.broadcast_to(np.asarray(periods, np.float64), (x.shape[1],)))
        if not (np.isfinite(periods_arr).all() and (periods_arr > 0).all()):
            raise TransportInputError(f"torus periods must be finite and > 0, got {periods_arr.tolist()}")
    elif periods is not None:
        raise TransportInputError("periods only apply to metric='torus'")
    a = _as_masses(a, "a", x.shape[0])
    b = _as_masses(b, "b", y.shape[0])
    return a, b, metric, x, y, None, periods_arr, p


def memory_estimate(n, m, dim):
    """Bytes the native solve will allocate: 48 candidate arcs of 12 B per source, ~128 B per
    node of the spanning tree, its Euler tour and the k-d trees (~64 B more per source: the
    sources' own tree and the heights of the search from fallen targets), point copies, the
    returned plan and duals, and the coarse problems of the multiscale start (~1/7 more)."""
    per_source = 48 * 12 + 128 + 64 + 16 * dim
    per_target = 128 + 16 * dim
    plan = (n + m) * (4 + 4 + 8 + 8 + 8)
    return int((n * per_source + m * per_target + plan) * 8 / 7)


# Problems at least this large (both sides) first solve a clustered copy of themselves
# (measured on the DOTmark-style classes: 500 beat 2000 on every class, Shapes at 128^2 0.95 ->
# 0.58 s, whose ~1,500 non-zero bins were solved cold; 250 gained nothing more).
MULTISCALE_MIN = 500
# Points per k-d cell of the clustered copy: cells of 1-2 points make the refined coarse
# optimum close to the fine one (fewer pivots), at more levels of recursion. Assignments
# (equal masses) gain less from the start and pay for the levels: cells of 2-4 points
# (measured: uniform 100k 16 s with 2-4, 21 s with 1-2; random masses 32k 8 s with 1-2,
# 9 s with 2-4, 15 s with 4-8).
CLUSTER_SIZE = 2
CLUSTER_SIZE_EQUAL_MASSES = 4


def kd_clusters(pts, size=CLUSTER_SIZE):
    """Labels grouping points into k-d tree cells of size/2..size points (median splits)."""
    n = pts.shape[0]
    return _native.kd_cells(pts, max(0, int(np.ceil(np.log2(n / size)))) if n else 0)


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
    # Rounding can split one (source, target) pair into two pieces: one arc each.
    pair, where = np.unique(s_idx[p_idx].astype(np.int64) * y.shape[0] + t_idx, return_inverse=True)
    return pair // y.shape[0], pair % y.shape[0], np.bincount(where, weights=flow)


def _multiscale_start(a, b, x, y, metric, p, periods, progress, cancel):
    """The start of a large solve from the optimum of a clustered copy of the problem.

    Each side is grouped into k-d cells of 1-2 points; the cells' transport problem is
    solved exactly (itself multiscale when large). Its plan, refined to the points
    (``_refine``), is the warm-start basis of the fine solve; minus its target duals,
    extrapolated to first order for |x-y|^2 (grad v(y) = 2 (y - T^-1(y))), choose each
    source's first candidate arcs. This only starts the solve: the fine optimum and its
    certificate over all pairs are the same. Returns (guide, warm arcs).
    """
    # Points without mass take no part (RBF weights are often sparse): cells of the others.
    ia, ib = np.flatnonzero(a > 0), np.flatnonzero(b > 0)
    a_on, b_on, x_on, y_on = a[ia], b[ib], x[ia], y[ib]
    cell_points = CLUSTER_SIZE_EQUAL_MASSES if (a_on == a_on[0]).all() and (b_on == b_on[0]).all() else CLUSTER_SIZE

    def cells(pts, w):
        emb = np.mod(pts, periods) if metric == "torus" else pts
        labels = kd_clusters(emb, cell_points)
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
    coarse = solve(ma, mb, cx, cy, metric=metric, p=p, periods=periods, mass_rtol=1.0,
                   progress=progress, cancel=cancel)
    guide_on = -coarse.v[ly]
    if metric == "euclidean" and p == 2:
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
        Points of the sources and targets (not given with ``cost``).
    metric : {'sqeuclidean', 'euclidean', 'sphere', 'torus'}
        Ground cost: |x-y|^2; |x-y|^p; great-circle distance^p between unit vectors of R^d;
        wrapped distance^p on the flat torus with the given ``periods``.
    p : float
        Exponent of the distance, >= 1 (2 for 'sqeuclidean').
    periods : array_like, shape (d,), optional
        Torus periods (``metric='torus'`` only).
    cost : array_like, shape (n, m), optional
        A dense cost matrix instead of points.
    max_iterations, max_seconds : int or float, optional
        Explicit limits; reaching one raises :class:`SolverLimitReached`.
    mass_rtol : float
        Allowed relative difference of the two totals.
    threads : int
        Pricing threads (0: all hardware threads).
    shortlist, tolerance : int, float
        Candidate targets per source (0: automatic) and the relative pricing tolerance
        (0: 1e-14); for experiments.
    multiscale : bool
        For point problems of at least ``MULTISCALE_MIN`` points per side, first solve the
        problem between k-d cells of 1-2 points; its plan refined to the points is the
        starting basis and its duals choose the first candidate arcs (same optimum).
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
        never returned.
    """
    a, b, metric, x, y, c, periods_arr, p = _prepare(a, b, x, y, metric, p, periods, cost)
    sa, sb = float(a.sum()), float(b.sum())
    if abs(sa - sb) > mass_rtol * max(sa, sb):
        raise TransportInputError(
            f"total masses differ: sum(a) = {sa!r}, sum(b) = {sb!r} (relative gap {abs(sa - sb) / max(sa, sb):.3g} "
            f"> mass_rtol = {mass_rtol:g}); normalise them first")
    for name, lim in (("max_iterations", max_iterations), ("max_seconds", max_seconds)):
        if lim is not None and not lim > 0:
            raise TransportInputError(f"{name} must be > 0 or None, got {lim!r}")
    need = memory_estimate(a.shape[0], b.shape[0], 0 if x is None else x.shape[1])
    have = available_memory()
    if have is not None and need > have:
        raise ResourceError(
            f"a transport problem of {a.shape[0]} x {b.shape[0]} points needs about {need / 2**30:.2f} GiB "
            f"of solver memory, but only {have / 2**30:.2f} GiB is available")

    # For |x - y|^2 the optimal plan depends only on <x_i, y_j>: translating and uniformly
    # scaling y leaves it unchanged. Matching y's mean and spread to x's makes each
    # source's cheapest targets good candidates even when one set is a moved copy of the
    # other. Duals are mapped back exactly to the original cost below.
    align = None
    if metric == "euclidean" and p == 2 and sa > 0 and sb > 0:
        # Sums by ufuncs, not BLAS products: OpenBLAS's threads spin for a while after a
        # product and take a core from the solver's second thread.
        mx, my = (a[:, None] * x).sum(0) / sa, (b[:, None] * y).sum(0) / sb
        vx = float((a * ((x - mx) ** 2).sum(1)).sum()) / sa
        vy = float((b * ((y - my) ** 2).sum(1)).sum()) / sb
        s = np.sqrt(vx / vy) if vx > 0 and vy > 0 else 1.0
        align = (mx, my, s)
        y_solve = np.ascontiguousarray(s * (y - my) + mx)
    else:
        y_solve = y

    guide = None
    if (multiscale and c is None and warm is None and sa > 0 and sb > 0
            and min(np.count_nonzero(a), np.count_nonzero(b)) >= MULTISCALE_MIN):
        guide, warm = _multiscale_start(a, b, x, y_solve, metric, p, periods_arr, progress, cancel)

    control = _native.Control()
    outcome = {}

    def work():
        try:
            outcome["value"] = _native.solve(a, b, metric, x, y_solve, c, periods_arr, p, max_iterations or 0,
                                             max_seconds or 0.0, threads, shortlist, tolerance, control, guide,
                                             warm)
        except BaseException as exc:  # re-raised in the caller's thread
            outcome["error"] = exc

    worker = threading.Thread(target=work, name="di-transport", daemon=True)
    worker.start()
    while True:
        worker.join(0.05)
        if not worker.is_alive():
            break
        if cancel is not None and cancel.is_set():
            control.cancel()
        if progress is not None:
            info = control.progress()
            report(progress, "transport", None,
                   f"{info['phase']}: {info['iterations']} pivots, {info['rounds']} pricing rounds")
    if "error" in outcome:
        raise outcome["error"]
    out = outcome["value"]
    status = out["status"]
    if status == "input_error":
        raise TransportInputError(out["message"])
    if status == "out_of_memory":
        raise ResourceError(f"the native solver ran out of memory on {a.shape[0]} x {b.shape[0]} points")
    if status == "internal_error":  # a bug in the solver, not the caller's fault
        raise RuntimeError(f"internal error in the native solver: {out['message']}")
    if status == "cancelled":
        raise SolverCancelled(f"transport solve cancelled after {out['iterations']} pivots")
    if status in ("iteration_limit", "time_limit"):
        raise SolverLimitReached(
            f"transport solve stopped on its {status.replace('_', ' ')} after {out['iterations']} pivots "
            f"(max_iterations={max_iterations}, max_seconds={max_seconds}) before reaching the optimum")
    u, v, total = out["u"], out["v"], out["cost"]
    if align is not None:
        mx, my, s = align
        # |x-y|^2 = |x-y'|^2 / s + alpha_i + beta_j for y' = s (y - my) + mx.
        xx, yy, ya = (x ** 2).sum(1), (y ** 2).sum(1), (y_solve ** 2).sum(1)
        alpha = xx * (1.0 - 1.0 / s) - 2.0 * (x * my).sum(1) + 2.0 * (x * mx).sum(1) / s
        beta = yy - ya / s
        u, v = u / s + alpha, v / s + beta
        d = x[out["source"]] - y[out["target"]]
        total = float(np.sum(out["mass"] * (d * d).sum(1)))
    return TransportResult(out["source"], out["target"], out["mass"], total, u, v,
                           status, out["iterations"], out["rounds"], out["warm_started"])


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
    perm = np.full(n, -1, dtype=np.intp)
    perm[res.source] = res.target
    if res.source.shape[0] != n or (perm < 0).any() or np.unique(perm).shape[0] != n:
        raise RuntimeError("internal error: the optimal assignment plan is not a permutation")
    return AssignmentResult(perm, res.cost, res.u, res.v, res.iterations)


def cost_matrix(x, y, *, metric="sqeuclidean", p=2, periods=None):
    """Dense ground-cost matrix, in numpy, for small problems and checks."""
    x = _as_points(x, "x")
    y = _as_points(y, "y")
    if metric == "sqeuclidean":
        return ((x[:, None, :] - y[None, :, :]) ** 2).sum(-1)
    if metric == "euclidean":
        return np.sqrt(((x[:, None, :] - y[None, :, :]) ** 2).sum(-1)) ** p
    if metric == "sphere":
        diff = np.linalg.norm(x[:, None, :] - y[None, :, :], axis=-1)
        summ = np.linalg.norm(x[:, None, :] + y[None, :, :], axis=-1)
        return (2.0 * np.arctan2(diff, summ)) ** p
    if metric == "torus":
        L = np.broadcast_to(np.asarray(periods, np.float64), (x.shape[1],))
        d = np.abs(x[:, None, :] - y[None, :, :]) % L
        d = np.minimum(d, L - d)
        return np.sqrt((d ** 2).sum(-1)) ** p
    raise TransportInputError(f"metric must be one of {METRICS}, got {metric!r}")
