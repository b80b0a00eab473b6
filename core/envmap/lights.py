"""Directional lights carrying all of a map's energy (median cut with exact energies),
the concentrated part of a map, and irradiance metrics.

A light's ``rgb_power`` is the map's radiance integrated over the light's region, i.e. the
irradiance (W/m^2) it gives a surface facing it: directly a Blender sun lamp's strength.
"""
import heapq
import warnings
from dataclasses import dataclass

import numpy as np

from .. import checks, defaults
from ..errors import EnvmapError, InputWarning
from ..progress import Budget
from .geometry import LUMA, pixel_directions, pixel_solid_angles, validate
from .summary import CellGrid, MapSummary, summarize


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



def _median_cut(weight, count, cos_row, budget):
    """Split a grid of cells into `count` regions of balanced weight. Regions are rectangles
    of cells (azimuth wraps are not needed: splits never cross the seam). The heaviest
    region is split next, across its longer side (measured on the sphere), at its weight
    median."""
    h, w = weight.shape
    sat = np.zeros((h + 1, w + 1))
    sat[1:, 1:] = weight.cumsum(0).cumsum(1)

    def total(r0, r1, c0, c1):
        return sat[r1, c1] - sat[r0, c1] - sat[r1, c0] + sat[r0, c0]

    heap = [(-total(0, h, 0, w), 0, (0, h, 0, w))]
    done = []
    serial = 1
    while heap and len(heap) + len(done) < count:
        if serial % 4096 == 0:
            budget.check("light extraction")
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


def _regions_to_lights(grid, regions, channel):
    """Exact energies, energy-weighted centroids and spreads per region, from the cells'
    sums (each the exact sum of its pixels)."""
    R, C = grid.shape
    label = np.empty((R, C), np.intp)
    for k, (a0, a1, b0, b1) in enumerate(regions):
        label[a0:a1, b0:b1] = k
    flat = label.ravel()
    n = len(regions)

    def box(a):
        a = a.reshape(R * C, -1)
        return np.stack([np.bincount(flat, weights=a[:, c], minlength=n) for c in range(a.shape[1])], axis=1)

    if channel < 0:
        rgb = box(grid.energy)
        weight = grid.energy @ LUMA
        moment = np.einsum("rcky,k->rcy", grid.moment, LUMA)
    else:
        rgb = np.zeros((n, 3))
        rgb[:, channel] = box(grid.energy[..., channel])[:, 0]
        weight = grid.energy[..., channel]
        moment = grid.moment[:, :, channel, :]
    reg = np.array(regions)
    d = box(moment)
    total = box(weight)[:, 0]
    solid = box(grid.solid)[:, 0]
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    # A region with no weight keeps its geometric centre.
    centre = grid.centre_directions(reg[:, 0], reg[:, 1], reg[:, 2], reg[:, 3])
    unit = np.where(norm > 1e-300, d / np.maximum(norm, 1e-300), centre)
    # Angular size: a disc as spread as the light's energy is. A uniform disc of radius R has
    # a mean squared angle R^2 / 2 about its centre, so R = sqrt(2) x the energy's RMS angle
    # (1 - cos theta ~ theta^2 / 2); the spread sum w (1 - d_p . d) is total - D . d. A sky
    # region lit evenly gets about its own size (soft shadows); a sun inside a big,
    # otherwise dark region gets the sun's size. At least one pixel across; a region with no
    # energy keeps the disc of its solid angle.
    spread = np.maximum(total - np.sum(d * unit, axis=1), 0.0)
    rms = np.sqrt(2.0 * spread / np.maximum(total, 1e-300))
    region_disc = np.arccos(np.clip(1.0 - solid / (2.0 * np.pi), -1.0, 1.0))
    pixel = grid.pixel_radius()
    radius = np.where(total > 0, np.minimum(np.maximum(np.sqrt(2.0) * rms, pixel), region_disc), region_disc)
    return Lights(unit, rgb, 2.0 * radius, np.full(n, channel))


def grid_lights(grid, count, mode, budget):
    """The lights of a cell grid (see summary.CellGrid): median cut on its cells."""
    mid_rows = 0.5 * (grid.row_edges[:-1] + grid.row_edges[1:])
    cos_row = np.cos((0.5 - mid_rows / grid.height) * np.pi)
    if mode == "luminance":
        weight = grid.energy @ LUMA
        return _regions_to_lights(grid, _median_cut(weight, count, cos_row, budget), -1)
    parts = []
    for c in range(3):
        budget.check("light extraction")
        weight = grid.energy[..., c]
        if not (weight > 0).any():
            continue
        parts.append(_regions_to_lights(grid, _median_cut(weight, count, cos_row, budget), c))
        budget.report("lights", (c + 1) / 3, f"channel {'RGB'[c]}")
    return Lights(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("directions", "rgb_power", "angle",
                                                                             "channel")))


def extract_lights(image, count=defaults.LIGHT_COUNT, mode="luminance", *, name="environment map", progress=None,
                   cancel=None, max_seconds=None):
    """Split a map into directional lights carrying all of its energy (median cut with
    exact per-region energies).

    Parameters
    ----------
    image : array_like, shape (H, W, 3), MapSummary or CellGrid
        An equirectangular map, 2:1, top row first (as :func:`load` returns it), or its
        :func:`summarize` (a production map is read once for everything it gives), or one
        of a summary's grids (``concentrated_grid``: the lights of the sun alone). NaN,
        infinite and negative pixels count as 0, with an :class:`InputWarning`.
    count : int
        Lights (per channel in 'per_channel' mode), 1 to 100000.
    mode : {'luminance', 'per_channel'}
        'luminance': ``count`` lights balanced by luminance, each with its region's colour.
        'per_channel' (the paper): R, G and B split separately into pure-colour lights.
    name : str
        What error messages call the map (its file name).
    progress, cancel, max_seconds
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
    mode = checks.choice(mode, "mode", EnvmapError, ("luminance", "per_channel"))
    count = checks.integer(count, "count", EnvmapError, low=1, high=100000)
    budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
    if isinstance(image, CellGrid):
        grid = image
    else:
        if isinstance(image, MapSummary):
            summary = image  # its caller has its warnings
        else:
            summary = summarize(image, name, concentrated=False, **budget.forward())
            for note in summary.warnings:
                warnings.warn(InputWarning(note), stacklevel=2)
        grid = summary.grid
    if not (grid.energy > 0).any():
        raise EnvmapError(f"{name}: the map is black (no energy to split into lights)")
    budget.report("lights", 0.0, f"splitting {grid.width}x{grid.height} map into {count} lights ({mode})")
    lights = grid_lights(grid, count, mode, budget)
    budget.report("lights", 1.0, f"{lights.count} lights")
    return lights


def split_concentrated(image, solid_angle=defaults.CONCENTRATED_SOLID_ANGLE, *, name="environment map"):
    """Hybrid lighting: split a map into its concentrated part (the sun and other bright
    sources, to become moving lamps) and a residual that stays in the world.

    The threshold tau is the luminance above which the brightest pixels cover ``solid_angle``
    steradians (default 0.02 sr, a cap of ~4.5 degrees radius; a flat-topped source that
    overfills it by up to 4x is taken whole); each pixel brighter than tau
    keeps tau in the residual and gives the excess to the concentrated part, colour kept.
    concentrated + residual == image exactly, so no energy is lost or counted twice.
    Returns (concentrated, residual, tau) as full-size float64 arrays (:func:`summarize`
    gives the same split without them)."""
    summary = summarize(image, name, solid_angle=solid_angle)
    img, _ = validate(image, name)
    conc = summary.concentrated
    concentrated = np.zeros_like(img)
    concentrated[conc.rows, conc.cols] = conc.rgb
    return concentrated, img - concentrated, conc.tau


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
