"""Our stippling against the two anchors of issue 28, on the same image and the same native
Lloyd step (one process):

    python bench/stipple_anchors.py

- ours: weighted Voronoi stippling (Secord 2002) as `stipple.stipple` runs it, 30 Lloyd
  iterations from points drawn by the density;
- weighted Linde-Buzo-Gray stippling (Deussen, Spicker & Zheng 2017), written here from the
  paper's description (not its code): from one point, each iteration moves every point to
  its cell's centroid, deletes the points whose cells hold less than (1 - h/2) of the target
  mass and splits those holding more than (1 + h/2) in two, with the hysteresis h growing
  by a step each iteration, until an iteration neither splits nor deletes. The paper reports
  36k points in 12-18 iterations; no timings to set beside ours, so both run here.

What each point set is measured on: how the stipple count follows the image's tone (the
slope of log count against log darkness over 32 x 32-pixel blocks: 1 is a count in
proportion to darkness, Lloyd's centroidal diagrams tend to 1/2 for fine stipples), the
spread of the cells' masses (a stipple drawing wants every dot to stand for the same ink),
the nearest-neighbour spacing relative to the local mean (blue noise: no clumps), and the
seconds and iterations to get there.
"""
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import write_json  # noqa: E402
from stipples_envmaps import image  # noqa: E402

COUNT = 20000
BLOCK = 32


def lbg(rho, count, seed=0, hysteresis=0.6, step=0.01, iterations=100, snapshot=18):
    """Weighted LBG stippling (our reading of Deussen et al. 2017, see the module's text; the
    hysteresis 0.6 and its step 0.01 are the defaults of the authors' program). Returns
    (points, iterations run, whether it converged, (points, seconds) after `snapshot`
    iterations: the paper's figure shows its drawings after 12, 14 and 18)."""
    from displacement_interpolation.core import _native

    rng = np.random.default_rng(seed)
    h, w = rho.shape
    target = rho.sum() / count
    pts = np.array([[rng.random() * w, rng.random() * h]])
    start, early = time.perf_counter(), None
    for it in range(iterations):
        if it == snapshot:
            early = (pts.copy(), time.perf_counter() - start)
        mass, sx, sy, _ = _native.lloyd_sums(rho, 1, pts)
        has = mass > 0
        centre = pts.copy()
        centre[has] = np.column_stack([sx[has], sy[has]]) / mass[has, None]
        band = hysteresis + it * step
        small = mass < (1 - band / 2) * target
        large = mass > (1 + band / 2) * target
        if not small.any() and not large.any():
            return centre, it + 1, True, early or (centre, time.perf_counter() - start)
        keep = centre[~small & ~large]
        split = centre[large]
        # Two points either side of the centroid, a quarter of the cell's width apart, in a
        # random direction (the cell's area from its mass and the density at its centroid).
        local = rho[np.clip(split[:, 1].astype(int), 0, h - 1), np.clip(split[:, 0].astype(int), 0, w - 1)]
        width = np.sqrt(mass[large] / np.maximum(local, 1e-3 * rho.max()))
        angle = rng.random(len(split)) * 2 * np.pi
        offset = 0.25 * width[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
        pts = np.concatenate([keep, split + offset, split - offset])
        pts[:, 0] = np.clip(pts[:, 0], 0, w)
        pts[:, 1] = np.clip(pts[:, 1], 0, h)
    return pts, iterations, False, early or (pts, time.perf_counter() - start)


def measures(rho, pts):
    """What a point set is judged on (see the module's text)."""
    from scipy.spatial import cKDTree

    from displacement_interpolation.core import _native

    h, w = rho.shape
    by, bx = h // BLOCK, w // BLOCK
    block = (np.minimum(pts[:, 1] // BLOCK, by - 1).astype(int), np.minimum(pts[:, 0] // BLOCK, bx - 1).astype(int))
    count = np.zeros((by, bx))
    np.add.at(count, block, 1)
    dark = rho[:by * BLOCK, :bx * BLOCK].reshape(by, BLOCK, bx, BLOCK).mean(axis=(1, 3))
    ok = (count > 0) & (dark > 0)
    slope = float(np.polyfit(np.log(dark[ok]), np.log(count[ok]), 1)[0])
    mass = _native.lloyd_sums(rho, 1, pts)[0]
    spread = float(mass.std() / mass.mean())
    # Nearest-neighbour distance against the spacing the local count implies.
    dist = cKDTree(pts).query(pts, k=2)[0][:, 1]
    relative = dist / np.sqrt(BLOCK * BLOCK / count[block])
    return {"count": int(len(pts)), "tone_slope": slope,
            "tone_correlation": float(np.corrcoef(count.ravel(), dark.ravel())[0, 1]), "cell_mass_spread": spread,
            "nn_spacing_min": float(relative.min()), "nn_spacing_p1": float(np.percentile(relative, 1)),
            "nn_spacing_mean": float(relative.mean())}


def main():
    from displacement_interpolation.core import stipple

    img = image()
    rho = np.ascontiguousarray(stipple.density(img), np.float64)
    rows = []
    runs = {"ours": [], "lbg": [], "lbg18": []}
    for _ in range(3):  # alternating, min of three
        t0 = time.perf_counter()
        energies = []
        ours = stipple.stipple(img, COUNT, iterations=30, energies=energies)
        runs["ours"].append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        theirs, iterations, converged, (early, early_seconds) = lbg(rho, COUNT)
        runs["lbg"].append(time.perf_counter() - t0)
        runs["lbg18"].append(early_seconds)
    for key, name, pts, its, conv in (
            ("ours", "weighted Voronoi stippling (ours, Secord 2002)", ours, len(energies), True),
            ("lbg18", "weighted LBG (Deussen et al. 2017), after 18 iterations", early, 18, False),
            ("lbg", "weighted LBG (Deussen et al. 2017), converged", theirs, iterations, converged)):
        row = {"method": name, "image": "1024^2 bench image", "stipples_asked": COUNT, "iterations": its,
               "converged": conv, "seconds": min(runs[key]), "runs": len(runs[key]), **measures(rho, pts)}
        rows.append(row)
        print(f"{name:<56} {row['count']:6d} stipples {its:3d} it {row['seconds']:6.2f} s | tone slope "
              f"{row['tone_slope']:.2f} r {row['tone_correlation']:.3f} | cell mass spread {row['cell_mass_spread']:.3f} | "
              f"nn spacing min {row['nn_spacing_min']:.2f} p1 {row['nn_spacing_p1']:.2f}", flush=True)
    write_json("stipple_anchors", {"rows": rows})


if __name__ == "__main__":
    main()
