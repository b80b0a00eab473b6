"""The two lists of the Displacement panel (environment maps, stipple images): a UIList,
operators to add (file browser, several files at once, or drag and drop), remove, move and
spread the frames, the same operators a script calls:

    bpy.ops.di.list_add(target="MAPS", filepath="/maps/sunrise.exr", frame=1)
    bpy.ops.di.list_add(target="MAPS", filepath="/maps/sunset.exr", frame=100)
    bpy.ops.di.animate_envmaps()
"""
import os

import bpy
from bpy.props import CollectionProperty, EnumProperty, IntProperty, StringProperty

from . import jobs, props

TARGETS = [("MAPS", "Environment Maps", "The list of environment maps (.exr, .hdr)"),
           ("IMAGES", "Stipple Images", "The list of images to stipple"),
           ("AUTO", "By File Type", "Maps for .exr and .hdr files, stipple images for the others")]


def _list(context, target):
    name, index, _ = props.LISTS[target]
    st = context.scene.di_settings
    return st, getattr(st, name), index


class ListOperator:
    """What every list operator shares: which list it works on, and that the scene has
    the add-on's settings."""
    bl_options = {"REGISTER", "UNDO"}

    target: EnumProperty(name="List", items=TARGETS[:2], description="Which list of the Displacement panel")

    @classmethod
    def poll(cls, context):
        return getattr(context.scene, "di_settings", None) is not None


class DI_UL_keys(bpy.types.UIList):
    """A row per key: the file (name, full path in the tooltip) and its frame."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_property, index=0, flt_flag=0):
        row = layout.row(align=True)
        missing = item.filepath and not os.path.isfile(bpy.path.abspath(item.filepath))
        row.alert = bool(missing)
        row.prop(item, "filepath", text="", emboss=False, icon="ERROR" if missing else "FILE_IMAGE")
        row.prop(item, "frame", text="")


class DI_OT_list_add(ListOperator, bpy.types.Operator):
    """Add files to a list of the Displacement panel (several at once from the file browser,
    or dropped onto the 3D View). Without a frame, the first files of an empty list spread
    over the scene's frame range and later ones continue the list's spacing"""
    bl_idname = "di.list_add"
    bl_label = "Add Files"

    target: EnumProperty(name="List", items=TARGETS, default="AUTO", description="Which list the files join")
    filepath: StringProperty(subtype="FILE_PATH", options={"SKIP_SAVE"}, description="A file to add")
    directory: StringProperty(subtype="DIR_PATH", options={"SKIP_SAVE", "HIDDEN"})
    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"SKIP_SAVE", "HIDDEN"})
    frame: IntProperty(name="Frame", default=1, description="Frame of the first added file (default: automatic)",
                       options={"SKIP_SAVE"})
    filter_glob: StringProperty(default="*" + ";*".join(props.IMAGE_EXTENSIONS), options={"HIDDEN"})

    def _paths(self):
        if self.files and self.directory:
            return [os.path.join(self.directory, f.name) for f in self.files if f.name]
        return [self.filepath] if self.filepath else []

    def invoke(self, context, event):
        if self._paths():  # dropped files, or a call with paths
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        paths = self._paths()
        if not paths:
            self.report({"ERROR"}, "no file given")
            return {"CANCELLED"}
        groups = {}
        for path in paths:
            target = self.target
            if target == "AUTO":
                target = "MAPS" if path.lower().endswith(props.MAP_EXTENSIONS) else "IMAGES"
            ext = os.path.splitext(path)[1].lower()
            if ext not in props.LISTS[target][2]:
                self.report({"ERROR"}, f"{os.path.basename(path)}: {ext or 'no extension'} is not a supported "
                                       f"file type for {dict((t[0], t[1]) for t in TARGETS)[target]}")
                return {"CANCELLED"}
            groups.setdefault(target, []).append(path)
        for target, group in groups.items():
            st, items, index = _list(context, target)
            frames = self._frames(context, items, len(group))
            for path, frame in zip(group, frames):
                item = items.add()
                item.filepath, item.frame = path, frame
            setattr(st, index, len(items) - 1)
        added = ", ".join(f"{len(g)} to {dict((t[0], t[1]) for t in TARGETS)[t]}" for t, g in groups.items())
        self.report({"INFO"}, f"added {added}")
        return {"FINISHED"}

    def _frames(self, context, items, count):
        if self.properties.is_property_set("frame"):
            step = _spacing(context, items, count)
            return [self.frame + k * step for k in range(count)]
        if len(items) == 0:
            return spread(context.scene.frame_start, context.scene.frame_end, count)
        last = max(item.frame for item in items)
        step = _spacing(context, items, count)
        return [last + (k + 1) * step for k in range(count)]


def _spacing(context, items, count):
    frames = sorted(item.frame for item in items)
    if len(frames) >= 2:
        return max(1, round((frames[-1] - frames[0]) / (len(frames) - 1)))
    scene = context.scene
    return max(1, round((scene.frame_end - scene.frame_start) / max(1, count)))


def spread(start, end, count):
    """``count`` integer frames from start to end, evenly spread (strictly increasing)."""
    if count == 1:
        return [start]
    end = max(end, start + count - 1)
    return [round(start + k * (end - start) / (count - 1)) for k in range(count)]


class DI_OT_list_remove(ListOperator, bpy.types.Operator):
    """Remove the active entry of the list"""
    bl_idname = "di.list_remove"
    bl_label = "Remove"

    def execute(self, context):
        st, items, index = _list(context, self.target)
        k = getattr(st, index)
        if not 0 <= k < len(items):
            self.report({"ERROR"}, "the list has no active entry")
            return {"CANCELLED"}
        items.remove(k)
        setattr(st, index, max(0, min(k, len(items) - 1)))
        return {"FINISHED"}


class DI_OT_list_move(ListOperator, bpy.types.Operator):
    """Move the active file up or down the list: it swaps places, and frames, with its
    neighbour, so it plays earlier or later"""
    bl_idname = "di.list_move"
    bl_label = "Move"

    direction: EnumProperty(name="Direction", items=[("UP", "Up", "Earlier in the list"),
                                                     ("DOWN", "Down", "Later in the list")],
                            description="Which way the active file moves")

    def execute(self, context):
        st, items, index = _list(context, self.target)
        k = getattr(st, index)
        other = k - 1 if self.direction == "UP" else k + 1
        if not (0 <= k < len(items) and 0 <= other < len(items)):
            return {"CANCELLED"}
        frame_k, frame_o = items[k].frame, items[other].frame
        items.move(k, other)
        items[other].frame, items[k].frame = frame_o, frame_k  # frames stay with the places
        setattr(st, index, other)
        return {"FINISHED"}


class DI_OT_list_distribute(ListOperator, bpy.types.Operator):
    """Spread the list's frames evenly over the scene's frame range, in list order"""
    bl_idname = "di.list_distribute"
    bl_label = "Distribute Frames"

    def execute(self, context):
        _, items, _ = _list(context, self.target)
        if not items:
            self.report({"ERROR"}, "the list is empty")
            return {"CANCELLED"}
        for item, frame in zip(items, spread(context.scene.frame_start, context.scene.frame_end, len(items))):
            item.frame = frame
        return {"FINISHED"}


class DI_FH_drop(bpy.types.FileHandler):
    """Drop .exr/.hdr maps or images onto the 3D View: they join the Displacement lists."""
    bl_idname = "DI_FH_drop"
    bl_label = "Displacement Interpolation"
    bl_import_operator = "di.list_add"
    bl_file_extensions = ";".join(props.IMAGE_EXTENSIONS)

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type in ("VIEW_3D", "PROPERTIES") and not jobs.busy()


CLASSES = [DI_UL_keys, DI_OT_list_add, DI_OT_list_remove, DI_OT_list_move, DI_OT_list_distribute, DI_FH_drop]
