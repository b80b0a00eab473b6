"""Run every example scene (what `make demo` does): renders land under --out."""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    out = sys.argv[sys.argv.index("--out") + 1] if "--out" in sys.argv else "out"
    for scene in ("sun_motion.py", "stipple_warp.py", "figures.py"):
        print(f"== {scene}", flush=True)
        subprocess.run([sys.executable, os.path.join(HERE, scene), "--out", out], check=True)
    print(f"demo done: contact sheets in {os.path.abspath(out)}/*/contact_sheet.png, paper figures in {os.path.abspath(out)}/figures")


if __name__ == "__main__":
    main()
