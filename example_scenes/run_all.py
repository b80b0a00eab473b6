"""Run every example scene (what `make demo` does): renders land under --out."""
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    out = sys.argv[sys.argv.index("--out") + 1] if "--out" in sys.argv else "out"
    extra = ["--quick"] if "--quick" in sys.argv else []
    for scene in ("sun_motion.py", "stipple_warp.py", "figures.py", "brdf.py", "value_functions.py"):
        print(f"== {scene}", flush=True)
        subprocess.run([sys.executable, os.path.join(HERE, scene), "--out", out, *extra], check=True)
    print(f"demo done in {os.path.abspath(out)}: sun_motion/day_comparison.png, day_animation.mp4, "
          "bundled_comparison.png, moving_sky.png, moving_sky.mp4; stipple_warp/contact_sheet.png, animation.mp4; "
          "figures/*.png; brdf/fig8_slices.png, fig9_w2.png; value_functions/fig11_paths.png, fig12_scores.png")


if __name__ == "__main__":
    main()
