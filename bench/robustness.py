"""What users bring, timed: degenerate geometry (coincident points, a lattice, one source,
sets on a line, a plane or a circle), few sources against many targets, a time limit on a
long solve, and the memory estimate against the measured peak from 1k to 1M points. Each
solve is checked by transport.verify (over all pairs; by the lifted nearest-neighbour query
past 2^28 pairs)."""
import argparse
import os
import subprocess
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import measure, memory_latency, write_json  # noqa: E402

from displacement_interpolation.core import transport as tr  # noqa: E402


def degenerate_cases(rng):
    """(name, a, b, x, y, target seconds from issue 25)."""
    n = 10000
    yield "10k sources at one point -> 10k random targets", np.full(n, 1 / n), np.full(n, 1 / n), np.zeros((n, 2)), \
        rng.random((n, 2)), 2.0
    m = 50000
    yield "50k sources on a 4x4 lattice -> 50k random targets", np.full(m, 1 / m), np.full(m, 1 / m), \
        rng.integers(0, 4, (m, 2)).astype(float), rng.random((m, 2)) * 4, 10.0
    yield "1 source -> 100k random targets", np.ones(1), np.full(100000, 1e-5), np.zeros((1, 2)), \
        rng.random((100000, 2)), 2.0
    a = rng.random(16) + 0.5
    yield "16 sources -> 200k random targets", a / a.sum(), np.full(200000, 1 / 200000), rng.random((16, 2)), \
        rng.random((200000, 2)), None
    half = np.r_[np.zeros((5000, 2)), rng.random((5000, 2))]
    yield "5k coincident + 5k random sources -> 10k random targets", np.full(n, 1 / n), np.full(n, 1 / n), half, \
        rng.random((n, 2)), None
    side = (np.arange(256) + 0.5) / 256
    lattice = np.stack(np.meshgrid(side, side), -1).reshape(-1, 2)
    dot, image = np.zeros(len(lattice)), rng.random(len(lattice))
    dot[len(lattice) // 3] = 1.0
    yield "a one-dot 256² image -> a 256² image", dot, image / image.sum(), lattice, lattice, None
    yield "no mass on either side, 100k points a side", np.zeros(100000), np.zeros(100000), \
        rng.random((100000, 2)), rng.random((100000, 2)), None
    x = rng.random((20000, 2)) + 1e8
    yield "20k points offset by 1e8", np.full(20000, 1 / 20000), np.full(20000, 1 / 20000), x, \
        rng.random((20000, 2)) + 1e8, None
    k = 30000
    t = rng.random(k)
    # Sets whose spreads differ by direction: a line took 25-31 s before the balancing map.
    yield "30k sources on a tilted line -> 30k random targets", np.full(k, 1 / k), np.full(k, 1 / k), \
        np.stack([0.2 + 0.7 * t, 0.1 + 0.3 * t], 1), rng.random((k, 2)), None
    u = rng.random((k, 2))
    yield "30k sources on a tilted plane -> 30k random points in a cube", np.full(k, 1 / k), np.full(k, 1 / k), \
        np.stack([u[:, 0], u[:, 1], 0.3 * u[:, 0] + 0.6 * u[:, 1]], 1), rng.random((k, 3)), None
    # A curve: 14-16 s before the multiscale start kept the wider side's points.
    angle = 2 * np.pi * rng.random(k)
    yield "30k sources on a circle -> 30k random targets", np.full(k, 1 / k), np.full(k, 1 / k), \
        np.stack([0.5 + 0.5 * np.cos(angle), 0.5 + 0.5 * np.sin(angle)], 1), rng.random((k, 2)), None


def time_limit_case(rng):
    """max_seconds=3 on a random-masses solve of ~20 s: the whole call must end within 4 s."""
    n = 250000
    a, b = rng.random(n) + 0.1, rng.random(n) + 0.1
    x, y = rng.random((n, 2)), rng.random((n, 2))
    t0 = time.perf_counter()
    try:
        tr.solve(a / a.sum(), b / b.sum(), x, y, max_seconds=3.0)
        outcome = "finished"
    except tr.SolverLimitReached:
        outcome = "time limit"
    return {"case": f"max_seconds=3 on random masses {n // 1000}k", "seconds": time.perf_counter() - t0,
            "outcome": outcome, "target_s": 4.0}


MEMORY_CHILD = """
import sys, time, numpy as np
sys.path.insert(0, {bench!r})
from common import measure
from displacement_interpolation.core import transport as tr
n = int(sys.argv[1])
rng = np.random.default_rng(7)
x, y = rng.random((n, 2)), rng.random((n, 2))
a, b = rng.random(n) + 0.1, rng.random(n) + 0.1
a, b = a / a.sum(), b / b.sum()
res, secs, peak = measure(tr.solve, a, b, x, y)
t0 = time.perf_counter()
cert = tr.verify(res, a, b, x, y)  # over all n * n pairs, after the measured solve
print("RESULT", n, secs, peak, tr.memory_estimate(n, n, 2) / 2**20, int(cert.ok), cert.dual_violation,
      time.perf_counter() - t0, flush=True)
"""


def memory_rows(sizes):
    """Peak resident growth of a solve (fresh process each) against memory_estimate."""
    rows = []
    for n in sizes:
        out = subprocess.run([sys.executable, "-c", MEMORY_CHILD.format(bench=os.path.dirname(os.path.abspath(__file__))),
                              str(n)], capture_output=True, text=True, timeout=3600)
        line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT")]
        if not line:
            raise SystemExit(out.stdout[-2000:] + out.stderr[-2000:])
        _, _, secs, peak, estimate, ok, violation, check_secs = line[0].split()
        rows.append({"n": n, "seconds": float(secs), "peak_mb": float(peak), "estimate_mb": float(estimate),
                     "certified": ok == "1", "dual_violation": float(violation), "check_seconds": float(check_secs)})
        print(f"memory {n}: peak {float(peak):.0f} MB, estimate {float(estimate):.0f} MB ({float(secs):.1f} s), "
              f"certified {ok == '1'} (dual violation {float(violation):.1e}, checked in {float(check_secs):.1f} s)",
              flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--memory-sizes", type=int, nargs="*", default=[1000, 10000, 100000, 300000, 1000000])
    args = ap.parse_args()
    rng = np.random.default_rng(25)
    rows, failed = [], []
    latency_before = memory_latency()  # the machine's state: its shared L3 makes solves 1.5-2x slower in some hours
    for name, a, b, x, y, target in degenerate_cases(rng):
        res, secs, peak = measure(tr.solve, a, b, x, y)
        cert = tr.verify(res, a, b, x, y)
        rows.append({"case": name, "seconds": secs, "peak_mb": peak, "target_s": target, "pivots": res.iterations,
                     "certified": cert.ok, "dual_violation": cert.dual_violation})
        print(f"{name}: {secs:.2f} s, {res.iterations} pivots, {cert}", flush=True)
        if not cert.ok:
            failed.append(name)
    limit = time_limit_case(rng)
    print(f"{limit['case']}: {limit['outcome']} after {limit['seconds']:.2f} s", flush=True)
    memory = memory_rows(args.memory_sizes)
    failed += [f"random masses {m['n']} a side" for m in memory if not m["certified"]]
    write_json("robustness", {"rows": rows, "time_limit": limit, "memory": memory,
                              "memory_latency_ns": {"before": latency_before, "after": memory_latency()}})
    if failed or limit["outcome"] != "time limit":
        raise SystemExit(f"failed: {failed or limit}")


if __name__ == "__main__":
    main()
