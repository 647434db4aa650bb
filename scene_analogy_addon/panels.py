"""The "Analogy" tab of the 3D Viewport sidebar: rooms, labels, Find analogy, results, transfers.

Object names are shown untranslated (``translate=False``); settings use
Blender's split layout (``use_property_split``). The leave-out mark is a
checkbox ("used in analogies"), not an eye: it has nothing to do with
visibility. The Results list has a "Dress" checkbox per analogous place and a
working name filter (``maplist``).
"""
from __future__ import annotations

import bpy

from . import results
from .analogy import label_report
from .export import is_ignored, object_of, user_label
from .lifecycle import LIVE
from .maplist import filter_flags, map_label

MAX_LABEL_ROWS = 8
MAX_WARNING_ROWS = 4


def _row_label(index: int, item) -> str:
    return map_label(index, [name for name in results.current_matches(item).values() if name is not None])


class SCENE_ANALOGY_UL_maps(bpy.types.UIList):
    """The found maps, best first: one analogous place each, with its "Dress" checkbox."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        row = layout.row(align=True)
        row.prop(item, "use", text="")
        row.label(text=_row_label(index, item), icon="ORIENTATION_GLOBAL", translate=False)
        row.label(text=f"cost {item.cost:.3f}", translate=False)

    def filter_items(self, context, data, propname):
        items = getattr(data, propname)
        shown = filter_flags([_row_label(i, item) for i, item in enumerate(items)], self.filter_name)
        return [self.bitflag_filter_item if s else 0 for s in shown], []


class _AnalogyPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Analogy"


def _split(layout: bpy.types.UILayout) -> bpy.types.UILayout:
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout


class SCENE_ANALOGY_PT_main(_AnalogyPanel, bpy.types.Panel):
    bl_label = "Scene Analogy"

    def draw(self, context):
        layout = _split(self.layout)
        settings = context.scene.scene_analogy
        layout.prop(settings, "reference_mode", expand=True)
        if settings.reference_mode == "COLLECTION":
            layout.prop(settings, "reference_collection", text="Reference")
        else:
            layout.prop(settings, "reference_scene", text="Reference")
        layout.prop(settings, "target_collection", text="Target")
        layout.row().prop(settings, "grouping", expand=True)
        col = layout.column(align=True)
        col.prop(settings, "top_k")
        col.prop(settings, "seed")
        count = len(context.selected_objects)
        layout.label(text=f"Region of interest: {count} selected object(s)",
                     icon="RESTRICT_SELECT_OFF" if count else "ERROR")
        live = LIVE.current()
        if live is not None:
            layout.progress(factor=live.status.fraction, type="BAR", text=live.line())
            layout.operator("scene_analogy.cancel", icon="CANCEL")
        else:
            layout.operator("scene_analogy.find", icon="VIEWZOOM")
        layout.operator("scene_analogy.export_json", icon="EXPORT")


class SCENE_ANALOGY_PT_labels(_AnalogyPanel, bpy.types.Panel):
    bl_label = "Labels"
    bl_parent_id = "SCENE_ANALOGY_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        selected = list(context.selected_objects)
        if not selected:
            layout.label(text="Select objects to see their labels")
            return
        col = layout.column(align=True)
        rows = label_report(context, selected)
        for name, text, label in rows[:MAX_LABEL_ROWS]:
            obj = object_of(name)
            row = col.row(align=True)
            row.alert = label is None
            used = not is_ignored(obj)
            op = row.operator("scene_analogy.set_ignored", text="", emboss=False,
                              icon="CHECKBOX_HLT" if used else "CHECKBOX_DEHLT")
            op.object, op.ignored = name, used
            row.label(text=name, icon="QUESTION" if label is None else "CHECKMARK", translate=False)
            shown = label or f"unknown '{text}'"
            op = row.operator("scene_analogy.set_label", translate=False,
                              text=shown if user_label(obj) else f"{shown} (suggested)")
            op.object = name
        if len(rows) > MAX_LABEL_ROWS:
            col.label(text=f"... and {len(rows) - MAX_LABEL_ROWS} more")
        layout.label(text="Unchecked objects are left out of both rooms", icon="INFO")
        layout.operator("scene_analogy.suggest_labels", icon="SHADERFX")


class SCENE_ANALOGY_PT_results(_AnalogyPanel, bpy.types.Panel):
    bl_label = "Results"
    bl_parent_id = "SCENE_ANALOGY_PT_main"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.scene_analogy
        if not settings.status:
            layout.label(text="No run yet")
            return
        if settings.status == "unmappable":
            layout.label(text="No analogy found (unmappable)", icon="ERROR")
        else:
            layout.label(text=f"{len(settings.maps)} analogous place(s), {len(results.checked(settings))} "
                              "checked to dress")
            layout.template_list("SCENE_ANALOGY_UL_maps", "", settings, "maps", settings, "active_map", rows=4)
            layout.prop(settings, "show_preview")
        layout.label(text=f"Estimated in {settings.timing_s:.1f} s", icon="TIME")
        notes = results.warnings(settings)
        for line in notes[:MAX_WARNING_ROWS]:
            layout.label(text=line, icon="INFO", translate=False)
        if len(notes) > MAX_WARNING_ROWS:
            layout.label(text=f"... and {len(notes) - MAX_WARNING_ROWS} more warnings")


class SCENE_ANALOGY_PT_transfer(_AnalogyPanel, bpy.types.Panel):
    bl_label = "Transfer"
    bl_parent_id = "SCENE_ANALOGY_PT_main"

    @classmethod
    def poll(cls, context):
        return results.has_maps(context.scene.scene_analogy)

    def draw(self, context):
        layout = _split(self.layout)
        settings = context.scene.scene_analogy
        count = len(results.checked(settings))
        layout.label(text=f"Once per checked place ({count})", icon="CHECKBOX_HLT" if count else "ERROR")
        layout.operator("scene_analogy.transfer_objects", text="Transfer Selected Props", icon="DUPLICATE")
        layout.prop(settings, "path_mode")
        layout.operator("scene_analogy.transfer_path", text="Transfer Active Agent's Path", icon="ANIM")


CLASSES = (SCENE_ANALOGY_UL_maps, SCENE_ANALOGY_PT_main, SCENE_ANALOGY_PT_labels,
           SCENE_ANALOGY_PT_results, SCENE_ANALOGY_PT_transfer)
