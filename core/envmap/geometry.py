"""Pixel geometry of equirectangular maps (Blender's Environment Texture, z up).

A direction d maps to u = 0.5 - atan2(d.y, d.x) / (2 pi), v = 0.5 + asin(d.z) / pi, v = 0 at
the bottom row. Arrays here are top row first (as stored in EXR/HDR files), so row r has
v = 1 - (r + .5)/H.
"""
import numpy as np

from ..errors import EnvmapError

LUMA = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709, Blender's default linear space


def pixel_directions(height, width):
    """Unit direction of every pixel centre, (H, W, 3), top row first."""
    v = 1.0 - (np.arange(height) + 0.5) / height
    u = (np.arange(width) + 0.5) / width
    elev = (v - 0.5) * np.pi
    azim = (0.5 - u) * 2.0 * np.pi
    ce = np.cos(elev)[:, None]
    return np.stack([ce * np.cos(azim)[None, :], ce * np.sin(azim)[None, :],
                     np.repeat(np.sin(elev)[:, None], width, axis=1)], axis=-1)


def direction_to_uv(d):
    d = np.asarray(d, float)
    u = 0.5 - np.arctan2(d[..., 1], d[..., 0]) / (2 * np.pi)
    v = 0.5 + np.arcsin(np.clip(d[..., 2], -1, 1)) / np.pi
    return np.mod(u, 1.0), v


def pixel_solid_angles(height, width):
    """Exact solid angle of each pixel row band (sum = 4 pi), shape (H, 1)."""
    edges = np.pi / 2 - np.arange(height + 1) * np.pi / height  # elevation of row edges, top first
    band = (np.sin(edges[:-1]) - np.sin(edges[1:])) * (2 * np.pi / width)
    return band[:, None]


def validate(image, name="environment map", clean=True):
    """Check shape (2:1 RGB) and values. Non-finite or negative pixels raise unless
    ``clean``: then they are set to 0 and counted in the returned warning list."""
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] < 3:
        raise EnvmapError(f"{name}: expected an (H, W, 3) RGB image, got shape {img.shape}")
    h, w = img.shape[:2]
    if w != 2 * h:
        raise EnvmapError(f"{name}: an equirectangular map is 2:1, this one is {w}x{h}")
    img = np.asarray(img[..., :3], np.float64)
    warnings = []
    bad = ~np.isfinite(img) | (img < 0)
    if bad.any():
        count = int(bad.any(axis=-1).sum())
        if not clean:
            raise EnvmapError(f"{name}: {count} pixels are NaN, infinite or negative")
        img = np.where(bad, 0.0, img)
        warnings.append(f"{name}: {count} NaN/infinite/negative pixels set to 0")
    if not (img > 0).any():
        raise EnvmapError(f"{name}: the map is black (no energy to split into lights)")
    return img, warnings



def capped(image, tau):
    """The residual sky of a map: each pixel's luminance capped at ``tau`` (its colour
    kept), i.e. image x min(1, tau / luminance). The world shader forms the same from the
    map itself, so no residual image is ever written."""
    img = np.asarray(image, np.float64)[..., :3]
    lum = img @ LUMA
    return img * np.where(lum > tau, tau / np.where(lum > 0, lum, 1.0), 1.0)[..., None]


def map_energy(image):
    """Integral of the map over the sphere per channel (sum of radiance x solid angle)."""
    img = np.asarray(image, np.float64)[..., :3]
    return (img * pixel_solid_angles(*img.shape[:2])[..., None]).sum(axis=(0, 1))

