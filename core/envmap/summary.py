"""What the lights need of a map, gathered in one pass over its pixels in strips.

A production map (8k x 4k: 33 M pixels) must not be copied whole in float64 for every
step. ``summarize`` walks it in strips of rows and keeps, per cell of a grid of at most
``MAX_CELL_ROWS`` rows (each cell a block of pixels; one pixel per cell for maps of up to
that many rows), the energy per channel (radiance x solid angle) and its moment along the
pixels' directions. Every light is then a region of whole cells: its energy is the exact
sum of its pixels', its direction the energy-weighted centroid of its pixels' directions,
and its angular size the spread of that energy, all at the map's own resolution; only the
region boundaries are drawn on the cell grid.

The same pass finds the map's concentrated light (the sun: the brightest pixels covering a
solid angle, see ``split_concentrated``) as a sparse set of pixels, so the residual sky is
the map minus a few thousand pixels' excess, never a second full-size image.
"""
from dataclasses import dataclass, field

import numpy as np

from .. import checks, defaults
from ..errors import EnvmapError, ResourceError
from ..progress import Budget
from ..system import available_memory
from .geometry import LUMA

# Cells of the grid the regions are drawn on: a map of up to this many rows keeps one pixel
# per cell (the median cut on pixels), a larger one gets blocks (an 8k map: 8 x 8 pixels,
# 0.35 degrees a side, finer than the sun's half-degree disc).
MAX_CELL_ROWS = 512
# Rows per strip of the pass: its temporaries are ~0.2 GB at 16k x 8k.
STRIP_PIXELS = 1 << 21
# Luminance histogram bins per octave (the concentrated threshold's first, coarse step).
BINS_PER_OCTAVE = 16


@dataclass
class CellGrid:
    """Energy and moments of a map on a grid of cells (rows ``row_edges``, columns
    ``col_edges`` in pixels of a ``height`` x ``width`` map, top row first)."""
    height: int
    width: int
    row_edges: np.ndarray   # (R + 1,) pixel rows where cell rows start (and the end)
    col_edges: np.ndarray   # (C + 1,)
    energy: np.ndarray      # (R, C, 3) radiance x solid angle per channel
    moment: np.ndarray      # (R, C, 3, 3) per channel, energy x unit direction summed
    solid: np.ndarray       # (R, C) solid angle of each cell

    @property
    def shape(self):
        return self.energy.shape[:2]

    def total(self):
        return self.energy.sum(axis=(0, 1))

    def minus(self, other):
        """This grid less another on the same cells (the residual sky: map less sun)."""
        return CellGrid(self.height, self.width, self.row_edges, self.col_edges,
                        np.maximum(self.energy - other.energy, 0.0), self.moment - other.moment, self.solid)

    def pixel_radius(self):
        """Angular radius of a disc as large as the map's largest pixel."""
        return float(np.sqrt(_row_solid_angles(self.height, self.width).max() / np.pi))

    def centre_directions(self, r0, r1, c0, c1):
        """Direction of the centre pixel of each cell block [r0, r1) x [c0, c1) (cells)."""
        row = (self.row_edges[r0] + self.row_edges[r1] - 1) // 2
        col = (self.col_edges[c0] + self.col_edges[c1] - 1) // 2
        return _directions(row, col, self.height, self.width)

    def mean_radiance(self, rows):
        """The map on a (rows, 2 rows) grid: the area-weighted mean radiance of each block of
        cells, when the cell grid divides into it; None otherwise."""
        R, C = self.shape
        if R % rows or C % (2 * rows):
            return None
        fy, fx = R // rows, C // (2 * rows)
        energy = self.energy.reshape(rows, fy, 2 * rows, fx, 3).sum(axis=(1, 3))
        area = self.solid.reshape(rows, fy, 2 * rows, fx).sum(axis=(1, 3))
        return energy / area[..., None]


@dataclass
class Concentrated:
    """The concentrated light of a map: the excess over ``tau`` of its brightest pixels."""
    tau: float
    rows: np.ndarray        # pixel rows (top first) and columns
    cols: np.ndarray
    rgb: np.ndarray         # (k, 3) the excess radiance of each pixel


@dataclass
class MapSummary:
    """One map as the lights see it: the cell grid of the whole map, its concentrated light
    (when asked for) and the same grid of that light alone; ``cleaned`` pixels were NaN,
    infinite or negative and count as 0."""
    name: str
    grid: CellGrid
    cleaned: int
    solid_angle: float = None
    concentrated: Concentrated = None
    concentrated_grid: CellGrid = None
    warnings: list = field(default_factory=list)
    residual_minimum: np.ndarray = None   # (R, C, 3) the least radiance of the residual sky in each cell

    @property
    def height(self):
        return self.grid.height

    @property
    def width(self):
        return self.grid.width

    def energy(self):
        return self.grid.total()

    def residual_grid(self):
        return self.grid if self.concentrated_grid is None else self.grid.minus(self.concentrated_grid)

    def has_concentrated_light(self):
        return self.concentrated_grid is not None and self.concentrated_grid.total().sum() > 1e-9 * self.energy().sum()


def _row_solid_angles(height, width):
    edges = np.pi / 2 - np.arange(height + 1) * np.pi / height
    return (np.sin(edges[:-1]) - np.sin(edges[1:])) * (2 * np.pi / width)


def _directions(row, col, height, width):
    """Unit directions of pixel centres (row, col), top row first (geometry.pixel_directions)."""
    elev = (0.5 - (np.asarray(row) + 0.5) / height) * np.pi
    azim = (0.5 - (np.asarray(col) + 0.5) / width) * 2.0 * np.pi
    return np.stack([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)], axis=-1)


def _edges(pixels, cells):
    return np.round(np.arange(cells + 1) * (pixels / cells)).astype(np.intp)


def estimate_memory(height, width):
    """Bytes ``summarize`` needs besides the pixels themselves: the cell grids and one strip."""
    rows = min(height, MAX_CELL_ROWS)
    cells = rows * 2 * rows
    strip = min(height, max(1, STRIP_PIXELS // max(width, 1))) * width
    return cells * (3 + 9 + 1) * 8 * 3 + strip * 3 * 8 * 8 + height * 64


def _check_image(image, name):
    img = image if isinstance(image, np.ndarray) else checks.array(image, name, EnvmapError, finite=False)
    if img.ndim != 3 or img.shape[2] < 3:
        raise EnvmapError(f"{name}: expected an (H, W, 3) RGB image, got shape {img.shape}")
    h, w = img.shape[:2]
    if w != 2 * h:
        raise EnvmapError(f"{name}: an equirectangular map is 2:1, this one is {w}x{h}")
    if img.dtype.kind not in "fiu":
        raise EnvmapError(f"{name}: pixels must be numbers, got dtype {img.dtype}")
    return img


def summarize(image, name="environment map", *, solid_angle=defaults.CONCENTRATED_SOLID_ANGLE, concentrated=True,
              progress=None, cancel=None, max_seconds=None):
    """The map's cell grid, and (``concentrated``) its concentrated light, in one pass.

    Parameters
    ----------
    image : array_like, shape (H, W, 3 or 4)
        An equirectangular map, 2:1, top row first, any float (or integer) dtype; it is
        read in strips and never copied whole. NaN, infinite and negative pixels count as
        0 (and are counted in ``cleaned`` and ``warnings``).
    name : str
        What messages call the map (its file name).
    solid_angle : float
        The cap (steradians) the concentrated light is found in (``split_concentrated``).
    progress, cancel, max_seconds
        As for :func:`transport.solve`.

    Raises
    ------
    EnvmapError
        Not a 2:1 RGB map, or black.
    ResourceError
        The grids would not fit in the available memory.
    """
    budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
    img = _check_image(image, name)
    if concentrated:
        solid_angle = checks.number(solid_angle, "solid_angle", EnvmapError, low=0.0, high=4 * np.pi,
                                    low_open=True, high_open=True)
    h, w = img.shape[:2]
    need, have = estimate_memory(h, w), available_memory()
    if have is not None and need > have:
        raise ResourceError(f"{name}: summarising a {w}x{h} map needs about {need / 2**20:.0f} MiB, "
                            f"but only {have / 2**20:.0f} MiB is available")
    rows = min(h, MAX_CELL_ROWS)
    row_edges, col_edges = _edges(h, rows), _edges(w, 2 * rows)
    omega = _row_solid_angles(h, w)
    cell_rows = np.searchsorted(row_edges, np.arange(h), side="right") - 1   # cell row of each pixel row
    elev = (0.5 - (np.arange(h) + 0.5) / h) * np.pi
    row_weights = np.stack([omega, omega * np.cos(elev), omega * np.sin(elev)], axis=1)
    columns = _ColumnSums(w, col_edges)
    energy = np.zeros((rows, 2 * rows, 3))
    moment = np.zeros((rows, 2 * rows, 3, 3))
    minimum = np.full((rows, 2 * rows, 3), np.inf)  # per cell and channel: what the moving sky may take away
    # Each pixel's luminance bin (2 bytes a pixel), and the solid angle in every bin: they
    # find the concentrated threshold without a second pass over the pixels.
    bins = np.empty((h, w), np.uint16) if concentrated else None
    hist = np.zeros(1 << 16)
    cleaned = 0
    strip = max(1, STRIP_PIXELS // w)
    # Strips start on cell rows, so each strip holds whole cells.
    starts = row_edges[::max(1, int(np.ceil(strip / max(1, h // rows))))]
    bounds = list(starts) + ([h] if starts[-1] != h else [])
    for k, (r0, r1) in enumerate(zip(bounds[:-1], bounds[1:])):
        budget.check(f"summarising {name}")
        px, bad = _clean(img[r0:r1])
        cleaned += bad
        plain, along_cos, along_sin = columns(px)                     # (s, C, 3) each
        local = np.unique(cell_rows[r0:r1], return_index=True)[1]   # strip rows where its cell rows start
        c_idx = cell_rows[r0:r1][local]
        wr = row_weights[r0:r1]
        energy[c_idx] += np.add.reduceat(plain * wr[:, 0, None, None], local, axis=0)
        moment[c_idx, :, :, 0] += np.add.reduceat(along_cos * wr[:, 1, None, None], local, axis=0)
        moment[c_idx, :, :, 1] += np.add.reduceat(along_sin * wr[:, 1, None, None], local, axis=0)
        moment[c_idx, :, :, 2] += np.add.reduceat(plain * wr[:, 2, None, None], local, axis=0)
        minimum[c_idx] = np.minimum(minimum[c_idx], np.minimum.reduceat(columns.minimum(px), local, axis=0))
        if concentrated:
            b = _bins(px.reshape(-1, 3) @ LUMA)
            bins[r0:r1] = b.reshape(r1 - r0, w)
            hist += np.bincount(b, weights=np.repeat(omega[r0:r1], w), minlength=hist.size)
        budget.report("map", (k + 1) / (len(bounds) - 1), f"reading {name}")
    solid = np.add.reduceat(omega, row_edges[:-1])[:, None] * np.diff(col_edges)[None, :]
    grid = CellGrid(h, w, row_edges, col_edges, energy, moment, solid)
    warnings = [f"{name}: {cleaned} NaN/infinite/negative pixels set to 0"] if cleaned else []
    if not (energy > 0).any():
        raise EnvmapError(f"{name}: the map is black (no energy to split into lights)")
    summary = MapSummary(name, grid, cleaned, solid_angle if concentrated else None, warnings=warnings,
                         residual_minimum=minimum)
    if concentrated:
        conc = _concentrated(img, bins, hist, omega, solid_angle)
        summary.concentrated = conc
        summary.concentrated_grid = _sparse_grid(grid, conc, omega)
        if conc.rows.size:  # the residual keeps tau's worth of those pixels: lower their cells' minima
            img_rows = np.searchsorted(row_edges, conc.rows, side="right") - 1
            img_cols = np.searchsorted(col_edges, conc.cols, side="right") - 1
            raw, _ = _clean(img[conc.rows, conc.cols])
            np.minimum.at(minimum, (img_rows, img_cols), raw - conc.rgb)
    return summary


class _ColumnSums:
    """Per cell column, the sums of a strip's pixels weighted by 1, cos(azimuth) and
    sin(azimuth). Where the cells are equally wide the three sums are one matrix product:
    within a cell the azimuth is its first column's plus an offset d_j that is the same for
    every cell, so sum p cos(a_k + d_j) = cos a_k sum p cos d_j - sin a_k sum p sin d_j."""

    def __init__(self, width, col_edges):
        self.width, self.col_edges = width, col_edges
        azim = (0.5 - (np.arange(width) + 0.5) / width) * 2.0 * np.pi
        self.cos_a, self.sin_a = np.cos(azim), np.sin(azim)
        widths = np.diff(col_edges)
        self.f = int(widths[0]) if (widths == widths[0]).all() else None
        if self.f is not None:
            f = self.f
            offset = -2.0 * np.pi * np.arange(f) / width
            weights = np.stack([np.ones(f), np.cos(offset), np.sin(offset)])   # (3, f)
            # (pixel j, channel c) -> (weight w, channel c)
            self.kernel = np.einsum("wj,cd->jcwd", weights, np.eye(3)).reshape(3 * f, 9)
            first = col_edges[:-1]
            self.cos_k, self.sin_k = self.cos_a[first][:, None], self.sin_a[first][:, None]

    def minimum(self, px):
        """Per cell column, the least value of each channel in each row of a strip."""
        if self.f is None:
            return np.minimum.reduceat(px, self.col_edges[:-1], axis=1)
        return px.reshape(px.shape[0], self.width // self.f, self.f, 3).min(axis=2)

    def __call__(self, px):
        s = px.shape[0]
        if self.f is None:
            cols = self.col_edges[:-1]
            return (np.add.reduceat(px, cols, axis=1), np.add.reduceat(px * self.cos_a[None, :, None], cols, axis=1),
                    np.add.reduceat(px * self.sin_a[None, :, None], cols, axis=1))
        cells = self.width // self.f
        sums = (px.reshape(s * cells, 3 * self.f) @ self.kernel).reshape(s, cells, 3, 3)
        plain, c, sn = sums[:, :, 0], sums[:, :, 1], sums[:, :, 2]
        return plain, self.cos_k * c - self.sin_k * sn, self.sin_k * c + self.cos_k * sn


def _clean(block):
    """A strip as float64 RGB with NaN, infinite and negative values set to 0, and the
    number of pixels that had any."""
    px = np.ascontiguousarray(block[..., :3], dtype=np.float64)
    if px.min() >= 0 and np.isfinite(px.sum()):  # NaN fails the first test, inf the second
        return px, 0
    bad = ~np.isfinite(px) | (px < 0)
    count = int(bad.any(axis=-1).sum())
    px[bad] = 0.0
    return px, count


def _bins(lum):
    """A monotone histogram bin of each luminance (>= 0, float64): the top 16 bits of its
    bit pattern, i.e. its exponent and the first 4 bits of its mantissa (16 bins per
    octave; 0 holds the black pixels)."""
    return (np.ascontiguousarray(lum).view(np.int64) >> 48).astype(np.uint16)


def _bin_floor(level):
    """The smallest luminance in a bin."""
    return float(np.array([int(level) << 48], np.int64).view(np.float64)[0])


def _concentrated(img, bins, hist, omega, solid_angle):
    """The threshold tau of split_concentrated and the pixels above it. The histogram finds
    the bin where the brightest pixels' solid angle reaches the cap; the pixels of that bin
    and above (about a cap's worth) decide tau exactly, as a sort of all pixels would."""
    lit = np.flatnonzero(hist[1:]) + 1
    if lit.size == 0:
        return Concentrated(0.0, np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros((0, 3)))
    top_down = np.cumsum(hist[lit[::-1]])
    reached = np.flatnonzero(top_down >= solid_angle)
    # One bin lower than the crossing: the histogram's sums round differently from the sort's.
    at = min(int(reached[0]) + 1, lit.size - 1) if reached.size else lit.size - 1
    start = int(lit[::-1][at])
    rows, cols = np.nonzero(bins >= start)
    rgb, _ = _clean(img[rows, cols])
    lum = rgb @ LUMA
    order = np.argsort(-lum, kind="stable")
    rows, cols, rgb, flat = rows[order], cols[order], rgb[order], lum[order]
    covered = np.cumsum(omega[rows])
    if covered[-1] < solid_angle and start == lit[0]:
        tau = 0.0  # every lit pixel together covers less than the cap: all of it is concentrated
    else:
        k = min(int(np.searchsorted(covered, solid_angle)), flat.size - 1)
        tau = float(flat[k])
        # A source of one flat brightness (a clipped or synthetic sun) that overfills the cap
        # would give nothing above tau: it goes whole with the cap, down to the next lower
        # luminance, unless the tie is the sky itself (4x the cap or more).
        tied = int(np.searchsorted(-flat, -tau, side="right"))
        if flat[0] == tau and covered[tied - 1] <= 4 * solid_angle:
            tau = float(flat[tied]) if tied < flat.size else _brightest_below(img, bins, start)
    keep = flat > tau
    px, l = rgb[keep], flat[keep]
    excess = px - px * (tau / l)[:, None]
    return Concentrated(tau, rows[keep].astype(np.intp), cols[keep].astype(np.intp), excess)


def _brightest_below(img, bins, start):
    """The largest luminance of the pixels in bins below ``start`` (0 when there are none)."""
    lower = bins[bins < start]
    top = int(lower.max()) if lower.size else 0
    if top == 0:
        return 0.0
    rows, cols = np.nonzero(bins == top)
    rgb, _ = _clean(img[rows, cols])
    return float((rgb @ LUMA).max())


def _sparse_grid(grid, conc, omega):
    """The cell grid of a sparse set of pixels (the concentrated light)."""
    R, C = grid.shape
    energy = np.zeros((R, C, 3))
    moment = np.zeros((R, C, 3, 3))
    if conc.rows.size:
        cr = np.searchsorted(grid.row_edges, conc.rows, side="right") - 1
        cc = np.searchsorted(grid.col_edges, conc.cols, side="right") - 1
        e = conc.rgb * omega[conc.rows][:, None]
        d = _directions(conc.rows, conc.cols, grid.height, grid.width)
        np.add.at(energy, (cr, cc), e)
        np.add.at(moment, (cr, cc), e[:, :, None] * d[:, None, :])
    return CellGrid(grid.height, grid.width, grid.row_edges, grid.col_edges, energy, moment, grid.solid)
