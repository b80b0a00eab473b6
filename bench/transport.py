"""Exact transport: our native network simplex against POT on the same problems, one process.

    python bench/transport.py [--sizes 8000 16000 ...] [--kinds ...] [--quick]

POT ot.emd (dense, numItermax high enough to reach the optimum; its cost matrix counts in
its memory since it needs one) and POT ot.emd2_lazy (costs from coordinates) are run on
the same inputs, alternating with ours, up to the sizes where they fit in memory and
finish in minutes (--pot-max, --lazy-max). POT's network simplex runs on one thread; ours
is timed on 1 thread (the like-for-like column) and on 2 threads (this machine's cores,
its pricing passes are parallel), min and median of --repeats runs. Every one of our
results is certified over all pairs by the solver (it returns only then) and checked again
here independently; a violated certificate fails the run (exit status 1). Prints seconds,
peak MB, pivots, and the fitted scaling exponent t ~ n^k per problem and solver.

Peak memory is the RSS growth sampled in this process; glibc's adaptive mmap threshold
would let one solver reuse pages another freed, so the script runs with a fixed threshold
(large blocks are mapped and unmapped, and show up in RSS while they live).
"""
import argparse
import gc
import os
import sys

if __name__ == "__main__" and os.environ.get("MALLOC_MMAP_THRESHOLD_") is None:
    # See the docstring; glibc reads it at start, so the script restarts itself with it.
    os.environ["MALLOC_MMAP_THRESHOLD_"] = "131072"
    os.execv(sys.executable, [sys.executable] + sys.argv)

import numpy as np
import ot

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import measure, repeat, write_json  # noqa: E402

from displacement_interpolation.core import transport as tr  # noqa: E402


def unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def problem(kind, n, rng):
    m = n
    if kind == "n!=m":
        m = int(n * 1.25)
    if kind == "sphere":
        x, y = unit(rng.normal(size=(n, 3))), unit(rng.normal(size=(m, 3)))
    elif kind == "ring->blobs":
        # Two different shapes: the optimal map is far from the identity everywhere.
        t = rng.random(n) * 2 * np.pi
        x = np.c_[np.cos(t), np.sin(t)] * (1 + 0.05 * rng.normal(size=(n, 1)))
        h = m // 2
        y = np.r_[rng.normal(size=(h, 2)) * 0.2 + [-1.5, 0.3], rng.normal(size=(m - h, 2)) * 0.3 + [1.2, -0.4]]
    else:
        x, y = rng.random((n, 2)), rng.random((m, 2))
    a, b = np.full(n, 1.0 / n), np.full(m, 1.0 / m)
    if kind == "random masses":
        a, b = rng.random(n) + 0.01, rng.random(m) + 0.01
        a, b = a / a.sum(), b / b.sum()
    return x, y, a, b


def run_ours(kind, x, y, a, b, threads):
    metric = "sphere" if kind == "sphere" else "sqeuclidean"
    return tr.solve(a, b, x, y, metric=metric, threads=threads)


def certify(kind, res, x, y, a, b):
    """transport.verify (numpy/scipy, not our solver) over all pairs: (the worst dual
    violation relative to the problem's scale, negative when every constraint holds with
    room to spare; the failures it names)."""
    cert = tr.verify(res, a, b, x, y, metric="sphere" if kind == "sphere" else "sqeuclidean")
    return -cert.dual_violation, cert.failures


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


KINDS = ["uniform 2D", "random masses", "ring->blobs", "n!=m", "sphere"]


def fit_exponent(ns, secs):
    """Least-squares slope of log t against log n (needs two sizes)."""
    ns, secs = np.asarray(ns, float), np.asarray(secs, float)
    ok = np.isfinite(secs) & (secs > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns[ok]), np.log(secs[ok]), 1)[0])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[8000, 16000, 32000, 64000, 100000])
    ap.add_argument("--kinds", nargs="+", default=KINDS)
    ap.add_argument("--pot-max", type=int, default=8000, help="largest n for POT ot.emd (dense: ~41 B per arc)")
    ap.add_argument("--pot-max-for", nargs="*", default=["uniform 2D=16000"],
                    help="per-problem caps for POT ot.emd (kind=n)")
    ap.add_argument("--lazy-max", type=int, default=8000, help="largest n for POT emd2_lazy")
    ap.add_argument("--ours-max", nargs="*", default=["random masses=100000", "sphere=32000", "ring->blobs=64000",
                                                      "n!=m=32000"],
                    help="per-problem size caps for our solver (kind=n)")
    ap.add_argument("--repeats", type=int, default=2, help="runs of ours per size up to 16k (1 above)")
    ap.add_argument("--quick", action="store_true", help="sizes 1000 2000 4000 only")
    ap.add_argument("--out", default="transport")
    ap.add_argument("--merge", action="store_true",
                    help="replace only the rows of --kinds in the existing results file (a rerun of some problems)")
    args = ap.parse_args()
    if args.quick:
        args.sizes = [1000, 2000, 4000]
    caps = {k: int(v) for k, v in (item.rsplit("=", 1) for item in args.ours_max)}
    caps_pot = {k: int(v) for k, v in (item.rsplit("=", 1) for item in args.pot_max_for)}
    rows, broken, kept = [], [], []
    if args.merge:
        from common import earlier_rows
        kept = earlier_rows(args.out, lambda r: r["problem"] in args.kinds)
    print(f"{'problem':<14}{'n':>7} | {'ours 1t s':>9}{'2t s':>7}{'MB':>7}{'pivots':>9}{'cert':>9} | {'POT emd s':>10}{'MB':>8}"
          f"{'x 1t':>7}{'mem x':>7} | {'lazy s':>8}{'MB':>7}{'x 1t':>7} | cost rel diff")
    nan = float("nan")
    for kind in args.kinds:
        for n in args.sizes:
            if n > caps.get(kind, 10**9):
                continue
            rng = np.random.default_rng(n)
            x, y, a, b = problem(kind, n, rng)
            row = {"problem": kind, "n": n, "m": len(b)}
            for threads in (1, 2):
                gc.collect()
                runs = args.repeats if n <= 16000 else 1
                (res, times), _, mb = measure(lambda: repeat(lambda: run_ours(kind, x, y, a, b, threads), runs))
                worst, failures = certify(kind, res, x, y, a, b)
                row[f"ours_{threads}t"] = {**times, "peak_mb": mb, "cost": float(res.cost),
                                           "pivots": res.iterations, "certificate_worst": worst, "failures": failures}
                broken += [f"{kind} {n} ({threads} thread): {f}" for f in failures]
            row["ours"] = {**row["ours_1t"], "seconds": row["ours_1t"]["min"]}
            solvers = []
            if n <= caps_pot.get(kind, args.pot_max):
                solvers.append(("pot_emd", run_pot_dense))
            if n <= args.lazy_max and kind != "sphere":
                solvers.append(("pot_lazy", run_pot_lazy))
            for name, fn in solvers:
                gc.collect()
                (cost, pivots), secs, mb = measure(fn, kind, x, y, a, b)
                row[name] = {"seconds": secs, "runs": 1, "peak_mb": mb, "cost": cost, "pivots": pivots}
            ours = row["ours"]
            for name, tag in (("pot_emd", "emd"), ("pot_lazy", "lazy")):
                other = row.get(name)
                if other and other["cost"] is not None:
                    row[f"speedup_vs_{tag}"] = other["seconds"] / ours["seconds"]
                    row[f"cost_rel_diff_{tag}"] = abs(ours["cost"] - other["cost"]) / other["cost"]
                    row[f"memory_ratio_vs_{tag}"] = ours["peak_mb"] / max(other["peak_mb"], 1e-9)
            rows.append(row)
            dense = row.get("pot_emd")
            lazy = row.get("pot_lazy")
            dz = (f"{dense['seconds']:10.2f}{dense['peak_mb']:8.0f}{row['speedup_vs_emd']:7.1f}"
                  f"{1 / max(row['memory_ratio_vs_emd'], 1e-9):7.0f}" if dense else f"{'–':>10}{'':>8}{'':>7}{'':>7}")
            lz = (f"{lazy['seconds']:8.2f}{lazy['peak_mb']:7.0f}{row['speedup_vs_lazy']:7.1f}"
                  if lazy and lazy["cost"] is not None else f"{'–':>8}{'':>7}{'':>7}")
            diff = max(row.get("cost_rel_diff_emd", 0.0), row.get("cost_rel_diff_lazy", 0.0)) if (dense or lazy) else nan
            print(f"{kind:<14}{n:>7} | {ours['seconds']:9.2f}{row['ours_2t']['min']:7.2f}{ours['peak_mb']:7.1f}"
                  f"{ours['pivots']:9d}{min(ours['certificate_worst'], row['ours_2t']['certificate_worst']):9.0e} | "
                  f"{dz} | {lz} | {diff:.1e}", flush=True)
            write_json(args.out, {"rows": kept + rows, "certificate_failures": broken}, quiet=True)  # keep partial runs
    rows = sorted(kept + rows, key=lambda r: (KINDS.index(r["problem"]) if r["problem"] in KINDS else 99, r["n"]))
    exponents = {}
    for kind in dict.fromkeys(r["problem"] for r in rows):
        for name in ("ours_1t", "ours_2t", "pot_emd", "pot_lazy"):
            pts = [(r["n"], r[name].get("min", r[name].get("seconds"))) for r in rows if r["problem"] == kind and name in r]
            if len(pts) >= 2:
                exponents[f"{kind} / {name}"] = fit_exponent(*zip(*pts))
    print("scaling exponent k in t ~ n^k:")
    for key, k in exponents.items():
        print(f"  {key:<28} {k:5.2f}")
    write_json(args.out, {"rows": rows, "exponents": exponents, "certificate_failures": broken})
    if broken:
        print("CERTIFICATE VIOLATED:\n  " + "\n  ".join(broken))
        sys.exit(1)


if __name__ == "__main__":
    main()
