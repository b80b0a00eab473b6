"""Whole skies between maps: displacement interpolation (the paper's section 3 on the
sphere) of each map's residual (the map without its concentrated light, which travels as
sun discs), rendered as in-between maps. One transport plan (on luminance) carries the three
colour channels, so each channel's energy is (1 - t) E_a + t E_b (the paper's Eq. 5) and
colours move with the light; clouds and bright windows move.

    sky = SkyInterpolation(residual_a, residual_b)       # fit and transport once
    img = sky.at(0.5, 512, 1024)                           # (H, W, 3) float32, top row first
"""
import os

import numpy as np

from .. import checks
from ..errors import EnvmapError
from ..interpolate import DisplacementInterpolation
from ..progress import Budget
from .geometry import LUMA, direction_to_uv, map_energy, pixel_directions, pixel_solid_angles, validate
from .lights import fibonacci_sphere
from .summary import MapSummary

# The sky moves at the spacing of a grid of this many rows (~3 degrees for 64): its light
# (clouds, windows, the glow around the sun) is that coarse; finer detail cross-fades.
SAMPLE_ROWS = 64
# The in-between maps are evaluated at no more than this many rows, then resized.
EVALUATION_ROWS = 128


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


def _sky_key(image, name):
    """A residual sky as an array: an image as it is, or a MapSummary's residual cells (its
    map less the concentrated light) as mean radiance on the cell grid."""
    if isinstance(image, MapSummary):
        grid = image.residual_grid()
        return grid.energy / grid.solid[..., None]
    return validate(image, name)[0]


class SkyInterpolation:
    """Displacement interpolation between two skies, per colour channel, on the sphere.

    The sky's light moves at the scale of its representation (``rows``: 64 gives ~3 degrees,
    clouds and bright windows); what is finer than that (the skyline, leaves) cross-fades, so
    the keys come back exactly and nothing jumps at them:

        sky(t) = DI(t) + (1 - t) (key_a - DI(0)) + t (key_b - DI(1))

    ``image_a``, ``image_b``: residual skies as (H, W, 3) arrays, or MapSummary objects (the
    residual of each map is then read off its cells: a production map is never copied).
    """

    def __init__(self, image_a, image_b, *, rows=SAMPLE_ROWS, neighbor=3, name=("map a", "map b"),
                 progress=None, cancel=None, max_seconds=None):
        budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
        rows = checks.integer(rows, "rows", EnvmapError, low=4, high=1024)
        a = _sky_key(image_a, name[0])
        b = _sky_key(image_b, name[1])
        self.energy = (map_energy(a), map_energy(b))
        self.keys = (a, b)
        rows = min(rows, a.shape[0], b.shape[0])
        small = [downsample(m, rows) for m in (a, b)]
        small = [s if s.shape[0] == rows else resize(s, rows, 2 * rows) for s in small]
        # Samples spread evenly over the sphere at the grid's equatorial spacing: on the
        # equirectangular grid itself the kernels would shrink towards the poles (their
        # widths come from neighbour distances) and leave stripes between the rows.
        dirs = fibonacci_sphere(max(64, int(4 * rows * rows / np.pi)))
        budget.report("sky", 0.0, "fit and transport")
        # One plan for the three channels, solved on luminance: colours ride with the light
        # (a plan per channel would part them into fringes), and each channel's energy is
        # still linear in t.
        fa, fb = (np.maximum(sample(s, dirs), 0.0) for s in small)
        self.moving = None
        if (fa @ LUMA).any() and (fb @ LUMA).any():   # else a black sky: it fades
            self.moving = DisplacementInterpolation(dirs, fa, dirs, fb, manifold="sphere", neighbor=neighbor,
                                                    channel_weights=LUMA, **budget.forward("sky interpolation"))
        self._details = {}
        budget.report("sky", 1.0, "fitted")

    def _moved(self, t, rows):
        """The displaced part at t on a (rows, 2 rows) grid (zero for a black sky)."""
        if self.moving is None:
            return np.zeros((rows, 2 * rows, 3))
        return self.moving.evaluate(t, pixel_directions(rows, 2 * rows).reshape(-1, 3)).reshape(rows, 2 * rows, 3)

    def _detail(self, height, width, rows):
        """What the displaced part misses of each key, at the output size (cached)."""
        if (height, width) not in self._details:
            self._details[(height, width)] = [resize(key, height, width) - resize(self._moved(float(k), rows), height, width)
                                              for k, key in enumerate(self.keys)]
        return self._details[(height, width)]

    def at(self, t, height, width):
        """The sky at t in [0, 1] as an (height, width, 3) float32 map, top row first. The keys
        themselves at t = 0 and 1; in between, each channel's energy is exactly the linear
        blend of the keys' (the Gaussians' few-per-mille overlap outside the sphere's grid and
        the clipping of negative values scaled out)."""
        t = checks.number(t, "t", EnvmapError, low=0.0, high=1.0)
        height = checks.integer(height, "height", EnvmapError, low=1, high=1 << 15)
        width = checks.integer(width, "width", EnvmapError, low=1, high=1 << 16)
        if t in (0.0, 1.0):
            return resize(self.keys[int(t)], height, width).astype(np.float32)
        rows = min(height, EVALUATION_ROWS)
        detail = self._detail(height, width, rows)
        out = resize(self._moved(t, rows), height, width) + (1 - t) * detail[0] + t * detail[1]
        out = np.maximum(out, 0.0)
        want = (1 - t) * self.energy[0] + t * self.energy[1]
        have = map_energy(out)
        out *= np.where(have > 0, want / np.maximum(have, 1e-300), 0.0)
        return out.astype(np.float32)


def sky_frames(images, frames, height, width, *, names=None, progress=None, cancel=None, max_seconds=None):
    """The in-between skies of a sequence of maps keyed at ``frames`` (strictly increasing
    whole numbers, one per map): yields (frame, map) for every frame from the first key to
    the last, one SkyInterpolation per segment. ``images``: residual skies or MapSummary
    objects (as :class:`SkyInterpolation` takes them)."""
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
    checks.integer(height, "height", EnvmapError, low=1, high=1 << 15)
    checks.integer(width, "width", EnvmapError, low=1, high=1 << 16)
    total = frames[-1] - frames[0] + 1
    for k in range(len(images) - 1):
        sky = SkyInterpolation(images[k], images[k + 1], name=(names[k], names[k + 1]),
                               **budget.forward("sky frames"))
        first = frames[k] if k == 0 else frames[k] + 1
        for frame in range(first, frames[k + 1] + 1):
            budget.check("sky frames")
            t = (frame - frames[k]) / (frames[k + 1] - frames[k])
            budget.report("sky frames", (frame - frames[0] + 1) / total, f"frame {frame}")
            yield frame, sky.at(t, height, width)


def save_exr(path, image):
    """Write an (H, W, 3) map, top row first, as a float EXR (the OpenEXR package)."""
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
    channels = {c: np.ascontiguousarray(img[..., k]) for k, c in enumerate("RGB")}
    try:
        with OpenEXR.File(header, channels) as f:
            f.write(str(path))
    except (OSError, RuntimeError, ValueError) as exc:
        raise EnvmapError(f"{path}: cannot write the image ({exc})") from exc
