"""The paper's BRDF validation (§5.2, Fig. 8 and 9): two Ashikhmin-Shirley brushed metals
that differ only in their anisotropy angle (0 and 60 degrees), one slice (light 45 degrees
above the surface), interpolated by linear blending and by displacement interpolation on
the sphere, against the model at the interpolated angle.

    python example_scenes/brdf.py --out out        (bpy module, used for PNG writing)

  brdf/fig8_slices.png   rows linear / ours / reference, t = 0, 1/4, 1/2, 3/4, 1: the
                         outgoing hemisphere seen from above (log scale). Linear shows two
                         highlights half way; ours turns the highlight as the model does.
  brdf/fig9_w2.png       left: W2 to the reference, ours and linear; right: W2 of ours to
                         either input over W2 between them (the straight lines t and 1 - t)
  brdf/fig9.json         the numbers
"""
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

TIMES = (0.0, 0.25, 0.5, 0.75, 1.0)
LABELS = ["t=0", "t=1/4", "t=1/2", "t=3/4", "t=1"]


def disc_directions(size):
    """Directions of the upper hemisphere seen from above (orthographic), row-major."""
    yy, xx = (np.mgrid[0:size, 0:size] + 0.5) / size * 2 - 1
    inside = xx ** 2 + yy ** 2 < 1
    z = np.sqrt(np.clip(1 - xx ** 2 - yy ** 2, 0, 1))
    return np.column_stack([xx.ravel(), -yy.ravel(), z.ravel()]), inside.ravel()


def heat(values, inside, size, top):
    v = np.clip(np.log1p(np.maximum(values, 0)) / np.log1p(top), 0, 1)
    rgb = np.stack([np.clip(1.8 * v, 0, 1), np.clip(1.8 * v - 0.6, 0, 1), np.clip(3 * v - 2, 0, 1)], 1)
    rgb[~inside] = 1.0
    return np.concatenate([rgb, np.ones((rgb.shape[0], 1))], 1).reshape(size, size, 4).astype(np.float32)


def main(argv=None):
    from common import contact_sheet, module, plot_curves, write_png, figure_args
    args, out = figure_args(__doc__.splitlines()[0], "brdf", "fewer samples", argv)
    brdf = module("core.brdf")
    t0 = time.perf_counter()
    v = brdf.anisotropic_validation(times=(0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875),
                                    samples=800 if args.quick else 2000)
    print(f"brdf: fit, transport and W2 curves in {time.perf_counter() - t0:.1f} s", flush=True)
    size = 48 if args.quick else 140
    q, inside = disc_directions(size)
    qs = q[inside]
    angles = (0.0, 60.0)

    def image(values):
        full = np.zeros(len(q))
        full[inside] = values
        return heat(full, inside, size, top)

    a, b = v["model"](angles[0], qs), v["model"](angles[1], qs)
    top = max(a.max(), b.max())
    rows = [[image((1 - t) * a + t * b) for t in TIMES],
            [image(v["slices"].at(t, qs)) for t in TIMES],
            [image(v["model"]((1 - t) * angles[0] + t * angles[1], qs)) for t in TIMES]]
    write_png(os.path.join(out, "fig8_slices.png"),
              contact_sheet(rows, ["linear", "ours", "reference"], LABELS, title="figure 8: a brushed metal turns"))
    ts = [r["t"] for r in v["rows"]]
    err = plot_curves([("ours", ts, [r["w2_ours"] for r in v["rows"]]),
                       ("linear", ts, [r["w2_linear"] for r in v["rows"]])], (0, 1),
                      (0, 1.1 * max(r["w2_linear"] for r in v["rows"])), title="W2 to the reference")
    lin = plot_curves([("to input a", ts, [r["log_to_a"] for r in v["rows"]]),
                       ("to input b", ts, [r["log_to_b"] for r in v["rows"]]),
                       ("t", [0, 1], [0, 1])], (0, 1), (0, 1), title="W2 to the inputs / W2(a, b)",
                      legend="bottom")
    write_png(os.path.join(out, "fig9_w2.png"), contact_sheet([[err, lin]], gap=8))
    with open(os.path.join(out, "fig9.json"), "w") as fh:
        json.dump({"rows": v["rows"], "w2_inputs": v["w2_inputs"], "fit_residuals": v["fit_residuals"]}, fh, indent=1)
    for r in v["rows"]:
        print(f"  t={r['t']:.3f}: W2 to the reference ours {r['w2_ours']:.4f}, linear {r['w2_linear']:.4f} "
              f"({r['ratio']:.2f}x); W2 to a, b over W2(a, b) {r['log_to_a']:.3f}, {r['log_to_b']:.3f}; "
              f"energy {r['energy']:.3f} of linear", flush=True)
    print(f"brdf figures written to {os.path.abspath(out)}")


if __name__ == "__main__":
    main()
