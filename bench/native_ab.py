"""This checkout's solver against an earlier revision's, in one process.

    python bench/native_ab.py --base REV [--sizes 256] [--classes ...] [--threads 1 2]
                              [--repeats 3] [--random 100000] [--unlike 30000] [--name native_ab]

Each DOTmark-style pair (and, with --random, one problem of random masses on uniform
points) is solved by both libraries round-robin, --repeats times, and the min of each is
kept: a slow spell of the machine costs both builds alike. The ratio is what the change
bought. bench/dotmark.py's absolute seconds move with the machine (an identical solve here
took 2.4 s and 5.1 s within the same hour, with no steal to see), its ratios do not. The
memory latency past the L2 (bench/latency_probe.c) is recorded before and after: it tells a
quick hour from a slow one. With --unlike, sets whose spreads differ by direction (a line,
a plane, a band, a circle and a sine curve of sources against uniform targets) are raced too.

Both libraries are compiled here by the same compiler as the shipped Linux wheel (zig,
native/build_wheel.py), and each is driven by its own revision's core/ (REV's imported as a
package of its own), so what is raced is the whole solve, Python included, and REV may have
another ABI. The two must agree on every optimal cost, and this checkout's plan is
certified over all pairs (transport.verify).
Results: bench/results/<name>-<env>.json (native_ab unless --name says otherwise)."""
import argparse
import importlib
import importlib.util
import io
import os
import subprocess
import sys
import tarfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "native"))
sys.path.insert(0, HERE)

import build_wheel  # noqa: E402
import dotmark  # noqa: E402
from common import environment, interleaved, memory_latency, write_json  # noqa: E402

from displacement_interpolation.core import _native, transport  # noqa: E402


def build(label, source_dir, build_dir):
    """The library of the sources in source_dir, compiled as the shipped wheel's is."""
    target = "linux-x64" if sys.platform.startswith("linux") else "host"
    out = os.path.join(build_dir, label)
    return build_wheel.compile_library(target, out, cxx="zig", sources=os.path.join(source_dir, "capi.cpp"))


def revision_sources(rev, dest):
    """native/src and core/ of git revision `rev`, unpacked under dest; returns (that folder,
    the full hash)."""
    full = subprocess.check_output(["git", "-C", ROOT, "rev-parse", "--verify", f"{rev}^{{commit}}"], text=True).strip()
    data = subprocess.check_output(["git", "-C", ROOT, "archive", "--format=tar", full, "native/src", "core"])
    folder = os.path.join(dest, full[:12])
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(folder, filter="data") if sys.version_info >= (3, 12) else tar.extractall(folder)
    return folder, full


def revision_transport(folder, library):
    """The transport module of the core/ unpacked in `folder` (a package named after it, so
    it sits beside this checkout's), its binding loading `library`."""
    name = "native_ab_base_" + os.path.basename(folder)
    spec = importlib.util.spec_from_file_location(name, os.path.join(folder, "core", "__init__.py"),
                                                  submodule_search_locations=[os.path.join(folder, "core")])
    package = importlib.util.module_from_spec(spec)
    sys.modules[name] = package
    spec.loader.exec_module(package)
    importlib.import_module(f"{name}._native").use_library(library)  # refuses a build of another ABI than its own
    return importlib.import_module(f"{name}.transport")


def unlike_spreads(n):
    """Sets whose spreads differ by direction, n equal masses a side against uniform points:
    sources on a tilted line, on a tilted plane in a cube, in a band 0.01 wide, on a circle
    and on a sine curve (curves: no linear map of the points helps them)."""
    rng = np.random.default_rng(3)
    t, u, angle = rng.random(n), rng.random((n, 2)), 2 * np.pi * rng.random(n)
    sets = {"a tilted line": (np.stack([0.2 + 0.7 * t, 0.1 + 0.3 * t], 1), rng.random((n, 2))),
            "a tilted plane in a cube": (np.stack([u[:, 0], u[:, 1], 0.3 * u[:, 0] + 0.6 * u[:, 1]], 1),
                                         rng.random((n, 3))),
            "a band 0.01 wide": (np.stack([0.01 * u[:, 0], u[:, 1]], 1), rng.random((n, 2))),
            "a circle": (np.stack([0.5 + 0.5 * np.cos(angle), 0.5 + 0.5 * np.sin(angle)], 1), rng.random((n, 2))),
            "a sine curve": (np.stack([t, 0.5 + 0.3 * np.sin(6 * t)], 1), rng.random((n, 2)))}
    for name, (x, y) in sets.items():
        yield {"class": f"sources on {name}, uniform targets", "size": n}, (np.full(n, 1 / n), np.full(n, 1 / n), x, y)


def problems(sizes, classes, random_n, unlike_n):
    for size in sizes:
        for kind in classes:
            pts, a, b = dotmark.problem(kind, size)
            yield {"class": kind, "size": size}, (a, b, pts, pts)
    if unlike_n:
        yield from unlike_spreads(unlike_n)
    if random_n:
        rng = np.random.default_rng(1)
        x, y = rng.random((random_n, 2)), rng.random((random_n, 2))
        a, b = rng.random(random_n) + 0.1, rng.random(random_n) + 0.1
        yield {"class": "random masses, uniform points", "size": random_n}, (a / a.sum(), b / b.sum(), x, y)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the git revision to race (its native/src)")
    ap.add_argument("--sizes", type=int, nargs="*", default=[256])
    ap.add_argument("--classes", nargs="+", default=list(dotmark.CLASSES))
    ap.add_argument("--threads", type=int, nargs="+", default=[1])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--random", type=int, default=0, help="also random masses on this many uniform points a side")
    ap.add_argument("--unlike", type=int, default=0,
                    help="also sets of unlike spreads (a line, a plane, a band, two curves) of this many points a side")
    ap.add_argument("--name", default="native_ab", help="results file bench/results/<name>-<env>.json")
    args = ap.parse_args()

    build_dir = os.path.join(ROOT, "build", "native_ab")
    base_dir, base_rev = revision_sources(args.base, os.path.join(build_dir, "src"))
    head = subprocess.check_output(["git", "-C", ROOT, "rev-parse", "HEAD"], text=True).strip()
    dirty = subprocess.run(["git", "-C", ROOT, "diff", "--quiet", "HEAD", "--", "native/src", "core"]).returncode != 0
    libs = {"base": build("base", os.path.join(base_dir, "native", "src"), build_dir),
            "ours": build("ours", os.path.join(ROOT, "native", "src"), build_dir)}
    _native.use_library(libs["ours"])  # refuses another ABI before anything is timed
    solvers = {"base": revision_transport(base_dir, libs["base"]), "ours": transport}

    latency = {"before": memory_latency()}
    print(f"memory latency, ns a dependent load: {latency['before']}", flush=True)
    rows = []
    print(f"{'problem':34s} thr | base s   ours s   ratio | pivots base / ours", flush=True)
    for spec, (a, b, x, y) in problems(args.sizes, args.classes, args.random, args.unlike):
        for threads in args.threads:
            results = {}

            def run(name):
                def solve():
                    results[name] = solvers[name].solve(a, b, x, y, threads=threads)
                return solve

            times = dict(zip(libs, interleaved([run(name) for name in libs], args.repeats)))
            base, ours = results["base"], results["ours"]
            if not np.isclose(base.cost, ours.cost, rtol=1e-12, atol=0.0):
                raise SystemExit(f"{spec}: the two builds disagree on the optimal cost ({base.cost!r} vs {ours.cost!r})")
            check = transport.verify(ours, a, b, x, y)
            if not check.ok:
                raise SystemExit(f"{spec}: this build's plan failed its certificate: {check.failures}")
            row = {**spec, "threads": threads, "cost": ours.cost,
                   "base": {**times["base"], "pivots": base.iterations, "rounds": base.rounds},
                   "ours": {**times["ours"], "pivots": ours.iterations, "rounds": ours.rounds},
                   "ratio": times["base"]["min"] / times["ours"]["min"],
                   "certificate_worst": check.dual_violation}
            rows.append(row)
            name = f"{spec['class']} {spec['size']}" + ("²" if spec["size"] < 10000 else "")
            print(f"{name:34s} {threads:3d} | {times['base']['min']:6.2f}   {times['ours']['min']:6.2f}   "
                  f"{row['ratio']:5.2f} | {base.iterations} / {ours.iterations}", flush=True)
    latency["after"] = memory_latency()
    print(f"memory latency, ns a dependent load: {latency['after']}")
    ratios = [r["ratio"] for r in rows]
    print(f"ratios {min(ratios):.2f}-{max(ratios):.2f} (base / ours, min of {args.repeats} each)")
    write_json(args.name, {"base": base_rev, "ours": head + ("+uncommitted native/src or core" if dirty else ""),
                             "repeats": args.repeats, "rows": rows, "memory_latency_ns": latency,
                             "measured_with": environment()})


if __name__ == "__main__":
    main()
