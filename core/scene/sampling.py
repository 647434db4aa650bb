"""Keypoint sampling of paper §3.1 and supplement A.1.

Each object of a scene is represented by a sparse set of keypoints: its mesh
surface is sampled uniformly by area (about 10,000 samples) and farthest point
sampling (FPS) keeps 50 of them, spread evenly over the object. Room corners
``C`` come from the scene file when it has them; otherwise they are the 2-D
convex hull of all points, placed at floor and at top height (docs/formats.md §1).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..geometry.polygon import hull_candidates

KEYPOINT_BUDGET = 50          # keypoints per object (supp. A.1)
SURFACE_SAMPLES = 10_000      # uniform surface samples FPS chooses from (supp. A.1)
FLAT_PADDING = 0.05           # metres added on each side of a flat derived room
_FLAT_EXTENT = 1e-6           # an extent below this (metres) counts as flat


def _as_points(points: np.ndarray, what: str) -> np.ndarray:
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{what} must have shape (N, 3), got {arr.shape}")
    return arr


def triangle_areas(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The area of each triangle (T,) of a mesh, in the vertices' float precision."""
    vertices = np.asarray(vertices)
    if not np.issubdtype(vertices.dtype, np.floating):
        vertices = vertices.astype(np.float64)
    triangles = np.asarray(triangles).reshape(-1, 3)
    a = vertices[triangles[:, 0]]
    ab = vertices[triangles[:, 1]] - a
    ac = vertices[triangles[:, 2]] - a
    x = ab[:, 1] * ac[:, 2] - ab[:, 2] * ac[:, 1]
    y = ab[:, 2] * ac[:, 0] - ab[:, 0] * ac[:, 2]
    z = ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]
    return 0.5 * np.sqrt(x * x + y * y + z * z)


def sample_surface(vertices: np.ndarray, triangles: np.ndarray, count: int,
                   rng: np.random.Generator, areas: np.ndarray | None = None) -> np.ndarray:
    """``count`` points uniformly distributed over the surface of a triangle mesh.

    A triangle is chosen with probability proportional to its area (cumulative
    areas and a binary search), a point in it by the square-root barycentric
    rule, which is uniform over the triangle. Zero-area triangles are never
    chosen. A mesh without area (no triangles, or only degenerate ones) has no
    surface to sample: its distinct vertices are returned instead, so the
    result has fewer than ``count`` rows. ``areas`` may pass in the
    ``triangle_areas`` already computed.
    """
    vertices = _as_points(vertices, "vertices")
    triangles = np.asarray(triangles, dtype=np.int64)
    if triangles.size == 0:
        triangles = triangles.reshape(0, 3)
    if triangles.ndim != 2 or triangles.shape[1] != 3:
        raise ValueError(f"triangles must have shape (T, 3), got {triangles.shape}")
    if len(vertices) == 0:
        raise ValueError("mesh has no vertices")
    areas = triangle_areas(vertices, triangles) if areas is None else areas
    surface = np.flatnonzero(areas > 0.0)
    if len(surface) == 0:
        used = vertices[np.unique(triangles)] if len(triangles) else vertices
        return np.unique(used, axis=0)
    cumulative = np.cumsum(areas[surface])
    keys = rng.random(count) * cumulative[-1]
    order = np.argsort(keys)                  # sorted keys are searched faster; the picks are the same
    picks = np.empty(count, dtype=np.int64)
    picks[order] = np.searchsorted(cumulative, keys[order], side="right")
    chosen = triangles[surface[np.minimum(picks, len(surface) - 1)]]
    a = vertices[chosen[:, 0]]
    ab = vertices[chosen[:, 1]] - a
    ac = vertices[chosen[:, 2]] - a
    r1, r2 = rng.random((2, count))
    s = np.sqrt(r1)
    return a + (s * (1.0 - r2))[:, None] * ab + (s * r2)[:, None] * ac


def fan_triangles(corner_vertices: np.ndarray, face_sizes: np.ndarray) -> np.ndarray:
    """Triangles (T, 3) of polygons given as their corners' vertex indices, face after face.

    ``face_sizes`` holds each face's corner count; a face of n >= 3 corners
    becomes the n - 2 triangles of a fan around its first corner (exact for
    convex faces), smaller faces give none.
    """
    corner_vertices = np.asarray(corner_vertices)
    sizes = np.asarray(face_sizes, dtype=np.int64)
    polygons = sizes >= 3
    starts = (np.cumsum(sizes) - sizes)[polygons]
    fan = sizes[polygons] - 2
    first = np.repeat(starts, fan)
    step = np.arange(fan.sum()) - np.repeat(np.cumsum(fan) - fan, fan)
    return np.column_stack([corner_vertices[first], corner_vertices[first + step + 1],
                            corner_vertices[first + step + 2]])


def farthest_point_sampling(points: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``min(k, N)`` points chosen by farthest point sampling.

    Starts at the point farthest from the centroid (ties: lowest index); each
    next point is the one farthest from all chosen so far (running minimum of
    squared distances, ties: lowest index). The choice depends only on
    distances, so it is the same after any rigid motion or mirror of the input
    (up to floating-point ties). A chosen point is never chosen again, and a
    duplicate of a chosen point only once no distinct point remains.
    """
    return farthest_point_samplings([points], k)[0]


FPS_BATCH_POINTS = 1 << 19    # padded points per vectorised batch of ``farthest_point_samplings``


def farthest_point_samplings(point_sets: Sequence[np.ndarray], k: int) -> list[np.ndarray]:
    """``farthest_point_sampling`` of many point sets at once, the same indices as one by one.

    The keypoints of a whole scene (supplement A.1: 50 per object) in one pass
    per pick instead of one pass per pick and object: sets of similar size are
    padded into batches whose padding can never be chosen, and every distance
    is computed with the same operations in the same order as for a single
    set, so the result does not depend on the batching.
    """
    sets = [_as_points(p, "points") for p in point_sets]
    out = [np.empty(0, dtype=np.int64)] * len(sets)
    budget = max(int(k), 0)
    order = sorted((i for i in range(len(sets)) if len(sets[i]) and budget),
                   key=lambda i: len(sets[i]))
    while order:
        width = len(sets[order[0]])
        size = 1
        while size < len(order) and (size + 1) * len(sets[order[size]]) <= max(FPS_BATCH_POINTS, width):
            size += 1
        batch, order = order[:size], order[size:]
        for i, chosen in zip(batch, _fps_batch([sets[i] for i in batch], budget)):
            out[i] = chosen
    return out


def _fps_batch(sets: list[np.ndarray], k: int) -> list[np.ndarray]:
    """FPS of non-empty point sets padded to one array (padding has distance -inf)."""
    lengths = np.array([len(s) for s in sets])
    width, rows = int(lengths.max()), np.arange(len(sets))
    valid = np.arange(width)[None, :] < lengths[:, None]
    coords = np.zeros((3, len(sets), width))
    for b, s in enumerate(sets):
        coords[:, b, :len(s)] = s.T
    centre = np.array([s.mean(axis=0) for s in sets])
    picks = int(min(k, lengths.max()))
    chosen = np.empty((len(sets), picks), dtype=np.int64)
    dist, term = np.empty((len(sets), width)), np.empty((len(sets), width))

    def squared_distance(to: np.ndarray) -> np.ndarray:
        # (x - a)^2 + (y - b)^2 + (z - c)^2, summed in the order np.sum(..., axis=1) uses
        np.square(np.subtract(coords[0], to[:, 0, None], out=dist), out=dist)
        for axis in (1, 2):
            np.add(dist, np.square(np.subtract(coords[axis], to[:, axis, None], out=term), out=term),
                   out=dist)
        return dist

    chosen[:, 0] = np.argmax(np.where(valid, squared_distance(centre), -np.inf), axis=1)
    nearest = np.where(valid, np.inf, -np.inf)   # squared distance to the nearest chosen point
    for i in range(1, picks):
        previous = chosen[:, i - 1]
        np.minimum(nearest, squared_distance(coords[:, rows, previous].T), out=nearest)
        nearest[rows, previous] = -1.0   # below every distance: never chosen again
        chosen[:, i] = np.argmax(nearest, axis=1)
    return [chosen[b, :min(k, n)] for b, n in enumerate(lengths)]


def object_keypoints(points: np.ndarray, budget: int = KEYPOINT_BUDGET) -> np.ndarray:
    """The keypoints of one object: an FPS subset of ``budget`` points, or all points when fewer."""
    points = _as_points(points, "points")
    if budget < 1:
        raise ValueError(f"keypoint budget must be at least 1, got {budget}")
    if len(points) <= budget:
        return points.copy()
    return points[farthest_point_sampling(points, budget)]


def sample_mesh_keypoints(vertices: np.ndarray, triangles: np.ndarray,
                          budget: int = KEYPOINT_BUDGET, surface_samples: int = SURFACE_SAMPLES,
                          rng: np.random.Generator | None = None) -> np.ndarray:
    """Keypoints of a mesh: uniform surface samples reduced by FPS (supp. A.1).

    Without ``rng`` the samples come from a generator seeded with 0, so the
    keypoints of a mesh are always the same.
    """
    rng = np.random.default_rng(0) if rng is None else rng
    return object_keypoints(sample_surface(vertices, triangles, surface_samples, rng), budget)


def _bounding_ring(xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise corners of the xy bounding rectangle, flat axes padded."""
    low, high = xy.min(axis=0), xy.max(axis=0)
    flat = (high - low) < _FLAT_EXTENT
    low = np.where(flat, low - FLAT_PADDING, low)
    high = np.where(flat, high + FLAT_PADDING, high)
    return np.array([[low[0], low[1]], [high[0], low[1]], [high[0], high[1]], [low[0], high[1]]])


def unique_rows(a: np.ndarray) -> np.ndarray:
    """The distinct rows of a 2-D array in lexicographic order: ``np.unique(a, axis=0)``'s
    result, by one ``np.lexsort`` (``np.unique`` sorts rows as structured records, which
    takes half a second on the 300,000 points of a large room)."""
    rows = a[np.lexsort(a.T[::-1])]
    keep = np.ones(len(rows), dtype=bool)
    keep[1:] = np.any(rows[1:] != rows[:-1], axis=1)
    return rows[keep]


def _footprint_ring(xy: np.ndarray) -> np.ndarray:
    """Counter-clockwise 2-D convex hull of ``xy`` from its lowest (x, then y) vertex; the
    bounding rectangle when it has no area."""
    distinct = unique_rows(hull_candidates(xy))
    if len(distinct) >= 3:
        try:
            hull = ConvexHull(distinct)
        except QhullError:   # all points on one line
            hull = None
        if hull is not None and hull.volume > _FLAT_EXTENT ** 2:
            ring = distinct[hull.vertices]
            return np.roll(ring, -int(np.lexsort(ring.T[::-1])[0]), axis=0)
    return _bounding_ring(distinct)


def derive_corners(points: np.ndarray) -> np.ndarray:
    """Room corners for a scene file without any (docs/formats.md §1): (2H, 3).

    The convex hull ring of all points seen from above, first at floor height
    (lowest z), then the same ring at top height (highest z). Fewer than three
    distinct footprint points, or collinear ones, give the xy bounding
    rectangle instead, padded by ``FLAT_PADDING`` along any flat axis.
    """
    points = _as_points(points, "points")
    if len(points) == 0:
        raise ValueError("cannot derive room corners from no points")
    ring = _footprint_ring(points[:, :2])
    floor = np.full((len(ring), 1), points[:, 2].min())
    top = np.full((len(ring), 1), points[:, 2].max())
    return np.vstack([np.hstack([ring, floor]), np.hstack([ring, top])])
