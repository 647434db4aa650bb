"""Viewport preview of the chosen map: the RoI keypoints P_RoI and their images F(P_RoI).

A ``SpaceView3D`` draw handler (UI sessions only; there is no viewport in
background mode) draws the stored points of the active map; parsing is cached
per stored map text, so redraws cost only the draw call.
"""
from __future__ import annotations

import json
from functools import lru_cache

import bpy
import gpu
import numpy as np
from gpu_extras.batch import batch_for_shader

SOURCE_COLOUR = (0.2, 0.6, 1.0, 0.8)
MAPPED_COLOUR = (1.0, 0.45, 0.1, 0.9)
POINT_SIZE = 6.0


@lru_cache(maxsize=8)
def _points(map_json: str) -> tuple[np.ndarray, np.ndarray]:
    data = json.loads(map_json)
    return (np.asarray(data.get("roi_points", []), dtype=np.float32).reshape(-1, 3),
            np.asarray(data.get("mapped_points", []), dtype=np.float32).reshape(-1, 3))


def draw_preview() -> None:
    settings = bpy.context.scene.scene_analogy
    if not settings.show_preview or settings.status != "mapped" or not settings.maps:
        return
    index = min(settings.active_map, len(settings.maps) - 1)
    source, mapped = _points(settings.maps[index].map_json)
    shader = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
    gpu.state.point_size_set(POINT_SIZE)
    gpu.state.blend_set("ALPHA")
    for points, colour in ((source, SOURCE_COLOUR), (mapped, MAPPED_COLOUR)):
        if len(points):
            batch = batch_for_shader(shader, "POINTS", {"pos": points})
            shader.uniform_float("color", colour)
            batch.draw(shader)
    gpu.state.blend_set("NONE")
    gpu.state.point_size_set(1.0)


def add_handler():
    """Register the draw callback; returns the handle ``remove_handler`` needs."""
    return bpy.types.SpaceView3D.draw_handler_add(draw_preview, (), "WINDOW", "POST_VIEW")


def remove_handler(handle) -> None:
    bpy.types.SpaceView3D.draw_handler_remove(handle, "WINDOW")
    _points.cache_clear()
