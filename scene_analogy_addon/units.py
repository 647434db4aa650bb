"""A scene's length unit: Blender units <-> the metres the estimator works in.

The estimator's sizes are metric (the field's radius of 0.75 m, the 0.25 m
accuracy of a map, the agent's clearance), while a Blender unit is
``unit_settings.scale_length`` metres: files made for game engines that count
in centimetres have a Unit Scale of 0.01 and a desk 160 units wide. Every
crossing between a scene's world space and the core goes through here: the
export carries world coordinates into metres (``to_metres``), and what comes
back (placements, paths, preview points) is carried into the world space of
the scene it is written to or drawn in (``from_metres``), so a prop keeps its
size in metres between two scenes of different units. A scene without a unit
system ("None") counts one unit as one metre, as Blender's own tools do.
"""
from __future__ import annotations

import bpy
import numpy as np


def metres_per_unit(scene: bpy.types.Scene) -> float:
    """How many metres one Blender unit of ``scene`` is."""
    units = scene.unit_settings
    return 1.0 if units.system == "NONE" else float(units.scale_length)


def scaling(factor: float) -> np.ndarray:
    """(4, 4) uniform scale by ``factor``: one length unit into another."""
    return np.diag([factor, factor, factor, 1.0])


def to_metres(scene: bpy.types.Scene) -> np.ndarray:
    """(4, 4) from ``scene``'s world space to the estimator's metres."""
    return scaling(metres_per_unit(scene))


def from_metres(scene: bpy.types.Scene) -> np.ndarray:
    """(4, 4) from the estimator's metres to ``scene``'s world space."""
    return scaling(1.0 / metres_per_unit(scene))


def points_from_metres(scene: bpy.types.Scene, points: np.ndarray) -> np.ndarray:
    """(N, 3) points in metres as coordinates of ``scene``'s world space."""
    return np.asarray(points, dtype=np.float64) / metres_per_unit(scene)
