"""Viewport preview of the stored maps: the RoI keypoints P_RoI, their images F(P_RoI), the lines between.

A ``SpaceView3D`` draw handler (UI sessions only; there is no viewport in
background mode). Each view draws what lies in the scene it shows
(``preview_plan.drawing_for``), so the reference points appear when viewing
the reference scene; nothing is drawn while the view's overlays are off. GPU
batches are cached per result (``preview_plan.BatchCache``, per result and viewed scene) and rebuilt only
when the result, the active map or the checked maps change, not per redraw.
"""
from __future__ import annotations

import json
from functools import partial

import bpy
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

from . import results
from .preview_plan import (
    BatchCache,
    Drawing,
    ResultView,
    cache_key,
    drawing_for,
    geometry,
)
from .units import points_from_metres

SOURCE_COLOUR = (0.2, 0.6, 1.0, 0.8)
MAPPED_COLOUR = (1.0, 0.45, 0.1, 0.9)
OTHER_COLOUR = (1.0, 0.75, 0.3, 0.6)
LINE_COLOUR = (1.0, 1.0, 1.0, 0.25)
POINT_SIZE = 6.0


def result_view(scene: bpy.types.Scene) -> ResultView | None:
    """The stored result of ``scene`` as the preview sees it (None: nothing to preview)."""
    settings = scene.scene_analogy
    if not settings.show_preview or not results.has_maps(settings):
        return None
    other = settings.result_scene if settings.result_kind == "SCENE" else None
    active = min(settings.active_map, len(settings.maps) - 1)
    return ResultView(scene.name, other.name if other is not None else scene.name, settings.result_key,
                      active, tuple(results.checked(settings)))


def _map_points(settings, index: int) -> tuple[np.ndarray, np.ndarray]:
    """Map ``index``'s RoI points and their images (stored in metres), each in the world space of
    the scene it lies in."""
    data = json.loads(settings.maps[index].map_json)
    scene = settings.id_data
    other = settings.result_scene if settings.result_kind == "SCENE" and settings.result_scene else scene
    return (points_from_metres(scene, data.get("roi_points", [])),
            points_from_metres(other, data.get("mapped_points", [])))


def build_batches(settings, drawing: Drawing) -> list:
    """(batch, shader, colour) per non-empty layer of the drawing."""
    geo = geometry(lambda i: _map_points(settings, i), drawing)
    points = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
    lines = gpu.shader.from_builtin("UNIFORM_COLOR")
    layers = [(lines, "LINES", geo.lines, LINE_COLOUR), (points, "POINTS", geo.source, SOURCE_COLOUR),
              (points, "POINTS", geo.others, OTHER_COLOUR), (points, "POINTS", geo.active, MAPPED_COLOUR)]
    return [(batch_for_shader(shader, kind, {"pos": pos}), shader, colour)
            for shader, kind, pos, colour in layers if len(pos)]


def visible_results(space, viewed: bpy.types.Scene) -> list[tuple[bpy.types.Scene, ResultView, Drawing]]:
    """The stored results a 3D view of scene ``viewed`` draws, and what of each; nothing while the
    view's overlays are off."""
    if space is None or not space.overlay.show_overlays:
        return []
    shown = []
    for scene in bpy.data.scenes:
        view = result_view(scene)
        drawing = drawing_for(viewed.name, view) if view is not None else None
        if drawing is not None:
            shown.append((scene, view, drawing))
    return shown


class PreviewDrawer:
    """The draw callback and its batch cache (one per registered handler)."""

    def __init__(self) -> None:
        self.cache = BatchCache()

    def draw(self) -> None:
        context = bpy.context
        shown = visible_results(context.space_data, context.scene)
        if not shown:
            return
        gpu.state.point_size_set(POINT_SIZE)
        gpu.state.blend_set("ALPHA")
        for scene, view, drawing in shown:
            build = partial(build_batches, scene.scene_analogy, drawing)
            for batch, shader, colour in self.cache.get((scene.name, context.scene.name),
                                                        cache_key(view, drawing), build):
                shader.uniform_float("color", colour)
                batch.draw(shader)
        gpu.state.blend_set("NONE")
        gpu.state.point_size_set(1.0)


_HANDLES: list = []    # (draw handler, drawer) while registered in a UI session


def register() -> None:
    drawer = PreviewDrawer()
    _HANDLES.append((bpy.types.SpaceView3D.draw_handler_add(drawer.draw, (), "WINDOW", "POST_VIEW"), drawer))


def unregister() -> None:
    while _HANDLES:
        handle, drawer = _HANDLES.pop()
        bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
        drawer.cache.clear()
