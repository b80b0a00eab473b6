"""Stipple images and collision-free warps between them (paper section 5.5).

Positions are in image pixel units: x to the right, y down, pixel (r, c) covers
[c, c+1) x [r, r+1). ``stipple`` is weighted Voronoi stippling (Secord 2002); ``pair`` is
the exact optimal assignment under squared Euclidean cost, so paired stipples move on
straight lines and never meet (the paths of an optimal quadratic plan do not collide).
"""
import numpy as np
from scipy.spatial import cKDTree

from . import _native, checks, defaults, transport
from .errors import ResourceError, StippleError
from .progress import Budget
from .system import available_memory


def density(image, *, gamma=1.0, contrast=1.0, invert=False):
    """Stipple density from an image: darkness of its luminance (dark = dense), shaped by
    gamma and contrast; an alpha channel masks (transparent = no stipples)."""
    img = checks.array(image, "image", StippleError, ndims=(2, 3), finite=False)
    gamma = checks.number(gamma, "gamma", StippleError, low=0.0, low_open=True)
    contrast = checks.number(contrast, "contrast", StippleError, low=0.0)
    invert = checks.flag(invert, "invert", StippleError)
    if img.ndim == 3 and img.shape[2] in (1, 2, 3, 4):
        alpha = img[..., 3] if img.shape[2] == 4 else (img[..., 1] if img.shape[2] == 2 else None)
        grey = img[..., :3] @ np.array([0.2126, 0.7152, 0.0722]) if img.shape[2] >= 3 else img[..., 0]
    elif img.ndim == 2:
        grey, alpha = img, None
    else:
        raise StippleError(f"expected a 2-D greyscale or (H, W, 3/4) image, got shape {img.shape}")
    if grey.size == 0:
        raise StippleError(f"the image is empty (shape {img.shape})")
    if not np.isfinite(grey).all() or (alpha is not None and not np.isfinite(alpha).all()):
        raise StippleError("image has non-finite pixels")
    scale = max(float(grey.max()), 1.0) if grey.max() > 1.0 else 1.0  # 8-bit images
    dark = 1.0 - np.clip(grey / scale, 0.0, 1.0)
    if invert:
        dark = 1.0 - dark
    dark = np.clip(0.5 + contrast * (dark - 0.5), 0.0, 1.0) ** gamma
    if alpha is not None:
        dark = dark * np.clip(alpha / (alpha.max() if alpha.max() > 1 else 1.0), 0.0, 1.0)
    if not (dark > 0).any():
        raise StippleError("the image is blank: no dark pixels to place stipples on")
    return dark


# Bytes per pixel of stippling: the image's float copy and the density's temporaries (the
# Lloyd steps visit the supersampled samples without storing them).
LLOYD_BYTES_PER_PIXEL = 48


def stipple(image, count=defaults.STIPPLE_COUNT, *, iterations=defaults.LLOYD_ITERATIONS, seed=0, tolerance=0.01, supersample=1, gamma=1.0,
            contrast=1.0, invert=False, energies=None, progress=None, cancel=None, max_seconds=None):
    """Weighted Voronoi stippling (Secord 2002).

    Lloyd iterations move each point to the density-weighted centroid of its Voronoi cell
    (exact nearest points of the pixel centres, or of s x s samples a pixel, in the native
    library) until the mean move is below ``tolerance`` pixels or ``iterations`` is reached.

    Parameters
    ----------
    image : array_like, shape (H, W), (H, W, 3) or (H, W, 4)
        Dark is dense; an alpha channel masks. 8-bit values are scaled to [0, 1].
    count : int
        Stipples, 1 to 1,000,000.
    iterations, tolerance : int, float
        Lloyd iterations at most (0 to 10,000), and the mean move (pixels) that stops them early.
    seed : int
        The result is deterministic for a seed.
    supersample, gamma, contrast, invert
        Density shaping: pixels per side per pixel (1 to 8), and the curve of :func:`density`.
    energies : list, optional
        Receives the Lloyd energy (sum of density x squared distance) of each iteration.
    progress, cancel, max_seconds
        As for :func:`transport.solve`.

    Returns
    -------
    ndarray, shape (count, 2)
        Positions in pixel units: x to the right, y down, pixel (r, c) covers
        [c, c+1) x [r, r+1).
    """
    budget = Budget(progress, cancel, max_seconds, error=StippleError)
    count = checks.integer(count, "count", StippleError, low=1, high=1_000_000)
    iterations = checks.integer(iterations, "iterations", StippleError, low=0, high=10_000)
    seed = checks.integer(seed, "seed", StippleError, low=0)
    tolerance = checks.number(tolerance, "tolerance", StippleError, low=0.0)
    s = checks.integer(supersample, "supersample", StippleError, low=1, high=8)
    if energies is not None and not hasattr(energies, "append"):
        raise StippleError(f"energies must be a list (or None), got {checks.describe(energies)}")
    image = checks.array(image, "image", StippleError, ndims=(2, 3), finite=False)
    h, w = image.shape[:2]
    need, have = h * w * LLOYD_BYTES_PER_PIXEL, available_memory()
    if have is not None and need > have:
        raise ResourceError(f"stippling a {w}x{h} image needs about {need / 2**30:.2f} GiB, "
                            f"but only {have / 2**30:.2f} GiB is available")
    rho = np.ascontiguousarray(density(image, gamma=gamma, contrast=contrast, invert=invert), np.float64)
    rng = np.random.default_rng(seed)
    # Initial points: a pixel by its density, then uniform within it.
    cdf = np.cumsum(rho.ravel())
    pick = np.minimum(np.searchsorted(cdf, rng.random(count) * cdf[-1], side="right"), rho.size - 1)
    pts = np.column_stack([pick % w, pick // w]) + rng.random((count, 2))
    for it in range(iterations):
        budget.check("stippling")
        mass, sx, sy, energy = _native.lloyd_sums(rho, s, pts)
        if energies is not None:
            energies.append(energy)
        has = mass > 0  # a point that owns no sample stays where it is
        new = pts.copy()
        new[has, 0] = sx[has] / mass[has]
        new[has, 1] = sy[has] / mass[has]
        move = float(np.mean(np.linalg.norm(new - pts, axis=1)))
        pts = new
        budget.report("stippling", (it + 1) / max(iterations, 1), f"iteration {it + 1}, mean move {move:.3g} px")
        if move < tolerance:
            break
    return pts


def dot_radii(image, points, radius, variation=0.5, *, gamma=1.0, contrast=1.0, invert=False):
    """Per-stipple dot radius from the local darkness: radius * (1 - variation + variation *
    d / mean(d)), d the stipple density at each point (its pixel). variation 0 gives equal
    dots; 1 makes dots in the darkest parts largest and dots on white vanish."""
    if not (0.0 <= variation <= 1.0):
        raise StippleError(f"variation must be between 0 and 1, got {variation!r}")
    rho = density(image, gamma=gamma, contrast=contrast, invert=invert)
    pts = np.asarray(points, float)
    h, w = rho.shape
    col = np.clip(pts[:, 0].astype(int), 0, w - 1)
    row = np.clip(pts[:, 1].astype(int), 0, h - 1)
    d = rho[row, col]
    mean = float(d.mean()) if d.size and d.mean() > 0 else 1.0
    return radius * np.maximum(1.0 - variation + variation * d / mean, 0.0)


def orientations(image, points, scale=2.0, *, gamma=1.0, contrast=1.0, invert=False):
    """Angle (radians, counter-clockwise from +x in the image plane with y up) along which a
    line stipple at each point should lie: the direction of least change of the density,
    from its structure tensor smoothed over ``scale`` pixels (along edges and stripes).
    Where the image is flat the angle is 0."""
    from scipy.ndimage import gaussian_filter
    rho = density(image, gamma=gamma, contrast=contrast, invert=invert)
    gy, gx = np.gradient(rho)           # rows go down the image
    gy = -gy                             # y up, as in the plane the stipples are shown in
    jxx = gaussian_filter(gx * gx, scale)
    jyy = gaussian_filter(gy * gy, scale)
    jxy = gaussian_filter(gx * gy, scale)
    # Dominant gradient direction: 0.5 atan2(2 Jxy, Jxx - Jyy); lines run across it.
    across = 0.5 * np.arctan2(2.0 * jxy, jxx - jyy)
    pts = np.asarray(points, float)
    h, w = rho.shape
    col = np.clip(pts[:, 0].astype(int), 0, w - 1)
    row = np.clip(pts[:, 1].astype(int), 0, h - 1)
    flat = (jxx + jyy)[row, col] <= 1e-12
    return np.where(flat, 0.0, across[row, col] + 0.5 * np.pi)


def pair(points_a, points_b, *, progress=None, cancel=None, max_seconds=None):
    """Exact optimal assignment of two stipple sets (squared Euclidean cost).

    Minimal total squared distance: every stipple moves on a straight line at constant
    speed and no two ever meet (the paths of an optimal quadratic plan do not collide).

    Parameters
    ----------
    points_a, points_b : array_like, shape (n, 2)
        Equal counts (for unequal counts resample one side first, see :func:`resample`).
    max_seconds, progress, cancel
        As for :func:`transport.solve`.

    Returns
    -------
    ndarray, shape (n,)
        ``points_b[perm[i]]`` is the partner of ``points_a[i]``.
    """
    a = checks.array(points_a, "points_a", StippleError, ndims=(2,))
    b = checks.array(points_b, "points_b", StippleError, ndims=(2,))
    if a.shape != b.shape:
        raise StippleError(f"pair needs equal counts: {a.shape[0]} and {b.shape[0]} stipples; "
                           "resample one side to the other's count first")
    return transport.assign(a, b, max_seconds=max_seconds, progress=progress, cancel=cancel).perm


def resample(points, count, seed=0):
    """Repeat or drop points to reach ``count`` (deterministic): used for unequal counts."""
    pts = checks.array(points, "points", StippleError, ndims=(2,))
    count = checks.integer(count, "count", StippleError, low=1)
    rng = np.random.default_rng(checks.integer(seed, "seed", StippleError, low=0))
    if count <= len(pts):
        return pts[np.sort(rng.choice(len(pts), count, replace=False))]
    extra = rng.choice(len(pts), count - len(pts), replace=True)
    return np.concatenate([pts, pts[extra]])


def greedy_pair(points_a, points_b, seed=0):
    """The baseline the paper compares against: each stipple in random order takes its
    nearest still-free partner."""
    a = checks.array(points_a, "points_a", StippleError, ndims=(2,))
    b = checks.array(points_b, "points_b", StippleError, ndims=(2,))
    if a.shape != b.shape:
        raise StippleError(f"greedy_pair needs equal counts: {a.shape[0]} and {b.shape[0]} stipples")
    n = len(a)
    order = np.random.default_rng(seed).permutation(n)
    # Everyone's 16 nearest at once; a stipple finding them all taken asks a tree of the
    # partners still free (rebuilt once a tenth of its points have been taken).
    near = np.atleast_2d(cKDTree(b).query(a, k=min(16, n))[1].reshape(n, -1)).tolist()
    free = np.ones(n, bool)
    left = n
    pool, tree = np.arange(n), cKDTree(b)
    perm = np.full(n, -1, np.intp)
    for i in order.tolist():
        j = next((j for j in near[i] if free[j]), None)
        if j is None and 10 * left < 9 * len(pool):
            pool = np.flatnonzero(free)
            tree = cKDTree(b[pool])
        k = 16
        while j is None:  # ends: the pool holds every free partner, and one is free
            idx = pool[np.atleast_1d(tree.query(a[i], k=min(k, len(pool)))[1])]
            ok = idx[free[idx]]
            j = int(ok[0]) if ok.size else None
            k *= 4
        perm[i] = j
        free[j] = False
        left -= 1
    return perm


def kinetic_energy(points_a, points_b_paired):
    """Sum of squared path lengths (constant speed over t in [0, 1])."""
    d = np.asarray(points_b_paired, float) - np.asarray(points_a, float)
    return float(np.sum(d * d))


def _closest_approach(a, da, i, j):
    r0 = a[i] - a[j]
    dv = da[i] - da[j]
    vv = np.sum(dv * dv, axis=1)
    t = np.where(vv > 0, np.clip(-np.sum(r0 * dv, axis=1) / np.where(vv > 0, vv, 1.0), 0.0, 1.0), 0.0)
    return np.linalg.norm(r0 + t[:, None] * dv, axis=1), t


def min_separation(points_a, points_b_paired, *, radius=None, slices=None):
    """Exact minimum distance between any two stipples over t in [0, 1] when every stipple
    moves on its straight line. With ``radius``, also counts the pairs that come closer than
    it (collisions). Returns (min_distance, collisions).

    Pruned with KD-trees at ``slices`` times: a pair can only come closer than a bound U if,
    at the nearest slice, it is within U + (max relative speed) * dt / 2. By default there
    are enough slices that this margin is about half the stipple spacing (32 to 1024)."""
    a = np.asarray(points_a, float)
    b = np.asarray(points_b_paired, float)
    n = len(a)
    if n < 2:
        return float("inf"), 0
    da = b - a
    vmax = 2.0 * float(np.max(np.linalg.norm(da, axis=1)))
    if slices is None:
        spacing = float(np.median(cKDTree(a).query(a, k=2)[0][:, 1]))
        slices = int(np.clip(np.ceil(vmax / max(spacing, 1e-300)), 32, 1024))
    times = np.linspace(0.0, 1.0, slices + 1)
    upper = min(float(cKDTree(a + t * da).query(a + t * da, k=2)[0][:, 1].min()) for t in times[::max(slices // 4, 1)])
    bound = max(upper, radius or 0.0)
    reach = bound + vmax * 0.5 / slices
    keys = [cKDTree(a + t * da).query_pairs(reach, output_type="ndarray") for t in times]
    keys = np.unique(np.concatenate([k[:, 0].astype(np.int64) * n + k[:, 1] for k in keys if len(k)] or [np.zeros(0, np.int64)]))
    if keys.size == 0:
        return upper, 0
    dist, _ = _closest_approach(a, da, keys // n, keys % n)
    collisions = int(np.sum(dist < radius)) if radius is not None else 0
    return float(min(dist.min(), upper)), collisions
