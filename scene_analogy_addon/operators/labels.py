"""Labels (``l_i`` of paper §3.1) and the "leave out" mark of objects: suggest, set, toggle."""
from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from ...core import VOCABULARY
from .. import analogy
from ..export import IGNORE_PROPERTY, LABEL_PROPERTY, object_of, user_label


class SCENE_ANALOGY_OT_suggest_labels(bpy.types.Operator):
    """Give the selected assets without a label the label their names (or their parts' names) suggest"""

    bl_idname = "scene_analogy.suggest_labels"
    bl_label = "Suggest Labels"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        filled = 0
        for name, _, label in analogy.label_report(context, list(context.selected_objects)):
            obj = object_of(name)
            if not user_label(obj) and label:
                obj[LABEL_PROPERTY] = label
                filled += 1
        self.report({"INFO"}, f"suggested {filled} label(s)")
        return {"FINISHED"}


LABEL_ITEMS = [(word, word, f"Label the object '{word}'") for word in VOCABULARY]


def _object(op: bpy.types.Operator) -> bpy.types.Object | None:
    obj = object_of(op.object)
    if obj is None:
        op.report({"ERROR"}, f"there is no object named '{op.object}'")
    return obj


class SCENE_ANALOGY_OT_set_label(bpy.types.Operator):
    """Choose the object's label from the model vocabulary"""

    bl_idname = "scene_analogy.set_label"
    bl_label = "Set Label"
    bl_options = {"REGISTER", "UNDO"}
    bl_property = "label"

    object: StringProperty(name="Object", options={"SKIP_SAVE"})
    label: EnumProperty(name="Label", items=LABEL_ITEMS)

    def execute(self, context):
        obj = _object(self)
        if obj is None:
            return {"CANCELLED"}
        obj[LABEL_PROPERTY] = self.label
        return {"FINISHED"}

    def invoke(self, context, event):
        context.window_manager.invoke_search_popup(self)
        return {"RUNNING_MODAL"}


class SCENE_ANALOGY_OT_set_ignored(bpy.types.Operator):
    """Leave the object out of both rooms when finding analogies (e.g. props to transfer), or take it back in"""

    bl_idname = "scene_analogy.set_ignored"
    bl_label = "Leave Out"
    bl_options = {"REGISTER", "UNDO"}

    object: StringProperty(name="Object", options={"SKIP_SAVE"})
    ignored: BoolProperty(name="Left Out", default=True)

    def execute(self, context):
        obj = _object(self)
        if obj is None:
            return {"CANCELLED"}
        obj[IGNORE_PROPERTY] = self.ignored
        return {"FINISHED"}


CLASSES = (SCENE_ANALOGY_OT_suggest_labels, SCENE_ANALOGY_OT_set_label, SCENE_ANALOGY_OT_set_ignored)
