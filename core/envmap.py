"""Environment maps -> directional lights -> displacement-interpolated sun motion.

Conventions (Blender's Environment Texture, equirectangular, z up): a direction d maps to
u = 0.5 - atan2(d.y, d.x) / (2 pi), v = 0.5 + asin(d.z) / pi, v = 0 at the bottom row.
Arrays here are top row first (as stored in EXR/HDR files), so row r has v = 1 - (r + .5)/H.

A light's ``rgb_power`` is the map's radiance integrated over the light's region, i.e. the
irradiance (W/m^2) it gives a surface facing it: directly a Blender sun lamp's strength.
"""
import heapq
import os
from dataclasses import dataclass

import numpy as np

from . import transport
from .manifold import Sphere
from .progress import check_cancel, report

LUMA = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709, Blender's default linear space


class EnvmapError(ValueError):
    """A map file or array cannot be used; the message names the file or the value."""


# --- reading -------------------------------------------------------------------------------

def load(path):
    """Read an equirectangular HDR map (.exr or Radiance .hdr) as float32 (H, W, 3), top row first."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise EnvmapError(f"environment map not found: {path}")
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".exr":
            img = _load_exr(path)
        elif ext in (".hdr", ".pic", ".rgbe"):
            img = _load_hdr(path)
        else:
            raise EnvmapError(f"{path}: unsupported environment map type {ext!r} (use .exr or .hdr)")
    except EnvmapError:
        raise
    except Exception as exc:
        raise EnvmapError(f"{path}: cannot read the image ({exc})") from exc
    return img


def _load_exr(path):
    import OpenEXR

    with OpenEXR.File(path) as f:
        ch = f.channels()
        if "RGB" in ch:
            img = ch["RGB"].pixels
        elif "RGBA" in ch:
            img = ch["RGBA"].pixels[..., :3]
        elif all(c in ch for c in "RGB"):
            img = np.stack([ch[c].pixels for c in "RGB"], axis=-1)
        elif "Y" in ch:
            img = np.repeat(ch["Y"].pixels[..., None], 3, axis=-1)
        else:
            raise EnvmapError(f"{path}: no RGB channels (found {sorted(ch)})")
    return np.ascontiguousarray(img, dtype=np.float32)


def _load_hdr(path):
    """Radiance RGBE, flat or new-style run-length encoded scanlines."""
    with open(path, "rb") as fh:
        data = fh.read()
    if not (data.startswith(b"#?RADIANCE") or data.startswith(b"#?RGBE")):
        raise EnvmapError(f"{path}: not a Radiance .hdr file (bad magic)")
    pos = data.find(b"\n\n")
    if pos < 0:
        raise EnvmapError(f"{path}: truncated header")
    header = data[:pos].decode("latin-1")
    if "FORMAT=32-bit_rle_xyze" in header:
        raise EnvmapError(f"{path}: XYZE .hdr files are not supported")
    end = data.find(b"\n", pos + 2)
    res = data[pos + 2:end].split()
    if len(res) != 4 or res[0] not in (b"-Y", b"+Y"):
        raise EnvmapError(f"{path}: unsupported resolution line {data[pos + 2:end]!r}")
    h, w = int(res[1]), int(res[3])
    buf = np.frombuffer(data, np.uint8, offset=end + 1)
    out = np.empty((h, w, 4), np.uint8)
    p = 0
    for row in range(h):
        if w >= 8 and w < 32768 and buf[p] == 2 and buf[p + 1] == 2 and (int(buf[p + 2]) << 8 | buf[p + 3]) == w:
            p += 4
            for c in range(4):
                x = 0
                while x < w:
                    count = int(buf[p])
                    p += 1
                    if count > 128:
                        count -= 128
                        out[row, x:x + count, c] = buf[p]
                        p += 1
                    else:
                        out[row, x:x + count, c] = buf[p:p + count]
                        p += count
                    x += count
        else:
            out[row] = buf[p:p + 4 * w].reshape(w, 4)
            p += 4 * w
    e = out[..., 3].astype(np.int32)
    scale = np.where(e > 0, np.ldexp(1.0, e - 136), 0.0)
    img = (out[..., :3].astype(np.float64) + 0.5) * scale[..., None]  # Radiance decodes mantissa centres
    if res[0] == b"+Y":
        img = img[::-1]
    return img.astype(np.float32)


# --- geometry -------------------------------------------------------------------------------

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


# --- lights -------------------------------------------------------------------------------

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


def map_energy(image):
    """Integral of the map over the sphere per channel (sum of radiance x solid angle)."""
    img = np.asarray(image, np.float64)[..., :3]
    return (img * pixel_solid_angles(*img.shape[:2])[..., None]).sum(axis=(0, 1))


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
    # Angular diameter of a disc with the region's solid angle: shadows as soft as the region.
    angle = 2.0 * np.arccos(np.clip(1.0 - solid / (2.0 * np.pi), -1.0, 1.0))
    return Lights(d, rgb, angle, np.full(len(regions), channel))


def extract_lights(image, count=300, mode="luminance", *, name="environment map", progress=None, cancel=None):
    """Split a map into directional lights carrying all of its energy.

    mode='luminance': ``count`` lights balanced by luminance, each with its region's colour.
    mode='per_channel' (the paper): R, G and B are split separately, ``count`` pure-colour
    lights per channel (3 * count lights in all).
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


def split_concentrated(image, solid_angle=0.02, *, name="environment map"):
    """Hybrid lighting: split a map into its concentrated part (the sun and other bright
    sources, to become moving lamps) and a residual that stays in the world.

    The threshold tau is the luminance above which the brightest pixels cover ``solid_angle``
    steradians (default 0.02 sr, a cap of ~4.5 degrees radius); each pixel brighter than tau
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
    k = int(np.searchsorted(covered, solid_angle))
    tau = float(lum.ravel()[order[min(k, order.size - 1)]])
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


# --- interpolation --------------------------------------------------------------------------

@dataclass
class LightPaths:
    """Lamps that travel through a sequence of keys. Each lamp l has, at key k, a direction,
    a share of the key's energy, a colour and an angle; in between it moves on the great
    circle at constant speed and everything else is linear."""
    directions: np.ndarray   # (keys, lamps, 3)
    strength: np.ndarray     # (keys, lamps) luminance-like strength (or channel power)
    color: np.ndarray        # (keys, lamps, 3) colour with unit luminance (or a pure channel)
    angle: np.ndarray        # (keys, lamps)
    channel: np.ndarray      # (lamps,)

    @property
    def lamps(self):
        return self.directions.shape[1]

    def at(self, t):
        """Lights at parameter t in [0, keys - 1] (segment k is t in [k, k + 1])."""
        keys = self.directions.shape[0]
        if not (0.0 <= t <= keys - 1):
            raise ValueError(f"t must be in [0, {keys - 1}], got {t!r}")
        k = min(int(np.floor(t)), keys - 2)
        s = t - k
        d = Sphere().geodesic(self.directions[k], self.directions[k + 1], s)
        strength = (1 - s) * self.strength[k] + s * self.strength[k + 1]
        color = (1 - s) * self.color[k] + s * self.color[k + 1]
        angle = (1 - s) * self.angle[k] + s * self.angle[k + 1]
        return Lights(d, strength[:, None] * color, angle, self.channel.copy())


def strength_and_color(lights):
    """Split rgb power into a scalar strength and a colour: luminance-normalised colour for
    full-colour lights, the channel's power and a unit primary for pure lights."""
    rgb = lights.rgb_power
    pure = lights.channel >= 0
    strength = np.where(pure, rgb.max(axis=1), rgb @ LUMA)
    color = np.where(strength[:, None] > 0, rgb / np.maximum(strength, 1e-300)[:, None], 1.0)
    return strength, color


def interpolate_lights(lights_a, lights_b, *, p=2, max_seconds=None, progress=None, cancel=None):
    """Pair two light sets by optimal transport on the sphere (geodesic^p cost, strength as
    mass) and return LightPaths with ``at(t)`` for t in [0, 1]. ``max_seconds`` bounds each
    solve (transport.SolverLimitReached past it)."""
    return interpolate_sequence([lights_a, lights_b], p=p, max_seconds=max_seconds, progress=progress, cancel=cancel)


def interpolate_sequence(light_sets, *, p=2, max_seconds=None, progress=None, cancel=None):
    """Lamps on continuous paths through three or more keys: plans between consecutive keys
    are chained at every middle light (its incoming and outgoing masses are matched in
    order), so no lamp pops in or out at a key."""
    if len(light_sets) < 2:
        raise EnvmapError("need at least two light sets to interpolate")
    modes = {bool((ls.channel >= 0).any()) for ls in light_sets}
    if len(modes) != 1:
        raise EnvmapError("all maps must be split in the same mode (luminance or per_channel)")
    per_channel = modes.pop()
    groups = [0, 1, 2] if per_channel else [-1]
    per_group = []
    for g in groups:
        sets = [_subset(ls, g) for ls in light_sets]
        if any(s.count == 0 for s in sets):
            raise EnvmapError(f"channel {'RGB'[g]} has no energy in one of the maps")
        per_group.append(_chain(sets, p, max_seconds, progress, cancel))
    return LightPaths(*(np.concatenate([pg[f] for pg in per_group], axis=1 if f != "channel" else 0)
                        for f in ("directions", "strength", "color", "angle", "channel")))


def _subset(lights, channel):
    keep = lights.channel == channel
    return Lights(lights.directions[keep], lights.rgb_power[keep], lights.angle[keep], lights.channel[keep])


def _chain(sets, p, max_seconds, progress, cancel):
    strengths, colors = zip(*(strength_and_color(s) for s in sets))
    totals = [float(s.sum()) for s in strengths]
    # paths: list of index arrays per key, plus the fraction of mass each path carries.
    plans = []
    for k in range(len(sets) - 1):
        check_cancel(cancel, "light interpolation")
        a = strengths[k] / totals[k]
        b = strengths[k + 1] / totals[k + 1]
        res = transport.solve(a, b, sets[k].directions, sets[k + 1].directions, metric="sphere", p=p,
                              mass_rtol=1e-6, max_seconds=max_seconds, progress=progress, cancel=cancel)
        plans.append(res)
    # Start: one path per first-plan entry; extend through each middle key.
    idx = [plans[0].source, plans[0].target]
    mass = plans[0].mass
    for k in range(1, len(plans)):
        nxt = plans[k]
        idx, mass = _extend_paths(idx, mass, nxt.source, nxt.target, nxt.mass, len(strengths[k]))
    keys = len(sets)
    dirs = np.stack([sets[k].directions[idx[k]] for k in range(keys)])
    strength = np.stack([mass * totals[k] for k in range(keys)])
    color = np.stack([colors[k][idx[k]] for k in range(keys)])
    angle = np.stack([sets[k].angle[idx[k]] for k in range(keys)])
    channel = sets[0].channel[idx[0]]
    return {"directions": dirs, "strength": strength, "color": color, "angle": angle, "channel": channel}


def _extend_paths(idx, mass, src, tgt, m, nodes):
    """Match paths ending at each middle light (mass `mass`) with the next plan's entries
    leaving it (mass `m`), in order, splitting where the masses do not line up."""
    end = idx[-1]
    out_idx = [[] for _ in range(len(idx) + 1)]
    out_mass = []
    in_order = np.argsort(end, kind="stable")
    out_order = np.argsort(src, kind="stable")
    in_start = np.searchsorted(end[in_order], np.arange(nodes + 1))
    out_start = np.searchsorted(src[out_order], np.arange(nodes + 1))
    for node in range(nodes):
        ins = in_order[in_start[node]:in_start[node + 1]]
        outs = out_order[out_start[node]:out_start[node + 1]]
        if len(ins) == 0 or len(outs) == 0:
            continue
        a = mass[ins].astype(float).copy()
        b = m[outs].astype(float).copy()
        # Both sides carry the node's mass (normalised per key): rescale to match exactly.
        b *= a.sum() / b.sum()
        tol = 1e-12 * a.sum()
        i = j = 0
        while i < len(a) and j < len(b):
            q = min(a[i], b[j])
            if q > 0:
                for level in range(len(idx)):
                    out_idx[level].append(idx[level][ins[i]])
                out_idx[-1].append(tgt[outs[j]])
                out_mass.append(q)
            a[i] -= q
            b[j] -= q
            if a[i] <= tol:
                i += 1
            if b[j] <= tol:
                j += 1
    return [np.asarray(v, np.intp) for v in out_idx], np.asarray(out_mass)


# --- lamp rotations for Blender ---------------------------------------------------------------
# A sun lamp shines along its local -Z, so its +Z must point at the light's direction.
# Each lamp hangs from a pivot (parent) whose rotation P_k is constant during segment k;
# the lamp itself turns about a fixed axis a_k (in the pivot's frame) by a linearly keyed
# angle. With P_k = Rot(n_k, -theta_k) Q_k (Q_k takes +Z to d_k) and a_k = P_k^-1 n_k, the
# lamp's +Z is Rot(n_k, theta - theta_k) d_k: exactly the great circle d_k -> d_k+1 at
# constant speed, two keys per segment.

def quat_from_axis_angle(axis, angle):
    half = 0.5 * np.asarray(angle, float)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def quat_mul(q, r):
    w1, x1, y1, z1 = np.moveaxis(q, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(r, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def quat_rotate(q, v):
    qv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return quat_mul(quat_mul(q, qv), conj)[..., 1:]


def _perpendicular(d):
    """A unit vector perpendicular to each d, from the axis least aligned with it (the same
    rule as Sphere.geodesic for antipodal pairs)."""
    e = np.eye(3)[np.argmin(np.abs(d), axis=-1)]
    t = e - np.sum(d * e, axis=-1, keepdims=True) * d
    return t / np.linalg.norm(t, axis=-1, keepdims=True)


def quat_between_z(d):
    """Rotation taking +Z to each unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(np.broadcast_to(z, d.shape), d)
    s = np.linalg.norm(axis, axis=-1)
    angle = np.arctan2(s, d[..., 2])
    axis = np.where(s[..., None] > 1e-12, axis / np.maximum(s, 1e-300)[..., None], np.array([1.0, 0.0, 0.0]))
    return quat_from_axis_angle(axis, angle)


def sun_rotation_keys(directions):
    """Per lamp and segment: pivot quaternions (segments, lamps, 4) in (w, x, y, z), lamp
    axes in the pivot frame (segments, lamps, 3), and the lamp's cumulative angle at every
    key (keys, lamps)."""
    d = np.asarray(directions, float)
    keys = d.shape[0]
    pivots, axes, angles = [], [], [np.zeros(d.shape[1])]
    for k in range(keys - 1):
        a, b = d[k], d[k + 1]
        delta = Sphere().distance(a, b)
        n = np.cross(a, b)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        # Equal or antipodal ends: the great circle of Sphere.geodesic (towards _perpendicular).
        fallback = np.cross(a, _perpendicular(a))
        n = np.where(norm > 1e-9, n / np.maximum(norm, 1e-300), fallback)
        theta_k = angles[-1]
        P = quat_mul(quat_from_axis_angle(n, -theta_k), quat_between_z(a))
        conj = P * np.array([1.0, -1.0, -1.0, -1.0])
        pivots.append(P)
        axes.append(quat_rotate(conj, n))
        angles.append(theta_k + delta)
    return np.stack(pivots), np.stack(axes), np.stack(angles)


def sun_direction_from_keys(pivot, axis, angle):
    """The lamp's +Z in the world for a pivot quaternion, lamp axis and angle."""
    child = quat_from_axis_angle(axis, angle)
    return quat_rotate(quat_mul(pivot, child), np.broadcast_to(np.array([0.0, 0.0, 1.0]), axis.shape))


def dominant_direction(lights, within_deg=8.0):
    """The sun's direction: power-weighted mean of the lights near the brightest one (median
    cut splits a bright disc into several lights)."""
    power = lights.rgb_power @ LUMA
    top = lights.directions[np.argmax(power)]
    near = lights.directions @ top > np.cos(np.radians(within_deg))
    d = power[near] @ lights.directions[near]
    return d / np.linalg.norm(d)
