"""The built extension zip, installed the way a user installs it, into an environment that
has only bpy (and what bpy itself needs): no scipy, no OpenEXR, no POT, not this checkout.
Everything core imports must then come from the zip. Inside: every operator runs, core reads
EXR and .hdr maps, the README's script lines run as written, a frame renders, and nothing is
printed as an exception at interpreter exit."""
import json
import os
import re
import subprocess
import sys
import textwrap
import tomllib
import zipfile

import pytest

pytest.importorskip("bpy")

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from helpers import PLATFORMS  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "tools"))
from only_bpy import clean_environment, only_bpy_environment  # noqa: E402


def readme_block(name):
    """The Python block of README.md that follows the marker <!-- example: name -->."""
    text = open(os.path.join(ROOT, "README.md")).read()
    m = re.search(rf"<!-- example: {name} -->\s*```python\n(.*?)```", text, re.S)
    assert m, f"README.md has no example block '{name}'"
    return m.group(1)


def manifest(zip_path):
    with zipfile.ZipFile(zip_path) as zf:
        data = tomllib.loads(zf.read("blender_manifest.toml").decode())
        names = zf.namelist()
    effective = {**data, **data.get("build", {}).get("generated", {})}  # Blender's per-platform override
    return effective, names


WHEEL_PLATFORM = {"linux-x64": ("manylinux_2_28_x86_64", "manylinux"), "windows-x64": ("win_amd64", "win_amd64"),
                  "macos-arm64": ("macosx_11_0_arm64", "arm64"), "macos-x64": ("macosx_11_0_x86_64", "x86_64")}


@pytest.mark.parametrize("platform", PLATFORMS)
def test_each_zip_lists_exactly_its_platform_and_wheels(zips, platform):
    data, names = manifest(zips[platform])
    assert data["platforms"] == [platform]
    wheels = sorted(os.path.basename(w) for w in data["wheels"])
    native_tag, marker = WHEEL_PLATFORM[platform]
    assert wheels == sorted(n[len("wheels/"):] for n in names if n.startswith("wheels/"))
    assert [w for w in wheels if w.startswith("displacement_interpolation_native")] == \
        [f"displacement_interpolation_native-0.1.0-py3-none-{native_tag}.whl"]
    for dist in ("scipy-1.17.1", "openexr-3.5.3"):
        mine = [w for w in wheels if w.startswith(dist)]
        assert sorted(w.split("-")[2] for w in mine) == ["cp311", "cp313"], mine
        assert all(marker in w for w in mine), mine
    assert len(wheels) == 5


INSIDE = textwrap.dedent(r"""
    import importlib, importlib.util, json, os, sys
    user = os.environ["BLENDER_USER_RESOURCES"]
    out = sys.argv[2]
    before = {m: importlib.util.find_spec(m) is not None for m in ("scipy", "OpenEXR", "ot", "displacement_interpolation")}
    import bpy
    import numpy as np
    result = bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default", enable_on_install=True)
    name = "bl_ext.user_default.displacement_interpolation"
    enabled = name in {a.module for a in bpy.context.preferences.addons}
    import scipy, OpenEXR, displacement_interpolation_native as native
    envmap = importlib.import_module(name + ".core.envmap")
    world = os.path.join(bpy.utils.system_resource("DATAFILES"), "studiolights", "world")
    report = {"before": before, "install": sorted(result), "enabled": enabled, "scipy": scipy.__file__,
              "openexr": OpenEXR.__file__, "native": native.library_path(), "user": user}

    # core reads EXR (OpenEXR from the zip) and .hdr (Blender-written, run-length encoded)
    exr = envmap.load(os.path.join(world, "sunrise.exr"))
    img = bpy.data.images.new("hdr", 64, 32, float_buffer=True)
    img.pixels.foreach_set(np.tile(np.float32([2.0, 1.0, 0.5, 1.0]), 64 * 32))
    img.filepath_raw, img.file_format = os.path.join(out, "t.hdr"), "HDR"
    img.save()
    hdr = envmap.load(os.path.join(out, "t.hdr"))
    back = bpy.data.images.load(os.path.join(out, "t.hdr"))
    ref = np.empty(64 * 32 * 4, np.float32)
    back.pixels.foreach_get(ref)
    report["exr"], report["hdr"] = list(exr.shape), [float(v) for v in hdr[5, 5]]
    report["hdr_blender"] = [float(v) for v in ref.reshape(32, 64, 4)[::-1][5, 5, :3]]

    # The README's script lines, exactly as written.
    exec(compile(%(readme_envmaps)r, "README example: envmaps", "exec"), {})
    # Every operator, from the panel's own data.
    ops = {}
    ops["envmap_to_lights"] = bpy.ops.di.envmap_to_lights(filepath=os.path.join(world, "forest.exr"), count=8)
    st = bpy.context.scene.di_settings
    for k, (a, b) in enumerate([((0.1, 0.9), (0.9, 0.1)), ((0.8, 0.3), (0.2, 0.7))]):
        im = bpy.data.images.new(f"s{k}", 48, 48)
        grad = np.linspace(a[0], a[1], 48)[None, :, None] * np.linspace(b[0], b[1], 48)[:, None, None]
        px = np.ones((48, 48, 4), np.float32)
        px[..., :3] = grad
        im.pixels.foreach_set(px.ravel())
        im.filepath_raw, im.file_format = os.path.join(out, f"s{k}.png"), "PNG"
        im.save()
        bpy.data.images.remove(im)
    image_a, image_b = os.path.join(out, "s0.png"), os.path.join(out, "s1.png")
    exec(compile(%(readme_stipples)r, "README example: stipples", "exec"), {"image_a": image_a, "image_b": image_b})
    photo, palette = bpy.data.images.load(image_a), bpy.data.images.load(image_b)
    exec(compile(%(readme_colours)r, "README example: colours", "exec"), {"photo": photo, "palette": palette})
    made = bpy.data.images.get(f"{photo.name} to {palette.name}")
    report["colour_image"] = None if made is None else [list(made.size), made.packed_file is not None]
    ops["image_to_stipples"] = bpy.ops.di.image_to_stipples(filepath=image_a, count=200, iterations=3)
    ops["list_move"] = bpy.ops.di.list_move(target="IMAGES", direction="UP")
    ops["list_distribute"] = bpy.ops.di.list_distribute(target="IMAGES")
    ops["select_result"] = bpy.ops.di.select_result(role="sun_lamps")
    ops["hybrid"] = bpy.ops.di.animate_envmaps(count=4, hybrid=True)
    ops["list_remove"] = bpy.ops.di.list_remove(target="MAPS")
    report["ops"] = {k: sorted(v) for k, v in ops.items()}
    report["lamps"] = sum(1 for o in bpy.data.objects if o.type == "LIGHT")
    report["stipple_verts"] = len(bpy.data.objects["DI Stipple Warp"].data.vertices)

    scene = bpy.context.scene
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location, cam.rotation_euler = (0, -6, 3), (1.1, 0, 0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    bpy.ops.mesh.primitive_plane_add(size=6)
    scene.render.engine, scene.cycles.samples = "CYCLES", 2
    scene.render.resolution_x, scene.render.resolution_y = 32, 18
    scene.frame_set(50)
    scene.render.filepath = os.path.join(out, "frame.png")
    bpy.ops.render.render(write_still=True)
    rendered = bpy.data.images.load(os.path.join(out, "frame.png"))
    pix = np.empty(32 * 18 * 4, np.float32)
    rendered.pixels.foreach_get(pix)
    report["render_std"] = float(pix.reshape(-1, 4)[:, :3].std())
    print("RESULT " + json.dumps(report), flush=True)
""")


def test_installed_zip_works_in_an_environment_with_only_bpy(zips, tmp_path):
    python, dists = only_bpy_environment(tmp_path)
    assert "scipy" not in dists and "openexr" not in dists
    user = tmp_path / "user"
    script = tmp_path / "inside.py"
    script.write_text(INSIDE % {"readme_envmaps": readme_block("envmaps"), "readme_stipples": readme_block("stipples"),
                                "readme_colours": readme_block("colours")})
    env = clean_environment(user)
    proc = subprocess.run([str(python), str(script), zips["linux-x64"], str(tmp_path)], env=env,
                          capture_output=True, text=True, timeout=900, cwd=str(tmp_path))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-4000:] + proc.stderr[-4000:]
    info = json.loads(lines[-1][len("RESULT "):])
    assert info["before"] == {"scipy": False, "OpenEXR": False, "ot": False, "displacement_interpolation": False}
    assert info["install"] == ["FINISHED"] and info["enabled"]
    for key in ("scipy", "openexr", "native"):
        assert info[key].startswith(str(user)), (key, info[key])
    assert info["exr"] == [512, 1024, 3]
    assert info["hdr"] == pytest.approx(info["hdr_blender"], rel=1e-6) and max(info["hdr"]) > 0.5
    assert all(v == ["FINISHED"] for v in info["ops"].values()), info["ops"]
    assert info["lamps"] > 8 and info["stipple_verts"] > 0
    assert info["colour_image"] == [[48, 48], True]
    assert info["render_std"] > 0.005
    # Blender's disable and the at-exit hook both unregister: no traceback, no noise.
    printed = proc.stdout + proc.stderr
    assert "Exception" not in printed and "Traceback" not in printed, printed[-3000:]
