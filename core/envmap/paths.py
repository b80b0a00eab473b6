"""Lamps that travel between maps: light sets paired by optimal transport on the sphere
(geodesic^p cost), chained through sequences, moving on great circles at constant speed."""
from dataclasses import dataclass

import numpy as np

from .. import checks, defaults, transport
from ..errors import EnvmapError
from ..manifold import Sphere
from ..progress import Budget
from .geometry import LUMA
from .lights import Lights, extract_lights, merge_close
from .summary import MapSummary, summarize


@dataclass
class LightPaths:
    """Lamps that travel through a sequence of keys. Each lamp l has, at key k, a direction,
    an RGB power (its share of the key map's energy, per channel) and an angle; in between it
    moves on the great circle at constant speed and its RGB power and angle are linear, so
    the total power of all lamps is (1 - s) E_k + s E_k+1 per channel (the paper's Eq. 5)."""
    directions: np.ndarray   # (keys, lamps, 3)
    rgb_power: np.ndarray    # (keys, lamps, 3) irradiance per channel, W/m^2
    angle: np.ndarray        # (keys, lamps)
    channel: np.ndarray      # (lamps,) -1 for full-colour lamps, 0/1/2 for pure R/G/B lamps

    @property
    def lamps(self):
        return self.directions.shape[1]

    @property
    def keys(self):
        return self.directions.shape[0]

    def at(self, t):
        """Lights at parameter t in [0, keys - 1] (segment k is t in [k, k + 1])."""
        keys = self.keys
        if not (0.0 <= t <= keys - 1):
            raise EnvmapError(f"t must be in [0, {keys - 1}], got {t!r}")
        if keys == 1:
            return Lights(self.directions[0].copy(), self.rgb_power[0].copy(), self.angle[0].copy(), self.channel.copy())
        k = min(int(np.floor(t)), keys - 2)
        s = t - k
        d = Sphere().geodesic(self.directions[k], self.directions[k + 1], s)
        rgb = (1 - s) * self.rgb_power[k] + s * self.rgb_power[k + 1]
        angle = (1 - s) * self.angle[k] + s * self.angle[k + 1]
        return Lights(d, rgb, angle, self.channel.copy())

    @classmethod
    def still(cls, lights):
        """One key: the lights as they are (lamps that do not move)."""
        return cls(lights.directions[None], lights.rgb_power[None], lights.angle[None], lights.channel.copy())


def strength_and_color(rgb_power, channel):
    """Split RGB power (..., 3) into a scalar strength and a colour, as a Blender lamp has
    them (energy x color): the luminance and a colour of unit luminance for full-colour
    lights (channel -1), the channel's power and a unit primary for pure lights. Strength is
    linear in the RGB power, so keyed linearly it stays exact between keys."""
    rgb = np.asarray(rgb_power, float)
    pure = np.asarray(channel) >= 0
    strength = np.where(pure, rgb.max(axis=-1), rgb @ LUMA)
    color = np.where(strength[..., None] > 0, rgb / np.maximum(strength, 1e-300)[..., None], 1.0)
    return strength, color


def interpolate_lights(lights_a, lights_b, *, p=2, progress=None, cancel=None, max_seconds=None):
    """Pair two light sets by optimal transport on the sphere and let each pair travel.

    Parameters
    ----------
    lights_a, lights_b : Lights
        Split in the same mode (:func:`extract_lights`).
    p : float
        Cost exponent: geodesic distance^p between directions (2: the paper's choice).
    progress, cancel, max_seconds
        As for :func:`transport.solve` (the time limit bounds the whole call).

    Returns
    -------
    LightPaths
        ``at(t)`` for t in [0, 1]: every pair on its great circle at constant speed, its
        RGB power linear in t, so the total power is (1 - t) E_a + t E_b per channel.
    """
    return interpolate_sequence([lights_a, lights_b], p=p, progress=progress, cancel=cancel, max_seconds=max_seconds)


def interpolate_sequence(light_sets, *, p=2, progress=None, cancel=None, max_seconds=None):
    """Lamps on continuous paths through three or more keys: plans between consecutive keys
    are chained at every middle light (its incoming and outgoing masses are matched in
    order), so no lamp pops in or out at a key."""
    budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
    light_sets = list(light_sets)
    if len(light_sets) < 2:
        raise EnvmapError("need at least two light sets to interpolate")
    if not all(isinstance(ls, Lights) for ls in light_sets):
        raise EnvmapError("interpolate_sequence takes Lights (from extract_lights)")
    p = checks.number(p, "p", EnvmapError, low=1.0, high=64.0)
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
        per_group.append(_chain(sets, p, budget))
    return LightPaths(*(np.concatenate([pg[f] for pg in per_group], axis=1 if f != "channel" else 0)
                        for f in ("directions", "rgb_power", "angle", "channel")))


def interpolate_within(light_sets_for, lamps, keys, *, per_channel=False, p=2, progress=None, cancel=None,
                       max_seconds=None):
    """At most ``lamps`` lamps through ``keys`` maps: the most lights a map whose chained
    paths (one lamp each) number at most ``lamps``. A plan between maps of n lights has up to
    2n - 1 entries, and a chain of K maps up to K n - (K - 1) paths, so n = floor((lamps + K - 1)
    / K) always fits; larger n are tried by bisection (lamps do not grow with n strictly, so
    the answer is checked, not assumed).

    Parameters
    ----------
    light_sets_for : callable
        ``light_sets_for(n)``: one Lights per map, n lights each (per channel in
        ``per_channel`` mode, where the three channels share the budget).
    lamps, keys : int
        The budget, and the number of maps.

    Returns
    -------
    (LightPaths, n)
        The paths, at most ``lamps`` of them, and the lights a map they came from.
    """
    budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
    lamps = checks.integer(lamps, "lamps", EnvmapError, low=1)
    keys = checks.integer(keys, "keys", EnvmapError, low=2)
    share = lamps // 3 if per_channel else lamps
    if share < 1:
        raise EnvmapError(f"{lamps} lamps cannot hold three colour channels (give at least 3)")
    tried = {}

    def paths(n):
        if n not in tried:
            tried[n] = interpolate_sequence(light_sets_for(n), p=p, **budget.forward("light interpolation"))
        return tried[n]

    lo = max(1, (share + keys - 1) // keys)
    if paths(lo).lamps > lamps:  # cannot happen for full light sets; a map with fewer regions may
        raise EnvmapError(f"{paths(lo).lamps} lamps from {lo} lights a map exceed the {lamps} asked for")
    hi = share
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if paths(mid).lamps <= lamps:
            lo = mid
        else:
            hi = mid - 1
    return paths(lo), lo


def _subset(lights, channel):
    keep = lights.channel == channel
    return Lights(lights.directions[keep], lights.rgb_power[keep], lights.angle[keep], lights.channel[keep])


def _chain(sets, p, budget):
    strengths, colors = zip(*(strength_and_color(s.rgb_power, s.channel) for s in sets))
    totals = [float(s.sum()) for s in strengths]
    # paths: list of index arrays per key, plus the fraction of mass each path carries.
    plans = []
    for k in range(len(sets) - 1):
        a = strengths[k] / totals[k]
        b = strengths[k + 1] / totals[k + 1]
        res = transport.solve(a, b, sets[k].directions, sets[k + 1].directions, metric="sphere", p=p,
                              mass_rtol=1e-6, **budget.forward("light interpolation"))
        plans.append(res)
    # Start: one path per first-plan entry; extend through each middle key.
    idx = [plans[0].source, plans[0].target]
    mass = plans[0].mass
    for k in range(1, len(plans)):
        nxt = plans[k]
        idx, mass = _extend_paths(idx, mass, nxt.source, nxt.target, nxt.mass, len(strengths[k]))
    keys = len(sets)
    dirs = np.stack([sets[k].directions[idx[k]] for k in range(keys)])
    # Each path carries its share of the light's strength, in the light's own colour: the
    # paths through a light add up to exactly its RGB power.
    rgb = np.stack([(mass * totals[k])[:, None] * colors[k][idx[k]] for k in range(keys)])
    angle = np.stack([sets[k].angle[idx[k]] for k in range(keys)])
    channel = sets[0].channel[idx[0]]
    return {"directions": dirs, "rgb_power": rgb, "angle": angle, "channel": channel}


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



@dataclass
class VisibleSun:
    """What a camera sees of a sequence of maps: each map's residual (the map with every
    pixel's luminance capped at its ``tau``, see :func:`capped`) and the concentrated light as
    discs that travel like the lamps."""
    taus: list               # per key: the luminance cap that leaves the residual sky
    discs: "LightPaths | None"  # None when a key has no concentrated light (then show the maps)
    summaries: list          # per key: the MapSummary (its residual cells feed the moving sky)


def visible_sun(images, *, solid_angle=defaults.CONCENTRATED_SOLID_ANGLE, count=defaults.SUN_DISCS,
                within_deg=defaults.SUN_SOURCE_DEG, names=None, progress=None, cancel=None, max_seconds=None):
    """The visible sky between maps: the concentrated part of each map (``split_concentrated``)
    split into ``count`` lights that merge into one disc per source (within ``within_deg``:
    a sun and its aureole are one disc, two studio lamps two), paired across keys by optimal
    transport on the sphere like the lamps; and the residual skies (smooth: they cross-fade
    without a double sun). concentrated + residual is each map exactly.

    ``images``: maps (arrays) or their :func:`summarize` (with the concentrated light, at
    this ``solid_angle``)."""
    budget = Budget(progress, cancel, max_seconds, error=EnvmapError)
    names = names or [f"map {k + 1}" for k in range(len(images))]
    if len(names) != len(images):
        raise EnvmapError(f"{len(names)} names for {len(images)} maps")
    summaries, sets = [], []
    for img, name in zip(images, names):
        budget.check("visible sun")
        summary = img if isinstance(img, MapSummary) else summarize(img, name, solid_angle=solid_angle,
                                                                    **budget.forward("visible sun"))
        if summary.concentrated is None:
            raise EnvmapError(f"{summary.name}: summarised without its concentrated light (summarize(concentrated=True))")
        summaries.append(summary)
        # A map without concentrated light (overcast, a studio without lamps) has no disc
        # to pair: then no key gets discs, and the camera sees the maps cross-faded.
        if not summary.has_concentrated_light():
            sets = None
        elif sets is not None:
            sets.append(merge_close(extract_lights(summary.concentrated_grid, count, name=name), within_deg))
    budget.report("visible sun", None, f"{count} sun discs per map" if sets else "no concentrated light")
    discs = interpolate_sequence(sets, **budget.forward("visible sun")) if sets else None
    return VisibleSun([s.concentrated.tau for s in summaries], discs, summaries)
