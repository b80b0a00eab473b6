"""Benchmark helpers: peak-RSS sampling inside this process, timing, JSON output."""
import json
import os
import platform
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


def machine():
    return {"machine": platform.machine(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "date": time.strftime("%Y-%m-%d %H:%M")}


def write_json(name, payload, quiet=False):
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
    os.makedirs(here, exist_ok=True)
    path = os.path.join(here, name)
    with open(path, "w") as fh:
        json.dump(payload, fh, indent=1)
    if not quiet:
        print(f"wrote {path}")
