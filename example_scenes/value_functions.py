"""The paper's value-function example (§5.3, Fig. 11 and 12): an oriented particle steers
(position, heading, turn rate: a 4-D state) to a target square past an obstacle square.
Value functions are computed for the target and obstacle on the left (A) and on the right
(B); displacement interpolation gives one for any placement in between without solving for
it. The baseline is the value function of the linearly interpolated reward (two
half-targets, two half-obstacles).

    python example_scenes/value_functions.py --out out        (bpy module, for PNG writing)

  value_functions/fig11_paths.png   top views: paths under reward A, reward B, and half way
                                    under ours, under linear reward interpolation and under
                                    the reference (target and obstacle solved in between)
  value_functions/fig12_scores.png  score against t (100 %: the reference policy)
  value_functions/fig12.json        the numbers
"""
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)


def top_view(paths, placement, half_width, size=170):
    """Paths (steps, particles, 4) over the unit square, target green, obstacle red."""
    img = np.ones((size, size, 4), np.float32)

    def square(c, colour):
        x0, x1 = [int((c[0] + s * half_width) * (size - 1)) for s in (-1, 1)]
        y0, y1 = [int((1 - c[1] - s * half_width) * (size - 1)) for s in (1, -1)]
        img[max(y0, 0):y1 + 1, max(x0, 0):x1 + 1, :3] = colour

    square(placement.target, (0.55, 0.85, 0.55))
    square(placement.obstacle, (0.9, 0.5, 0.45))
    for k in range(paths.shape[1]):
        xs, ys = paths[:, k, 0] * (size - 1), (1 - paths[:, k, 1]) * (size - 1)
        for a in range(len(xs) - 1):
            n = int(max(abs(xs[a + 1] - xs[a]), abs(ys[a + 1] - ys[a]))) + 2
            for s in np.linspace(0, 1, n):
                img[int(round(ys[a] + s * (ys[a + 1] - ys[a]))), int(round(xs[a] + s * (xs[a + 1] - xs[a]))), :3] = 0.15
    img[[0, -1], :, :3] = 0.3
    img[:, [0, -1], :3] = 0.3
    return img


def main(argv=None):
    from common import contact_sheet, labelled, module, plot_curves, write_png, figure_args
    args, out = figure_args(__doc__.splitlines()[0], "value_functions", "fewer particles", argv)
    vf = module("core.value_functions")
    t0 = time.perf_counter()
    times = (0.0, 0.25, 0.5, 0.75, 1.0) if args.quick else (0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0)
    run = vf.validation(times=times, particles=12 if args.quick else 40)
    print(f"value functions: value iteration, interpolation and {len(times)} rollouts in "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    rows = {r["t"]: r for r in run["rows"]}
    hw = run["world"].half_width
    a, b = run["placements"]
    half = rows[0.5]
    panels = [labelled(top_view(rows[0.0]["paths"]["reference"], a, hw), "reward a"),
              labelled(top_view(rows[1.0]["paths"]["reference"], b, hw), "reward b"),
              labelled(top_view(half["paths"]["ours"], half["placement"], hw), "ours"),
              labelled(top_view(half["paths"]["linear reward"], half["placement"], hw), "linear reward"),
              labelled(top_view(half["paths"]["reference"], half["placement"], hw), "reference")]
    write_png(os.path.join(out, "fig11_paths.png"),
              contact_sheet([panels], title="figure 11: paths, and half way (target, obstacle in between)"))
    ts = [r["t"] for r in run["rows"]]
    plot = plot_curves([("ours", ts, [r["ours"] for r in run["rows"]]),
                        ("linear reward", ts, [r["linear_reward"] for r in run["rows"]])], (0, 1), (0, 105),
                       width=420, title="score, % of the reference", legend="bottom")
    write_png(os.path.join(out, "fig12_scores.png"), plot)
    with open(os.path.join(out, "fig12.json"), "w") as fh:
        json.dump([{"t": r["t"], "ours": r["ours"], "linear_reward": r["linear_reward"]} for r in run["rows"]], fh,
                  indent=1)
    for r in run["rows"]:
        print(f"  t={r['t']:.3f}: score ours {r['ours']:.1f} %, linear reward {r['linear_reward']:.1f} %", flush=True)
    print(f"value-function figures written to {os.path.abspath(out)}")


if __name__ == "__main__":
    main()
