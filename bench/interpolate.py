"""Displacement interpolation on the paper's Figure 7 inputs (140 x 140): timings.

    python bench/interpolate.py

Per example: one RBF fit (sparse NNLS, the bar is <= 10 s at <= 1 % residual), and the
whole pipeline, fit both + transport + 5 frames evaluated on the 19,600-pixel grid (bar
<= 60 s), with the linear blend's cost beside it for scale.
"""
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from common import write_json  # noqa: E402  (bench/common, before example_scenes/ is on the path)

sys.path.append(os.path.join(HERE, "..", "example_scenes"))
from figures import TIMES, figure7_inputs, grid_points  # noqa: E402

from displacement_interpolation.core.interpolate import DisplacementInterpolation, fit_rbf  # noqa: E402
from displacement_interpolation.core.manifold import make_manifold  # noqa: E402


def main(size=140):
    pts = grid_points(size)
    rows = []
    print(f"{'example':<12} | {'fit s':>6} {'resid %':>8} | {'DI total s':>10} {'of which eval s':>15} | particles")
    for name, f, g, neighbor in figure7_inputs(size):
        t0 = time.perf_counter()
        fit = fit_rbf(make_manifold("euclidean"), pts, f.ravel(), neighbor=neighbor)
        fit_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        di = DisplacementInterpolation(pts, f.ravel(), pts, g.ravel(), neighbor=neighbor)
        t1 = time.perf_counter()
        for t in TIMES:
            di.evaluate(t, pts)
        total, ev = time.perf_counter() - t0, time.perf_counter() - t1
        count = len(di.particles(0.5).mass)
        rows.append({"example": name, "fit_seconds": fit_s, "fit_residual": fit.residual,
                     "pipeline_seconds": total, "evaluate_seconds": ev, "particles": count})
        print(f"{name:<12} | {fit_s:6.2f} {100 * fit.residual:8.3f} | {total:10.2f} {ev:15.2f} | {count}", flush=True)
    write_json("interpolate", {"size": size, "runs": 1, "rows": rows})


if __name__ == "__main__":
    main()
