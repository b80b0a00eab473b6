"""Colour transfer by mass transport (the paper's §5.4, after Morovic and Sun 2003).

Each image's colours are clustered (median cut, Heckbert 1982, weighted by pixel counts,
over a fine colour histogram); the optimal transport between the two sets of clusters
(squared Euclidean cost in the images' RGB values, the bundled network simplex: 16,000
clusters a side where a transportation simplex stopped near 3,000) pairs them. A source
cluster whose mass the plan splits between several reference clusters hands its pixels
out in order along the direction those clusters spread (the 1-D optimal split), so every
reference cluster receives exactly its share of the pixels. Every pixel then moves by its
pair's displacement, ``pixel + t * (reference centroid - source centroid)``: at t = 0 the
source comes back unchanged, at t = 1 its colour histogram is the reference's (at the
clusters' resolution), and in between the colours travel on straight lines (displacement
interpolation, not a cross-fade). Moving pixels by their cluster's displacement, rather
than replacing them with the reference cluster's colour, keeps the source's fine colour
variation: no quantisation bands.

    transfer = ColourTransfer(source_rgba, reference_rgba, clusters=16000)
    out = transfer.at(0.5)            # same shape and dtype as the source; alpha kept
"""
import os
import struct
import zlib

import numpy as np

from . import checks, defaults, transport
from .errors import ColourError, ResourceError
from .system import available_memory
from .progress import Budget

__all__ = ["ColourTransfer", "ColourError", "median_cut", "save_png", "DEFAULT_CLUSTERS"]

DEFAULT_CLUSTERS = defaults.COLOUR_CLUSTERS
HISTOGRAM_LEVELS = 128  # per channel: 2^21 bins, far finer than 16k clusters
# Peak memory per pixel of the two images (float64 copies, keys, the sort, the output):
# 100 B measured on 4k and 8k images (bench/colour.py), with a margin.
BYTES_PER_PIXEL = 128
MAX_CLUSTERS = 65536


def _as_image(img, name):
    arr = np.asarray(img)
    if arr.ndim == 2:
        arr = arr[..., None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ColourError(f"{name}: expected an image of shape (height, width, 3 or 4), got shape {np.shape(img)}")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise ColourError(f"{name}: pixels must be real numbers, got dtype {arr.dtype}")
    rgb = arr[..., :3] if arr.shape[2] >= 3 else np.repeat(arr, 3, axis=2)
    rgb = rgb.reshape(-1, 3).astype(np.float64)
    if not np.isfinite(rgb).all():
        raise ColourError(f"{name}: {int((~np.isfinite(rgb)).any(axis=1).sum())} pixels are NaN or infinite")
    return arr, rgb


def _histogram(rgb, levels=HISTOGRAM_LEVELS):
    """Occupied bins of a levels^3 histogram: (bin of every pixel, pixel count per bin, mean
    colour per bin)."""
    lo, hi = rgb.min(axis=0), rgb.max(axis=0)
    scale = np.where(hi > lo, levels / np.maximum(hi - lo, 1e-300), 0.0)
    cell = np.clip(((rgb - lo) * scale).astype(np.int64), 0, levels - 1)
    key = (cell[:, 0] * levels + cell[:, 1]) * levels + cell[:, 2]
    bins = levels ** 3
    counts = np.bincount(key, minlength=bins)
    occupied = np.flatnonzero(counts)
    index = np.zeros(bins, dtype=np.int64)
    index[occupied] = np.arange(occupied.size)
    means = np.stack([np.bincount(key, weights=rgb[:, c], minlength=bins)[occupied] for c in range(3)], axis=1)
    counts = counts[occupied].astype(np.float64)
    return index[key], counts, means / counts[:, None]


def median_cut(points, weights, clusters):
    """Labels (0 .. k-1, k <= clusters) splitting weighted points into boxes by median cut:
    boxes are halved at their weighted median along their widest axis, level by level, the
    boxes of largest weight x extent^2 first (Heckbert 1982, weighted)."""
    n = points.shape[0]
    order = np.arange(n)          # the points sorted by box
    box = np.zeros(n, dtype=np.int64)  # the box of each point in that order (non-decreasing)
    count = 1
    while count < clusters:
        pts, w = points[order], weights[order]
        starts = np.flatnonzero(np.r_[True, box[1:] != box[:-1]])
        size = np.diff(np.r_[starts, n])
        lo = np.minimum.reduceat(pts, starts, axis=0)
        extent = np.maximum.reduceat(pts, starts, axis=0) - lo
        axis = np.argmax(extent, axis=1)
        widest = extent[np.arange(starts.size), axis]
        box_weight = np.add.reduceat(w, starts)
        splittable = np.flatnonzero((size > 1) & (widest > 0))
        if splittable.size == 0:
            break
        if splittable.size > clusters - count:  # the last level splits only the widest-spread boxes
            spread = box_weight[splittable] * widest[splittable] ** 2
            splittable = splittable[np.argsort(-spread, kind="stable")[:clusters - count]]
        split = np.zeros(starts.size, dtype=bool)
        split[splittable] = True
        # Sort each box along its widest axis (the key keeps the boxes in order).
        coord = pts[np.arange(n), axis[box]]
        frac = (coord - lo[box, axis[box]]) / np.where(widest > 0, widest, 1.0)[box]
        within = np.argsort(box + 0.999 * frac, kind="stable")
        order, w = order[within], w[within]
        before = np.cumsum(w) - w - np.r_[0.0, np.cumsum(w)][starts][box]  # weight before each point in its box
        pos = np.arange(n) - starts[box]
        # The upper half from the weighted median on, never empty and never the whole box.
        upper = ((before >= 0.5 * box_weight[box]) | (pos == size[box] - 1)) & (pos > 0) & split[box]
        box = np.cumsum(np.r_[True, (box[1:] != box[:-1]) | (upper[1:] != upper[:-1])]) - 1
        count = int(box[-1]) + 1
    labels = np.empty(n, dtype=np.int64)
    labels[order] = box
    return labels


class ColourTransfer:
    """The pairing of two images' colour clusters, and the source remapped at any t.

    Parameters
    ----------
    source, reference : array_like, shape (h, w, 3 or 4)
        Pixels (floats or integers, in any one colour space for both: the cost is squared
        distance in those values). Sizes may differ. The source's alpha is kept.
    clusters : int
        Colour clusters per image (at most), 1 to 65536.
    progress, cancel, max_seconds
        As for :func:`core.transport.solve`.

    Attributes
    ----------
    pairing : core.transport.TransportResult
        The optimal plan between the clusters (certified over all pairs).
    source_centroids, reference_centroids : ndarray, shape (k, 3)
    source_counts, reference_counts : ndarray
        Pixels per cluster.
    """

    def __init__(self, source, reference, clusters=DEFAULT_CLUSTERS, *, progress=None, cancel=None,
                 max_seconds=None):
        budget = Budget(progress, cancel, max_seconds, error=ColourError)
        clusters = checks.integer(clusters, "clusters", ColourError, low=1, high=MAX_CLUSTERS)
        src_arr, ref_arr = np.asarray(source), np.asarray(reference)
        pixels = (src_arr.shape[0] * src_arr.shape[1] if src_arr.ndim >= 2 else 0) + \
            (ref_arr.shape[0] * ref_arr.shape[1] if ref_arr.ndim >= 2 else 0)
        need, have = pixels * BYTES_PER_PIXEL, available_memory()
        if have is not None and need > have:
            raise ResourceError(f"colour transfer of {pixels} pixels needs about {need / 2**30:.1f} GiB, but only "
                                f"{have / 2**30:.1f} GiB is available; use smaller images")
        self._source, src_rgb = _as_image(src_arr, "source image")
        _, ref_rgb = _as_image(ref_arr, "reference image")
        self.shape = self._source.shape
        self._rgb = src_rgb
        budget.report("clustering colours", 0.0, "source")
        src_labels, self.source_centroids, self.source_counts = self._cluster(src_rgb, clusters)
        budget.check("colour clustering")
        budget.report("clustering colours", 0.5, "reference")
        _, self.reference_centroids, self.reference_counts = self._cluster(ref_rgb, clusters)
        budget.report("pairing colours", None, f"{len(self.source_counts)} x {len(self.reference_counts)} clusters")
        a = self.source_counts / self.source_counts.sum()
        b = self.reference_counts / self.reference_counts.sum()
        self.pairing = transport.solve(a, b, self.source_centroids, self.reference_centroids,
                                       **budget.forward("colour pairing"))
        budget.report("remapping pixels", None, f"{src_rgb.shape[0]} pixels")
        self._arc_of_pixel = self._hand_out(src_rgb, src_labels)
        self._displacement = (self.reference_centroids[self.pairing.target]
                              - self.source_centroids[self.pairing.source])
        self.display_range = bool(src_rgb.min() >= 0 and src_rgb.max() <= 1 and ref_rgb.min() >= 0
                                  and ref_rgb.max() <= 1 and np.issubdtype(self._source.dtype, np.floating))

    @staticmethod
    def _cluster(rgb, clusters):
        bin_of_pixel, bin_counts, bin_means = _histogram(rgb)
        box = median_cut(bin_means, bin_counts, clusters)
        k = int(box.max()) + 1
        counts = np.bincount(box, weights=bin_counts, minlength=k)
        centroids = np.stack([np.bincount(box, weights=bin_counts * bin_means[:, c], minlength=k) for c in range(3)],
                             axis=1) / counts[:, None]
        return box[bin_of_pixel], centroids, counts

    def _hand_out(self, rgb, labels):
        """The plan entry of every source pixel: a cluster's pixels, ordered along the axis
        its reference clusters spread on, go to those clusters in the same order, each
        receiving its planned share (rounded cumulatively, so the shares sum exactly)."""
        plan = self.pairing
        k = len(self.source_counts)
        ys = self.reference_centroids[plan.target]
        # Per source cluster, the axis its targets spread along (their principal axis).
        w = plan.mass
        tot = np.bincount(plan.source, weights=w, minlength=k)
        mean = np.stack([np.bincount(plan.source, weights=w * ys[:, c], minlength=k) for c in range(3)], 1) \
            / np.maximum(tot, 1e-300)[:, None]
        d = ys - mean[plan.source]
        cov = np.zeros((k, 3, 3))
        np.add.at(cov, plan.source, w[:, None, None] * d[:, :, None] * d[:, None, :])
        axis = np.linalg.eigh(cov)[1][:, :, -1]
        arc_key = np.einsum("ij,ij->i", ys, axis[plan.source])
        arcs = np.lexsort((arc_key, plan.source))
        # Pixels sorted by (cluster, position along the cluster's axis).
        pix_key = np.einsum("ij,ij->i", rgb, axis[labels])
        span = np.ptp(pix_key) or 1.0
        order = np.argsort(labels + 0.999 * (pix_key - pix_key.min()) / span, kind="stable")
        counts = self.source_counts
        cluster_start = np.r_[0.0, np.cumsum(counts)][:-1]
        share = w[arcs] / np.maximum(tot[plan.source[arcs]], 1e-300) * counts[plan.source[arcs]]
        src_sorted = plan.source[arcs]
        first = np.r_[True, src_sorted[1:] != src_sorted[:-1]]
        group = np.cumsum(first) - 1
        cum = np.cumsum(share)
        cum -= np.r_[0.0, cum][np.flatnonzero(first)][group]  # cumulative within each cluster
        end = np.rint(cluster_start[src_sorted] + cum)
        last = np.r_[src_sorted[1:] != src_sorted[:-1], True]
        end[last] = cluster_start[src_sorted[last]] + counts[src_sorted[last]]
        arc_of_sorted = np.searchsorted(end, np.arange(rgb.shape[0]), side="right")
        arc_of_pixel = np.empty(rgb.shape[0], dtype=np.int64)
        arc_of_pixel[order] = arcs[np.minimum(arc_of_sorted, arcs.size - 1)]
        return arc_of_pixel

    def partners(self):
        """The reference cluster every source pixel is handed to, shape (h, w)."""
        return self.pairing.target[self._arc_of_pixel].reshape(self.shape[:2])

    def assigned_counts(self):
        """Source pixels handed to each reference cluster (scaled to the reference's pixel
        count, this is its histogram at t = 1)."""
        return np.bincount(self.partners().ravel(), minlength=len(self.reference_counts))

    def at(self, t):
        """The source with its colours moved a fraction t of the way (0: the source itself,
        1: the reference's colour distribution); same shape and dtype, alpha kept."""
        t = checks.number(t, "t", ColourError, low=0, high=1)
        rgb = self._rgb + t * self._displacement[self._arc_of_pixel] if t > 0 else self._rgb.copy()
        if self.display_range:
            np.clip(rgb, 0.0, 1.0, out=rgb)
        out = self._source.copy()
        dtype = out.dtype
        if out.shape[2] >= 3:
            moved = rgb.reshape(out.shape[0], out.shape[1], 3)
        else:  # grey: the mean of the moved channels
            moved = rgb.mean(axis=1).reshape(out.shape[0], out.shape[1], 1)
        if np.issubdtype(dtype, np.integer):
            info = np.iinfo(dtype)
            moved = np.clip(np.rint(moved), info.min, info.max)
        out[..., :moved.shape[2]] = moved.astype(dtype)
        return out


def save_png(path, image):
    """Write an (H, W, 4) uint8 image, top row first, as an 8-bit RGBA PNG (stdlib zlib)."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 4 or img.dtype != np.uint8 or img.shape[0] == 0 or img.shape[1] == 0:
        raise ColourError(f"{path}: expected an (H, W, 4) uint8 image, got shape {img.shape} dtype {img.dtype}")
    folder = os.path.dirname(os.path.abspath(os.fspath(path)))
    if not os.path.isdir(folder):
        raise ColourError(f"{path}: cannot write the image: the folder {folder} does not exist")
    h, w = img.shape[:2]
    rows = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, 4 * w)], axis=1)  # filter 0 per row

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    data = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))
    try:
        with open(path, "wb") as f:
            f.write(data)
    except OSError as exc:
        raise ColourError(f"{path}: cannot write the image ({exc})") from exc
