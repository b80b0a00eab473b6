"""Operators: each is one undo step, reports clearly, and calls the same core functions a
script would. Long work runs through jobs.JobOperator (worker thread from the UI).

The animate operators work on the scene's lists (Displacement panel), which scripts fill
with the same list operators a click uses (addon/lists.py). A property the caller did not
set takes the panel's value, so the panel's button and a bare script call do the same."""
import os
import shutil

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, StringProperty

from ..core import colour, defaults, envmap, stipple
from ..core.errors import ColourError, EnvmapError, InputError, StippleError
from ..core.progress import Budget
from . import jobs, prefs, props, scene_data, stipples, sun_lamps



def _settings_fill(op, context, mapping):
    """Properties the caller did not set take the scene's (panel's) values."""
    st = context.scene.di_settings
    for prop, setting in mapping.items():
        if not op.properties.is_property_set(prop):
            setattr(op, prop, getattr(st, setting))


def _keys(items, what):
    """(frame, absolute path) of list entries, sorted by frame; clear errors otherwise."""
    entries = sorted(((item.frame, bpy.path.abspath(item.filepath)) for item in items if item.filepath),
                     key=lambda e: e[0])
    if len(entries) < 2:
        raise InputError(f"add at least two {what} to the list (Displacement panel), found {len(entries)}")
    frames = [f for f, _ in entries]
    for a, b in zip(entries, entries[1:]):
        if a[0] == b[0]:
            raise InputError(f"{os.path.basename(a[1])} and {os.path.basename(b[1])} share frame {a[0]}")
    return frames, [p for _, p in entries]


def _two_in_list(cls, context, name, what):
    """Poll of the animate operators: their list needs two files (the tooltip says so)."""
    st = getattr(context.scene, "di_settings", None)
    if st is None or sum(1 for item in getattr(st, name) if item.filepath) < 2:
        cls.poll_message_set(f"Add at least two {what} to the list")
        return False
    return True


def _other_lamps_note(context, role):
    other = {scene_data.ROLE_MAP_LIGHTS: scene_data.ROLE_LAMPS, scene_data.ROLE_LAMPS: scene_data.ROLE_MAP_LIGHTS}[role]
    coll = scene_data.find_owned_collection(context.scene, other)
    if coll is None or coll.hide_render:
        return ""
    return f"; note: '{coll.name}' ({scene_data.ROLE_LABELS[other]}) also lights the scene"


def _with_warnings(message, warnings):
    """Pixels cleaned on load (NaN, infinite, negative -> 0) are counted in the report."""
    return message if not warnings else f"{message}; warning: {'; '.join(warnings)}"


class LoadingOperator(jobs.JobOperator):
    """Images loaded in prepare are removed again on any failure, and after success unless
    the result uses them."""

    def _loader(self):
        self._images = scene_data.LoadedImages()
        return self._images

    def discard(self, context):
        images = getattr(self, "_images", None)
        if images is not None:
            images.release()


def _map_path(filepath):
    """The absolute path of a map file, refused (by name) when missing or not EXR/HDR."""
    path = bpy.path.abspath(filepath)
    if not path or not os.path.isfile(path):
        raise EnvmapError(f"file not found: {path or '(no file chosen)'}")
    if os.path.splitext(path)[1].lower() not in props.MAP_EXTENSIONS:
        raise EnvmapError(f"{path}: environment maps are .exr or .hdr files")
    return path


def _summary(source, name, budget, concentrated, solid_angle=defaults.CONCENTRATED_SOLID_ANGLE):
    """A map summarised in the worker thread (no bpy). ``source``: a file path, read there
    (its pixels are dropped as soon as its cells and concentrated light are known, so two 8k
    maps never sit in memory together), or pixels Blender read (see _map_source)."""
    pixels = envmap.load(source, dtype=None) if isinstance(source, str) else source
    return envmap.summarize(pixels, name, solid_angle=solid_angle, concentrated=concentrated,
                            **budget.forward(f"reading {name}"))


def _map_source(loader, path):
    """(Blender image, what _summary reads). A map Blender shows as scene-linear Rec.709 (what
    HDRIs are) is read from its file in the worker; one it converts from another colour space
    (Blender 5 honours a file's colour metadata: ACEScg, sRGB ...) is read through Blender,
    so the lamps carry exactly the light the world shows."""
    img = loader.datablock(path, EnvmapError)
    if scene_data.reads_linear(img):
        return img, path
    return img, loader.load(path, EnvmapError)[1][..., :3]


class DI_OT_envmap_to_lights(LoadingOperator, bpy.types.Operator):
    """Split an environment map into sun lamps that carry all of its energy (the active map
    of the list when run from the panel; a file browser from a menu or search)"""
    bl_idname = "di.envmap_to_lights"
    bl_label = "Environment Map to Lights"
    bl_options = {"REGISTER", "UNDO", "PRESET"}
    file_property = "filepath"

    filepath: StringProperty(name="Map", subtype="FILE_PATH", options={"SKIP_SAVE"},
                             description="The environment map (.exr or .hdr) to split into lamps")
    filter_glob: StringProperty(default="*.exr;*.hdr", options={"HIDDEN"})
    count: props.light_count()
    mode: props.light_mode()

    def prepare(self, context):
        _settings_fill(self, context, {"count": "light_count", "mode": "light_mode"})
        path = _map_path(self.filepath)
        _, source = _map_source(self._loader(), path)
        self._images.release()  # only the pixels are needed
        count, mode, limit, name = self.count, self.mode, prefs.time_limit(context), os.path.basename(path)
        self._warnings = []

        def work(progress, cancel):
            budget = Budget(progress, cancel, limit)
            summary = _summary(source, name, budget, concentrated=False)
            self._warnings = summary.warnings
            return envmap.extract_lights(summary, count, mode, name=path, **budget.forward("light extraction"))

        return work

    def finish(self, context, lights):
        name = os.path.basename(self.filepath)
        coll = sun_lamps.build_lamps(context.scene, envmap.LightPaths.still(lights), None,
                                     scene_data.ROLE_MAP_LIGHTS, "DI Map Lights", f"{lights.count} lamps from {name}")
        note = _other_lamps_note(context, scene_data.ROLE_MAP_LIGHTS)
        return _with_warnings(f"{lights.count} sun lamps from {name} in '{coll.name}'{note}", self._warnings)


class DI_OT_animate_envmaps(LoadingOperator, bpy.types.Operator):
    """Key sun lamps that move between the environment maps of the list, at their frames,
    by optimal transport on the sphere"""
    bl_idname = "di.animate_envmaps"
    bl_label = "Animate Between Environment Maps"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    count: props.light_count()
    mode: props.light_mode()
    set_world: props.set_world()
    visible_sky: props.visible_sky()
    hybrid: props.hybrid()
    hybrid_solid_angle: props.hybrid_solid_angle()

    @classmethod
    def poll(cls, context):
        return super().poll(context) and _two_in_list(cls, context, "envmaps", "environment maps")

    def prepare(self, context):
        _settings_fill(self, context, props.LIGHT_SETTINGS)
        frames, paths = _keys(context.scene.di_settings.envmaps, "environment maps")
        paths = [_map_path(p) for p in paths]
        loader = self._loader()
        self._maps, sources = zip(*(_map_source(loader, p) for p in paths))
        self._frames, self._paths, self._warnings = frames, paths, []
        count, mode, limit = self.count, self.mode, prefs.time_limit(context)
        hybrid, solid_angle = self.hybrid, self.hybrid_solid_angle
        shows_sky = self.set_world or hybrid
        sun_discs = shows_sky and self.visible_sky in ("SUN_DISCS", "MOVING_SKY")
        names = [os.path.basename(p) for p in paths]
        folder = None
        if shows_sky and self.visible_sky == "MOVING_SKY":
            if not bpy.data.filepath:
                raise InputError("save the .blend first: the moving sky's frames are written next to it")
            base = os.path.splitext(bpy.data.filepath)[0]
            folder = self._sky_folder = base + "_di_sky"
            self._sky_partial = folder + ".partial"
            if os.path.exists(self._sky_partial):
                shutil.rmtree(self._sky_partial)
            os.makedirs(self._sky_partial)

        def work(progress, cancel):
            budget = Budget(progress, cancel, limit)
            concentrated = hybrid or sun_discs
            summaries = [_summary(src, name, budget, concentrated, solid_angle) for src, name in zip(sources, names)]
            self._warnings = [w for s in summaries for w in s.warnings]
            # Hybrid: only the concentrated part becomes lamps; the rest stays in the world.
            parts = [s.concentrated_grid if hybrid else s for s in summaries]

            def light_sets(n):
                return [envmap.extract_lights(part, n, mode, name=name, **budget.forward("light extraction"))
                        for part, name in zip(parts, names)]

            # "Lights" is the scene's lamp count: as many lights a map as keep the paths within it.
            lamps, self._per_map = envmap.interpolate_within(light_sets, count, len(parts),
                                                             per_channel=mode == "per_channel",
                                                             **budget.forward("light interpolation"))
            sky = None
            if concentrated:
                sky = envmap.visible_sun(summaries, solid_angle=solid_angle, names=names,
                                         **budget.forward("visible sun"))
            if folder is not None:  # the residual skies move too: a small motion layer a frame
                for frame, layer in envmap.motion_frames(summaries, frames, names=names,
                                                         **budget.forward("sky motion")):
                    envmap.save_exr(os.path.join(self._sky_partial, f"sky_{frame:04d}.exr"), layer)
            return lamps, sky

        return work

    def discard(self, context):
        super().discard(context)
        partial = getattr(self, "_sky_partial", None)
        if partial and os.path.isdir(partial):
            shutil.rmtree(partial)

    def finish(self, context, result):
        paths, sky = result
        frames = self._frames
        # With moving sun discs, glossy rays see the sun in the world: the lamps hide from them.
        discs = sky.discs if sky is not None and self.visible_sky in ("SUN_DISCS", "MOVING_SKY") else None
        sequence = None
        if getattr(self, "_sky_partial", None):  # the new frames replace the old folder only now
            if os.path.isdir(self._sky_folder):
                shutil.rmtree(self._sky_folder)
            os.replace(self._sky_partial, self._sky_folder)
            sequence = sun_lamps.sky_sequence(os.path.join(self._sky_folder, f"sky_{frames[0]:04d}.exr"), frames)
        summary = f"{paths.lamps} lamps, {len(frames)} maps, frames {frames[0]}-{frames[-1]}"
        try:
            coll = sun_lamps.build_lamps(context.scene, paths, frames, scene_data.ROLE_LAMPS, "DI Sun Lamps", summary,
                                         glossy=discs is None)
            if self.hybrid or self.set_world:
                # The world shows the user's own maps: the residual sky (each pixel's luminance
                # capped at its map's tau) is formed in the shader, so nothing is written; the
                # moving sky adds its motion layers to exactly those residuals.
                camera_taus = sky.taus if discs is not None or sequence is not None else None
                sun_lamps.build_world(context.scene, frames, self._maps, camera_taus=camera_taus,
                                      lighting_taus=sky.taus if self.hybrid else None, discs=discs,
                                      motion_sequence=sequence)
        except BaseException:
            if sequence is not None and sequence.name in bpy.data.images and sequence.users == 0:
                bpy.data.images.remove(sequence)
            raise
        self._images.release(self._maps if self.hybrid or self.set_world else ())
        kind = "hybrid: lamps for the concentrated light, residual maps in the world" if self.hybrid else "lamps"
        if discs is not None:
            kind += f"; the camera sees {discs.lamps} moving sun disc{'s' if discs.lamps > 1 else ''}"
        if sequence is not None:
            kind += f"{' over' if discs is not None else '; the camera sees'} the moving sky in " \
                    f"{bpy.path.relpath(self._sky_folder)}"
        elif discs is None and sky is not None and self.visible_sky != "CROSSFADE":
            kind += "; a map has no concentrated light, so the camera sees the maps cross-faded"
        note = _other_lamps_note(context, scene_data.ROLE_LAMPS)
        per_map = f"{self._per_map} lights a map{' and channel' if self.mode == 'per_channel' else ''}"
        return _with_warnings(f"{paths.lamps} lamps ({per_map}, {self.count} asked for) keyed over frames "
                              f"{frames[0]}-{frames[-1]} in '{coll.name}' ({kind}){note}", self._warnings)


def _auto_radius(size, count):
    return 0.3 * (size[0] * size[1] / max(count, 1)) ** 0.5


class DI_OT_image_to_stipples(LoadingOperator, bpy.types.Operator):
    """Turn an image into stipple dots (weighted Voronoi stippling): the active image of the
    list when run from the panel; a file browser from a menu or search"""
    bl_idname = "di.image_to_stipples"
    bl_label = "Image to Stipples"
    bl_options = {"REGISTER", "UNDO", "PRESET"}
    file_property = "filepath"

    filepath: StringProperty(name="Image", subtype="FILE_PATH", options={"SKIP_SAVE"},
                             description="The image to stipple (dark is dense)")
    filter_glob: StringProperty(default="*" + ";*".join(props.IMAGE_EXTENSIONS), options={"HIDDEN"})
    count: props.stipple_count()
    iterations: props.stipple_iterations()
    seed: props.seed()
    dot_radius: FloatProperty(name="Dot Radius (px)", default=0.0, min=0.0,
                              description="The dots' radius in image pixels (0: from the stipple spacing)")
    size_variation: props.size_variation()
    shape: props.shape()

    def prepare(self, context):
        _settings_fill(self, context, props.STIPPLE_SETTINGS)
        _, px = self._loader().load(self.filepath, StippleError)
        self._images.release()  # only the pixels are needed
        self._pixels = px
        self._size = (px.shape[1], px.shape[0])
        count, iterations, seed, limit = self.count, self.iterations, self.seed, prefs.time_limit(context)
        return lambda progress, cancel: stipple.stipple(px, count, iterations=iterations, seed=seed,
                                                        progress=progress, cancel=cancel, max_seconds=limit)

    def finish(self, context, pts):
        radius = self.dot_radius or _auto_radius(self._size, self.count)
        radius = stipple.dot_radii(self._pixels, pts, radius, self.size_variation)
        angles = stipple.orientations(self._pixels, pts) if self.shape == "LINES" else None
        name = os.path.basename(self.filepath)
        coll = stipples.build(context.scene, scene_data.ROLE_STIPPLES, "DI Stipples", pts, self._size, radius,
                              angles=angles, summary=f"{len(pts)} stipples of {name}")
        return f"{len(pts)} stipples of {name} in '{coll.name}'"


class DI_OT_animate_stipple_warp(LoadingOperator, bpy.types.Operator):
    """Stipple the images of the list and warp each into the next, at their frames, along
    collision-free straight paths"""
    bl_idname = "di.animate_stipple_warp"
    bl_label = "Animate Stipple Warp"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    count: props.stipple_count()
    iterations: props.stipple_iterations()
    seed: props.seed()
    size_variation: props.size_variation()
    shape: props.shape()

    @classmethod
    def poll(cls, context):
        return super().poll(context) and _two_in_list(cls, context, "stipple_images", "images")

    def prepare(self, context):
        _settings_fill(self, context, props.STIPPLE_SETTINGS)
        frames, paths = _keys(context.scene.di_settings.stipple_images, "images")
        if (self.size_variation > 0 or self.shape == "LINES") and len(paths) > 2:
            raise InputError("size variation and lines blend between two images; use dots of one size for a sequence")
        loader = self._loader()
        pixels = [loader.load(p, StippleError)[1] for p in paths]
        loader.release()
        h0, w0 = pixels[0].shape[:2]
        for px, p in zip(pixels[1:], paths[1:]):
            if abs(px.shape[1] / px.shape[0] - w0 / h0) > 1e-3 * w0 / h0:
                raise InputError(f"images differ in aspect: {os.path.basename(paths[0])} is {w0}x{h0}, "
                                 f"{os.path.basename(p)} is {px.shape[1]}x{px.shape[0]}")
        self._size, self._frames = (w0, h0), frames
        count, iterations, seed, limit = self.count, self.iterations, self.seed, prefs.time_limit(context)
        variation, radius, lines = self.size_variation, _auto_radius(self._size, count), self.shape == "LINES"

        def work(progress, cancel):
            # Each image's own stipples, in the first image's pixel frame; consecutive sets are
            # paired optimally and the pairings chained, so every stipple has one path. One
            # time limit bounds the whole job.
            budget = Budget(progress, cancel, limit)
            sets = [stipple.stipple(px, count, iterations=iterations, seed=seed + k, **budget.forward("stippling"))
                    * (w0 / px.shape[1]) for k, px in enumerate(pixels)]
            chain = [np.arange(count)]
            for k in range(len(sets) - 1):
                perm = stipple.pair(sets[k][chain[-1]], sets[k + 1], **budget.forward("stipple pairing"))
                chain.append(perm)
            keyed = [s[idx] for s, idx in zip(sets, chain)]
            radii = [stipple.dot_radii(px, s * (px.shape[1] / w0), radius, variation) for px, s in zip(pixels, keyed)]
            turns = [stipple.orientations(px, s * (px.shape[1] / w0)) for px, s in zip(pixels, keyed)] if lines else None
            return keyed, radii, turns

        return work

    def finish(self, context, result):
        keyed, radii, turns = result
        two = len(keyed) == 2
        frames = self._frames
        summary = f"{self.count} stipples, {len(frames)} images, frames {frames[0]}-{frames[-1]}"
        coll = stipples.build(context.scene, scene_data.ROLE_WARP, "DI Stipple Warp", keyed[0], self._size, radii[0],
                              keyed[1:], frames, radius_b=radii[1] if two else None,
                              angles=turns[0] if turns else None, angles_b=turns[1] if turns else None,
                              summary=summary)
        return f"{self.count} stipples warp over frames {frames[0]}-{frames[-1]} in '{coll.name}'"


def _srgb_to_linear(c):
    return np.where(c <= 0.04045, c / 12.92, ((np.maximum(c, 0) + 0.055) / 1.055) ** 2.4)


def _linear_to_srgb(c):
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.maximum(c, 0) ** (1 / 2.4) - 0.055)


def _image_pixels(img, role):
    """(float RGBA pixels top row first, their encoding: 'linear' or 'srgb') of an image
    datablock, or a ColourError naming the image."""
    if img.source not in ("FILE", "GENERATED"):
        raise ColourError(f"{role} image '{img.name}' is a {img.source.lower()}; use a single image")
    w, h = img.size
    if w == 0 or h == 0:
        raise ColourError(f"{role} image '{img.name}' has no pixels (missing or unreadable file?)")
    buf = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(buf)
    px = buf.reshape(h, w, 4)[::-1]
    if img.is_float or scene_data.reads_linear(img):
        encoding = "linear"  # Blender holds float images scene-linear
    elif img.colorspace_settings.name == "sRGB":
        encoding = "srgb"
    else:
        raise ColourError(f"{role} image '{img.name}' is in colour space '{img.colorspace_settings.name}'; "
                          "colour transfer reads sRGB and linear images")
    return np.ascontiguousarray(px), encoding


class DI_OT_transfer_colours(jobs.JobOperator, bpy.types.Operator):
    """Give the source image the colour distribution of the reference image by optimal
    transport between their colour clusters (a new image; the two are never changed),
    at any factor between them, or as an image sequence over a frame range"""
    bl_idname = "di.transfer_colours"
    bl_label = "Transfer Colours"
    bl_options = {"REGISTER", "UNDO"}

    source: StringProperty(name="Source", description="Name of the image whose colours move (default: the panel's, "
                                                      "else the image the Image Editor shows)")
    reference: StringProperty(name="Reference", description="Name of the image whose colour distribution the "
                                                            "source takes on (default: the panel's)")
    factor: props.colour_factor()
    clusters: props.colour_clusters()
    sequence: props.colour_sequence()
    frame_start: props.colour_frame_start()
    frame_end: props.colour_frame_end()

    def _images(self, context):
        st = context.scene.di_settings
        names = {}
        for role, setting in (("source", "colour_source"), ("reference", "colour_reference")):
            name = getattr(self, role)
            if not self.properties.is_property_set(role) or not name:
                chosen = getattr(st, setting)
                if chosen is None and role == "source":
                    space = getattr(context, "space_data", None)
                    chosen = getattr(space, "image", None) if getattr(space, "type", "") == "IMAGE_EDITOR" else None
                name = chosen.name if chosen is not None else ""
            if not name:
                raise ColourError(f"choose a {role} image (Transfer Colours panel)")
            if name not in bpy.data.images:
                raise ColourError(f"no image named '{name}' ({role})")
            names[role] = bpy.data.images[name]
        return names["source"], names["reference"]

    def prepare(self, context):
        _settings_fill(self, context, props.COLOUR_SETTINGS)
        src_img, ref_img = self._images(context)
        src, src_enc = _image_pixels(src_img, "source")
        ref, ref_enc = _image_pixels(ref_img, "reference")
        if ref_enc != src_enc:  # compare colours in one encoding: the source's
            ref = ref.copy()
            ref[..., :3] = _srgb_to_linear(ref[..., :3]) if src_enc == "linear" else _linear_to_srgb(ref[..., :3])
        self._names = (src_img.name, ref_img.name)
        self._float = src_img.is_float
        self._colour_space = src_img.colorspace_settings.name
        frames = None
        if self.sequence:
            if self.frame_end <= self.frame_start:
                raise ColourError(f"the sequence needs Frame End after Frame Start, got {self.frame_start}-"
                                  f"{self.frame_end}")
            if not bpy.data.filepath:
                raise ColourError("save the .blend first: the sequence's images are written next to it")
            frames = list(range(self.frame_start, self.frame_end + 1))
            base = os.path.splitext(bpy.data.filepath)[0]
            self._folder = f"{base}_di_colours"
            self._partial = self._folder + ".partial"
            if os.path.exists(self._partial):
                shutil.rmtree(self._partial)
            os.makedirs(self._partial)
        clusters, factor, limit, is_float = self.clusters, self.factor, prefs.time_limit(context), self._float
        stem = bpy.path.clean_name(f"{src_img.name}_to_{ref_img.name}")
        self._stem = stem

        def work(progress, cancel):
            budget = Budget(progress, cancel, limit, error=ColourError)
            transfer = colour.ColourTransfer(src, ref, clusters, **budget.forward("colour transfer"))
            if frames is None:
                return transfer.at(factor), transfer
            for k, frame in enumerate(frames):
                budget.check("writing the colour sequence")
                budget.report("writing frames", k / len(frames), f"frame {frame}")
                img = transfer.at(k / (len(frames) - 1))
                if is_float:
                    envmap.save_exr(os.path.join(self._partial, f"{stem}_{frame:04d}.exr"), img)
                else:
                    colour.save_png(os.path.join(self._partial, f"{stem}_{frame:04d}.png"),
                                    np.clip(np.rint(img * 255), 0, 255).astype(np.uint8))
            return None, transfer

        return work

    def discard(self, context):
        partial = getattr(self, "_partial", None)
        if partial and os.path.isdir(partial):
            shutil.rmtree(partial)

    def finish(self, context, result):
        pixels, transfer = result
        src_name, ref_name = self._names
        clusters = f"{len(transfer.source_counts)} x {len(transfer.reference_counts)} colour clusters"
        if pixels is None:
            if os.path.isdir(self._folder):
                shutil.rmtree(self._folder)
            os.replace(self._partial, self._folder)
            ext = "exr" if self._float else "png"
            first = os.path.join(self._folder, f"{self._stem}_{self.frame_start:04d}.{ext}")
            img = bpy.data.images.load(first)
            img.source = "SEQUENCE"
            img.use_fake_user = True
            scene_data.tag(img, scene_data.ROLE_COLOURS)
            return (f"'{img.name}': {self.frame_end - self.frame_start + 1} frames ({self.frame_start}-"
                    f"{self.frame_end}) from {src_name}'s colours to {ref_name}'s in "
                    f"{bpy.path.relpath(self._folder)} ({clusters})")
        h, w = pixels.shape[:2]
        name = f"{src_name} to {ref_name}"
        img = bpy.data.images.get(name)
        if img is None or not scene_data.owned(img, scene_data.ROLE_COLOURS) or img.source == "SEQUENCE" \
                or tuple(img.size) != (w, h) or img.is_float != self._float:
            img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=self._float)
            scene_data.tag(img, scene_data.ROLE_COLOURS)
        if not self._float:
            img.colorspace_settings.name = self._colour_space
        img.pixels.foreach_set(np.ascontiguousarray(pixels[::-1], dtype=np.float32).ravel())
        img.update()
        img.pack()  # kept in the .blend (a render farm needs no file) ...
        img.use_fake_user = True  # ... even before a material uses it
        return f"'{img.name}': {src_name} with {ref_name}'s colours at factor {self.factor:g} ({clusters})"


class DI_OT_select_result(bpy.types.Operator):
    """Select the objects an operator of this add-on built (its collection)"""
    bl_idname = "di.select_result"
    bl_label = "Select Result"
    bl_options = {"REGISTER", "UNDO"}

    role: EnumProperty(name="Result", items=[(r, label, f"The {label.lower()} this add-on built")
                                             for r, label in scene_data.ROLE_LABELS.items()],
                       description="Which result to select")

    @classmethod
    def poll(cls, context):
        return context.view_layer is not None

    def execute(self, context):
        coll = scene_data.find_owned_collection(context.scene, self.role)
        if coll is None:
            self.report({"ERROR"}, f"no {scene_data.ROLE_LABELS[self.role]} in this scene yet")
            return {"CANCELLED"}
        visible = set(context.view_layer.objects)
        for ob in context.view_layer.objects:
            ob.select_set(False)
        chosen = [ob for ob in coll.all_objects if ob in visible]
        for ob in chosen:
            ob.select_set(True)
        if chosen:
            context.view_layer.objects.active = chosen[0]
        self.report({"INFO"}, f"selected {len(chosen)} objects of '{coll.name}'")
        return {"FINISHED"}


CLASSES = [DI_OT_envmap_to_lights, DI_OT_animate_envmaps, DI_OT_image_to_stipples, DI_OT_animate_stipple_warp,
           DI_OT_transfer_colours, DI_OT_select_result]
