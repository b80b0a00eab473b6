"""DOTmark-style problems (Schrieber, Schuhmacher and Gottschlich 2017): pairs of grey
images on an n x n grid, masses = intensities, squared Euclidean cost in pixel units; and
the benchmark of our solver on them beside POT.

    python bench/dotmark.py [--sizes 32 64 128 256] [--pot-max 128]

The classes are generated here, with DOTmark's names (its image files are not in this
repository): WhiteNoise, GRFrough / GRFmoderate / GRFsmooth (Gaussian random fields of three
correlation lengths, shifted to be non-negative), LogGRF, LogitGRF, CauchyDensity (mixtures
of Cauchy bumps) and Shapes (filled shapes on black: most bins are zero). Each row is one
pair of a class at one size (seeded), certified by the independent check of
bench/transport.py.
"""
import argparse
import os
import sys

import numpy as np

CLASSES = ["WhiteNoise", "GRFrough", "GRFmoderate", "GRFsmooth", "LogGRF", "LogitGRF", "CauchyDensity", "Shapes"]


def _grf(size, rng, correlation):
    """A Gaussian random field, unit variance, correlation length `correlation` pixels."""
    noise = rng.normal(size=(size, size))
    k = np.fft.fftfreq(size)
    kk = k[:, None] ** 2 + k[None, :] ** 2
    field = np.real(np.fft.ifft2(np.fft.fft2(noise) * np.exp(-2 * (np.pi * correlation) ** 2 * kk)))
    return (field - field.mean()) / max(field.std(), 1e-300)


def image(kind, size, rng):
    """One non-negative image of the class, (size, size), total mass 1."""
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    if kind == "WhiteNoise":
        img = rng.random((size, size))
    elif kind.startswith("GRF"):
        corr = {"GRFrough": size / 64, "GRFmoderate": size / 16, "GRFsmooth": size / 4}[kind]
        g = _grf(size, rng, corr)
        img = g - g.min()
    elif kind == "LogGRF":
        img = np.exp(_grf(size, rng, size / 16))
    elif kind == "LogitGRF":
        img = 1.0 / (1.0 + np.exp(-2.0 * _grf(size, rng, size / 16)))
    elif kind == "CauchyDensity":
        img = np.zeros((size, size))
        for _ in range(int(rng.integers(2, 6))):
            cx, cy = rng.random(2) * size
            s = size * (0.02 + 0.1 * rng.random())
            img += rng.random() / (1.0 + ((xx - cx) ** 2 + (yy - cy) ** 2) / s ** 2) ** 1.5
    elif kind == "Shapes":
        img = np.zeros((size, size))
        for _ in range(int(rng.integers(1, 4))):
            cx, cy = (0.2 + 0.6 * rng.random(2)) * size
            r = size * (0.05 + 0.15 * rng.random())
            if rng.random() < 0.5:
                img[(xx - cx) ** 2 + (yy - cy) ** 2 < r * r] = 1.0
            else:
                img[(np.abs(xx - cx) < r) & (np.abs(yy - cy) < 0.6 * r)] = 1.0
    else:
        raise ValueError(f"unknown class {kind!r}")
    # 2^20 grey levels: numpy 1.26 and 2.x compute the fields above to within a few ulps of
    # each other (their FFTs and powers round differently), and the integer levels make the
    # two environments' pairs the same to the bit (their integer sums are exact).
    img = np.rint(img * (2.0 ** 20 / img.max()))
    return img.ravel() / img.sum()


def problem(kind, size, seed=0):
    """Grid points (pixel centres, pixel units) and the masses of two images of a class."""
    rng = np.random.default_rng([seed, size, CLASSES.index(kind)])
    yy, xx = np.mgrid[0:size, 0:size] + 0.5
    pts = np.column_stack([xx.ravel(), yy.ravel()])
    return pts, image(kind, size, rng), image(kind, size, rng)


def main():
    if os.environ.get("MALLOC_MMAP_THRESHOLD_") is None:  # as in bench/transport.py
        os.environ["MALLOC_MMAP_THRESHOLD_"] = "131072"
        os.execv(sys.executable, [sys.executable] + sys.argv)
    import gc

    import ot

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from common import earlier_rows, interleaved, measure, memory_latency, write_json
    from transport import certify
    from displacement_interpolation.core import transport as tr

    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[32, 64, 128, 256])
    ap.add_argument("--classes", nargs="+", default=CLASSES)
    ap.add_argument("--pot-max", type=int, default=64,
                    help="largest side for POT ot.emd (dense; on these lattices POT takes up to ~40 s at 64^2)")
    ap.add_argument("--repeats", type=int, default=5,
                    help="timed runs of ours per pair up to 128^2 (min reported), round-robin over the pairs of a "
                         "size: one identical solve here varies by up to ~40 %% between minutes")
    ap.add_argument("--repeats-256", type=int, default=3,
                    help="the same at 256^2 (a solve takes seconds there; 512^2 is timed by one run)")
    ap.add_argument("--extra-seeds", type=int, nargs="*", default=[1, 2],
                    help="more pairs of every class at --extra-size (1 thread): one seed is one pair, not a class")
    ap.add_argument("--extra-size", type=int, default=128)
    ap.add_argument("--merge", action="store_true",
                    help="replace only the rows of --sizes x --classes in the existing results file")
    args = ap.parse_args()
    rows, broken = [], []

    def ours(a, b, pts, threads, checked=None):
        """Our solve of one pair, its memory measured, certified over all pairs; timed by one run
        (replaced by the round-robin timing where there is one). `checked`: an earlier solve of
        the pair and its certificate, which carries over when this plan and these duals are
        the same to the bit (the thread count does not change them; the check takes minutes
        at 512²)."""
        gc.collect()
        res, secs, mb = measure(lambda: tr.solve(a, b, pts, pts, threads=threads))
        same = checked is not None and all(np.array_equal(getattr(res, k), getattr(checked[0], k))
                                           for k in ("source", "target", "mass", "u", "v"))
        worst, failures = checked[1] if same else certify("grid", res, pts, pts, a, b)
        return res, {"min": secs, "median": secs, "runs": 1, "peak_mb": mb, "pivots": res.iterations,
                     "rounds": res.rounds, "cost": float(res.cost), "certificate_worst": worst, "failures": failures,
                     "certificate": "that of the 1-thread solve (the same plan and duals)" if same else "checked"}

    def time_round_robin(entries, runs):
        """entries: (result dict of ours, a, b, pts, threads); their times become the min and median
        of `runs` more runs, round-robin over all entries."""
        if runs <= 1:
            return
        gc.collect()
        fns = [lambda a=a, b=b, pts=pts, t=t: tr.solve(a, b, pts, pts, threads=t) for _, a, b, pts, t in entries]
        for (out, *_), times in zip(entries, interleaved(fns, runs)):
            out.update(times)

    kept = earlier_rows("dotmark", lambda r: r["size"] in args.sizes and r["class"] in args.classes) if args.merge else []
    # Seed 0 is the pair of each class in the main table; --extra-seeds add pairs at one size.
    print(f"{'class':<14}{'size':>5} | {'ours 1t s':>9}{'2t s':>8}{'MB':>6}{'pivots':>9}{'cert':>8} | {'POT s':>8}{'MB':>7}"
          f"{'x 1t':>7} | cost rel diff")
    for size in args.sizes:
        size_rows, timed = [], []
        for kind in args.classes:
            pts, a, b = problem(kind, size)
            row = {"class": kind, "size": size, "bins": size * size, "zero_bins": int((a == 0).sum() + (b == 0).sum())}
            checked = None
            for threads in (1, 2):
                res, row[f"ours_{threads}t"] = ours(a, b, pts, threads, checked)
                checked = checked or (res, (row["ours_1t"]["certificate_worst"], row["ours_1t"]["failures"]))
                timed.append((row[f"ours_{threads}t"], a, b, pts, threads))
                broken += [f"{kind} {size}^2 ({threads} thread): {f}" for f in row[f"ours_{threads}t"]["failures"]]
            if size <= args.pot_max:
                gc.collect()
                cost, secs, mb = measure(lambda: float(ot.emd2(a, b, ot.dist(pts, pts), numItermax=10**9)))
                row["pot_emd"] = {"seconds": secs, "runs": 1, "peak_mb": mb, "cost": cost}
                row["cost_rel_diff"] = abs(row["ours_1t"]["cost"] - cost) / cost
            size_rows.append(row)
        time_round_robin(timed, args.repeats if size <= 128 else args.repeats_256 if size <= 256 else 1)
        latency = memory_latency()  # the machine's state when these rows were timed
        for row in size_rows:
            row["memory_latency_ns"] = latency
        for row in size_rows:
            kind = row["class"]
            rows.append(row)
            o1, pot = row["ours_1t"], row.get("pot_emd")
            cert = min(o1["certificate_worst"], row["ours_2t"]["certificate_worst"])
            tail = (f"{pot['seconds']:8.2f}{pot['peak_mb']:7.0f}{pot['seconds'] / o1['min']:7.1f} | {row['cost_rel_diff']:.1e}"
                    if pot else f"{'–':>8}{'':>7}{'':>7} |")
            print(f"{kind:<14}{size:>5} | {o1['min']:9.2f}{row['ours_2t']['min']:8.2f}{o1['peak_mb']:6.0f}"
                  f"{o1['pivots']:9d}{cert:8.0e} | {tail}", flush=True)
            write_json("dotmark", {"rows": kept + rows, "certificate_failures": broken}, quiet=True)
    if args.extra_size in args.sizes:
        extra, timed = [], []
        for seed in args.extra_seeds:
            for kind in args.classes:
                pts, a, b = problem(kind, args.extra_size, seed)
                _, o1 = ours(a, b, pts, 1)
                timed.append((o1, a, b, pts, 1))
                extra.append({"class": kind, "size": args.extra_size, "seed": seed, "bins": args.extra_size ** 2,
                              "zero_bins": int((a == 0).sum() + (b == 0).sum()), "ours_1t": o1})
                broken += [f"{kind} {args.extra_size}^2 seed {seed}: {f}" for f in o1["failures"]]
        time_round_robin(timed, args.repeats)
        for row in extra:
            o1 = row["ours_1t"]
            rows.append(row)
            print(f"{row['class']:<14}{args.extra_size:>5} seed {row['seed']} | {o1['min']:9.2f}{'':8}{o1['peak_mb']:6.0f}"
                  f"{o1['pivots']:9d}{o1['certificate_worst']:8.0e}", flush=True)
        write_json("dotmark", {"rows": kept + rows, "certificate_failures": broken}, quiet=True)
    order = {c: k for k, c in enumerate(CLASSES)}
    rows = sorted(kept + rows, key=lambda r: (r["size"], r.get("seed", 0), order.get(r["class"], 99)))
    write_json("dotmark", {"rows": rows, "certificate_failures": broken})
    if broken:
        print("CERTIFICATE VIOLATED:\n  " + "\n  ".join(broken))
        sys.exit(1)


if __name__ == "__main__":
    main()
