"""Contrastive training triplets (S, S+, S-) and their query points (paper §3.2.1, supp. A.1).

- S+ (positive): every object is swapped for another model of the same label,
  drawn from the K = 100 models with the most similar bounding-box aspect
  ratio and rescaled into the original object's box, same pose ("swapping
  objects ... with randomly selected objects sharing the same semantic label",
  §3.2.1).
- S- (negative): the source scene with pose noise on every object, as in the
  paper ("adding noise perturbations to the object poses") and its reference
  code: a planar translation from U(-0.5, 0.5) m per axis and a rotation
  about z from U(-90, 90) degrees about the object's box centre.
- Context negative (beyond the paper; a share ``context_share`` of the
  triplets): one focus object stays exactly in place and all its queries are
  drawn on it, while its surroundings change: every other object is removed
  with p = 0.5 or else moved by the same pose noise. The paper's negative moves
  the query's own object too, which the field can tell from the object alone;
  this one can only be told by looking at the neighbours, so the field learns
  to describe context ("the same desk without its chair is another place").
- Positive jitter (beyond the paper; off unless ``positive_translation`` or
  ``positive_yaw`` > 0): every object of S+ is also moved by a small pose
  noise, its query counterparts with it, so that S+ is "the same place,
  re-furnished and slightly rearranged" and the field learns to tolerate a
  chair pulled back or a nightstand turned (the hard set's *deform* pairs).
- Hard negatives (beyond the paper; a share ``hard_share`` of the triplets,
  issue 15): negatives that the paper's random network already tells apart
  only at chance level. Half of them are *rearranged*: every object moved by
  a small pose noise (``HARD_TRANSLATION``, ``HARD_YAW``), so that S+ (other
  shapes, same poses) must be nearer than S- (same shapes, slightly other
  poses), which asks the field for the arrangement rather than the shapes.
  The other half are *mirrored* (``mirror_about``): the scene reflected in the
  vertical plane through a focus object's box centre across its x axis, the
  queries on that object. The field is invariant to mirroring a whole scene,
  so D_S-(q) is D_S at q's mirror image: the other side of the same object,
  which only its (asymmetric) surroundings tell apart; it is the wrong mirror
  image of a group. The focus needs a neighbour within the field's radius
  (``context_focus``); a mirrored draw in a scene without one is a rearranged
  one.
- Query points, per object (supp. A.1): points of a grid in the object's box
  and an equal share of points near its surface. Each is paired with a point
  of S+; the negative query lies at the same place as the positive one (§3.2.1,
  Eq. 2). A grid point is associated by nearest neighbour in the canonical box
  frame; the S and S+ boxes of an object are the same box, so the grids
  coincide and the nearest neighbour is the same canonical cell, i.e. the
  same world point. Surface points are associated by a Hungarian matching
  (``scipy.optimize.linear_sum_assignment``) of the two objects' canonical
  surface samples; the near-surface offset is the same on both sides.

The query count per triplet is fixed (``n_queries``), so batches stack. One
triplet of a 15-object room takes about 10 ms on a 2-core CPU (most of it the
per-object matchings of ``match_points`` samples), so training can draw them
on the fly.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

from ..data.shapes import (
    ASPECT_NEIGHBOURS,
    ShapeLibrary,
    box_size,
    to_canonical,
)
from ..geometry.rigid import homogeneous, reflection, rotation_z, transform_points
from ..scene.scene import Scene, SceneObject

QUERIES = 256               # query points per triplet
GRID = 7                    # grid cells per box axis (supp. A.1 uses 20^3; subsampled here)
SURFACE_SHARE = 0.5         # "an equal number of points sampled near the object surface"
NEAR_SURFACE = 0.03         # metres: standard deviation of the near-surface offset
TRANSLATION_NOISE = 0.5     # metres: U(-0.5, 0.5) per planar axis
YAW_NOISE = np.pi / 2       # radians: U(-90, 90) degrees
MATCH_POINTS = 64           # surface samples per object in the Hungarian matching
CONTEXT_REMOVE = 0.5        # context negative: probability that a surrounding object is removed
CONTEXT_RADIUS = 0.75       # metres: a focus object needs a neighbour this close (the field's r)
HARD_TRANSLATION = 0.15     # metres: U(-0.15, 0.15) per planar axis, a rearranged hard negative
HARD_YAW = np.radians(20.0)  # radians: U(-20, 20) degrees


@dataclass
class Triplet:
    """A source scene, its positive and negative, and paired query points."""

    anchor: Scene
    positive: Scene
    negative: Scene
    queries: np.ndarray        # (Q, 3) query points in the anchor
    queries_pos: np.ndarray    # (Q, 3) the corresponding points in the positive = places in the negative
    query_objects: np.ndarray  # (Q,) index of the object each query was drawn for


def _matrices(scene: Scene) -> np.ndarray:
    """(n, 4, 4) box frames of all objects; every object needs a ``matrix_world``."""
    missing = [o.id for o in scene.objects if o.matrix_world is None]
    if missing:
        raise ValueError(f"scene '{scene.name}': object '{missing[0]}' has no matrix_world (its box frame)")
    return np.stack([np.asarray(o.matrix_world, dtype=np.float64) for o in scene.objects])


def swap_shapes(scene: Scene, matrices: np.ndarray, shapes: ShapeLibrary, rng: np.random.Generator,
                k: int = ASPECT_NEIGHBOURS) -> tuple[Scene, list[np.ndarray]]:
    """S+: every object replaced by a model among the ``k`` nearest in aspect ratio, in the same box.

    Returns the scene and, per object, the canonical points it now carries
    (an object whose label has no shape keeps its own points).
    """
    objects, canonical = [], []
    for obj, matrix in zip(scene.objects, matrices):
        candidates = shapes.nearest_indices(obj.label, box_size(matrix), k)
        if len(candidates) == 0:
            objects.append(obj)
            canonical.append(to_canonical(obj.points, matrix))
            continue
        points = shapes.shapes_for(obj.label)[int(candidates[rng.integers(len(candidates))])].points
        count = min(len(obj.points), len(points))
        start = int(rng.integers(len(points) - count + 1))   # samples are in random order: any window is uniform
        chosen = points[start:start + count]
        canonical.append(chosen)
        objects.append(SceneObject(obj.id, obj.label, transform_points(chosen, matrix), matrix))
    return Scene(tuple(objects), scene.corners, scene.name), canonical


def perturb_poses(scene: Scene, matrices: np.ndarray, rng: np.random.Generator,
                  translation: float = TRANSLATION_NOISE, yaw: float = YAW_NOISE) -> Scene:
    """S-: each object turned about its box centre by U(-yaw, yaw) and shifted by U(-t, t) in x and y."""
    n = len(scene.objects)
    angles = rng.uniform(-yaw, yaw, n)
    shifts = rng.uniform(-translation, translation, (n, 2))
    rot = rotation_z(angles)
    centres = matrices[:, :3, 3]
    moved = centres + np.column_stack([shifts, np.zeros(n)])
    objects = []
    for i, obj in enumerate(scene.objects):
        points = (obj.points - centres[i]) @ rot[i].T + moved[i]
        matrix = np.eye(4)
        matrix[:3, :3] = rot[i] @ matrices[i, :3, :3]
        matrix[:3, 3] = moved[i]
        objects.append(SceneObject(obj.id, obj.label, points, matrix))
    return Scene(tuple(objects), scene.corners, scene.name)


def perturb_context(scene: Scene, matrices: np.ndarray, focus: int, rng: np.random.Generator,
                    remove: float = CONTEXT_REMOVE, translation: float = TRANSLATION_NOISE,
                    yaw: float = YAW_NOISE) -> Scene:
    """Context S-: object ``focus`` kept in place, every other one removed (p) or pose-perturbed."""
    moved = perturb_poses(scene, matrices, rng, translation, yaw)
    gone = rng.random(len(scene.objects)) < remove
    objects = [scene.objects[i] if i == focus else moved.objects[i]
               for i in range(len(scene.objects)) if i == focus or not gone[i]]
    return Scene(tuple(objects), scene.corners, scene.name)


def jitter_positive(positive: Scene, matrices: np.ndarray, owners: np.ndarray,
                    queries_pos: np.ndarray, rng: np.random.Generator, translation: float,
                    yaw: float) -> tuple[Scene, np.ndarray]:
    """S+ with every object's pose perturbed, and each query counterpart moved with its owner."""
    moved = perturb_poses(positive, matrices, rng, translation, yaw)
    frames = np.stack([np.asarray(o.matrix_world) for o in moved.objects]) @ np.linalg.inv(matrices)
    t = frames[owners]
    return moved, np.einsum("qij,qj->qi", t[:, :3, :3], queries_pos) + t[:, :3, 3]


def mirror_about(scene: Scene, matrices: np.ndarray, focus: int) -> Scene:
    """The scene reflected in the vertical plane through object ``focus``'s box centre
    whose normal is that box's horizontal x axis (box frames become improper)."""
    mirror = reflection(np.array([*matrices[focus, :2, 0], 0.0]))
    centre = matrices[focus, :3, 3]
    motion = homogeneous(mirror, centre - mirror @ centre)
    objects = tuple(SceneObject(obj.id, obj.label, transform_points(obj.points, motion), motion @ matrix)
                    for obj, matrix in zip(scene.objects, matrices))
    corners = None if scene.corners is None else transform_points(scene.corners, motion)
    return Scene(objects, corners, scene.name)


def context_focus(scene: Scene, rng: np.random.Generator, radius: float = CONTEXT_RADIUS) -> int | None:
    """A random object with another object within ``radius`` of its points (None: no such object)."""
    centres = np.array([o.points.mean(axis=0) for o in scene.objects])
    for i in rng.permutation(len(scene.objects)):
        others = [j for j in range(len(scene.objects)) if j != i
                  and np.linalg.norm(centres[j, :2] - centres[i, :2]) < 4.0]
        pts = scene.objects[int(i)].points
        if any(np.min(cdist(pts, scene.objects[j].points)) < radius for j in others):
            return int(i)
    return None


def _grid_queries(matrices: np.ndarray, owners: np.ndarray, rng: np.random.Generator,
                  grid: int) -> np.ndarray:
    """World points of random cells of a ``grid``^3 lattice in each owner's box."""
    cells = (rng.integers(grid, size=(len(owners), 3)) + 0.5) / grid - 0.5
    m = matrices[owners]
    return np.einsum("qij,qj->qi", m[:, :3, :3], cells) + m[:, :3, 3]


def _surface_queries(anchor: Scene, matrices: np.ndarray, positive_canonical: list[np.ndarray],
                     owners: np.ndarray, rng: np.random.Generator, match_points: int,
                     near_surface: float) -> tuple[np.ndarray, np.ndarray]:
    """Near-surface query pairs: Hungarian-matched canonical samples of S and S+, same offset."""
    q = np.zeros((len(owners), 3))
    q_pos = np.zeros((len(owners), 3))
    for i in np.unique(owners):
        rows = np.flatnonzero(owners == i)
        source = anchor.objects[i].points
        a = rng.choice(len(source), min(match_points, len(source)), replace=False)
        b = rng.choice(len(positive_canonical[i]), len(a), replace=len(positive_canonical[i]) < len(a))
        ca = to_canonical(source[a], matrices[i])
        cb = positive_canonical[i][b]
        ra, rb = linear_sum_assignment(cdist(ca, cb, "sqeuclidean"))
        pick = rng.integers(len(ra), size=len(rows))
        q[rows] = source[a[ra[pick]]]
        q_pos[rows] = transform_points(cb[rb[pick]], matrices[i])
    offset = rng.normal(0.0, near_surface, (len(owners), 3))
    return q + offset, q_pos + offset


def make_triplet(scene: Scene, shapes: ShapeLibrary, rng: np.random.Generator,
                 n_queries: int = QUERIES, grid: int = GRID, surface_share: float = SURFACE_SHARE,
                 near_surface: float = NEAR_SURFACE, translation: float = TRANSLATION_NOISE,
                 yaw: float = YAW_NOISE, k: int = ASPECT_NEIGHBOURS,
                 match_points: int = MATCH_POINTS, context_share: float = 0.0,
                 positive_translation: float = 0.0, positive_yaw: float = 0.0,
                 hard_share: float = 0.0) -> Triplet:
    """One training triplet of ``scene`` with ``n_queries`` paired query points.

    With probability ``context_share`` it is a context triplet, else with
    probability ``hard_share`` a hard one (rearranged or mirrored, evenly);
    with a positive jitter S+ is also slightly rearranged (module docstring).
    """
    if not scene.objects:
        raise ValueError(f"scene '{scene.name}' has no objects to build a triplet from")
    matrices = _matrices(scene)
    positive, positive_canonical = swap_shapes(scene, matrices, shapes, rng, k)
    focus = context_focus(scene, rng) if rng.random() < context_share else None
    # the stream of the paper's and context triplets is unchanged without hard ones
    hard = hard_share > 0 and focus is None and rng.random() < hard_share
    mirrored = hard and rng.random() < 0.5
    if mirrored:
        focus = context_focus(scene, rng)
    if focus is not None:
        negative = (mirror_about(scene, matrices, focus) if mirrored
                    else perturb_context(scene, matrices, focus, rng, translation=translation, yaw=yaw))
        owners = np.full(n_queries, focus)
    else:
        negative = perturb_poses(scene, matrices, rng, *((HARD_TRANSLATION, HARD_YAW) if hard
                                                         else (translation, yaw)))
        owners = rng.integers(len(scene.objects), size=n_queries)
    n_surface = int(round(n_queries * surface_share))
    grid_points = _grid_queries(matrices, owners[n_surface:], rng, grid)
    surface, surface_pos = _surface_queries(scene, matrices, positive_canonical, owners[:n_surface], rng,
                                            match_points, near_surface)
    queries_pos = np.concatenate([surface_pos, grid_points])
    if positive_translation > 0 or positive_yaw > 0:
        positive, queries_pos = jitter_positive(positive, matrices, owners, queries_pos, rng,
                                                positive_translation, positive_yaw)
    return Triplet(anchor=scene, positive=positive, negative=negative,
                   queries=np.concatenate([surface, grid_points]), queries_pos=queries_pos,
                   query_objects=owners)


def triplet_stream(scenes: Sequence[Scene], shapes: ShapeLibrary, seed: int,
                   **options: float) -> Iterator[Triplet]:
    """Endless triplets of randomly drawn scenes, reproducible for a ``seed``."""
    if not scenes:
        raise ValueError("no scenes to draw triplets from")
    rng = np.random.default_rng(seed)
    while True:
        yield make_triplet(scenes[int(rng.integers(len(scenes)))], shapes, rng, **options)
