"""Colour transfer, measured (the paper's §5.4 and Fig. 13): a 4096 x 2048 image given the
colours of another, with 16,000 clusters a side and with 3,000 (where Morovic and Sun's
transportation simplex stopped), against two baselines:

* Morovic-Sun style replacement: every pixel takes its paired reference cluster's colour
  (what a cluster transfer gives without our per-pixel offset) - the quantisation Fig. 13
  shows;
* Pitié et al. 2005, iterative distribution transfer (our own implementation, here only):
  random rotations, 1-D histogram matching along each axis, 20 iterations.

Measured on each: seconds and peak memory; how close the output's colours are to the
reference's (sliced W2 over 64 directions, 8-bit units); how far the colours moved (RMS,
8-bit units: the transport minimises this at the clusters' resolution); the quantisation,
as distinct output colours and false edges (neighbouring pixels that differ by more than
3/255 in the output while they differ by less than 1/255 in the source: bands in smooth
gradients). The inputs are Blender's bundled forest.exr and sunset.exr, tone-mapped to
sRGB and resized (bilinear) to 4096 x 2048, so their skies are smooth gradients."""
import argparse
import glob
import importlib.util
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import measure, write_json  # noqa: E402

from displacement_interpolation.core import colour, envmap  # noqa: E402


def bundled(name):
    spec = importlib.util.find_spec("bpy")
    world = glob.glob(os.path.join(spec.submodule_search_locations[0], "*", "datafiles", "studiolights", "world"))[0]
    return envmap.load(os.path.join(world, f"{name}.exr"))


def display_image(name, h, w):
    """A bundled map tone-mapped (Reinhard, exposure to a mid-grey mean) to sRGB in [0, 1], resized."""
    hdr = bundled(name).astype(np.float64)
    lum = hdr @ np.array([0.2126, 0.7152, 0.0722])
    hdr *= 0.18 / np.exp(np.mean(np.log(lum + 1e-6)))
    hdr = np.maximum(hdr, 0.0)
    ldr = hdr / (1.0 + hdr)
    srgb = np.where(ldr <= 0.0031308, 12.92 * ldr, 1.055 * ldr ** (1 / 2.4) - 0.055)
    return resize(srgb, h, w).astype(np.float32)


def resize(img, h, w):
    """Bilinear resize (pixel centres aligned)."""
    H, W = img.shape[:2]
    ys = np.clip((np.arange(h) + 0.5) * H / h - 0.5, 0, H - 1)
    xs = np.clip((np.arange(w) + 0.5) * W / w - 0.5, 0, W - 1)
    y0, x0 = np.floor(ys).astype(int), np.floor(xs).astype(int)
    y1, x1 = np.minimum(y0 + 1, H - 1), np.minimum(x0 + 1, W - 1)
    fy, fx = (ys - y0)[:, None, None], (xs - x0)[None, :, None]
    top = img[y0][:, x0] * (1 - fx) + img[y0][:, x1] * fx
    bottom = img[y1][:, x0] * (1 - fx) + img[y1][:, x1] * fx
    return top * (1 - fy) + bottom * fy


def pitie_idt(src, ref, iterations=20, bins=300, seed=0):
    """Pitié, Kokaram and Dahyot 2005: N-dimensional probability density function transfer.
    Each iteration rotates both colour sets at random and matches the 1-D marginals."""
    rng = np.random.default_rng(seed)
    x = src.reshape(-1, 3).astype(np.float64).copy()
    y = ref.reshape(-1, 3).astype(np.float64)
    for _ in range(iterations):
        rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        px, py = x @ rot, y @ rot
        for d in range(3):
            lo, hi = min(px[:, d].min(), py[:, d].min()), max(px[:, d].max(), py[:, d].max())
            edges = np.linspace(lo, hi, bins + 1)
            cx = np.cumsum(np.histogram(px[:, d], edges)[0]).astype(np.float64)
            cy = np.cumsum(np.histogram(py[:, d], edges)[0]).astype(np.float64)
            cx /= cx[-1]
            cy /= cy[-1]
            # the value of y's CDF inverse at x's CDF, per bin edge, then per pixel
            mapped_edges = np.interp(cx, cy, edges[1:])
            px[:, d] = np.interp(px[:, d], edges[1:], mapped_edges)
        x = px @ rot.T
    return np.clip(x, 0, 1).reshape(src.shape)


def sliced_w2(a, b, directions=64, samples=400000, seed=1):
    rng = np.random.default_rng(seed)
    a, b = a.reshape(-1, 3), b.reshape(-1, 3)
    a = a[rng.choice(len(a), min(samples, len(a)), replace=False)]
    b = b[rng.choice(len(b), min(samples, len(b)), replace=False)]
    dirs = rng.normal(size=(directions, 3))
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    q = np.linspace(0.0005, 0.9995, 1000)
    qa, qb = np.quantile(a @ dirs.T, q, axis=0), np.quantile(b @ dirs.T, q, axis=0)
    return float(255 * np.sqrt(np.mean((qa - qb) ** 2)))


def quantisation(out, src):
    o8 = np.clip(np.rint(out * 255), 0, 255).astype(np.int32)
    s8 = src * 255
    distinct = np.unique((o8[..., 0] << 16) | (o8[..., 1] << 8) | o8[..., 2]).size
    edges, smooth = 0, 0
    for axis in (0, 1):
        do = np.abs(np.diff(o8, axis=axis)).max(axis=2)
        ds = np.abs(np.diff(s8, axis=axis)).max(axis=2)
        flat = ds < 1.0
        smooth += int(flat.sum())
        edges += int((flat & (do > 3)).sum())
    return distinct, edges / max(smooth, 1)


def row(name, out, src, ref, seconds, peak_mb, extra=None):
    moved = float(255 * np.sqrt(np.mean((out.astype(np.float64) - src) ** 2)))
    distinct, false_edges = quantisation(out, src)
    r = {"method": name, "seconds": round(seconds, 2), "peak_mb": round(peak_mb), "sliced_w2_to_reference": round(
        sliced_w2(out, ref), 3), "rms_colour_change": round(moved, 3), "distinct_colours": distinct,
        "false_edge_fraction": round(false_edges, 6)}
    r.update(extra or {})
    print(r, flush=True)
    return r


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=4096, help="image width (height: half)")
    args = parser.parse_args()
    w, h = args.size, args.size // 2
    src, ref = display_image("forest", h, w), display_image("sunset", h, w)
    rows = [row("reference itself", ref, src, ref, 0.0, 0.0)]
    for k in (3000, 16000):
        transfer, secs, peak = measure(colour.ColourTransfer, src, ref, k)
        t0 = time.perf_counter()
        out = transfer.at(1.0)
        at_secs = time.perf_counter() - t0
        rows.append(row(f"ours, {k} clusters", out[..., :3], src, ref, secs + at_secs, peak,
                        {"clusters": k, "at_seconds": round(at_secs, 3)}))
        # Morovic-Sun style: each pixel replaced by its paired reference cluster's colour.
        replaced = transfer.reference_centroids[transfer.partners()]
        rows.append(row(f"cluster colour (Morovic-Sun style), {k} clusters", replaced.astype(np.float32), src, ref,
                        secs, peak, {"clusters": k}))
    out, secs, peak = measure(pitie_idt, src, ref)
    rows.append(row("Pitié et al. 2005 IDT, 20 iterations", out, src, ref, secs, peak))
    write_json("colour", {"image": f"{w}x{h}", "inputs": "forest.exr -> sunset.exr, tone-mapped sRGB", "rows": rows})


if __name__ == "__main__":
    main()
