"""Operators: each is one undo step, reports clearly, and calls the same core functions a
script would. In background mode progress is printed."""
import bpy
from bpy.props import CollectionProperty, EnumProperty, IntProperty, StringProperty

from ..core import envmap, stipple
from ..core.progress import OperationCancelled, print_progress
from . import props, stipples, sun_lamps


def _progress():
    return print_progress if bpy.app.background else None


class DI_OT_envmap_to_lights(bpy.types.Operator):
    """Split an environment map into sun lamps that carry all of its energy"""
    bl_idname = "di.envmap_to_lights"
    bl_label = "Environment Map to Lights"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Map", subtype="FILE_PATH")
    count: IntProperty(name="Lights", default=64, min=1, max=5000)
    mode: EnumProperty(name="Mode", items=props.LIGHT_MODES, default="luminance")

    def execute(self, context):
        try:
            _, pixels = sun_lamps.read_map(self.filepath)
            lights = envmap.extract_lights(pixels, self.count, self.mode, name=self.filepath, progress=_progress())
            coll = sun_lamps.build_static_lamps(context.scene, lights)
        except (envmap.EnvmapError, ValueError, OperationCancelled) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{lights.count} sun lamps in '{coll.name}'")
        return {"FINISHED"}


class DI_OT_animate_envmaps(bpy.types.Operator):
    """Key sun lamps that move between two or more environment maps by optimal transport"""
    bl_idname = "di.animate_envmaps"
    bl_label = "Animate Between Environment Maps"
    bl_options = {"REGISTER", "UNDO"}

    maps: CollectionProperty(type=props.DI_EnvmapKey, name="Maps")
    count: IntProperty(name="Lights", default=64, min=1, max=5000)
    mode: EnumProperty(name="Mode", items=props.LIGHT_MODES, default="luminance")
    set_world: bpy.props.BoolProperty(name="Camera Sees Maps", default=True)

    def invoke(self, context, event):
        st = context.scene.di_settings
        if not self.maps:
            for item in st.envmaps:
                new = self.maps.add()
                new.filepath, new.frame = item.filepath, item.frame
        self.count, self.mode, self.set_world = st.light_count, st.light_mode, st.set_world
        return self.execute(context)

    def execute(self, context):
        try:
            entries = sorted(((m.frame, m.filepath) for m in self.maps), key=lambda e: e[0])
            if len(entries) < 2:
                raise ValueError("give at least two environment maps with frames")
            frames = [f for f, _ in entries]
            if len(set(frames)) != len(frames):
                raise ValueError(f"two maps share a frame: {frames}")
            images, sets = [], []
            for frame, path in entries:
                img, pixels = sun_lamps.read_map(path)
                images.append(img)
                sets.append(envmap.extract_lights(pixels, self.count, self.mode, name=path, progress=_progress()))
            paths = envmap.interpolate_sequence(sets, progress=_progress())
            coll = sun_lamps.build_animated_lamps(context.scene, paths, frames)
            if self.set_world:
                sun_lamps.build_world(context.scene, images, frames)
        except (envmap.EnvmapError, ValueError, OperationCancelled) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{paths.lamps} lamps keyed over frames {frames[0]}-{frames[-1]} in '{coll.name}'")
        return {"FINISHED"}


class DI_OT_image_to_stipples(bpy.types.Operator):
    """Turn an image into stipple dots (weighted Voronoi stippling)"""
    bl_idname = "di.image_to_stipples"
    bl_label = "Image to Stipples"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Image", subtype="FILE_PATH")
    count: IntProperty(name="Stipples", default=4000, min=1, max=100000)
    iterations: IntProperty(name="Lloyd Iterations", default=30, min=0, max=500)
    seed: IntProperty(name="Seed", default=0, min=0)
    dot_radius: bpy.props.FloatProperty(name="Dot Radius (px)", default=0.0, min=0.0,
                                        description="0: from the stipple spacing")

    def execute(self, context):
        try:
            px = stipples.read_image(self.filepath)
            pts = stipple.stipple(px, self.count, iterations=self.iterations, seed=self.seed, progress=_progress())
            size = (px.shape[1], px.shape[0])
            coll = stipples.build(context.scene, "DI Stipples", pts, size, self.dot_radius or _auto_radius(size, self.count))
        except (stipple.StippleError, ValueError, OperationCancelled) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(pts)} stipples in '{coll.name}'")
        return {"FINISHED"}


def _auto_radius(size, count):
    return 0.3 * (size[0] * size[1] / max(count, 1)) ** 0.5


class DI_OT_animate_stipple_warp(bpy.types.Operator):
    """Stipple two images and warp one into the other along collision-free straight paths"""
    bl_idname = "di.animate_stipple_warp"
    bl_label = "Animate Stipple Warp"
    bl_options = {"REGISTER", "UNDO"}

    image_a: StringProperty(name="Image A", subtype="FILE_PATH")
    image_b: StringProperty(name="Image B", subtype="FILE_PATH")
    count: IntProperty(name="Stipples", default=4000, min=1, max=100000)
    iterations: IntProperty(name="Lloyd Iterations", default=30, min=0, max=500)
    seed: IntProperty(name="Seed", default=0, min=0)
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=100)

    def execute(self, context):
        try:
            if self.frame_end <= self.frame_start:
                raise ValueError(f"frame range {self.frame_start}-{self.frame_end} is empty or reversed")
            pa = stipples.read_image(self.image_a)
            pb = stipples.read_image(self.image_b)
            ra, rb = pa.shape[1] / pa.shape[0], pb.shape[1] / pb.shape[0]
            if abs(ra - rb) > 1e-3 * max(ra, rb):
                raise ValueError(f"images differ in aspect: {pa.shape[1]}x{pa.shape[0]} and {pb.shape[1]}x{pb.shape[0]}")
            a = stipple.stipple(pa, self.count, iterations=self.iterations, seed=self.seed, progress=_progress())
            b = stipple.stipple(pb, self.count, iterations=self.iterations, seed=self.seed + 1, progress=_progress())
            b = b * (pa.shape[1] / pb.shape[1])  # same pixel frame as image A
            perm = stipple.pair(a, b, progress=_progress())
            size = (pa.shape[1], pa.shape[0])
            coll = stipples.build(context.scene, "DI Stipple Warp", a, size, _auto_radius(size, self.count),
                                  b[perm], (self.frame_start, self.frame_end))
        except (stipple.StippleError, ValueError, OperationCancelled) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{self.count} stipples warp over frames {self.frame_start}-{self.frame_end} in '{coll.name}'")
        return {"FINISHED"}


CLASSES = [DI_OT_envmap_to_lights, DI_OT_animate_envmaps, DI_OT_image_to_stipples, DI_OT_animate_stipple_warp]
