"""Copy the demo's headline renders into docs/images for README, smaller (JPEG, 1400 px wide).

    python tools/readme_images.py out        (a Python with bpy; after make demo)
"""
import os
import sys

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IMAGES = {"sun_motion/moving_sky.png": "moving_sky.jpg", "sun_motion/day_comparison.png": "day_comparison.jpg",
          "brdf/fig8_slices.png": "brdf_slices.jpg", "value_functions/fig11_paths.png": "value_function_paths.jpg"}


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "out"
    dest = os.path.join(ROOT, "docs", "images")
    os.makedirs(dest, exist_ok=True)
    missing = []
    for src, name in IMAGES.items():
        if not os.path.isfile(os.path.join(out, src)):
            missing.append(src)
            continue
        img = bpy.data.images.load(os.path.join(out, src))
        w, h = img.size
        if w > 1400:
            img.scale(1400, round(h * 1400 / w))
        img.file_format = "JPEG"
        bpy.context.scene.render.image_settings.quality = 88
        img.filepath_raw = os.path.join(dest, name)
        img.save()
        bpy.data.images.remove(img)
        print(f"wrote docs/images/{name}")
    if missing:
        raise SystemExit(f"not in {out} (run make demo first): {', '.join(missing)}")


if __name__ == "__main__":
    main()
