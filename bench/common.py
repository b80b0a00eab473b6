"""Benchmark helpers: peak-RSS sampling inside this process, repeated timing, the versions
and thread counts a result was measured with, and results files per environment."""
import json
import os
import platform
import statistics
import sys
import threading
import time


def rss_bytes():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def measure(fn, *args, **kwargs):
    """Run fn, returning (result, seconds, peak RSS above the starting RSS in MB)."""
    base = rss_bytes()
    peak = [base]
    done = threading.Event()

    def sample():
        while not done.wait(0.002):
            peak[0] = max(peak[0], rss_bytes())

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    t0 = time.perf_counter()
    try:
        out = fn(*args, **kwargs)
    finally:
        elapsed = time.perf_counter() - t0
        done.set()
        th.join()
    peak[0] = max(peak[0], rss_bytes())
    return out, elapsed, (peak[0] - base) / 2**20


def repeat(fn, times):
    """Run fn `times` times: (last result, {"min", "median", "runs"} seconds)."""
    secs, out = [], None
    for _ in range(times):
        t0 = time.perf_counter()
        out = fn()
        secs.append(time.perf_counter() - t0)
    return out, {"min": min(secs), "median": statistics.median(secs), "runs": times}


def interleaved(fns, times):
    """Run each of fns `times` times, round-robin over all of them: one slow spell of the
    machine (an identical solve here varies by up to ~40 % between minutes) then costs every
    fn one run, not one fn all of its back-to-back runs. Per fn {"min", "median", "runs"}."""
    secs = [[] for _ in fns]
    for _ in range(times):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            secs[k].append(time.perf_counter() - t0)
    return [{"min": min(s), "median": statistics.median(s), "runs": times} for s in secs]


def environment():
    """Machine, interpreter and library versions: what a results file was measured with."""
    info = {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d %H:%M")}
    for name in ("numpy", "scipy", "ot", "bpy"):
        module = sys.modules.get(name)
        if module is not None:
            info[name if name != "ot" else "POT"] = getattr(module, "__version__", None) or \
                getattr(getattr(module, "app", None), "version_string", "?")
    return info


def memory_latency(sizes_kib=(256, 512, 2048, 8192, 32768)):
    """ns per dependent load from random places in buffers of these sizes (bench/latency_probe.c,
    built with zig): the machine's state when a timing was taken. Here, past the 1 MiB L2, it
    read ~185 ns (DRAM: the shared L3 held nothing of ours) on an evening when the solves took
    2-2.5x as long as on the bench rows. None where the probe cannot be built."""
    import subprocess

    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "latency_probe.c")
    exe = os.path.join(ROOT_DIR, "build", "latency_probe")  # built once, rebuilt when the source is newer
    try:
        if not os.path.exists(exe) or os.path.getmtime(exe) < os.path.getmtime(src):
            os.makedirs(os.path.dirname(exe), exist_ok=True)
            subprocess.run([sys.executable, "-m", "ziglang", "cc", "-O2", src, "-o", exe], check=True,
                           capture_output=True)
        out = subprocess.run([exe, *map(str, sizes_kib)], check=True, capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return {f"{int(kib)} KiB": float(ns) for kib, ns, _ in (line.split() for line in out.splitlines())}


def env_tag():
    """Results files are per environment: py311 (bpy 4.5) and py313 (bpy 5.3)."""
    return f"py{sys.version_info[0]}{sys.version_info[1]}"


ROOT_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")


def write_json(name, payload, quiet=False):
    """bench/results/<name>-<env>.json"""
    os.makedirs(RESULTS, exist_ok=True)
    path = os.path.join(RESULTS, f"{name}-{env_tag()}.json")
    with open(path, "w") as fh:
        json.dump({"environment": environment(), **payload}, fh, indent=1)
    if not quiet:
        print(f"wrote {path}")
    return path


def earlier_rows(name, rerun):
    """For a partial rerun (--merge): the rows of this environment's results file that the
    rerun does not replace (``rerun(row)`` False)."""
    path = os.path.join(RESULTS, f"{name}-{env_tag()}.json")
    if not os.path.isfile(path):
        return []
    with open(path) as fh:
        return [r for r in json.load(fh)["rows"] if not rerun(r)]
