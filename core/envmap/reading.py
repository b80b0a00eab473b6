"""Reading equirectangular HDR maps: OpenEXR (through the OpenEXR package, bundled with the
extension) and Radiance .hdr (our own reader: flat and run-length encoded RGBE, every
orientation header). Arrays are float32 (H, W, 3), top row first."""
import os
import re

import numpy as np

from ..errors import EnvmapError, ResourceError
from ..system import available_memory


def load(path, *, dtype=np.float32):
    """Read an equirectangular HDR map (.exr or Radiance .hdr) as an (H, W, 3) array, top
    row first: float32 by default, or (``dtype=None``) as the file stores it (half floats
    stay half: an 8k map is then 0.2 GB, not 0.4). Refuses, before reading the pixels, a map
    whose pixels would not fit in the available memory (:class:`ResourceError`, with the
    estimate)."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise EnvmapError(f"environment map not found: {path}")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".exr":
        img = _load_exr(path)
    elif ext in (".hdr", ".pic", ".rgbe"):
        img = _load_hdr(path)
    else:
        raise EnvmapError(f"{path}: unsupported environment map type {ext!r} (use .exr or .hdr)")
    return img if dtype is None or img.dtype == dtype else img.astype(dtype)


def _check_size(path, height, width, bytes_per_pixel):
    if height <= 0 or width <= 0:
        raise EnvmapError(f"{path}: the image is empty ({width} x {height})")
    need = height * width * bytes_per_pixel
    have = available_memory()
    if have is not None and need > have:
        raise ResourceError(f"{path}: a {width} x {height} map needs about {need / 2**30:.2f} GiB to read, "
                            f"but only {have / 2**30:.2f} GiB is available")


def _load_exr(path):
    try:
        import OpenEXR
    except ImportError as exc:  # the extension bundles it; a plain library install needs it
        raise EnvmapError(f"{path}: reading EXR needs the OpenEXR package (pip install OpenEXR)") from exc
    try:
        with OpenEXR.File(path, header_only=True) as f:
            box = f.header().get("dataWindow")
        if box is not None:
            (x0, y0), (x1, y1) = box
            _check_size(path, int(y1) - int(y0) + 1, int(x1) - int(x0) + 1, 3 * 4 * 2)
        return _exr_pixels(OpenEXR, path)
    except (OSError, RuntimeError, ValueError, TypeError) as exc:  # what OpenEXR raises on unreadable files
        raise EnvmapError(f"{path}: cannot read the image ({exc})") from exc


def _exr_pixels(OpenEXR, path):
    with OpenEXR.File(path) as f:
        ch = f.channels()
        if "RGB" in ch:
            img = ch["RGB"].pixels
        elif "RGBA" in ch:
            img = ch["RGBA"].pixels[..., :3]
        elif all(c in ch for c in "RGB"):
            img = np.stack([ch[c].pixels for c in "RGB"], axis=-1)
        elif "Y" in ch:
            img = np.repeat(ch["Y"].pixels[..., None], 3, axis=-1)
        else:
            raise EnvmapError(f"{path}: no RGB channels (found {sorted(ch)})")
    if img.dtype.kind != "f":
        img = img.astype(np.float32)
    return np.ascontiguousarray(img)


# Radiance resolution line: the first axis is the one scanlines step along; "-Y" means
# scanlines go from the top down, "+X" that pixels in a scanline go left to right.
_AXES = re.compile(rb"^([-+])([XY]) +(\d+) +([-+])([XY]) +(\d+)$")


def _load_hdr(path):
    """Radiance RGBE: flat, new-style run-length encoded (what Blender and most tools write)
    and old-style repeat scanlines, in any of the eight orientations. EXPOSURE header lines
    are ignored, as Blender's own loader does."""
    with open(path, "rb") as fh:
        data = fh.read()
    if not data.startswith(b"#?"):
        raise EnvmapError(f"{path}: not a Radiance .hdr file (bad magic {data[:10]!r})")
    end = data.find(b"\n\n")
    if end < 0:
        raise EnvmapError(f"{path}: truncated header (no blank line after it)")
    header = data[:end].decode("latin-1")
    fmt = [line[7:].strip() for line in header.splitlines() if line.startswith("FORMAT=")]
    if fmt and fmt[-1] == "32-bit_rle_xyze":
        raise EnvmapError(f"{path}: XYZE .hdr files are not supported (only RGBE)")
    if fmt and fmt[-1] != "32-bit_rle_rgbe":
        raise EnvmapError(f"{path}: unsupported pixel format {fmt[-1]!r}")
    line_end = data.find(b"\n", end + 2)
    res = _AXES.match(data[end + 2:line_end if line_end >= 0 else len(data)].strip())
    if line_end < 0 or res is None or res.group(2) == res.group(5):
        raise EnvmapError(f"{path}: unsupported resolution line {data[end + 2:end + 40]!r}")
    slow_sign, slow_axis, slow_n, fast_sign, _, fast_n = res.groups()
    lines, width = int(slow_n), int(fast_n)
    if lines == 0 or width == 0:
        raise EnvmapError(f"{path}: the image is empty ({lines} x {width})")
    # Every scanline takes at least 4 bytes, whatever its encoding: a header claiming more
    # lines than the data can hold is refused before anything is allocated.
    data_bytes = len(data) - line_end - 1
    if lines * 4 > data_bytes:
        raise EnvmapError(f"{path}: the header claims {width} x {lines} pixels, but the file holds only "
                          f"{data_bytes} bytes of pixel data (truncated or corrupt)")
    _check_size(path, lines, width, 4 + 12 + 12)
    rgbe = _decode_scanlines(np.frombuffer(data, np.uint8, offset=line_end + 1), lines, width, path)
    # Arrange as (rows top first, columns left first).
    if slow_axis == b"X":
        rgbe = rgbe.transpose(1, 0, 2)
        x_sign, y_sign = slow_sign, fast_sign
    else:
        x_sign, y_sign = fast_sign, slow_sign
    if y_sign == b"+":
        rgbe = rgbe[::-1]
    if x_sign == b"-":
        rgbe = rgbe[:, ::-1]
    # Mantissa x 2^(e - 136), as Blender's loader decodes it (Radiance's own tools add half a
    # mantissa step): the lights then carry the energy the world shows in Blender. Row by
    # row into float32, without a float64 copy of the whole map.
    img = np.empty(rgbe.shape[:2] + (3,), np.float32)
    for r0 in range(0, rgbe.shape[0], 256):
        block = rgbe[r0:r0 + 256]
        e = block[..., 3].astype(np.int32)
        scale = np.where(e > 0, np.ldexp(1.0, e - 136), 0.0)
        img[r0:r0 + 256] = block[..., :3] * scale[..., None]
    return img


def _decode_scanlines(buf, lines, width, path):
    out = np.empty((lines, width, 4), np.uint8)
    size = buf.shape[0]
    p = 0

    def need(count):
        if p + count > size:
            raise EnvmapError(f"{path}: truncated pixel data (file ends in scanline {row + 1} of {lines})")

    for row in range(lines):
        need(4)
        head = buf[p:p + 4]
        # Python ints: a uint8 shifted by 8 overflows under numpy 2's promotion rules.
        run_length = 8 <= width < 32768 and int(head[0]) == 2 and int(head[1]) == 2 and not (int(head[2]) & 0x80)
        if run_length:
            if (int(head[2]) << 8 | int(head[3])) != width:
                raise EnvmapError(f"{path}: scanline {row + 1} has length {int(head[2]) << 8 | int(head[3])}, "
                                  f"the header says {width}")
            p += 4
            for c in range(4):
                x = 0
                while x < width:
                    need(1)
                    count = int(buf[p])
                    p += 1
                    if count > 128:
                        count -= 128
                        need(1)
                        if x + count > width:
                            raise EnvmapError(f"{path}: corrupt run in scanline {row + 1}")
                        out[row, x:x + count, c] = buf[p]
                        p += 1
                    else:
                        if count == 0 or x + count > width:
                            raise EnvmapError(f"{path}: corrupt run in scanline {row + 1}")
                        need(count)
                        out[row, x:x + count, c] = buf[p:p + count]
                        p += count
                    x += count
            continue
        # Flat pixels, where (1, 1, 1, n) repeats the previous pixel (old-style encoding).
        x, shift = 0, 0
        while x < width:
            need(4)
            px = buf[p:p + 4]
            p += 4
            if int(px[0]) == 1 and int(px[1]) == 1 and int(px[2]) == 1 and x > 0:
                count = int(px[3]) << shift
                if x + count > width:
                    raise EnvmapError(f"{path}: corrupt run in scanline {row + 1}")
                out[row, x:x + count] = out[row, x - 1]
                x += count
                shift += 8
                continue
            out[row, x] = px
            x += 1
            shift = 0
    return out
