"""Exact transport: our native network simplex against POT on the same problems, one process.

    python bench/transport.py [--sizes 1000 2000 4000 8000] [--quick]

POT ot.emd (dense, numItermax high enough to reach the optimum; its cost matrix counts in
its memory since it needs one) and POT ot.emd2_lazy (costs from coordinates) are run on
the same inputs, alternating with ours. Prints seconds, peak MB, pivots and cost agreement.
"""
import argparse
import gc
import os
import sys

import numpy as np
import ot

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import machine, measure, write_json  # noqa: E402

from displacement_interpolation.core import transport as tr  # noqa: E402


def unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def problem(kind, n, rng):
    m = n
    if kind == "n!=m":
        m = int(n * 1.25)
    if kind == "sphere":
        x, y = unit(rng.normal(size=(n, 3))), unit(rng.normal(size=(m, 3)))
    else:
        x, y = rng.random((n, 2)), rng.random((m, 2))
    a, b = np.full(n, 1.0 / n), np.full(m, 1.0 / m)
    if kind == "random masses":
        a, b = rng.random(n) + 0.01, rng.random(m) + 0.01
        a, b = a / a.sum(), b / b.sum()
    return x, y, a, b


def run_ours(kind, x, y, a, b):
    metric = "sphere" if kind == "sphere" else "sqeuclidean"
    res = tr.solve(a, b, x, y, metric=metric)
    return res.cost, res.iterations


def run_pot_dense(kind, x, y, a, b):
    C = tr.cost_matrix(x, y, metric="sphere") if kind == "sphere" else ot.dist(x, y)
    cost, log = ot.emd2(a, b, C, numItermax=10**9, log=True)
    return float(cost), None


def run_pot_lazy(kind, x, y, a, b):
    if kind == "sphere":
        return None, None  # emd2_lazy only knows Euclidean-type metrics
    cost = ot.emd2_lazy(x, y, a, b, metric="sqeuclidean", numItermax=10**9, return_matrix=False)
    cost = cost[0] if isinstance(cost, tuple) else cost
    return float(cost), None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000, 8000])
    ap.add_argument("--kinds", nargs="+", default=["uniform 2D", "random masses", "n!=m", "sphere"])
    ap.add_argument("--no-lazy", action="store_true", help="skip POT emd2_lazy (slow)")
    ap.add_argument("--out", default="transport.json")
    args = ap.parse_args()
    rows = []
    print(f"{'problem':<14}{'n':>7} | {'ours s':>8}{'MB':>7}{'pivots':>9} | {'POT emd s':>10}{'MB':>8}"
          f"{'x':>7}{'mem x':>7} | {'lazy s':>8}{'MB':>7}{'x':>7} | cost rel diff")
    for kind in args.kinds:
        for n in args.sizes:
            rng = np.random.default_rng(n)
            x, y, a, b = problem(kind, n, rng)
            row = {"problem": kind, "n": n, "m": len(b)}
            solvers = [("ours", run_ours), ("pot_emd", run_pot_dense)]
            if not args.no_lazy:
                solvers.append(("pot_lazy", run_pot_lazy))
            for name, fn in solvers:
                gc.collect()
                (cost, pivots), secs, mb = measure(fn, kind, x, y, a, b)
                row[name] = {"seconds": secs, "peak_mb": mb, "cost": cost, "pivots": pivots}
            ours, dense = row["ours"], row["pot_emd"]
            lazy = row.get("pot_lazy", {"seconds": float("nan"), "peak_mb": float("nan"), "cost": None})
            row["speedup_vs_emd"] = dense["seconds"] / ours["seconds"]
            row["memory_ratio_vs_emd"] = ours["peak_mb"] / max(dense["peak_mb"], 1e-9)
            row["cost_rel_diff_emd"] = abs(ours["cost"] - dense["cost"]) / dense["cost"]
            if lazy["cost"] is not None:
                row["speedup_vs_lazy"] = lazy["seconds"] / ours["seconds"]
                row["cost_rel_diff_lazy"] = abs(ours["cost"] - lazy["cost"]) / lazy["cost"]
            rows.append(row)
            lz = (f"{lazy['seconds']:8.2f}{lazy['peak_mb']:7.0f}{row.get('speedup_vs_lazy', float('nan')):7.1f}"
                  if lazy["cost"] is not None else f"{'n/a':>8}{'':>7}{'':>7}")
            print(f"{kind:<14}{n:>7} | {ours['seconds']:8.2f}{ours['peak_mb']:7.1f}{ours['pivots']:9d} | "
                  f"{dense['seconds']:10.2f}{dense['peak_mb']:8.0f}{row['speedup_vs_emd']:7.1f}"
                  f"{1 / max(row['memory_ratio_vs_emd'], 1e-9):7.0f} | {lz} | {row['cost_rel_diff_emd']:.1e}", flush=True)
    write_json(args.out, {"machine": machine(), "rows": rows})


if __name__ == "__main__":
    main()
