"""Displacement interpolation of sampled functions (Bonneel et al. 2011, section 3).

    di = DisplacementInterpolation(samples_f, values_f, samples_g, values_g,
                                   manifold="euclidean", neighbor=10, bands=1)
    h = di.evaluate(0.5, query_points)      # h_t at any points, cheap after the fit
    p = di.particles(0.5)                   # advected particle centres, widths, masses

Pipeline: split into bands (the lowest one is blended linearly), split each band into
positive and negative parts, fit each part with non-negative Gaussian RBFs (Eq. 2), pair
the RBFs of f and g by exact optimal transport (cost d^p between centres), split particles
along the plan and advect them along geodesics (Eq. 3).
"""
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse

from . import _native, transport
from .errors import InterpolationError, ResourceError
from .manifold import make_manifold
from . import checks
from .progress import Budget
from .system import available_memory


@dataclass
class RBFFit:
    """f(x) ~ sum_i weights[i] * G_sigma[i](d(centers[i], x)) with unit-mass kernels."""
    centers: np.ndarray
    sigma: np.ndarray
    weights: np.ndarray
    residual: float          # ||A w - f||_2 / ||f||_2 at the samples

    @property
    def total(self):
        return float(self.weights.sum())


@dataclass
class Particles:
    centers: np.ndarray
    sigma: np.ndarray
    mass: np.ndarray         # signed contributions are given by `sign`
    sign: np.ndarray         # +1 for positive parts, -1 for negative parts
    band: np.ndarray         # band index (0 is the finest)
    channel_mass: np.ndarray = None  # (n, C) for multi-channel values: what each particle carries


def _pairs_within(manifold, a_pts, b_pts, radius):
    """All pairs (i, k) with d(a_i, b_k) <= radius, as (i, k, geodesic distance)."""
    ta = manifold.tree(a_pts)
    tb = manifold.tree(b_pts)
    rec = ta.sparse_distance_matrix(tb, max_distance=float(manifold.search_radius(radius)), output_type="ndarray")
    i, k = rec["i"].astype(np.intp), rec["j"].astype(np.intp)
    d = manifold.distance(a_pts[i], b_pts[k]) if manifold.name == "sphere" else rec["v"]
    return i, k, d


def kernel_values(manifold, centers, sigma, points, cutoff):
    """Sparse matrix K[k, i] = G_sigma_i(d(centers_i, points_k)), truncated at cutoff * sigma_i.
    Centres are grouped by width so a few wide kernels do not widen every search."""
    dim = centers.shape[1]
    norm = manifold.kernel_normalization(sigma, dim)
    rows, cols, vals = [], [], []
    groups = np.floor(np.log2(sigma / sigma.min() + 1e-300) * 2).astype(int)
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        i, k, d = _pairs_within(manifold, centers[idx], points, cutoff * sigma[idx].max())
        gi = idx[i]
        keep = d <= cutoff * sigma[gi]
        gi, k, d = gi[keep], k[keep], d[keep]
        rows.append(k)
        cols.append(gi)
        vals.append(norm[gi] * np.exp(-0.5 * (d / sigma[gi]) ** 2))
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(points.shape[0], centers.shape[0]))


def neighbor_widths(manifold, points, neighbor):
    """sigma_i = distance from x_i to its N-th nearest neighbour (paper, section 3.1)."""
    n = points.shape[0]
    if n < 2:
        raise InterpolationError("an RBF fit needs at least two samples")
    k = min(neighbor, n - 1)
    dist, idx = manifold.tree(points).query(manifold.tree_coords(points), k=k + 1)
    sigma = manifold.distance(points, points[idx[:, k]])
    positive = sigma[sigma > 0]
    if positive.size == 0:
        raise InterpolationError("all samples are at the same location")
    sigma = np.where(sigma > 0, sigma, positive.min())
    # Kernel peaks (2 pi sigma^2)^(-d/2) must stay finite and non-zero.
    dim = points.shape[1]
    lo, hi = float(sigma.min()), float(sigma.max())
    if dim * abs(np.log10(lo)) > 250 or dim * abs(np.log10(hi)) > 250:
        raise InterpolationError(f"kernel widths from {lo:.3g} to {hi:.3g} in {dim}-D make the Gaussians' "
                                 f"normalisation overflow; rescale the samples")
    return sigma


def lipschitz_constant(A):
    """||A||_2^2 (the gradient's Lipschitz constant for least squares) by power iteration,
    with a safety margin."""
    At = A.T.tocsr()
    v = np.random.default_rng(0).random(A.shape[1])
    for _ in range(30):
        v = At @ (A @ v)
        v /= np.linalg.norm(v)
    return 1.05 * float(np.linalg.norm(A @ v)) ** 2


def nonnegative_least_squares(A, f, target=1e-3, max_iter=3000, x0=None, lip=None, stall=1e-3, budget=None):
    """min ||A w - f||_2 subject to w >= 0 for a sparse A, by accelerated projected gradient
    (FISTA with adaptive restart). Stops once ||A w - f|| <= target * ||f||, once 100
    iterations improved the residual by less than ``stall`` (relative: the target cannot be
    reached, e.g. a hard edge the kernels cannot follow), or at max_iter. ``f`` (N,) or
    (N, C): C independent problems on one matrix, iterated together (each column restarts
    and stops on its own; a sparse product with C columns costs far less than C products).
    ``lip``: A's :func:`lipschitz_constant`, when the caller has it; ``budget``: a
    progress.Budget checked every 10 iterations (cancel, time limit). Returns (w, residual)
    of the shape of f's columns."""
    one = np.ndim(f) == 1
    f = np.asarray(f, float).reshape(f.shape[0], -1)
    cols = f.shape[1]
    At = A.T.tocsr()
    if lip is None:
        lip = lipschitz_constant(A)
    w = np.maximum(np.asarray(x0, float).reshape(-1, cols), 0.0) if x0 is not None else np.zeros((A.shape[1], cols))
    z, tk = w.copy(), np.ones(cols)
    norm_f = np.linalg.norm(f, axis=0)
    best_w, best_r = w.copy(), np.full(cols, np.inf)
    history = []                          # best residuals at every 10th iteration
    active = np.ones(cols, bool)          # columns still iterating
    for it in range(max_iter):
        r = A @ z - f
        w_new = np.maximum(z - (At @ r) / lip, 0.0)
        t_new = 0.5 * (1.0 + np.sqrt(1.0 + 4.0 * tk * tk))
        step = w_new - w
        restart = np.einsum("ij,ij->j", z - w_new, step) > 0  # momentum pointing uphill
        t_new = np.where(restart, 1.0, t_new)
        z = np.where(restart, w_new, w_new + ((tk - 1.0) / t_new) * step)
        w = np.where(active, w_new, w)
        z = np.where(active, z, w)
        tk = t_new
        if it % 10 == 0:
            if budget is not None:
                budget.check("the RBF fit")
            res = np.linalg.norm(A @ w - f, axis=0)
            better = res < best_r
            best_w[:, better] = w[:, better]
            best_r = np.where(better, res, best_r)
            history.append(best_r.copy())
            active &= ~(res <= target * norm_f)
            if len(history) > 11:
                active &= ~(best_r > (1.0 - stall) * history[-12])
            if not active.any():
                break
    res = np.linalg.norm(A @ w - f, axis=0)
    final = np.where(res <= best_r, 1.0, 0.0).astype(bool)
    out_w = np.where(final, w, best_w)
    out_r = np.where(final, res, best_r)
    return (out_w[:, 0], float(out_r[0])) if one else (out_w, out_r)


class KernelSystem:
    """The truncated kernel matrix of RBFs centred at the samples, scaled to unit peaks, and
    what the fit derives from it. Built once per sample set and reused by every fit on it
    (both parts of every band, and f and g when they share their samples)."""

    def __init__(self, manifold, points, sigma, cutoff):
        self.points, self.sigma, self.cutoff = points, sigma, cutoff
        self.peak = manifold.kernel_normalization(sigma, points.shape[1])
        self.A = kernel_values(manifold, points, sigma, points, cutoff).tocsr()
        self.scaled = (self.A @ sparse.diags(1.0 / self.peak)).tocsr()
        self.overlap = self.scaled @ np.ones(self.scaled.shape[1])
        self._lip = None

    @property
    def lip(self):
        if self._lip is None:
            self._lip = lipschitz_constant(self.scaled)
        return self._lip

    def same_as(self, points, sigma):
        return points.shape == self.points.shape and np.array_equal(points, self.points) and \
            np.array_equal(sigma, self.sigma)


def _check_kernel_memory(samples, dim, neighbor, cutoff):
    """Refuse fits whose truncated kernel matrices would not fit in memory: each sample sees
    about neighbor x cutoff^d others within its kernel's reach (three sparse copies of
    ~16 B a nonzero: the matrix, its scaled copy and its transpose)."""
    per_sample = min(neighbor * cutoff ** dim, samples)
    need = samples * per_sample * 16 * 3
    have = available_memory()
    if have is not None and need > have:
        raise ResourceError(f"RBF fits of {samples} samples in {dim}-D (neighbor {neighbor}, cutoff {cutoff:g}) "
                            f"need about {need / 2**30:.2f} GiB of kernel matrices, but only {have / 2**30:.2f} GiB "
                            f"is available; use fewer samples, a smaller neighbor or cutoff")


# RBF weights below this fraction of the largest are dropped after the fit: they hold about
# 1e-6 of the mass on the Figure 7 inputs (1000x below the fit's own 1e-3 target) but are a
# third of the nonzero weights, and every one would be a source or target of the transport.
PRUNE = 1e-6


def fit_rbf(manifold, points, values, neighbor=10, cutoff=4.0, sigma=None, target=1e-3, max_iter=3000,
            system=None, prune=PRUNE, budget=None):
    """Non-negative least squares fit of Gaussian RBFs centred at the samples (Eq. 2), on a
    truncated (sparse) kernel matrix (``system``: a KernelSystem of these samples to reuse).
    ``values`` (n,) or (n, C): C channels fitted at once on the same kernels (weights (n, C),
    residual the worst channel's). Weights below ``prune`` times the column's largest are
    set to zero; the residual includes that."""
    values = np.asarray(values, float)
    if (values < 0).any():
        raise InterpolationError("fit_rbf needs non-negative values (split signed functions first)")
    if system is not None:
        sigma, cutoff = system.sigma, system.cutoff
    elif sigma is None:
        sigma = neighbor_widths(manifold, points, neighbor)
    norm_f = np.linalg.norm(values.reshape(values.shape[0], -1), axis=0)
    if not norm_f.any():
        return RBFFit(points, sigma, np.zeros(values.shape), 0.0)
    if system is None:
        system = KernelSystem(manifold, points, sigma, cutoff)
    # Unknowns scaled to unit kernel peaks keep the problem well scaled; the start is the
    # samples' values themselves divided by each kernel's local overlap (a partition of unity).
    overlap = np.maximum(system.overlap, 1e-300)
    x0 = values / (overlap[:, None] if values.ndim == 2 else overlap)
    ws, _ = nonnegative_least_squares(system.scaled, values, target=target, max_iter=max_iter, x0=x0, lip=system.lip,
                                      budget=budget)
    w = ws / (system.peak[:, None] if values.ndim == 2 else system.peak)
    if prune > 0 and w.size:
        w = np.where(w >= prune * w.max(axis=0), w, 0.0)
    err = np.linalg.norm((system.A @ w - values).reshape(values.shape[0], -1), axis=0)
    residual = float(np.max(np.where(norm_f > 0, err / np.maximum(norm_f, 1e-300), 0.0)))
    return RBFFit(points, sigma, w, residual)


def gaussian_smooth(manifold, points, values, scale, max_neighbors=400, seed=0):
    """Normalised Gaussian convolution of scattered samples (a low-pass filter).

    A kernel much wider than the sample spacing would hold thousands of neighbours per
    point; it then averages over a fixed random subset of the samples instead (the
    normalisation by the kernel sum keeps it a weighted mean), bounding the memory."""
    n = points.shape[0]
    probe = points[np.random.default_rng(seed).choice(n, size=min(n, 64), replace=False)]
    tree = manifold.tree(points)
    counts = [len(c) for c in tree.query_ball_point(manifold.tree_coords(probe), float(manifold.search_radius(3.0 * scale)))]
    keep = np.arange(n)
    if np.mean(counts) > max_neighbors:
        keep = np.sort(np.random.default_rng(seed).choice(n, size=max(1, int(n * max_neighbors / np.mean(counts))), replace=False))
    K = kernel_values(manifold, points[keep], np.full(keep.size, scale), points, 3.0)
    norm = np.maximum(K @ np.ones(keep.size), 1e-300)
    return (K @ values[keep]) / (norm[:, None] if np.ndim(values) == 2 else norm)


def default_band_scale(manifold, points, bands):
    """Finest split scale: the coarsest smoothing (scale * 2^(bands-2)) is 1/8 of the domain,
    so with 2 bands already a feature of up to that size moves instead of blending."""
    if manifold.name == "sphere":
        extent = np.pi
    elif manifold.name == "torus":
        extent = float(np.max(manifold.periods))
    else:
        extent = float(np.max(points.max(0) - points.min(0)))
    return extent / 8.0 / 2.0 ** max(0, bands - 2)


def split_bands(manifold, points, values, bands, scale):
    """Band-pass split: values = sum(result); result[0] finest, result[-1] the low-pass."""
    out, current = [], np.asarray(values, float)
    for b in range(bands - 1):
        low = gaussian_smooth(manifold, points, current, scale * 2.0 ** b)
        out.append(current - low)
        current = low
    out.append(current)
    return out


@dataclass
class _Pair:
    """One non-negative part of one band, fitted on both sides and paired by transport."""
    fit_f: RBFFit
    fit_g: RBFFit
    sign: float
    band: int
    linear: bool                      # blend instead of transport (lowest band, or one side empty)
    channels_f: np.ndarray = field(default=None)   # (K, C) per-channel weights (multi-channel values)
    channels_g: np.ndarray = field(default=None)
    source: np.ndarray = field(default=None)
    target: np.ndarray = field(default=None)
    mass: np.ndarray = field(default=None)


class DisplacementInterpolation:
    """Displacement interpolation between two sampled functions (the paper's section 3).

    Fit and solve once; then evaluate h_t for any t in [0, 1] cheaply.

    Parameters
    ----------
    samples_f, values_f : array_like, shapes (n, d) and (n,) or (n, C)
        Samples of f (any positions; unit vectors on the sphere) and its values. With C
        channels (a colour image), one transport plan per band and sign moves them all: the
        plan is solved on ``channel_weights`` . values, and each particle carries its
        channels' share, so colours travel with the light instead of drifting apart, and
        each channel's integral is still linear in t.
    samples_g, values_g : array_like, shapes (m, d) and (m,)
        The same for g.
    manifold : {'euclidean', 'sphere', 'torus'}
        The domain; particles move along its geodesics.
    neighbor : int
        RBF width sigma_i = distance to the N-th nearest sample (1 to 64).
    bands : int
        Frequency bands (1 to 8); the lowest is blended linearly, the others advected.
    periods : array_like, optional
        Torus periods.
    band_scale : float, optional
        Finest band split scale (default: the coarsest smoothing is 1/8 of the domain).
    p : float
        Transport cost exponent (geodesic distance^p).
    cutoff : float
        Kernels are truncated at cutoff * sigma when fitting (and by default when evaluating).
    channel_weights : array_like, optional
        Positive weight per channel of the transported quantity (default: equal weights;
        luminance weights for colour).
    method : {'rbf', 'inverse_cdf'}
        'inverse_cdf' is the closed-form 1-D special case (section 3.5).
    fit_target, fit_iterations : float, int
        The RBF fits stop once their relative residual is below ``fit_target``, once it
        stalls, or after ``fit_iterations`` iterations.
    progress, cancel
        As for :func:`transport.solve`.

    Raises
    ------
    InterpolationError
        Malformed samples or values, or parameters out of range.
    """

    def __init__(self, samples_f, values_f, samples_g, values_g, *, manifold="euclidean", neighbor=10,
                 bands=1, periods=None, band_scale=None, p=2, cutoff=4.0, channel_weights=None, method="rbf",
                 fit_target=1e-3, fit_iterations=3000, progress=None, cancel=None, max_seconds=None):
        budget = Budget(progress, cancel, max_seconds, error=InterpolationError)
        self.fit_target = checks.number(fit_target, "fit_target", InterpolationError, low=0.0, high=1.0, low_open=True)
        self.fit_iterations = checks.integer(fit_iterations, "fit_iterations", InterpolationError, low=1)
        self.manifold = make_manifold(checks.choice(manifold, "manifold", InterpolationError,
                                                    ("euclidean", "sphere", "torus")), periods)
        self.method = checks.choice(method, "method", InterpolationError, ("rbf", "inverse_cdf"))
        xf = self._points(samples_f, "samples_f")
        xg = self._points(samples_g, "samples_g")
        if xf.shape[1] != xg.shape[1]:
            raise InterpolationError(f"samples_f and samples_g differ in dimension: {xf.shape[1]} and {xg.shape[1]}")
        if self.manifold.name == "torus" and self.manifold.periods.shape[0] not in (1, xf.shape[1]):
            raise InterpolationError(f"periods has {self.manifold.periods.shape[0]} entries for {xf.shape[1]}-D "
                                     f"samples (give one per dimension)")
        if self.manifold.name == "sphere":
            for name, x in (("samples_f", xf), ("samples_g", xg)):
                err = np.abs(np.linalg.norm(x, axis=1) - 1.0)
                if x.shape[1] < 2 or err.max() > 1e-6:
                    raise InterpolationError(f"{name} must be unit vectors on the sphere (row {int(np.argmax(err))} "
                                             f"has norm {np.linalg.norm(x[int(np.argmax(err))]):.9g})")
        vf = checks.array(values_f, "values_f", InterpolationError, ndims=(1, 2))
        vg = checks.array(values_g, "values_g", InterpolationError, ndims=(1, 2))
        self.channels = vf.shape[1] if vf.ndim == 2 else None
        if self.channels is None or vg.ndim != 2:
            if vf.ndim == 2 and vf.shape[1] != 1 or vg.ndim == 2 and vg.shape[1] != 1:
                raise InterpolationError(f"values_f {vf.shape} and values_g {vg.shape}: give both one value per "
                                         f"sample, or both the same number of channels")
            vf, vg = vf.reshape(-1), vg.reshape(-1)
            self.channels = None
        elif vg.shape[1] != self.channels:
            raise InterpolationError(f"values_f has {vf.shape[1]} channels and values_g {vg.shape[1]}")
        for name, x, v in (("values_f", xf, vf), ("values_g", xg, vg)):
            if v.shape[0] != x.shape[0]:
                raise InterpolationError(f"{name} has {v.shape[0]} values for {x.shape[0]} samples")
        bands = checks.integer(bands, "bands", InterpolationError, low=1, high=8)
        neighbor = checks.integer(neighbor, "neighbor", InterpolationError, low=1, high=64)
        self.p = checks.number(p, "p", InterpolationError, low=1.0, high=64.0)
        self.cutoff = cutoff = checks.number(cutoff, "cutoff", InterpolationError, low=0.0, high=1000.0, low_open=True)
        if band_scale is not None:
            band_scale = checks.number(band_scale, "band_scale", InterpolationError, low=0.0, low_open=True)
        self.samples_f, self.values_f, self.samples_g, self.values_g = xf, vf, xg, vg
        if self.method == "inverse_cdf":
            if self.channels is not None:
                raise InterpolationError("method='inverse_cdf' takes one channel")
            self._setup_cdf()
            return
        _check_kernel_memory(xf.shape[0] + xg.shape[0], xf.shape[1], neighbor, cutoff)
        sig_f = neighbor_widths(self.manifold, xf, neighbor)
        sig_g = neighbor_widths(self.manifold, xg, neighbor)
        if self.channels is not None:
            self._setup_channels(sig_f, sig_g, bands, band_scale, cutoff, channel_weights, budget)
            return
        if band_scale is None:
            band_scale = default_band_scale(self.manifold, np.concatenate([xf, xg]), int(bands))
        self.band_scale = band_scale
        bf = split_bands(self.manifold, xf, vf, bands, band_scale)
        bg = split_bands(self.manifold, xg, vg, bands, band_scale)
        self.pairs = []
        systems = None
        steps = 2 * bands
        for band in range(bands):
            lowest = bands > 1 and band == bands - 1
            for sign in (1.0, -1.0):
                budget.check("displacement interpolation")
                budget.report("rbf fit", (2 * band + (sign < 0)) / steps, f"band {band}, {'+' if sign > 0 else '-'} part")
                pf = np.maximum(sign * bf[band], 0.0)
                pg = np.maximum(sign * bg[band], 0.0)
                if not pf.any() and not pg.any():
                    continue
                if systems is None:  # only once a part has values: the kernel matrices
                    systems = [KernelSystem(self.manifold, xf, sig_f, cutoff)]
                    same = systems[0].same_as(xg, sig_g)
                    systems.append(systems[0] if same else KernelSystem(self.manifold, xg, sig_g, cutoff))
                fits = [fit_rbf(self.manifold, x, part, system=system, target=self.fit_target,
                                max_iter=self.fit_iterations, budget=budget)
                        for x, part, system in ((xf, pf, systems[0]), (xg, pg, systems[1]))]
                ff, fg = fits
                linear = lowest or ff.total == 0 or fg.total == 0
                pair = _Pair(ff, fg, sign, band, linear)
                if not linear:
                    self._pair_up(pair, budget)
                self.pairs.append(pair)
        budget.report("rbf fit", 1.0, "done")

    def _pair_up(self, pair, budget):
        """The optimal plan between the two fits' normalised weights."""
        ff, fg = pair.fit_f, pair.fit_g
        res = transport.solve(ff.weights / ff.total, fg.weights / fg.total, ff.centers, fg.centers, mass_rtol=1e-6,
                              **budget.forward("displacement interpolation"), **self.manifold.transport_args(self.p))
        pair.source, pair.target, pair.mass = res.source, res.target, res.mass

    def _setup_channels(self, sig_f, sig_g, bands, band_scale, cutoff, channel_weights, budget):
        """Multi-channel values: per band and sign a fit per channel on shared kernels (the
        part of each channel of that sign; signed values have both parts), and one plan on
        the weighted sum of the channels' weights; every particle carries its channels'
        shares."""
        cw = np.full(self.channels, 1.0 / self.channels) if channel_weights is None else \
            checks.array(channel_weights, "channel_weights", InterpolationError).reshape(-1)
        if cw.shape != (self.channels,) or not (cw > 0).all():
            raise InterpolationError(f"channel_weights must be {self.channels} positive numbers, got {channel_weights!r}")
        signed = bands > 1 or (self.values_f < 0).any() or (self.values_g < 0).any()
        if band_scale is None:
            band_scale = default_band_scale(self.manifold, np.concatenate([self.samples_f, self.samples_g]), bands)
        self.band_scale = band_scale
        bf = split_bands(self.manifold, self.samples_f, self.values_f, bands, band_scale)
        bg = split_bands(self.manifold, self.samples_g, self.values_g, bands, band_scale)
        sys_f = KernelSystem(self.manifold, self.samples_f, sig_f, cutoff)
        sys_g = sys_f if sys_f.same_as(self.samples_g, sig_g) else KernelSystem(self.manifold, self.samples_g, sig_g, cutoff)
        self.pairs = []
        steps = (2 if signed else 1) * bands * 2
        done = 0
        for band in range(bands):
            lowest = bands > 1 and band == bands - 1
            for sign in ((1.0, -1.0) if signed else (1.0,)):
                fits = []
                for values, system in ((bf[band], sys_f), (bg[band], sys_g)):
                    budget.check("displacement interpolation")
                    budget.report("rbf fit", done / steps, f"band {band}, {'+' if sign > 0 else '-'} part")
                    done += 1
                    fit = fit_rbf(self.manifold, system.points, np.maximum(sign * values, 0.0), system=system,
                                  target=self.fit_target, max_iter=self.fit_iterations, budget=budget)
                    fits.append((RBFFit(fit.centers, fit.sigma, fit.weights @ cw, fit.residual), fit.weights))
                (ff, wf), (fg, wg) = fits
                if ff.total == 0 and fg.total == 0:
                    continue
                pair = _Pair(ff, fg, sign, band, lowest or ff.total == 0 or fg.total == 0, channels_f=wf, channels_g=wg)
                if not pair.linear:
                    self._pair_up(pair, budget)
                self.pairs.append(pair)
        budget.report("rbf fit", 1.0, "done")

    def _points(self, pts, name):
        arr = checks.array(pts, name, InterpolationError, ndims=(1, 2))
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.shape[0] < 2 or arr.shape[1] < 1:
            raise InterpolationError(f"{name} must be a finite (n, d) array with n >= 2, got shape {np.shape(pts)}")
        # Squared distances and kernel normalisations must stay finite: |x| up to 1e100.
        if np.abs(arr).max() > 1e100:
            raise InterpolationError(f"{name} has coordinates up to {np.abs(arr).max():.3g}: squared distances "
                                     f"would overflow; rescale the samples (|x| <= 1e100)")
        return arr

    @property
    def fit_residuals(self):
        return [(p.band, p.sign, p.fit_f.residual, p.fit_g.residual) for p in self.pairs]

    def particles(self, t):
        """Advected particles at time t: centres gamma(t), sigma^2 interpolated linearly,
        masses s_h * w (Eq. 3). Blended parts keep their place and scale their mass."""
        t = self._check_t(t)
        if self.method != "rbf":
            raise InterpolationError("particles() needs method='rbf'")
        cs, ss, ms, sg, bd, ch = [], [], [], [], [], []
        for pr in self.pairs:
            if pr.linear:
                for fit, scale, channels in ((pr.fit_f, 1.0 - t, pr.channels_f), (pr.fit_g, t, pr.channels_g)):
                    keep = fit.weights > 0
                    cs.append(fit.centers[keep])
                    ss.append(fit.sigma[keep])
                    ms.append(scale * fit.weights[keep])
                    sg.append(np.full(keep.sum(), pr.sign))
                    bd.append(np.full(keep.sum(), pr.band))
                    if channels is not None:
                        ch.append(scale * channels[keep])
                continue
            s_h = (1.0 - t) * pr.fit_f.total + t * pr.fit_g.total
            x0 = pr.fit_f.centers[pr.source]
            x1 = pr.fit_g.centers[pr.target]
            cs.append(self.manifold.geodesic(x0, x1, t))
            ss.append(np.sqrt((1.0 - t) * pr.fit_f.sigma[pr.source] ** 2 + t * pr.fit_g.sigma[pr.target] ** 2))
            ms.append(s_h * pr.mass)
            sg.append(np.full(pr.mass.shape[0], pr.sign))
            bd.append(np.full(pr.mass.shape[0], pr.band))
            if pr.channels_f is not None:
                # Each plan entry carries its source's channel mix, turning into its target's:
                # at t = 0 a centre's entries sum to its channel weights exactly (and at 1).
                mix_f = pr.channels_f[pr.source] / pr.fit_f.weights[pr.source][:, None]
                mix_g = pr.channels_g[pr.target] / pr.fit_g.weights[pr.target][:, None]
                ch.append(pr.mass[:, None] * ((1.0 - t) * pr.fit_f.total * mix_f + t * pr.fit_g.total * mix_g))
        dim = self.samples_f.shape[1]
        if not cs:
            empty = np.zeros((0, self.channels)) if self.channels else None
            return Particles(np.zeros((0, dim)), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, int), empty)
        return Particles(np.concatenate(cs), np.concatenate(ss), np.concatenate(ms), np.concatenate(sg),
                         np.concatenate(bd).astype(int), np.concatenate(ch) if ch else None)

    def evaluate(self, t, points, cutoff=None, chunk=4000):
        """h_t at the query points: the sum of the advected particles' Gaussians, each
        truncated at cutoff * sigma (default: the fit's truncation, so that h_0 and h_1 are
        the fitted functions exactly as the fit saw them). On R^n and the sphere the native Gaussian sum visits only
        the query points within each kernel's reach (O((N + K) x support)); on the torus a
        k-d tree over the particles does the same in numpy. ``points``: (N, d) with the
        samples' dimension d (a single point may be given as a d-vector)."""
        t = self._check_t(t)
        dim = self.samples_f.shape[1]
        q = checks.array(points, "points", InterpolationError, ndims=(1, 2))
        if q.ndim == 1:
            q = q[None, :] if q.shape[0] == dim and dim > 1 else q[:, None]
        if q.shape[1] != dim:
            raise InterpolationError(f"points are {q.shape[1]}-D but the samples are {dim}-D (points has shape "
                                     f"{np.shape(points)})")
        cutoff = self.cutoff if cutoff is None else \
            checks.number(cutoff, "cutoff", InterpolationError, low=0.0, high=1000.0, low_open=True)
        chunk = checks.integer(chunk, "chunk", InterpolationError, low=1)
        if self.method == "inverse_cdf":
            return self._evaluate_cdf(t, q[:, 0])
        part = self.particles(t)
        live = np.flatnonzero(part.mass > 0)
        if self.channels is not None:  # (N, C): every channel in one sum
            return self._gaussian_sum(part, live, part.channel_mass * part.sign[:, None], q, cutoff, chunk)
        return self._gaussian_sum(part, live, part.mass * part.sign, q, cutoff, chunk)

    def _gaussian_sum(self, part, live, mass, q, cutoff, chunk):
        """sum over the live particles of mass x their unit-mass kernel at q: ``mass`` (P,) or
        (P, C) for C channels at once."""
        if self.manifold.name in ("euclidean", "sphere") and q.shape[1] <= 8:
            norm = self.manifold.kernel_normalization(part.sigma[live], q.shape[1])
            weight = mass[live] * (norm[:, None] if mass.ndim == 2 else norm)
            return _native.gaussian_sum(part.centers[live], part.sigma[live], weight, q, cutoff, self.manifold.name)
        out = np.zeros((q.shape[0],) + mass.shape[1:])
        for lo in range(0, live.size, chunk):
            idx = live[lo:lo + chunk]
            K = kernel_values(self.manifold, part.centers[idx], part.sigma[idx], q, cutoff)
            out += K @ mass[idx]
        return out

    @staticmethod
    def _check_t(t):
        return checks.number(t, "t", InterpolationError, low=0.0, high=1.0)

    # --- 1D special case (section 3.5): closed-form inverse-CDF interpolation -----------
    def _setup_cdf(self):
        if self.samples_f.shape[1] != 1 or self.samples_g.shape[1] != 1:
            raise InterpolationError("method='inverse_cdf' is for 1-D densities")
        for name, v in (("values_f", self.values_f), ("values_g", self.values_g)):
            if (v < 0).any() or not v.any():
                raise InterpolationError(f"{name} must be a non-negative density with positive mass")
        self._cdf = [_Quantile(self.samples_f[:, 0], self.values_f), _Quantile(self.samples_g[:, 0], self.values_g)]

    def _evaluate_cdf(self, t, x):
        qf, qg = self._cdf
        return inverse_cdf_density(qf, qg, t, x)


class _Quantile:
    """Piecewise-linear density on a sorted grid: its total and quantile function."""

    def __init__(self, x, f):
        order = np.argsort(x)
        self.x, self.f = x[order], f[order]
        seg = 0.5 * (self.f[1:] + self.f[:-1]) * np.diff(self.x)
        self.cdf = np.concatenate([[0.0], np.cumsum(seg)])
        self.total = float(self.cdf[-1])

    def quantile(self, u):
        # Exact inverse of the piecewise-quadratic CDF is not needed at this resolution:
        # the CDF is sampled finely enough (u grid of 20001) for linear inversion.
        return np.interp(u * self.total, self.cdf, self.x)


def inverse_cdf_density(q0, q1, t, x, levels=100001):
    """F_t^{-1} = (1-t) F_0^{-1} + t F_1^{-1}; returns s_h * dF_t/dx at x.

    The density is constant on each cell [F_t^{-1}(u_k), F_t^{-1}(u_k+1)] (mass 1/levels
    spread over it), so it conserves mass exactly; interpolating between cell midpoints
    instead smeared the long, light tail cells and moved the spread by ~2 %."""
    u = np.linspace(0.0, 1.0, levels)
    qt = (1.0 - t) * q0.quantile(u) + t * q1.quantile(u)
    qt = np.maximum.accumulate(qt)
    width = np.diff(qt)
    dens = np.where(width > 0, np.diff(u) / np.where(width > 0, width, 1.0), 0.0)
    cell = np.searchsorted(qt, np.asarray(x, float), side="right") - 1
    inside = (cell >= 0) & (cell < dens.size)
    s_h = (1.0 - t) * q0.total + t * q1.total
    return s_h * np.where(inside, dens[np.clip(cell, 0, dens.size - 1)], 0.0)
