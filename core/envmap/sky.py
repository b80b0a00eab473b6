"""Whole skies between maps, in layers a world shader can mix.

The sky the camera sees between two keys is

    sky(s) = max(0, (1 - s) key_a + s key_b + M(s))

``key_a`` and ``key_b`` are the residual skies (each map with its concentrated light taken
out: the sun travels as discs), at the maps' own resolution: the world forms them from the
maps themselves. ``M(s)`` is the motion: displacement interpolation (the paper's section 3
on the sphere, in bands as its section 3.4 does) of the two residual skies at a coarse
spacing, less its own cross-fade, DI(s) - (1 - s) DI(0) - s DI(1). It is zero at the keys,
so each key is its map exactly, and it is small: a (MOTION_ROWS, 2 MOTION_ROWS) image a frame.
One transport plan per band and sign (on luminance) carries the three channels, so colours
move with the light.

M(s) is made safe to add: no texel takes more than the least radiance of the cross-fade
anywhere it reaches (per cell minima of the keys, a texel further), so the sum is never
negative and the shader's clamp never acts; what that bound holds back is taken from the
moving light instead, so each channel's energy is exactly (1 - s) E_a + s E_b on the map's
pixel grid (the paper's Eq. 5).

    motion = SkyMotion(summary_a, summary_b)    # fit and transport once
    layer = motion.layer(0.5)                     # (MOTION_ROWS, 2 MOTION_ROWS, 3) float32
    sky = motion.at(0.5, 512, 1024)               # the whole sky, as the world shows it
"""
import os
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .. import checks
from ..errors import EnvmapError
from ..interpolate import DisplacementInterpolation
from ..progress import Budget
from .geometry import LUMA, direction_to_uv, map_energy, pixel_directions, pixel_solid_angles, validate
from .lights import fibonacci_sphere
from .summary import MapSummary

# The sky's light moves at the spacing of a grid of this many rows: 128 gives 1.4 degrees
# (20,860 sample directions); finer detail (a skyline, leaves) stays in the keys, at the maps'
# own resolution, and cross-fades.
SAMPLE_ROWS = 128
# Frequency bands of the motion (section 3.4): 2 blends the smooth sky (a grid of LOW_ROWS
# rows) and moves the light above it (clouds, the glow round the sun); 1 moves everything.
SKY_BANDS = 2
LOW_ROWS = 8
# Rows of the motion layer written per frame (twice the motion spacing's).
MOTION_ROWS = 256
# The sky's kernels are cut at 3 sigma (1 % of their peak) and fitted in at most this many
# iterations: the residual the fit leaves stays in the keys, exactly, and the motion is what
# a two-map shot waits for (measured on sunrise -> sunset: 4 sigma and 3000 iterations fitted
# to the same ~10 % in 15.7 s, these in about 7 s).
SKY_CUTOFF = 3.0
SKY_FIT_ITERATIONS = 150


def downsample(image, rows):
    """The map on a (rows, 2 rows) grid: the area-weighted mean radiance of each block, or
    (sizes that do not divide) a bilinear resize scaled to keep the energy per channel."""
    img = np.asarray(image, np.float64)
    h, w = img.shape[:2]
    if h <= rows:
        return img
    if h % rows or w % (2 * rows):
        small = resize(img, rows, 2 * rows)
        have = map_energy(small)
        return small * np.where(have > 0, map_energy(img) / np.maximum(have, 1e-300), 0.0)
    fy, fx = h // rows, w // (2 * rows)
    omega = pixel_solid_angles(h, w)[..., None]          # (h, 1, 1)
    weighted = (img * omega).reshape(rows, fy, 2 * rows, fx, 3).sum(axis=(1, 3))
    area = np.broadcast_to(omega, (h, w, 1)).reshape(rows, fy, 2 * rows, fx, 1).sum(axis=(1, 3))
    return weighted / area


def _bilinear(image, ry, rx):
    """image at fractional pixel coordinates (rows ry clamp, columns rx wrap around)."""
    h, w = image.shape[:2]
    ry = np.clip(ry, 0, h - 1)
    y0 = np.minimum(np.floor(ry).astype(int), h - 1)
    y1 = np.minimum(y0 + 1, h - 1)
    x0 = np.floor(rx).astype(int)
    fy, fx = ry - y0, rx - x0
    x0m, x1m = x0 % w, (x0 + 1) % w
    if image.ndim == 3:
        fy, fx = fy[..., None], fx[..., None]
    top = image[y0, x0m] * (1 - fx) + image[y0, x1m] * fx
    bottom = image[y1, x0m] * (1 - fx) + image[y1, x1m] * fx
    return top * (1 - fy) + bottom * fy


def resize(image, height, width):
    """Bilinear resize of an equirectangular map (columns wrap around, rows clamp)."""
    h, w = image.shape[:2]
    if (h, w) == (height, width):
        return image
    ry = (np.arange(height) + 0.5) * h / height - 0.5
    rx = (np.arange(width) + 0.5) * w / width - 0.5
    return _bilinear(image, ry[:, None], rx[None, :])


def sample(image, directions):
    """Bilinear lookup of an equirectangular map (top row first) in unit directions."""
    h, w = image.shape[:2]
    u, v = direction_to_uv(directions)
    return _bilinear(image, (1.0 - v) * h - 0.5, u * w - 0.5)


@dataclass
class _Key:
    """A residual sky as the motion needs it: its radiance on some grid (top row first), its
    energy per channel, the least radiance of each cell of that grid, and the size of the
    pixel grid it is measured on."""
    radiance: np.ndarray
    energy: np.ndarray
    minimum: np.ndarray
    size: tuple


def _key(image, name):
    """A key from a MapSummary (its residual cells: a production map is never copied) or
    from a residual sky as an (H, W, 3) array."""
    if isinstance(image, MapSummary):
        grid = image.residual_grid()
        minimum = image.residual_minimum if image.residual_minimum is not None else np.zeros(grid.energy.shape)
        return _Key(grid.energy / grid.solid[..., None], grid.total(), np.maximum(minimum, 0.0),
                    (image.height, image.width))
    img, _ = validate(image, name)
    return _Key(img, map_energy(img), img, img.shape[:2])


def _block_minimum(minimum, rows):
    """The least value of each channel over the cells each texel of a (rows, 2 rows) grid
    overlaps, then over its 3 x 3 neighbourhood (columns wrap): a bound on the radiance
    anywhere a bilinear lookup of that texel reaches."""
    R, C = minimum.shape[:2]
    out = np.empty((rows, 2 * rows, 3))
    r_lo = np.floor(np.arange(rows) * R / rows).astype(int)
    r_hi = np.maximum(np.ceil((np.arange(rows) + 1) * R / rows).astype(int), r_lo + 1)
    c_lo = np.floor(np.arange(2 * rows) * C / (2 * rows)).astype(int)
    c_hi = np.maximum(np.ceil((np.arange(2 * rows) + 1) * C / (2 * rows)).astype(int), c_lo + 1)
    by_rows = np.stack([minimum[a:b].min(axis=0) for a, b in zip(r_lo, r_hi)])          # (rows, C, 3)
    out[:] = np.stack([by_rows[:, a:b].min(axis=1) for a, b in zip(c_lo, c_hi)], axis=1)
    return ndimage.minimum_filter(out, size=(3, 3, 1), mode=("nearest", "wrap", "nearest"))


def _quadrature(rows, height, width):
    """Per texel of a (rows, 2 rows) layer, the solid angle its value covers once bilinearly
    resized to (height, width) and summed over those pixels (resize's own weights)."""
    band = pixel_solid_angles(height, width)[:, 0] * width / (2 * np.pi)   # each fine row's band
    ry = np.clip((np.arange(height) + 0.5) * rows / height - 0.5, 0, rows - 1)
    y0 = np.minimum(np.floor(ry).astype(int), rows - 1)
    y1 = np.minimum(y0 + 1, rows - 1)
    row_w = np.bincount(y0, weights=band * (1 - (ry - y0)), minlength=rows) + \
        np.bincount(y1, weights=band * (ry - y0), minlength=rows)
    cols = 2 * rows
    rx = (np.arange(width) + 0.5) * cols / width - 0.5
    x0 = np.floor(rx).astype(int)
    fx = rx - x0
    col_w = np.bincount(x0 % cols, weights=1 - fx, minlength=cols) + np.bincount((x0 + 1) % cols, weights=fx,
                                                                                 minlength=cols)
    return row_w[:, None] * col_w[None, :] * (2 * np.pi / width)


class SkyMotion:
    """The motion layer between two residual skies (see the module's docstring).

    Parameters
    ----------
    image_a, image_b : MapSummary or array_like, shape (H, W, 3)
        The keys' residual skies: summaries (their residual cells) or residual images.
    rows : int
        The motion's spacing, as rows of an equirectangular grid (128: 1.4 degrees).
    bands : int
        Frequency bands of the motion (the lowest is blended).
    motion_rows : int
        Rows of the layer :meth:`layer` returns (at most the keys' own).
    neighbor : int
        RBF width (the N-th nearest sample direction).
    progress, cancel, max_seconds
        As for :func:`transport.solve`.
    """

    def __init__(self, image_a, image_b, *, rows=SAMPLE_ROWS, bands=SKY_BANDS, motion_rows=MOTION_ROWS, neighbor=3,
                 name=("map a", "map b"), progress=None, cancel=None, max_seconds=None):
        budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
        rows = checks.integer(rows, "rows", EnvmapError, low=4, high=1024)
        bands = checks.integer(bands, "bands", EnvmapError, low=1, high=2)
        motion_rows = checks.integer(motion_rows, "motion_rows", EnvmapError, low=2, high=4096)
        self.keys = (_key(image_a, name[0]), _key(image_b, name[1]))
        self.energy = tuple(k.energy for k in self.keys)
        self.size = max(k.size for k in self.keys)   # the pixel grid the energies are held on
        self.rows = rows = min(rows, *(k.radiance.shape[0] for k in self.keys))
        self.motion_rows = min(motion_rows, max(k.size[0] for k in self.keys))
        small = [downsample(k.radiance, rows) for k in self.keys]
        small = [s if s.shape[0] == rows else resize(s, rows, 2 * rows) for s in small]
        # Samples spread evenly over the sphere at the grid's equatorial spacing: on the
        # equirectangular grid itself the kernels would shrink towards the poles (their
        # widths come from neighbour distances) and leave stripes between the rows.
        dirs = fibonacci_sphere(max(64, int(4 * rows * rows / np.pi)))
        budget.report("sky", 0.0, "fit and transport")
        fa, fb = (np.maximum(sample(s, dirs), 0.0) for s in small)
        self.moving = None
        if (fa @ LUMA).any() and (fb @ LUMA).any():   # else a black sky: it fades
            if bands == 2:
                # The smooth sky (LOW_ROWS rows, ~22 degrees, upsampled) is the blended band:
                # it contributes nothing to the motion, so only the rest is fitted. Of that,
                # the light above the smooth sky moves (clouds, the glow round the sun); what
                # is darker than it (trees, a skyline) stays and cross-fades: moved, it would
                # fly through the sky as dark blobs.
                fa, fb = (np.maximum(f - sample(resize(downsample(s, LOW_ROWS), rows, 2 * rows), dirs), 0.0)
                          for f, s in ((fa, small[0]), (fb, small[1])))
            self.moving = DisplacementInterpolation(dirs, fa, dirs, fb, manifold="sphere", neighbor=neighbor,
                                                    cutoff=SKY_CUTOFF, fit_iterations=SKY_FIT_ITERATIONS,
                                                    channel_weights=LUMA, **budget.forward("sky interpolation"))
        mr = self.motion_rows
        self._query = pixel_directions(mr, 2 * mr).reshape(-1, 3)
        self._ends = [self._moved(float(k)) for k in (0, 1)]
        self._floor = [_block_minimum(k.minimum, mr) for k in self.keys]
        self._weights = _quadrature(mr, *self.size)
        self.held_back = {}  # s -> per channel energy the bound moved, as a fraction of the frame's
        budget.report("sky", 1.0, "fitted")

    def _moved(self, s):
        mr = self.motion_rows
        if self.moving is None:
            return np.zeros((mr, 2 * mr, 3))
        return self.moving.evaluate(s, self._query).reshape(mr, 2 * mr, 3)

    def layer(self, s):
        """M(s) on the (motion_rows, 2 motion_rows) grid, float32: zero at s = 0 and 1."""
        s = checks.number(s, "s", EnvmapError, low=0.0, high=1.0)
        if s in (0.0, 1.0):
            return np.zeros((self.motion_rows, 2 * self.motion_rows, 3), np.float32)
        m = self._moved(s) - (1 - s) * self._ends[0] - s * self._ends[1]
        floor = -((1 - s) * self._floor[0] + s * self._floor[1])
        safe = np.maximum(m, floor)
        w = self._weights[..., None]
        held = ((safe - m) * w).sum(axis=(0, 1))
        # Back to an integral of exactly zero per channel: the negative part stays, the
        # positive part (the light arriving) is scaled by what the bound held back and by
        # the few-per-mille quadrature of the fit's Eq. 5 on this grid.
        neg = (np.minimum(safe, 0.0) * w).sum(axis=(0, 1))
        pos = (np.maximum(safe, 0.0) * w).sum(axis=(0, 1))
        scale = np.where(pos > 0, -neg / np.maximum(pos, 1e-300), 0.0)
        out = np.where(safe > 0, safe * scale, safe)
        want = (1 - s) * self.energy[0] + s * self.energy[1]
        self.held_back[s] = held / np.maximum(want, 1e-300)
        return out.astype(np.float32)

    def at(self, s, height, width):
        """The whole sky at s as the world shows it, (height, width, 3) float32, top row first:
        the keys cross-faded at that size plus the motion layer, resized bilinearly."""
        s = checks.number(s, "s", EnvmapError, low=0.0, high=1.0)
        height = checks.integer(height, "height", EnvmapError, low=1, high=1 << 15)
        width = checks.integer(width, "width", EnvmapError, low=1, high=1 << 16)
        a, b = (resize(k.radiance, height, width) for k in self.keys)
        out = (1 - s) * a + s * b if 0 < s < 1 else (a if s == 0 else b)
        if 0 < s < 1:
            out = np.maximum(out + resize(self.layer(s).astype(np.float64), height, width), 0.0)
        return out.astype(np.float32)


def motion_frames(images, frames, *, names=None, progress=None, cancel=None, max_seconds=None, **motion):
    """The motion layers of a sequence of residual skies keyed at ``frames`` (strictly
    increasing whole numbers, one per sky): yields (frame, layer) for every frame from the
    first key to the last, one SkyMotion per segment (keys: zero layers, so the segments meet
    without a jump). ``images`` and ``motion`` as :class:`SkyMotion` takes them."""
    budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
    images = list(images)
    frames = [checks.integer(f, f"frames[{k}]", EnvmapError) for k, f in enumerate(frames)]
    names = names or [f"map {k + 1}" for k in range(len(images))]
    if len(images) != len(frames) or len(images) < 2:
        raise EnvmapError(f"give at least two maps, each with a frame ({len(images)} maps, {len(frames)} frames)")
    for k in range(len(frames) - 1):
        if frames[k + 1] <= frames[k]:
            raise EnvmapError(f"key frames must increase strictly: {names[k]} at {frames[k]}, "
                              f"{names[k + 1]} at {frames[k + 1]}")
    total = frames[-1] - frames[0] + 1
    for k in range(len(images) - 1):
        sky = SkyMotion(images[k], images[k + 1], name=(names[k], names[k + 1]), **motion,
                        **budget.forward("sky motion"))
        first = frames[k] if k == 0 else frames[k] + 1
        for frame in range(first, frames[k + 1] + 1):
            budget.check("sky motion")
            s = (frame - frames[k]) / (frames[k + 1] - frames[k])
            budget.report("sky frames", (frame - frames[0] + 1) / total, f"frame {frame}")
            yield frame, sky.layer(s)


def save_exr(path, image):
    """Write an (H, W, 3) map (or (H, W, 4) with alpha), top row first, as a float EXR (the
    OpenEXR package)."""
    try:
        import OpenEXR
    except ImportError as exc:
        raise EnvmapError(f"{path}: writing EXR needs the OpenEXR package (pip install OpenEXR)") from exc
    img = checks.array(image, "image", EnvmapError, ndims=(3,), dtype=np.float32, finite=False)
    if img.shape[2] < 3 or img.shape[0] == 0 or img.shape[1] == 0:
        raise EnvmapError(f"{path}: expected an (H, W, 3) image, got shape {img.shape}")
    folder = os.path.dirname(os.path.abspath(os.fspath(path)))
    if not os.path.isdir(folder):
        raise EnvmapError(f"{path}: cannot write the image: the folder {folder} does not exist")
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    channels = {c: np.ascontiguousarray(img[..., k]) for k, c in enumerate("RGBA"[:min(img.shape[2], 4)])}
    try:
        with OpenEXR.File(header, channels) as f:
            f.write(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        raise EnvmapError(f"{path}: cannot write the image ({exc})") from exc
