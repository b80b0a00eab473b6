"""Every benchmark in this environment (make bench runs it in both): results land in
bench/results/<name>-<env>.json; a failed check (a violated certificate, a collision, an
irradiance error past its bound) fails the run."""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
BENCHES = ["transport.py", "dotmark.py", "interpolate.py", "render_lamps.py", "stipples_envmaps.py",
           "stipple_anchors.py", "quality.py", "robustness.py", "moving_sky.py", "production_maps.py", "colour.py",
           "applications.py"]


def main():
    failed = []
    for name in BENCHES:
        print(f"== {name} (Python {sys.version.split()[0]})", flush=True)
        if subprocess.run([sys.executable, os.path.join(HERE, name)]).returncode != 0:
            failed.append(name)
    if failed:
        raise SystemExit(f"benchmarks failed: {', '.join(failed)}")


if __name__ == "__main__":
    main()
