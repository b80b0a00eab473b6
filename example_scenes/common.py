"""Helpers shared by the example scenes: arguments after '--', the installed add-on (or this
checkout), Cycles settings (denoised, AgX, exposure from a probe render), labelled contact
sheets and MP4 animations. Runs in Blender (`blender --background --python ...`) or with
the bpy module (`python ...`)."""
import argparse
import importlib
import os
import sys

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def parse(description, add_args, size="480x270", samples=16):
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default="out")
    ap.add_argument("--size", default=size, help="render size WxH")
    ap.add_argument("--samples", type=int, default=samples)
    ap.add_argument("--quick", action="store_true", help="tiny renders and few frames (the tests use it)")
    add_args(ap)
    args = ap.parse_args(argv)
    if args.quick:
        args.size, args.samples = "64x36", 2
    return args


def figure_args(description, folder, quick_help, argv=None):
    """The figure scripts' arguments (--out, --quick; after '--' under Blender) and their
    output folder, created: (args, out/<folder>)."""
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default="out")
    ap.add_argument("--quick", action="store_true", help=f"{quick_help} (the tests use it)")
    args = ap.parse_args(argv)
    out = os.path.join(args.out, folder)
    os.makedirs(out, exist_ok=True)
    return args, out


_PACKAGE = []


def enable_addon():
    """The add-on's package: the installed extension when Blender has it (then its modules
    are bl_ext.<repo>.displacement_interpolation.*), else this checkout."""
    if _PACKAGE:
        return _PACKAGE[0]
    import addon_utils

    for mod in addon_utils.modules():
        if mod.__name__.endswith(".displacement_interpolation") or mod.__name__ == "displacement_interpolation":
            addon_utils.enable(mod.__name__, default_set=False)
            pkg = sys.modules[mod.__name__]
            break
    else:
        try:
            import displacement_interpolation as pkg
        except ImportError:
            sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))
            pkg = importlib.import_module(os.path.basename(os.path.dirname(HERE)))
    if not hasattr(bpy.types.Scene, "di_settings"):
        pkg.register()
    _PACKAGE.append(pkg)
    return pkg


def module(name):
    """A module of the add-on by its name inside the package, e.g. module("core.envmap")."""
    return importlib.import_module(f"{enable_addon().__name__}.{name}")


def new_scene(args, camera_location, look_at, lens=35.0):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    w, h = (int(v) for v in args.size.lower().split("x"))
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = args.samples
    scene.cycles.use_denoising = not args.quick
    scene.cycles.denoiser = "OPENIMAGEDENOISE"
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "AgX"
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = lens
    scene.collection.objects.link(cam)
    cam.location = camera_location
    import mathutils

    direction = mathutils.Vector(look_at) - mathutils.Vector(camera_location)
    cam.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene


def render_frame(scene, frame, path):
    scene.frame_set(frame)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    return read_png(path)


def auto_exposure(scene, frames, target=0.6):
    """Exposure (stops) such that the 99th percentile of scene luminance over the probe
    frames lands at `target` before AgX: highlights keep detail, nothing is blown out."""
    settings = scene.render.image_settings
    keep = (scene.render.resolution_percentage, settings.file_format, scene.view_settings.view_transform,
            scene.cycles.samples, scene.render.filepath)
    scene.render.resolution_percentage = 25
    settings.file_format = "OPEN_EXR"
    scene.view_settings.view_transform = "Standard"
    scene.cycles.samples = 4
    levels = []
    for f in frames:
        scene.frame_set(f)
        scene.render.filepath = os.path.join(bpy.app.tempdir or "/tmp", f"di_probe_{f}.exr")
        bpy.ops.render.render(write_still=True)
        img = bpy.data.images.load(scene.render.filepath)
        px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(px)
        bpy.data.images.remove(img)
        lum = px.reshape(-1, 4)[:, :3] @ np.array([0.2126, 0.7152, 0.0722])
        levels.append(float(np.percentile(lum, 99)))
    (scene.render.resolution_percentage, settings.file_format, scene.view_settings.view_transform,
     scene.cycles.samples, scene.render.filepath) = keep
    exposure = float(np.log2(target / max(max(levels), 1e-6)))
    scene.view_settings.exposure = exposure
    return exposure


def read_png(path):
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1].copy()  # top row first


def write_png(path, rgba):
    """rgba: (h, w, 4) floats in [0, 1], top row first."""
    h, w = rgba.shape[:2]
    img = bpy.data.images.new("sheet", w, h, alpha=True)
    img.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], np.float32).ravel())
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)


# --- labels: a 5 x 7 pixel font, drawn in numpy (no fonts or GPU needed headless) ---------
_GLYPHS = {
    "A": "01110100011000111111100011000110001", "B": "11110100011000111110100011000111110",
    "C": "01110100011000010000100001000101110", "D": "11110100011000110001100011000111110",
    "E": "11111100001000011110100001000011111", "F": "11111100001000011110100001000010000",
    "G": "01110100011000010111100011000101111", "H": "10001100011000111111100011000110001",
    "I": "01110001000010000100001000010001110", "J": "00111000100001000010000101001001100",
    "K": "10001100101010011000101001001010001", "L": "10000100001000010000100001000011111",
    "M": "10001110111010110101100011000110001", "N": "10001110011010110011100011000110001",
    "O": "01110100011000110001100011000101110", "P": "11110100011000111110100001000010000",
    "Q": "01110100011000110001101011001001101", "R": "11110100011000111110101001001010001",
    "S": "01111100001000001110000010000111110", "T": "11111001000010000100001000010000100",
    "U": "10001100011000110001100011000101110", "V": "10001100011000110001100010101000100",
    "W": "10001100011000110101101011010101010", "X": "10001100010101000100010101000110001",
    "Y": "10001100010101000100001000010000100", "Z": "11111000010001000100010001000011111",
    "0": "01110100011001110101110011000101110", "1": "00100011000010000100001000010001110",
    "2": "01110100010000100010001000100011111", "3": "11111000100010000010000011000101110",
    "4": "00010001100101010010111110001000010", "5": "11111100001111000001000011000101110",
    "6": "00110010001000011110100011000101110", "7": "11111000010001000100010000100001000",
    "8": "01110100011000101110100011000101110", "9": "01110100011000101111000010001001100",
    " ": "00000000000000000000000000000000000", ".": "00000000000000000000000000110001100",
    ",": "00000000000000000000001100010001000", ":": "00000011000110000000011000110000000",
    "-": "00000000000000011111000000000000000", "/": "00001000010001000100010001000010000",
    "(": "00010001000100001000010000010000010", ")": "01000001000001000010000100010001000",
    "=": "00000000001111100000111110000000000", "+": "00000001000010011111001000010000000",
    "%": "11000110010001000100010001001100011", "'": "00100001000100000000000000000000000",
    ">": "10000010000010000010001000100010000", "<": "00001000100010001000001000001000001",
}


def text_image(text, scale=2, color=(0.05, 0.05, 0.05)):
    """RGBA (h, w, 4) of the text on transparent, top row first."""
    glyphs = [np.array([int(c) for c in _GLYPHS.get(ch, _GLYPHS[" "])], bool).reshape(7, 5) for ch in text.upper()]
    mask = np.zeros((7, 6 * len(glyphs)), bool)
    for k, g in enumerate(glyphs):
        mask[:, 6 * k:6 * k + 5] = g
    mask = np.repeat(np.repeat(mask, scale, 0), scale, 1)
    out = np.zeros(mask.shape + (4,), np.float32)
    out[mask] = (*color, 1.0)
    return out


def paste(dst, src, top, left):
    """Alpha-composite src onto dst (both top row first) at (top, left), clipped."""
    h = min(src.shape[0], dst.shape[0] - top)
    w = min(src.shape[1], dst.shape[1] - left)
    if h <= 0 or w <= 0:
        return dst
    a = src[:h, :w, 3:4]
    dst[top:top + h, left:left + w, :3] = a * src[:h, :w, :3] + (1 - a) * dst[top:top + h, left:left + w, :3]
    dst[top:top + h, left:left + w, 3:4] = np.maximum(dst[top:top + h, left:left + w, 3:4], a)
    return dst


def labelled(img, text, scale=2):
    """The image with a caption on a light band along its top edge."""
    out = img.copy()
    band = 7 * scale + 6
    out[:band, :, :3] = 0.92 * out[:band, :, :3] * 0.2 + 0.8
    return paste(out, text_image(text, scale), 3, 4)


def contact_sheet(rows, row_titles=(), column_titles=(), gap=6, title="", scale=2):
    """rows: lists of (h, w, 4) images (top row first). Titles left of each row and above
    each column; returns the sheet, top row first."""
    h, w = rows[0][0].shape[:2]
    cols = max(len(r) for r in rows)
    left = max([text_image(t, scale).shape[1] for t in row_titles] + [0]) + (2 * gap if row_titles else 0)
    head = (7 * scale + 2 * gap) * (1 if column_titles else 0) + ((7 * scale + 2 * gap) if title else 0)
    sheet = np.ones((head + (h + gap) * len(rows), left + (w + gap) * cols, 4), np.float32)
    if title:
        paste(sheet, text_image(title, scale), gap, gap)
    col_top = head - 7 * scale - gap
    for c, t in enumerate(column_titles):
        paste(sheet, text_image(t, scale), col_top, left + c * (w + gap))
    for r, row in enumerate(rows):
        top = head + r * (h + gap)
        if r < len(row_titles):
            paste(sheet, text_image(row_titles[r], scale), top + h // 2 - 7 * scale // 2, gap)
        for c, img in enumerate(row):
            sheet[top:top + h, left + c * (w + gap):left + c * (w + gap) + w] = img
    return sheet


def side_by_side_movie(frames, left, right, folder, path, fps=12):
    """An MP4 of two rows of renders side by side, each labelled, with the frame number:
    ``left`` and ``right`` are (label, images) for the ``frames``."""
    os.makedirs(folder, exist_ok=True)
    paths = []
    for f, a, b in zip(frames, left[1], right[1]):
        pair = contact_sheet([[labelled(a, left[0]), labelled(b, right[0])]], gap=4)
        p = os.path.join(folder, f"frame_{f:04d}.png")
        write_png(p, paste(pair, text_image(f"frame {f}"), pair.shape[0] - 18, 8))
        paths.append(p)
    return encode_mp4(paths, path, fps=fps)


def encode_mp4(frame_paths, path, fps=24):
    """An H.264 MP4 from PNG frames (all the same size), through Blender's own FFmpeg."""
    first = read_png(frame_paths[0])
    h, w = first.shape[:2]
    scene = bpy.data.scenes.new("DI encode")
    try:
        editor = scene.sequence_editor_create()
        strips = editor.strips if hasattr(editor, "strips") else editor.sequences
        strip = strips.new_image("frames", frame_paths[0], 1, 1)
        for p in frame_paths[1:]:
            strip.elements.append(os.path.basename(p))
        scene.frame_start, scene.frame_end = 1, len(frame_paths)
        scene.render.resolution_x, scene.render.resolution_y = w + w % 2, h + h % 2
        scene.render.resolution_percentage = 100
        scene.render.fps = fps
        settings = scene.render.image_settings
        if hasattr(settings, "media_type"):  # Blender 5.x
            settings.media_type = "VIDEO"
        settings.file_format = "FFMPEG"
        scene.render.ffmpeg.format = "MPEG4"
        scene.render.ffmpeg.codec = "H264"
        scene.render.ffmpeg.constant_rate_factor = "HIGH"
        scene.render.filepath = path
        bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        bpy.data.scenes.remove(scene)
    return path


PALETTE = [(0.8, 0.25, 0.2), (0.2, 0.45, 0.85), (0.2, 0.65, 0.3), (0.55, 0.35, 0.75), (0.9, 0.6, 0.1)]


def plot_curves(series, x_range, y_range, width=360, height=220, title="", scale=2, legend="top"):
    """A line plot as an RGBA image (top row first): ``series`` is a list of (label, xs, ys);
    axes at the ranges' lower ends, a legend in the top- or bottom-left corner, ranges as labels."""
    pad_l, pad_b, pad_t = 40, 22, 14 + (7 * scale + 6 if title else 0)
    img = np.ones((height, width, 4), np.float32)
    x0, x1 = x_range
    y0, y1 = y_range
    pw, ph = width - pad_l - 10, height - pad_b - pad_t

    def px(x, y):
        return pad_l + (np.asarray(x) - x0) / (x1 - x0) * pw, pad_t + ph - (np.asarray(y) - y0) / (y1 - y0) * ph

    img[pad_t:pad_t + ph + 1, pad_l, :3] = 0.2
    img[pad_t + ph, pad_l:pad_l + pw + 1, :3] = 0.2
    for k, (label, xs, ys) in enumerate(series):
        colour = PALETTE[k % len(PALETTE)]
        cx, cy = px(xs, ys)
        for (ax, ay), (bx, by) in zip(zip(cx, cy), list(zip(cx, cy))[1:]):
            n = int(max(abs(bx - ax), abs(by - ay))) + 2
            for s in np.linspace(0, 1, n):
                x, y = int(round(ax + s * (bx - ax))), int(round(ay + s * (by - ay)))
                img[max(y - 1, 0):y + 1, max(x - 1, 0):x + 1, :3] = colour
        for x, y in zip(cx, cy):
            img[max(int(y) - 2, 0):int(y) + 3, max(int(x) - 2, 0):int(x) + 3, :3] = colour
        top = pad_t + 4 + 10 * k if legend == "top" else pad_t + ph - 12 - 10 * (len(series) - 1 - k)
        paste(img, text_image(label, scale=1, color=colour), top, pad_l + 8)
    if title:
        paste(img, text_image(title, scale), 4, 4)
    paste(img, text_image(f"{y1:.3g}", scale=1), pad_t - 3, 2)
    paste(img, text_image(f"{y0:.3g}", scale=1), pad_t + ph - 4, 2)
    paste(img, text_image(f"{x0:g}", scale=1), pad_t + ph + 6, pad_l - 4)
    paste(img, text_image(f"{x1:g}", scale=1), pad_t + ph + 6, pad_l + pw - 12)
    return img
