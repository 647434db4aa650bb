"""The floor: its height, its polygon, and which points lie inside a polygon or a convex hull.

A room's corner points C (paper §3.1) are a floor ring and the same ring at
ceiling height. The floor ring bounds where an agent may walk (the occupancy
grid of long trajectory transfer, supplement C) and where the evaluation pairs
may add objects (supplement C.3); the floor's height is where the agent's feet
and the objects standing on the floor are.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .rigid import planar_rotation

FLOOR_TOLERANCE = 0.05   # metres: corners this close above the lowest one belong to the floor ring
_CORNER_SIGNS = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float64)


def floor_height(points: np.ndarray) -> float:
    """The height of the floor under a room's points: the lowest z (0 for no points)."""
    return float(np.min(points[:, 2])) if len(points) else 0.0


def points_in_polygon(xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule: which of the (N, 2) points lie inside the closed (M, 2) polygon."""
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    px, py = xy[:, :1], xy[:, 1:2]
    crosses = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(crosses & (px < x_at), axis=1) % 2 == 1


def in_convex_hull(hull_points: np.ndarray, queries: np.ndarray, tolerance: float = 1e-12) -> np.ndarray:
    """Which (Q, 2) queries lie in the 2-D convex hull of ``hull_points`` (or within ``tolerance`` of it).

    Points spanning no area (fewer than three, or collinear) contain nothing.
    """
    try:
        eq = ConvexHull(hull_points).equations          # outward normals n, offsets c: n.x + c <= 0
    except QhullError:
        return np.zeros(len(queries), bool)
    return np.all(queries @ eq[:, :2].T + eq[:, 2] <= tolerance, axis=1)


def rectangle_corners(centre: np.ndarray, size: np.ndarray, yaw: float) -> np.ndarray:
    """(4, 2) counter-clockwise corners of a rectangle of ``size`` (width, depth) at ``centre``, turned by ``yaw``."""
    half = np.asarray(size[:2], dtype=np.float64) / 2
    return np.asarray(centre[:2]) + (_CORNER_SIGNS * half) @ planar_rotation(yaw).T


def convex_ring(xy: np.ndarray) -> np.ndarray | None:
    """The counter-clockwise convex hull of (N, 2) points, or None when they span no area."""
    try:
        return xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        return None


_OCTAGON = np.array([[np.cos(a), np.sin(a)] for a in np.arange(8) * np.pi / 4])


def hull_candidates(xy: np.ndarray) -> np.ndarray:
    """The (N, 2) points that can be vertices of their 2-D convex hull, in input order.

    Drops the points strictly inside the polygon of the extreme points in eight
    directions (Akl and Toussaint's throw-away step): that polygon lies inside the
    hull, so what it contains cannot be a hull vertex. A room's footprint of
    hundreds of thousands of points keeps the few near its boundary, and sorting
    and Qhull see only those; Qhull has no such pre-filter to call.
    """
    if len(xy) < 16:
        return xy
    xt = np.ascontiguousarray(xy.T)
    ring = xy[np.argmax(_OCTAGON @ xt, axis=1)]
    ring = ring[np.any(ring != np.roll(ring, 1, axis=0), axis=1)]
    if len(ring) < 3:
        return xy
    edge = np.roll(ring, -1, axis=0) - ring
    left = np.stack([-edge[:, 1], edge[:, 0]], axis=1)       # inward normals (ring is counter-clockwise)
    scale = np.abs(ring).max() + np.abs(edge).max()
    margin = left @ xt
    margin -= np.einsum("ij,ij->i", left, ring)[:, None]
    return xy[~np.logical_and.reduce(margin > 1e-9 * scale * scale, axis=0)]


def stands_on(upper: np.ndarray, lower: np.ndarray, tolerance: float) -> bool:
    """Whether the points ``upper`` stand on the points ``lower``.

    Upper's bottom is within ``tolerance`` of lower's top and upper's centroid
    lies above lower's footprint (the 2-D convex hull of its points).
    """
    if abs(upper[:, 2].min() - lower[:, 2].max()) > tolerance:
        return False
    return bool(in_convex_hull(lower[:, :2], upper.mean(axis=0)[None, :2])[0])


def is_simple(ring: np.ndarray) -> bool:
    """Whether no two non-adjacent edges of a closed ring cross."""
    a, b = ring, np.roll(ring, -1, axis=0)

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    m = len(ring)
    i, j = np.triu_indices(m, k=2)
    keep = ~((i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]
    crossing = ((orient(a[i], b[i], a[j]) * orient(a[i], b[i], b[j]) < 0)
                & (orient(a[j], b[j], a[i]) * orient(a[j], b[j], b[i]) < 0))
    return not crossing.any()


def floor_ring(corners: np.ndarray) -> np.ndarray | None:
    """The floor polygon (K, 2) of a room's corners, or None when they span no floor area.

    The corners at floor height in file order when they form a simple polygon
    of three or more vertices, else the convex hull of all corners seen from above.
    """
    ring = corners[corners[:, 2] <= corners[:, 2].min() + FLOOR_TOLERANCE, :2]
    if len(ring) >= 3 and is_simple(ring):
        return ring
    return convex_ring(np.unique(corners[:, :2], axis=0))
