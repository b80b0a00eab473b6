"""Operators: each is one undo step, reports clearly, and calls the same core functions a
script would. Long work runs through jobs.JobOperator (worker thread from the UI)."""
import bpy
import numpy as np
from bpy.props import CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core import envmap, stipple
from . import jobs, prefs, props, stipples, sun_lamps


class DI_OT_envmap_to_lights(jobs.JobOperator, bpy.types.Operator):
    """Split an environment map into sun lamps that carry all of its energy"""
    bl_idname = "di.envmap_to_lights"
    bl_label = "Environment Map to Lights"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filepath: StringProperty(name="Map", subtype="FILE_PATH")
    count: IntProperty(name="Lights", default=64, min=1, max=5000)
    mode: EnumProperty(name="Mode", items=props.LIGHT_MODES, default="luminance")

    def prepare(self, context):
        _default_count(self, context, "light_count")
        _, pixels = sun_lamps.read_map(self.filepath)
        self._warnings = envmap.validate(pixels, self.filepath)[1]
        path, count, mode = self.filepath, self.count, self.mode
        return lambda progress, cancel: envmap.extract_lights(pixels, count, mode, name=path,
                                                              progress=progress, cancel=cancel)

    def finish(self, context, lights):
        coll = sun_lamps.build_static_lamps(context.scene, lights)
        return _with_warnings(f"{lights.count} sun lamps in '{coll.name}'", self._warnings)


class DI_OT_animate_envmaps(jobs.JobOperator, bpy.types.Operator):
    """Key sun lamps that move between two or more environment maps by optimal transport
    (without maps given, the maps and settings of the scene's Displacement panel are used)"""
    bl_idname = "di.animate_envmaps"
    bl_label = "Animate Between Environment Maps"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    maps: CollectionProperty(type=props.DI_EnvmapKey, name="Maps")
    count: IntProperty(name="Lights", default=64, min=1, max=5000)
    mode: EnumProperty(name="Mode", items=props.LIGHT_MODES, default="luminance")
    set_world: bpy.props.BoolProperty(name="Camera Sees Maps", default=True)
    hybrid: bpy.props.BoolProperty(name="Hybrid", default=False, description=props.HYBRID_HELP)
    hybrid_solid_angle: FloatProperty(name="Concentrated Solid Angle", default=0.02, min=1e-5, max=12.0,
                                      description=props.HYBRID_ANGLE_HELP)

    def prepare(self, context):
        _default_count(self, context, "light_count")
        # Called with no maps (the panel's button), it takes the maps and settings of the scene.
        if not self.maps:
            st = context.scene.di_settings
            for item in st.envmaps:
                new = self.maps.add()
                new.filepath, new.frame = item.filepath, item.frame
            self.count, self.mode, self.set_world = st.light_count, st.light_mode, st.set_world
            self.hybrid, self.hybrid_solid_angle = st.hybrid, st.hybrid_solid_angle
        entries = sorted(((m.frame, m.filepath) for m in self.maps), key=lambda e: e[0])
        if len(entries) < 2:
            raise ValueError("give at least two environment maps with frames")
        frames = [f for f, _ in entries]
        if len(set(frames)) != len(frames):
            raise ValueError(f"two maps share a frame: {frames}")
        loaded = [sun_lamps.read_map(path) for _, path in entries]
        self._warnings = [w for (_, px), (_, path) in zip(loaded, entries) for w in envmap.validate(px, path)[1]]
        names = [path for _, path in entries]
        count, mode, limit = self.count, self.mode, prefs.time_limit(context)
        hybrid, solid_angle = self.hybrid, self.hybrid_solid_angle
        self._images, self._frames, self._names = [img for img, _ in loaded], frames, names

        def work(progress, cancel):
            residuals, sources = [], []
            for (_, px), name in zip(loaded, names):
                if hybrid:  # only the concentrated part becomes lamps; the rest stays in the world
                    px, rest, _ = envmap.split_concentrated(px, solid_angle, name=name)
                    residuals.append(rest)
                sources.append(px)
            sets = [envmap.extract_lights(px, count, mode, name=name, progress=progress, cancel=cancel)
                    for px, name in zip(sources, names)]
            return envmap.interpolate_sequence(sets, max_seconds=limit, progress=progress, cancel=cancel), residuals

        return work

    def finish(self, context, result):
        paths, residuals = result
        coll = sun_lamps.build_animated_lamps(context.scene, paths, self._frames)
        if residuals:
            import os
            lighting = [sun_lamps.residual_image(f"DI Residual {os.path.basename(n)}", r)
                        for n, r in zip(self._names, residuals)]
            try:
                sun_lamps.build_world(context.scene, self._images, self._frames, lighting_images=lighting)
            except BaseException:
                for img in lighting:
                    bpy.data.images.remove(img)
                raise
        elif self.set_world:
            sun_lamps.build_world(context.scene, self._images, self._frames)
        kind = "hybrid: lamps for the concentrated light, residual maps in the world" if residuals else "lamps"
        return _with_warnings(f"{paths.lamps} lamps keyed over frames {self._frames[0]}-{self._frames[-1]} "
                              f"in '{coll.name}' ({kind})", self._warnings)


def _with_warnings(message, warnings):
    """Pixels cleaned on load (NaN, infinite, negative -> 0) are counted in the report."""
    return message if not warnings else f"{message}; warning: {'; '.join(warnings)}"


def _default_count(op, context, name):
    """A count the caller did not give comes from the add-on preferences."""
    if not op.properties.is_property_set("count"):
        op.count = getattr(prefs.get(context), name)


def _auto_radius(size, count):
    return 0.3 * (size[0] * size[1] / max(count, 1)) ** 0.5


class DI_OT_image_to_stipples(jobs.JobOperator, bpy.types.Operator):
    """Turn an image into stipple dots (weighted Voronoi stippling)"""
    bl_idname = "di.image_to_stipples"
    bl_label = "Image to Stipples"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filepath: StringProperty(name="Image", subtype="FILE_PATH")
    count: IntProperty(name="Stipples", default=4000, min=1, max=100000)
    iterations: IntProperty(name="Lloyd Iterations", default=30, min=0, max=500)
    seed: IntProperty(name="Seed", default=0, min=0)
    dot_radius: FloatProperty(name="Dot Radius (px)", default=0.0, min=0.0, description="0: from the stipple spacing")
    size_variation: FloatProperty(name="Size Variation", default=0.0, min=0.0, max=1.0,
                                  description="Dots grow with the local darkness (0: all dots equal)")
    shape: EnumProperty(name="Shape", default="DOTS", items=props.STIPPLE_SHAPES)

    def prepare(self, context):
        _default_count(self, context, "stipple_count")
        px = stipples.read_image(self.filepath)
        self._pixels = px
        self._size = (px.shape[1], px.shape[0])
        count, iterations, seed = self.count, self.iterations, self.seed
        return lambda progress, cancel: stipple.stipple(px, count, iterations=iterations, seed=seed,
                                                        progress=progress, cancel=cancel)

    def finish(self, context, pts):
        radius = self.dot_radius or _auto_radius(self._size, self.count)
        radius = stipple.dot_radii(self._pixels, pts, radius, self.size_variation)
        angles = stipple.orientations(self._pixels, pts) if self.shape == "LINES" else None
        coll = stipples.build(context.scene, "DI Stipples", pts, self._size, radius, angles=angles)
        return f"{len(pts)} stipples in '{coll.name}'"


class DI_OT_animate_stipple_warp(jobs.JobOperator, bpy.types.Operator):
    """Stipple two images (or a sequence) and warp one into the next along collision-free
    straight paths"""
    bl_idname = "di.animate_stipple_warp"
    bl_label = "Animate Stipple Warp"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    image_a: StringProperty(name="Image A", subtype="FILE_PATH")
    image_b: StringProperty(name="Image B", subtype="FILE_PATH")
    count: IntProperty(name="Stipples", default=4000, min=1, max=100000)
    iterations: IntProperty(name="Lloyd Iterations", default=30, min=0, max=500)
    seed: IntProperty(name="Seed", default=0, min=0)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=100)
    size_variation: FloatProperty(name="Size Variation", default=0.0, min=0.0, max=1.0,
                                  description="Dots grow with the local darkness and blend to their partner's size "
                                              "(two images only)")
    images: CollectionProperty(type=props.DI_StippleKey, name="Sequence",
                               description="Three or more images with frames (instead of Image A/B and the range)")
    shape: EnumProperty(name="Shape", default="DOTS", items=props.STIPPLE_SHAPES)

    def prepare(self, context):
        _default_count(self, context, "stipple_count")
        if self.images:
            entries = sorted(((item.frame, item.filepath) for item in self.images), key=lambda e: e[0])
        else:
            entries = [(self.frame_start, self.image_a), (self.frame_end, self.image_b)]
        frames = [f for f, _ in entries]
        if len(entries) < 2:
            raise ValueError("give at least two images")
        if any(b <= a for a, b in zip(frames, frames[1:])):
            raise ValueError(f"frame range {'-'.join(map(str, frames))} is empty or reversed")
        if (self.size_variation > 0 or self.shape == "LINES") and len(entries) > 2:
            raise ValueError("size variation and lines blend between two images; use dots of one size for a sequence")
        pixels = [stipples.read_image(path) for _, path in entries]
        h0, w0 = pixels[0].shape[:2]
        for px in pixels[1:]:
            if abs(px.shape[1] / px.shape[0] - w0 / h0) > 1e-3 * w0 / h0:
                raise ValueError(f"images differ in aspect: {w0}x{h0} and {px.shape[1]}x{px.shape[0]}")
        self._size, self._frames = (w0, h0), frames
        count, iterations, seed, limit = self.count, self.iterations, self.seed, prefs.time_limit(context)
        variation, radius, lines = self.size_variation, _auto_radius(self._size, count), self.shape == "LINES"

        def work(progress, cancel):
            # Each image's own stipples, in the first image's pixel frame; consecutive sets are
            # paired optimally and the pairings chained, so every stipple has one path.
            sets = [stipple.stipple(px, count, iterations=iterations, seed=seed + k, progress=progress, cancel=cancel)
                    * (w0 / px.shape[1]) for k, px in enumerate(pixels)]
            chain = [np.arange(count)]
            for k in range(len(sets) - 1):
                perm = stipple.pair(sets[k][chain[-1]], sets[k + 1], max_seconds=limit, progress=progress, cancel=cancel)
                chain.append(perm)
            keyed = [s[idx] for s, idx in zip(sets, chain)]
            radii = [stipple.dot_radii(px, s * (px.shape[1] / w0), radius, variation) for px, s in zip(pixels, keyed)]
            turns = [stipple.orientations(px, s * (px.shape[1] / w0)) for px, s in zip(pixels, keyed)] if lines else None
            return keyed, radii, turns

        return work

    def finish(self, context, result):
        keyed, radii, turns = result
        two = len(keyed) == 2
        coll = stipples.build(context.scene, "DI Stipple Warp", keyed[0], self._size, radii[0], keyed[1:],
                              self._frames, radius_b=radii[1] if two else None,
                              angles=turns[0] if turns else None, angles_b=turns[1] if turns else None)
        return f"{self.count} stipples warp over frames {self._frames[0]}-{self._frames[-1]} in '{coll.name}'"


CLASSES = [DI_OT_envmap_to_lights, DI_OT_animate_envmaps, DI_OT_image_to_stipples, DI_OT_animate_stipple_warp]
