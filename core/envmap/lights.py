"""Directional lights carrying all of a map's energy (median cut with exact energies),
the concentrated part of a map, and irradiance metrics.

A light's ``rgb_power`` is the map's radiance integrated over the light's region, i.e. the
irradiance (W/m^2) it gives a surface facing it: directly a Blender sun lamp's strength.
"""
import heapq
from dataclasses import dataclass

import numpy as np

from .. import defaults
from ..progress import check_cancel, report
from .geometry import LUMA, pixel_directions, pixel_solid_angles, validate
from ..errors import EnvmapError


@dataclass
class Lights:
    directions: np.ndarray   # (k, 3) unit vectors towards the light, Blender world frame
    rgb_power: np.ndarray    # (k, 3) irradiance of each light, W/m^2 per channel
    angle: np.ndarray        # (k,) angular diameter in radians (sun lamp 'angle')
    channel: np.ndarray      # (k,) -1 for full-colour lights, 0/1/2 for pure R/G/B lights

    @property
    def count(self):
        return self.directions.shape[0]

    def total_power(self):
        return self.rgb_power.sum(axis=0)



def _median_cut(weight, count, dirs):
    """Split the map into `count` regions of balanced weight. Regions are pixel rectangles
    (azimuth wraps are not needed: splits never cross the seam). The heaviest region is
    split next, across its longer side (measured on the sphere), at its weight median."""
    h, w = weight.shape
    sat = np.zeros((h + 1, w + 1))
    sat[1:, 1:] = weight.cumsum(0).cumsum(1)
    cos_row = np.cos((0.5 - (np.arange(h) + 0.5) / h) * np.pi)

    def total(r0, r1, c0, c1):
        return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0]

    heap = [(-total(0, h, 0, w), 0, (0, h, 0, w))]
    done = []
    serial = 1
    while heap and len(heap) + len(done) < count:
        neg, _, (r0, r1, c0, c1) = heapq.heappop(heap)
        if (r1 - r0) * (c1 - c0) <= 1 or -neg <= 0:
            done.append((r0, r1, c0, c1))
            continue
        mid_cos = cos_row[(r0 + r1) // 2]
        width_on_sphere = (c1 - c0) * 2 * mid_cos
        if (width_on_sphere >= (r1 - r0) and c1 - c0 > 1) or r1 - r0 == 1:
            cum = sat[r1, c0 + 1:c1 + 1] - sat[r0, c0 + 1:c1 + 1] - (sat[r1, c0] - sat[r0, c0])
            cut = c0 + 1 + int(np.searchsorted(cum, 0.5 * cum[-1]))
            cut = min(max(cut, c0 + 1), c1 - 1)
            parts = [(r0, r1, c0, cut), (r0, r1, cut, c1)]
        else:
            cum = sat[r0 + 1:r1 + 1, c1] - sat[r0 + 1:r1 + 1, c0] - (sat[r0, c1] - sat[r0, c0])
            cut = r0 + 1 + int(np.searchsorted(cum, 0.5 * cum[-1]))
            cut = min(max(cut, r0 + 1), r1 - 1)
            parts = [(r0, cut, c0, c1), (cut, r1, c0, c1)]
        for rect in parts:
            heapq.heappush(heap, (-total(*rect), serial, rect))
            serial += 1
    return done + [rect for _, _, rect in heap]


def _regions_to_lights(regions, energy_rgb, weight, dirs, omega, channel):
    """Exact energies per region (summed-area tables) and energy-weighted centroids."""
    h, w = weight.shape

    # Exact per-region sums through a label image (summed-area differences would lose
    # digits next to a 30,000x brighter sun).
    label = np.empty((h, w), np.intp)
    for k, (a0, a1, b0, b1) in enumerate(regions):
        label[a0:a1, b0:b1] = k
    flat = label.ravel()
    n = len(regions)

    def box(a):
        a = a.reshape(h * w, -1)
        return np.stack([np.bincount(flat, weights=a[:, c], minlength=n) for c in range(a.shape[1])], axis=1)

    R = np.array(regions)
    r0, r1, c0, c1 = R[:, 0], R[:, 1], R[:, 2], R[:, 3]
    rgb = box(energy_rgb)
    d = box(weight[..., None] * dirs)
    solid = box(np.broadcast_to(omega, (h, w)).astype(float))[:, 0]
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    # A region with no weight keeps its geometric centre.
    centre = dirs[(r0 + r1 - 1) // 2, (c0 + c1 - 1) // 2]
    d = np.where(norm > 1e-300, d / np.maximum(norm, 1e-300), centre)
    # Angular size: a disc as spread as the light's energy is. A uniform disc of radius R has
    # a mean squared angle R^2 / 2 about its centre, so R = sqrt(2) x the energy's RMS angle
    # (1 - cos theta ~ theta^2 / 2). A sky region lit evenly gets about its own size (soft
    # shadows); a sun inside a big, otherwise dark region gets the sun's size. At least one
    # pixel across; a region with no energy keeps the disc of its solid angle.
    spread = box((weight * (1.0 - np.sum(dirs * d[label], axis=-1)))[..., None])[:, 0]
    total = box(weight[..., None])[:, 0]
    rms = np.sqrt(2.0 * np.maximum(spread, 0.0) / np.maximum(total, 1e-300))
    region_disc = np.arccos(np.clip(1.0 - solid / (2.0 * np.pi), -1.0, 1.0))
    pixel = np.sqrt(omega.max() / np.pi)
    radius = np.where(total > 0, np.minimum(np.maximum(np.sqrt(2.0) * rms, pixel), region_disc), region_disc)
    return Lights(d, rgb, 2.0 * radius, np.full(len(regions), channel))


def extract_lights(image, count=defaults.LIGHT_COUNT, mode="luminance", *, name="environment map", progress=None, cancel=None):
    """Split a map into directional lights carrying all of its energy (median cut with
    exact per-region energies).

    Parameters
    ----------
    image : array_like, shape (H, W, 3)
        An equirectangular map, 2:1, top row first (as :func:`load` returns it). NaN,
        infinite and negative pixels are set to 0.
    count : int
        Lights (per channel in 'per_channel' mode), 1 to 100000.
    mode : {'luminance', 'per_channel'}
        'luminance': ``count`` lights balanced by luminance, each with its region's colour.
        'per_channel' (the paper): R, G and B split separately into pure-colour lights.
    name : str
        What error messages call the map (its file name).
    progress, cancel
        As for :func:`transport.solve`.

    Returns
    -------
    Lights
        ``directions`` (k, 3) unit vectors towards each light, ``rgb_power`` (k, 3) its
        irradiance in W/m^2 per channel (the sum is the map's energy exactly), ``angle``
        (k,) the angular diameter of its region, ``channel`` (k,) -1 or 0/1/2.

    Raises
    ------
    EnvmapError
        A map that is not 2:1 RGB, is black, or a bad count or mode.
    """
    if mode not in ("luminance", "per_channel"):
        raise EnvmapError(f"mode must be 'luminance' or 'per_channel', got {mode!r}")
    if not (isinstance(count, (int, np.integer)) and 1 <= count <= 100000):
        raise EnvmapError(f"count must be an integer from 1 to 100000, got {count!r}")
    img, _ = validate(image, name)
    h, w = img.shape[:2]
    dirs = pixel_directions(h, w)
    omega = pixel_solid_angles(h, w)
    energy = img * omega[..., None]
    report(progress, "lights", 0.0, f"splitting {w}x{h} map into {count} lights ({mode})")
    if mode == "luminance":
        weight = energy @ LUMA
        lights = _regions_to_lights(_median_cut(weight, count, dirs), energy, weight, dirs, omega, -1)
    else:
        parts = []
        for c in range(3):
            check_cancel(cancel, "light extraction")
            weight = energy[..., c]
            if not (weight > 0).any():
                continue
            only = np.zeros_like(energy)
            only[..., c] = weight
            parts.append(_regions_to_lights(_median_cut(weight, count, dirs), only, weight, dirs, omega, c))
            report(progress, "lights", (c + 1) / 3, f"channel {'RGB'[c]}")
        lights = Lights(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                          ("directions", "rgb_power", "angle", "channel")))
    report(progress, "lights", 1.0, f"{lights.count} lights")
    return lights


def split_concentrated(image, solid_angle=defaults.CONCENTRATED_SOLID_ANGLE, *, name="environment map"):
    """Hybrid lighting: split a map into its concentrated part (the sun and other bright
    sources, to become moving lamps) and a residual that stays in the world.

    The threshold tau is the luminance above which the brightest pixels cover ``solid_angle``
    steradians (default 0.02 sr, a cap of ~4.5 degrees radius; a flat-topped source that
    overfills it by up to 4x is taken whole); each pixel brighter than tau
    keeps tau in the residual and gives the excess to the concentrated part, colour kept.
    concentrated + residual == image exactly, so no energy is lost or counted twice.
    Returns (concentrated, residual, tau)."""
    if not (np.isfinite(solid_angle) and 0 < solid_angle < 4 * np.pi):
        raise EnvmapError(f"solid_angle must be in (0, 4 pi) steradians, got {solid_angle!r}")
    img, _ = validate(image, name)
    h, w = img.shape[:2]
    lum = img @ LUMA
    omega = np.broadcast_to(pixel_solid_angles(h, w), (h, w))
    order = np.argsort(lum, axis=None)[::-1]
    covered = np.cumsum(omega.ravel()[order])
    k = min(int(np.searchsorted(covered, solid_angle)), order.size - 1)
    flat = lum.ravel()[order]
    tau = float(flat[k])
    # A source of one flat brightness (a clipped or synthetic sun) that overfills the cap
    # would give nothing above tau: it goes whole with the cap, down to the next lower
    # luminance, unless the tie is the sky itself (4x the cap or more).
    tied = int(np.searchsorted(-flat, -tau, side="right"))
    if flat[0] == tau and covered[tied - 1] <= 4 * solid_angle:
        tau = float(flat[tied]) if tied < flat.size else 0.0
    scale = np.where(lum > tau, tau / np.where(lum > 0, lum, 1.0), 1.0)[..., None]
    residual = img * scale
    concentrated = img - residual
    return concentrated, residual, tau


def irradiance(directions, power, normals):
    """Diffuse irradiance E(n) = sum power * max(0, n . d), per channel: (normals, 3)."""
    cosines = np.maximum(normals @ np.asarray(directions).T, 0.0)
    return cosines @ np.asarray(power)


def map_irradiance(image, normals, downsample=2):
    img = np.asarray(image, np.float64)[..., :3]
    if downsample > 1:
        h, w = img.shape[0] // downsample, img.shape[1] // downsample
        img = img[:h * downsample, :w * downsample].reshape(h, downsample, w, downsample, 3).mean(axis=(1, 3))
    h, w = img.shape[:2]
    dirs = pixel_directions(h, w).reshape(-1, 3)
    power = (img * pixel_solid_angles(h, w)[..., None]).reshape(-1, 3)
    return irradiance(dirs, power, normals)


def fibonacci_sphere(n):
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1 + 5 ** 0.5) * k
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def irradiance_error(image, lights, normals=400):
    """RMS error of the lights' diffuse irradiance against the map's, relative to the RMS
    of the map's, over ``normals`` directions (luminance)."""
    nrm = fibonacci_sphere(normals) if np.isscalar(normals) else normals
    ref = map_irradiance(image, nrm) @ LUMA
    est = irradiance(lights.directions, lights.rgb_power, nrm) @ LUMA
    return float(np.sqrt(np.mean((est - ref) ** 2)) / np.sqrt(np.mean(ref ** 2)))



def merge_close(lights, within_deg=10.0, negligible=1e-3):
    """Lights within ``within_deg`` of a brighter one merge into it: one light per source
    (a sun and its aureole), with the summed power, the power-weighted direction and a disc
    as spread as all of them (the RMS angle about the new centre of the members' own spread
    and offsets). Lights of one colour channel merge only with their channel. A light with
    less than ``negligible`` of the total power joins the nearest source, wherever it is, so
    stray specks do not become sources of their own (the power stays exact)."""
    power = lights.rgb_power.sum(axis=1)
    order = np.argsort(-power, kind="stable")
    group = np.full(lights.count, -1)
    heads = []
    cos_within = np.cos(np.radians(within_deg))
    small = power < negligible * power.sum()
    for i in order:
        near = [(lights.directions[h] @ lights.directions[i], g) for g, h in enumerate(heads)
                if lights.channel[h] == lights.channel[i]]
        best = max(near) if near else None
        if best is not None and (best[0] >= cos_within or small[i]):
            group[i] = best[1]
        else:
            group[i] = len(heads)
            heads.append(i)
    count = len(heads)
    rgb = np.stack([np.bincount(group, weights=lights.rgb_power[:, c], minlength=count) for c in range(3)], 1)
    w = np.bincount(group, weights=power, minlength=count)
    d = np.stack([np.bincount(group, weights=power * lights.directions[:, c], minlength=count) for c in range(3)], 1)
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(norm > 1e-300, d / np.maximum(norm, 1e-300), lights.directions[heads])
    offset2 = 2.0 * (1.0 - np.clip(np.sum(lights.directions * d[group], axis=1), -1.0, 1.0))  # theta^2
    own2 = 0.5 * (0.5 * lights.angle) ** 2       # a disc of radius R: mean theta^2 = R^2 / 2
    rms2 = np.bincount(group, weights=power * (own2 + offset2), minlength=count) / np.maximum(w, 1e-300)
    angle = 2.0 * np.sqrt(2.0 * rms2)
    return Lights(d, rgb, angle, lights.channel[heads])


def dominant_direction(lights, within_deg=8.0):
    """The sun's direction: power-weighted mean of the lights near the brightest one (median
    cut splits a bright disc into several lights)."""
    power = lights.rgb_power @ LUMA
    top = lights.directions[np.argmax(power)]
    near = lights.directions @ top > np.cos(np.radians(within_deg))
    d = power[near] @ lights.directions[near]
    return d / np.linalg.norm(d)
