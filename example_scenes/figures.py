"""The paper's Figures 2, 5 and 7, recomputed with our library and written as PNG strips.

    python example_scenes/figures.py --out out        (bpy module, used for PNG writing)

Each strip has t = 0, 1/4, 1/2, 3/4, 1 left to right; the top row is the linear blend
(1-t) f + t g, the rows below are displacement interpolation.
  fig2_two_gaussians.png   1-D: two Gaussians of different widths and heights
  fig5_bands.png           1-D: a bump on a constant, DI with 1, 2 and 3 bands
  fig7_<name>.png          2-D 140 x 140: translation, anisotropic, split, sharp shapes
"""
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

TIMES = (0.0, 0.25, 0.5, 0.75, 1.0)


def gauss(x, mu, s):
    return np.exp(-0.5 * ((x - mu) / s) ** 2)


def figure7_inputs(size=140):
    """The four 2-D examples as (name, f, g, neighbor) on a size x size pixel grid: inputs
    (values >= 0) and the RBF width parameter N (sigma = distance to the N-th neighbour)."""
    yy, xx = np.mgrid[0:size, 0:size].astype(float)
    s = size / 140.0

    def blob(cx, cy, sx, sy):
        return np.exp(-0.5 * (((xx - cx * s) / (sx * s)) ** 2 + ((yy - cy * s) / (sy * s)) ** 2))

    def edge(d):  # signed distance inside > 0 -> coverage, anti-aliased over ~3 pixels
        return 1.0 / (1.0 + np.exp(-d / 0.75))

    # Sharp shapes, anti-aliased: a hard 0/1 step is not representable by Gaussians as
    # narrow as the sample spacing (NNLS residual 11 % measured), a 3-pixel ramp is.
    square = edge(22 * s - np.maximum(np.abs(xx - 40 * s), np.abs(yy - 70 * s)))
    disc = edge(44 * s / np.sqrt(np.pi) - np.hypot(xx - 100 * s, yy - 70 * s))
    return [
        ("translation", blob(40, 45, 10, 10), blob(100, 95, 10, 10), 10),
        ("anisotropic", blob(70, 70, 24, 6), blob(70, 70, 6, 24), 10),
        ("split", blob(70, 70, 12, 12), 0.5 * blob(35, 70, 10, 10) + 0.5 * blob(105, 70, 10, 10), 10),
        # Edges need kernels of one pixel (N = 4 on a grid); N = 10 leaves 2.8 % residual.
        ("sharp", square, disc, 4),
    ]


def grid_points(size):
    yy, xx = np.mgrid[0:size, 0:size].astype(float)
    return np.column_stack([xx.ravel(), yy.ravel()])


def plot_1d(q, h, height=120, top=None):
    """Rasterise a curve as a filled plot: an (height, len(q), 4) RGBA image, top row first."""
    top = top or h.max()
    level = np.clip(h / top, 0, 1) * (height - 4)
    rows = np.arange(height)[:, None]
    fill = rows < level[None, :]
    img = np.ones((height, q.size, 4), np.float32)
    img[fill] = (0.25, 0.45, 0.8, 1.0)
    return img[::-1].copy()


def grey(img, top):
    v = np.clip(img / top, 0, 1)
    return np.dstack([1 - v, 1 - v, 1 - v, np.ones_like(v)]).astype(np.float32)


def interpolator():
    from common import module
    return module("core.interpolate").DisplacementInterpolation


LABELS = [f"t = {t:g}" for t in TIMES]


def figure2(out, write_png, contact_sheet):
    x = np.linspace(0, 1, 300)
    f, g = gauss(x, 0.25, 0.04), 2.0 * gauss(x, 0.72, 0.07)
    di = interpolator()(x, f, x, g, neighbor=6)
    q = np.linspace(0, 1, 300)
    top = 1.05 * g.max()
    rows = [[plot_1d(q, (1 - t) * np.interp(q, x, f) + t * np.interp(q, x, g), top=top) for t in TIMES],
            [plot_1d(q, di.evaluate(t, q), top=top) for t in TIMES]]
    write_png(os.path.join(out, "fig2_two_gaussians.png"),
              contact_sheet(rows, ["linear", "displacement"], LABELS, title="figure 2: two gaussians"))


def figure5(out, write_png, contact_sheet):
    x = np.linspace(0, 1, 300)
    f, g = 1.0 + gauss(x, 0.3, 0.04), 1.0 + gauss(x, 0.7, 0.04)
    q = np.linspace(0, 1, 300)
    top = 2.1
    rows = [[plot_1d(q, (1 - t) * np.interp(q, x, f) + t * np.interp(q, x, g), top=top) for t in TIMES]]
    for bands in (1, 2, 3):
        di = interpolator()(x, f, x, g, neighbor=6, bands=bands)
        rows.append([plot_1d(q, di.evaluate(t, q), top=top) for t in TIMES])
    write_png(os.path.join(out, "fig5_bands.png"),
              contact_sheet(rows, ["linear", "1 band", "2 bands", "3 bands"], LABELS, title="figure 5: a bump on a constant"))


def figure7(out, write_png, contact_sheet, size=140):
    pts = grid_points(size)
    for name, f, g, neighbor in figure7_inputs(size):
        t0 = time.perf_counter()
        di = interpolator()(pts, f.ravel(), pts, g.ravel(), neighbor=neighbor)
        frames = [di.evaluate(t, pts).reshape(size, size) for t in TIMES]
        top = max(f.max(), g.max())
        rows = [[grey((1 - t) * f + t * g, top) for t in TIMES], [grey(h, top) for h in frames]]
        write_png(os.path.join(out, f"fig7_{name}.png"),
                  contact_sheet(rows, ["linear", "displacement"], LABELS, title=f"figure 7: {name}"))
        res = max(max(r[2], r[3]) for r in di.fit_residuals)
        print(f"fig7 {name}: fit + transport + 5 frames {time.perf_counter() - t0:.1f} s, "
              f"worst RBF residual {100 * res:.2f} % of |f|", flush=True)


def main(argv=None):
    from common import contact_sheet, write_png, figure_args
    args, out = figure_args(__doc__.splitlines()[0], "figures", "small grids", argv)
    figure2(out, write_png, contact_sheet)
    figure5(out, write_png, contact_sheet)
    figure7(out, write_png, contact_sheet, size=40 if args.quick else 140)
    print(f"figures written to {os.path.abspath(out)}")


if __name__ == "__main__":
    main()
