"""Per-object registration: bring each matched RoI object onto its counterpart (local stage).

The paper's local stage (§3.3, Eq. 6, supplement A.3) moves every RoI point
by the descriptor cost alone. Once the objects are matched, that cost is a
poor guide for *where on* the counterpart a point belongs: two shapes of the
same label differ, and the descriptors prefer a wrong place for most of the
points that end up wrong (the closing note of issue 4). Here each matched
object is registered to its counterpart's keypoints, starting from the
current map:

1. an orientation snap: the object is turned about its centroid so that its
   footprint's minimum-area rectangle lines up with the counterpart's, by the
   smallest turn (modulo a quarter turn, at most ``max_turn``); round
   footprints, whose rectangle says nothing, are left as they are. Which of
   the turns by which a box fits its counterpart's box holds (a half turn, a
   quarter turn for a squarish one) stays the map's: choosing among them by
   the descriptor cost flipped TVs and nightstands on validation pairs
   (hard PCP@0.25 0.75 -> 0.73);
2. a box fit: in the counterpart's footprint frame, each axis of the object's
   extent is mapped onto the counterpart's (scale and offset per axis, the
   scale bounded), so that the object fills its counterpart's box, as the
   canonical box frames of the pseudo ground truth (supplement C.3) assume.
   Extents come from the keypoints, whose farthest point sampling takes the
   extremes first.

The result is a target position for every point of a matched object; the
thin-plate spline of Eq. 4 then interpolates between objects
(``coarse_to_fine``). Not in the paper.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.polygon import convex_ring
from ..geometry.rigid import planar_rotation


@dataclass(frozen=True)
class RegistrationSettings:
    """How one object is registered onto its counterpart."""

    scale_range: tuple[float, float] = (0.67, 1.5)   # bounds of the box fit's per-axis scale
    min_elongation: float = 1.15    # footprint area at 45 deg / aligned: below it, round
    max_turn: float = np.radians(40.0)   # largest orientation snap


def _rectangle_areas(hull: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Area of the bounding rectangle of ``hull`` (K, 2) in the frame turned by each angle."""
    c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
    x, y = hull[None, :, 0], hull[None, :, 1]
    return np.ptp(c * x + s * y, axis=1) * np.ptp(c * y - s * x, axis=1)


@dataclass(frozen=True)
class Footprint:
    """The minimum-area rectangle around an object's points seen from above."""

    angle: float                # orientation in [0, pi/2)
    elongation: float           # the rectangle's area 45 degrees off, over its own: 1 round, 2 square


def footprint(points: np.ndarray) -> Footprint:
    """The footprint rectangle of an object's points (rotating calipers over the hull)."""
    hull = convex_ring(points[:, :2])
    if hull is None:
        return Footprint(0.0, 1.0)
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2)
    areas = _rectangle_areas(hull, angles)
    best = int(np.argmin(areas))
    diagonal = _rectangle_areas(hull, np.array([angles[best] + np.pi / 4]))[0]
    return Footprint(float(angles[best]), float(diagonal / max(areas[best], 1e-12)))


@dataclass(frozen=True)
class Counterpart:
    """A matched reference object's keypoints, with its footprint and nearest-point search
    built once (every candidate map that matches the object registers onto the same one)."""

    points: np.ndarray

    @cached_property
    def footprint(self) -> Footprint:
        return footprint(self.points)

    @cached_property
    def tree(self) -> cKDTree:
        return cKDTree(self.points)


def turned_about_centre(points: np.ndarray, turn: float) -> np.ndarray:
    """The points turned by ``turn`` about the vertical axis through their centroid."""
    if turn == 0.0:
        return points.copy()
    centre = points[:, :2].mean(axis=0)
    out = points.copy()
    out[:, :2] = (points[:, :2] - centre) @ planar_rotation(turn).T + centre
    return out


def snap_orientation(src: np.ndarray, dst: Counterpart, settings: RegistrationSettings
                     ) -> np.ndarray:
    """``src`` turned about its centroid by the smallest turn (modulo a quarter turn) that
    lines its footprint rectangle up with ``dst``'s; unchanged when either is round or the
    turn exceeds ``max_turn`` (the map's own turn is then trusted)."""
    f_src, f_dst = footprint(src), dst.footprint
    if min(f_src.elongation, f_dst.elongation) < settings.min_elongation:
        return src.copy()
    turn = float(np.mod(f_dst.angle - f_src.angle + np.pi / 4, np.pi / 2) - np.pi / 4)
    if abs(turn) > settings.max_turn:
        return src.copy()
    return turned_about_centre(src, turn)


def box_fit(src: np.ndarray, dst: Counterpart, scale_range: tuple[float, float]) -> np.ndarray:
    """``src`` with each axis of its extent mapped onto ``dst``'s, in ``dst``'s footprint frame.

    Horizontal axes: the counterpart's minimum-area rectangle; vertical: the
    bottom and top. Per axis, an interval [a0, a1] goes to [b0, b1] (scale
    bounded by ``scale_range``, centred).
    """
    rot = planar_rotation(dst.footprint.angle)
    to_frame = np.eye(3)
    to_frame[:2, :2] = rot.T
    u, v = src @ to_frame.T, dst.points @ to_frame.T
    lo_u, hi_u = u.min(axis=0), u.max(axis=0)
    lo_v, hi_v = v.min(axis=0), v.max(axis=0)
    scale = np.clip((hi_v - lo_v) / np.maximum(hi_u - lo_u, 1e-6), *scale_range)
    fitted = (lo_v + hi_v) / 2 + scale * (u - (lo_u + hi_u) / 2)
    return fitted @ to_frame


def register_object(src: np.ndarray, dst: Counterpart, settings: RegistrationSettings
                    ) -> np.ndarray:
    """Registered positions (n, 3) of an object's mapped points ``src`` on counterpart ``dst``."""
    if len(src) < 3 or len(dst.points) < 3:
        return src.copy()
    return box_fit(snap_orientation(src, dst, settings), dst, settings.scale_range)


def register_objects(mapped: np.ndarray, owner: np.ndarray, counterparts: list[Counterpart | None],
                     settings: RegistrationSettings) -> np.ndarray:
    """Every matched object of ``mapped`` (N, 3) registered onto its counterpart's points.

    ``owner`` gives each point's object, ``counterparts[k]`` object k's
    counterpart or None (unmatched: its points stay where they are).
    """
    out = mapped.copy()
    for k, dst in enumerate(counterparts):
        if dst is None:
            continue
        sel = owner == k
        out[sel] = register_object(mapped[sel], dst, settings)
    return out
