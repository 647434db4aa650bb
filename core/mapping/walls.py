"""Wall term: what stands against a wall in the target stands against one in the reference.

The descriptor field sees the room only through its corner points (paper
§3.1: corners are scene points of their own class), which lie farther than
the field's radius from most furniture. So a counter against a wall and the
same counter turned half round, its front to the wall, look alike to it, and
so do a desk facing a wall and one facing the room. The wall term tells them
apart: for every RoI point it compares the horizontal distance to the nearest
wall in the target with that of its image in the reference, both capped at
``cap`` (farther is "free-standing"), and charges ``weight`` times the mean
difference divided by ``cap``. Walls are the edges of the floor polygon of
the corner points (``geometry.polygon.floor_ring``: the floor ring in file
order, else the corners' convex hull). It enters the candidates' ranking beside ``ContextTerm``,
like it relative to the best refined candidate, so a group moved into a room
where it stands otherwise (every candidate equally off) is judged by Eq. 6
alone. Not in the paper.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polygon import floor_ring
from ..scene.keypoints import KeypointScene


def wall_segments(kp: KeypointScene) -> np.ndarray:
    """(S, 2, 2) wall segments: the edges of the floor polygon of the scene's corner points."""
    corners = kp.points[~kp.object_mask]
    ring = floor_ring(corners) if len(corners) >= 3 else None
    if ring is None:
        return np.zeros((0, 2, 2))
    return np.stack([ring, np.roll(ring, -1, axis=0)], axis=1)


def wall_distance(xy: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Horizontal distance of each point (..., 2) to the nearest segment; inf without walls."""
    out = np.full(xy.shape[:-1], np.inf)
    for a, b in segments:
        ab = b - a
        rel = xy - a
        t = np.clip(rel @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(rel - t[..., None] * ab, axis=-1))
    return out


def capped_wall_distance(y: np.ndarray, segments: np.ndarray, cap: float) -> np.ndarray:
    """min(``wall_distance``, cap) of C sets of points (C, N, 2).

    A segment is measured only for the sets whose bounding box comes within
    ``cap`` of the segment's: the walls of a whole floor are many, and each set
    of mapped RoI points stands near a few of them.
    """
    out = np.full(y.shape[:-1], float(cap))
    low, high = y.min(axis=1) - cap, y.max(axis=1) + cap                # (C, 2)
    seg_low, seg_high = segments.min(axis=1), segments.max(axis=1)      # (S, 2)
    reach = np.all((low[:, None] <= seg_high[None]) & (seg_low[None] <= high[:, None]), axis=2)
    for s in np.flatnonzero(reach.any(axis=0)):
        rows = np.flatnonzero(reach[:, s])
        out[rows] = np.minimum(out[rows], wall_distance(y[rows], segments[s:s + 1]))
    return out


@dataclass(frozen=True)
class WallTerm:
    """Penalty of affine maps that change how near the walls the RoI points stand."""

    points: np.ndarray          # (N, 3) RoI points
    near: np.ndarray            # (N,) their capped wall distance in the target
    segments: np.ndarray        # (S, 2, 2) reference walls
    weight: float
    cap: float

    @classmethod
    def of(cls, target: KeypointScene, roi_points: np.ndarray, reference: KeypointScene,
           weight: float, cap: float) -> "WallTerm":
        near = np.minimum(wall_distance(roi_points[:, :2], wall_segments(target)), cap)
        return cls(roi_points, near, wall_segments(reference), weight, cap)

    def penalty(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(C,) penalty of C affine maps (A: (C, 3, 3), b: (C, 3))."""
        if self.weight == 0 or len(self.segments) == 0 or len(self.points) == 0:
            return np.zeros(len(A))
        y = np.einsum("cij,nj->cni", A[:, :2, :], self.points) + b[:, None, :2]
        mapped = capped_wall_distance(y, self.segments, self.cap)
        return self.weight * np.mean(np.abs(mapped - self.near[None]), axis=1) / self.cap
