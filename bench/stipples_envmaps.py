"""The stipple and environment-map bars of issues 5 and 6, timed in bpy (one process).

    python bench/stipples_envmaps.py

Stipples: a 1024 x 1024 image and a photograph (forest.exr's luminance, 1024 x 512) -> 20k
stipples and a 4096 x 4096 image -> 100k (Lloyd, 30 iterations), each beside the baseline
Lloyd step (every pixel centre listed and given its nearest stipple by scipy's cKDTree on
both cores, as this project did before the native step) on the same points; pairing 20k with 20k;
keying a 100k-point warp (object, shape keys, keys) and evaluating one frame of it.
Environment maps: sunrise.exr (1024 x 512) -> 300 lights; two maps -> keyed animation of
all lamps through the operator.
"""
import os
import sys
import time

import bpy
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import repeat, write_json  # noqa: E402


# 0.044 % measured on sunrise.exr with 300 lights (tests/test_envmap.py): 3x that fails the bench.
IRRADIANCE_BOUND = 0.0015


def image(n=1024):
    yy, xx = np.mgrid[0:n, 0:n] / n
    img = 0.35 + 0.6 * np.clip(np.hypot(xx - 0.4, yy - 0.45) / 0.5, 0, 1)   # dark centre, light rim
    img[(np.abs(xx - 0.72) < 0.12) & (np.abs(yy - 0.7) < 0.2)] = 0.1     # a dark block
    return img


def kd_tree_lloyd_step(rho, pts):
    """The baseline: one Lloyd step over the listed pixel centres with a k-d tree."""
    from scipy.spatial import cKDTree
    h, w = rho.shape
    ys, xs = np.mgrid[0:h, 0:w]
    px = np.column_stack([xs.ravel() + 0.5, ys.ravel() + 0.5])
    weight = rho.ravel()
    px, weight = px[weight > 0], weight[weight > 0]
    _, owner = cKDTree(pts).query(px, workers=-1)
    mass = np.bincount(owner, weights=weight, minlength=len(pts))
    cx = np.bincount(owner, weights=weight * px[:, 0], minlength=len(pts))
    cy = np.bincount(owner, weights=weight * px[:, 1], minlength=len(pts))
    return mass, cx, cy


def stipple_row(rows, label, img, count, runs):
    """Our stippling (30 Lloyd iterations) timed, and one Lloyd step of ours and of the
    baseline on its result (the same points, the same sums)."""
    from displacement_interpolation.core import _native, stipple
    pts = timed(rows, label, lambda: stipple.stipple(img, count, iterations=30), runs=runs)
    rho = stipple.density(img)
    ours, t_ours = repeat(lambda: _native.lloyd_sums(rho, 1, pts), 3)
    base, t_base = repeat(lambda: kd_tree_lloyd_step(rho, pts), 3)
    if not np.allclose(ours[0], base[0], rtol=1e-9, atol=1e-9):  # ties aside, the same partition
        raise SystemExit(f"{label}: the native Lloyd step and the k-d tree disagree")
    ratio = t_base["median"] / t_ours["median"]
    rows[-1].update(step_seconds=t_ours["median"], baseline_step_seconds=t_base["median"], step_ratio=ratio)
    print(f"  one Lloyd step: ours {1000 * t_ours['median']:.1f} ms, k-d tree baseline "
          f"{1000 * t_base['median']:.1f} ms ({ratio:.1f}x)")
    return pts


def timed(rows, label, fn, runs=3, **extra):
    out, times = repeat(fn, runs)
    rows.append({"step": label, **times, **extra})
    print(f"{label:<56} min {times['min']:8.3f} s, median {times['median']:8.3f} s ({runs} runs)", flush=True)
    return out


def main():
    import displacement_interpolation as di
    from displacement_interpolation.addon import stipples as blender_stipples
    from displacement_interpolation.core import envmap, stipple

    bpy.ops.wm.read_factory_settings(use_empty=True)
    di.register()
    rows, failures = [], []
    rng = np.random.default_rng(0)
    a, b = rng.random((100000, 2)) * 1024, rng.random((100000, 2)) * 1024
    scene = bpy.context.scene
    timed(rows, "key a 100k-point warp (object + shape keys + keys)",
          lambda: blender_stipples.build(scene, "bench", "Bench Warp", a, (1024, 1024), 1.0, b, (1, 101)))
    if "Bench Warp" not in bpy.data.objects:  # reruns keep the name: the last build stays
        raise SystemExit("the benchmark warp was not built")
    ob = bpy.data.objects["Bench Warp"]
    scene.frame_set(1)
    ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    per_frame = []
    for frame in range(20, 80, 5):  # 12 frames after the first evaluation
        t0 = time.perf_counter()
        scene.frame_set(frame)
        ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.vertices[0].co
        per_frame.append(time.perf_counter() - t0)
    label = "evaluate one frame of the 100k warp"
    rows.append({"step": label, "min": float(np.min(per_frame)), "median": float(np.median(per_frame)),
                 "max": float(np.max(per_frame)), "runs": len(per_frame)})
    print(f"{label:<56} median {1000 * np.median(per_frame):.3f} ms (max {1000 * np.max(per_frame):.3f} ms, 12 frames)")
    img = image()
    pts = stipple_row(rows, "1024^2 image -> 20k stipples (30 Lloyd iterations)", img, 20000, 3)
    world = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    forest = envmap.load(os.path.join(world, "forest.exr"))
    photo = forest @ np.array([0.2126, 0.7152, 0.0722])
    photo = photo / (1.0 + photo)  # Reinhard: a displayable photograph
    stipple_row(rows, f"{photo.shape[1]}x{photo.shape[0]} photograph -> 20k stipples (30 Lloyd iterations)", photo, 20000, 3)
    stipple_row(rows, "4096^2 image -> 100k stipples (30 Lloyd iterations)", np.kron(img, np.ones((4, 4))), 100000, 1)
    other = stipple.stipple(img[::-1, ::-1], 20000, iterations=30, seed=1)
    perm = timed(rows, "pair 20k stipples (exact assignment)", lambda: stipple.pair(pts, other), runs=2)
    sep, hits = stipple.min_separation(pts, other[perm], radius=0.01)
    rows[-1].update(min_separation_px=sep, collisions=hits)
    print(f"  minimum separation {sep:.3g} px, {hits} collisions below 0.01 px")
    if hits or not sep > 0:
        failures.append(f"the optimal 20k warp has {hits} collisions (separation {sep})")
    sunrise = envmap.load(os.path.join(world, "sunrise.exr"))
    lights = timed(rows, f"{sunrise.shape[1]}x{sunrise.shape[0]} map -> 300 lights", lambda: envmap.extract_lights(sunrise, 300))
    err = envmap.irradiance_error(sunrise, lights)
    rows[-1]["irradiance_error"] = err
    print(f"  irradiance error of the 300 lights: {100 * err:.3f} % RMS")
    if err > IRRADIANCE_BOUND:
        failures.append(f"irradiance error {100 * err:.3f} % above {100 * IRRADIANCE_BOUND:.2f} %")
    for name, frame in (("sunrise.exr", 1), ("sunset.exr", 100)):
        bpy.ops.di.list_add(target="MAPS", filepath=os.path.join(world, name), frame=frame)
    timed(rows, "two maps -> 300 keyed lamps (operator, incl. loading)",
          lambda: bpy.ops.di.animate_envmaps(count=300))
    write_json("stipples_envmaps", {"rows": rows, "failures": failures})
    di.unregister()
    if failures:
        print("FAILED:\n  " + "\n  ".join(failures))
        sys.exit(1)


if __name__ == "__main__":
    main()
