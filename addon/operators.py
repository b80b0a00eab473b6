"""Operators: each is one undo step, reports clearly, and calls the same core functions a
script would. In background mode progress is printed."""
import bpy
from bpy.props import CollectionProperty, EnumProperty, IntProperty, StringProperty

from ..core import envmap
from ..core.progress import OperationCancelled, print_progress
from . import props, sun_lamps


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


CLASSES = [DI_OT_envmap_to_lights, DI_OT_animate_envmaps]
