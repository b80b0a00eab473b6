"""Moving Sky, measured: the motion between two skies (fit and transport once, then a layer a
frame), what its bound holds back against what a plain clamp would remove, each frame's
energy against the linear blend, and whether detail both maps share (a sharp skyline) stays
itself at every frame. On Blender's bundled sunrise.exr -> sunset.exr (their residual skies,
the sun taken out as the add-on does) and on 4k maps made from them (bench/production_maps.py)
with one skyline painted on both."""
import glob
import importlib.util
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import write_json  # noqa: E402

from displacement_interpolation.core import envmap as em  # noqa: E402
from displacement_interpolation.core.envmap import sky as sky_module  # noqa: E402


def bundled_maps():
    spec = importlib.util.find_spec("bpy")
    world = glob.glob(os.path.join(spec.submodule_search_locations[0], "*", "datafiles", "studiolights", "world"))[0]
    return [em.load(os.path.join(world, f"{n}.exr")) for n in ("sunrise", "sunset")]


def residuals(maps):
    return [em.split_concentrated(m)[1] for m in maps]


def raw_clamp_loss(motion, keys, t):
    """The energy max(0, .) would remove from (1 - t) key_a + t key_b + M(t) if M were not
    held above its bound (per channel, as a fraction of the frame's energy)."""
    raw = motion._moved(t) - (1 - t) * motion._ends[0] - t * motion._ends[1]
    h, w = keys[0].shape[:2]
    total = (1 - t) * keys[0] + t * keys[1] + sky_module.resize(raw, h, w)
    lost = em.map_energy(np.maximum(-total, 0.0))
    return lost / ((1 - t) * em.map_energy(keys[0]) + t * em.map_energy(keys[1]))


def timings(motion, frames=9):
    ts = np.linspace(0.0, 1.0, frames + 2)[1:-1]
    t0 = time.perf_counter()
    layers = [motion.layer(float(t)) for t in ts]
    per_layer = (time.perf_counter() - t0) / frames
    path = os.path.join(os.environ.get("TMPDIR", "/tmp"), "di_bench_layer.exr")
    t0 = time.perf_counter()
    for layer in layers:
        em.save_exr(path, layer)
    per_write = (time.perf_counter() - t0) / frames
    os.remove(path)
    return per_layer, per_write


def energy_error(motion, keys, frames=9):
    h, w = keys[0].shape[:2]
    worst = 0.0
    for t in np.linspace(0.0, 1.0, frames + 2):
        want = (1 - t) * em.map_energy(keys[0]) + t * em.map_energy(keys[1])
        worst = max(worst, float(np.abs(em.map_energy(motion.at(float(t), h, w)) / want - 1).max()))
    return worst


def with_skyline(img, seed=3):
    """A sharp skyline along the horizon (dark blocks from 0.5 to 4 degrees high, edges a
    pixel wide): the same on every map it is painted on."""
    h, w = img.shape[:2]
    rng = np.random.default_rng(seed)
    out = np.array(img, np.float32)
    horizon = h // 2
    col = 0
    while col < w:
        width = int(rng.integers(w // 720, w // 90))
        rows = int(rng.uniform(0.5, 4.0) / 180 * h)
        out[horizon - rows:horizon, col:col + width] = 0.02 * rng.uniform(0.5, 1.5)
        col += width
    return out, (horizon - int(4.0 / 180 * h) - 2, horizon + 2)


def detail(img):
    """The high-pass of an image's luminance (itself less a 9-pixel box blur)."""
    from scipy.ndimage import uniform_filter
    lum = np.asarray(img, np.float64) @ em.LUMA
    return lum - uniform_filter(lum, size=9, mode=("nearest", "wrap"))


def skyline_correlation(width):
    """Two maps from the bundled ones, one skyline painted on both: in the skyline's band, the
    correlation of the world's high-pass at t = 1/4, 1/2, 3/4 with the cross-fade of the maps'
    (the detail both maps give that frame, at their own resolution: what the 1024 x 512 frames
    of the old Moving Sky kept 52 % of)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import production_maps
    paths = [production_maps.make_map(width, "sunrise"), production_maps.make_map(width, "sunset")]
    painted = [with_skyline(em.load(p)) for p in paths]
    band = slice(*painted[0][1])
    keys = [em.capped(img, em.summarize(img).concentrated.tau) for img, _ in painted]
    t0 = time.perf_counter()
    motion = em.SkyMotion(*keys)
    fit = time.perf_counter() - t0
    h, w = keys[0].shape[:2]
    ours, old = [], []
    for t in (0.25, 0.5, 0.75):
        want = detail((1 - t) * keys[0] + t * keys[1])[band].ravel()
        ours.append(float(np.corrcoef(detail(motion.at(t, h, w))[band].ravel(), want)[0, 1]))
        # The old frames: the same sky at 1024 x 512, resized to the map.
        small = sky_module.resize(motion.at(t, 512, 1024).astype(np.float64), h, w)
        old.append(float(np.corrcoef(detail(small)[band].ravel(), want)[0, 1]))
    return {"width": width, "fit_seconds": fit, "correlation": ours, "at_1024x512": old}


def main():
    maps = bundled_maps()
    keys = residuals(maps)
    t0 = time.perf_counter()
    motion = em.SkyMotion(*keys)
    fit = time.perf_counter() - t0
    per_layer, per_write = timings(motion)
    motion.layer(0.5)
    held = motion.held_back[0.5]
    raw = raw_clamp_loss(motion, keys, 0.5)
    error = energy_error(motion, keys)
    samples = max(64, int(4 * motion.rows * motion.rows / np.pi))
    spacing = float(np.degrees(np.sqrt(4 * np.pi / samples)))
    print(f"bundled sunrise -> sunset: fit + transport {fit:.2f} s, a {motion.motion_rows * 2}x{motion.motion_rows} "
          f"layer {1000 * per_layer:.0f} ms + {1000 * per_write:.0f} ms to write; motion spacing {spacing:.2f} degrees; "
          f"at t = 1/2 the bound holds back {100 * held.max():.3f} % (a plain clamp would remove "
          f"{100 * raw.max():.3f} %); energy off the linear blend by {error:.1e} at most", flush=True)
    skyline = skyline_correlation(4096)
    print(f"4k skyline shared by both maps: detail correlation {', '.join(f'{c:.3f}' for c in skyline['correlation'])} "
          f"at t = 1/4, 1/2, 3/4 (frames of 1024 x 512: "
          f"{', '.join(f'{c:.3f}' for c in skyline['at_1024x512'])}); fit {skyline['fit_seconds']:.1f} s",
          flush=True)
    write_json("moving_sky", {"bundled": {"fit_seconds": fit, "layer_seconds": per_layer, "write_seconds": per_write,
                                          "layer_size": [motion.motion_rows, 2 * motion.motion_rows],
                                          "spacing_deg": spacing, "held_back_half": held.tolist(),
                                          "raw_clamp_half": raw.tolist(), "energy_error": error},
                              "skyline": skyline})
    if error > 1e-6 or min(skyline["correlation"]) < 0.9:
        raise SystemExit("moving sky: energy or detail outside its bound")


if __name__ == "__main__":
    main()
