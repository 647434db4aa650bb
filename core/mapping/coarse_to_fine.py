"""Contextual scene map estimation, coarse to fine (paper §3.3, Eq. 5-6, supplement A.2-A.3).

1. Reference features are computed once at the reference keypoints; the field
   at any other point is inverse-distance interpolated over the nearest
   keypoints (``InterpolatedField``), which makes the cost differentiable in
   closed form: no autograd, numpy only.
2. Affine pool: every same-label (RoI object, reference object) pair x N_rot
   yaws x {no mirror, mirror}, translation centroid to centroid (supp. A.2);
   the yaws are offset so that the pair's principal axes align.
3. Coarse cost Eq. 5 (mean over RoI points of |D_tgt(p) - D_ref(Ap + b)|)
   after a geometric screen of a large pool (``screened``), keep K_coarse,
   merge duplicates, re-seat each candidate on its Hungarian-matched centroids,
   outlier objects by that matching (2 m); a candidate needs two inlier objects
   and more than half of the RoI.
4. Refine yaw, translation and per-axis (planar) scale with Adam. This and
   every later descent return their best iterate (``BestIterate``).
5. Local stage: per-object planar rigid motions on Eq. 6, then every matched
   object registered onto its counterpart (``registration``), then free
   per-point offsets on Eq. 6 starting there (the descriptor cost refines the
   registered positions within ``local_max_displacement``); the thin-plate
   spline of Eq. 4 is fitted to the result with smoothing lambda
   (``SceneMap``).
6. Top-K distinct maps under rho_valid, else "unmappable", in the order of
   ``selection.preferred_order``: full matches first, then the cost plus the
   map's reverse cost (``ReverseCost``: the matched reference objects and their
   surroundings carried back onto the RoI and its surroundings), near ties
   between interchangeable maps (a symmetry of the group apart) by
   orientation, other near ties by the group's arrangement
   (``arrangement.py``); the preferred map's near ties are then estimated
   backwards too, and the one of lowest rank both ways together comes first
   (``both_ways.py``). Or, for every analogous place, top-K maps claiming
   pairwise different reference objects, full matches first (``places.py``),
   the first map's near ties (another place, or its place's other
   handedness) settled both ways alike.

Beyond the paper: the cost may carry a surface term (``SurfaceTerm``: distance
to the nearest same-label reference keypoint), candidates are ranked with a
context penalty (``ContextTerm``: do the objects around the RoI land on
reference objects of their labels? optionally with ``walls.WallTerm``: do
points near a wall stay near one?), the local stage starts with per-object
rigid motions (``rigid_object_displacements``) and registration, and the
final maps are also ranked by their reverse cost. The presets switch them on.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Callable

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

from ..field.keypoint_features import KeypointFeatures
from ..geometry.polygon import floor_height
from ..geometry.rigid import planar_rotation, rotation_z, yaw_of
from ..preset import Preset
from ..scene.keypoints import KeypointScene
from ..scene.labels import class_index
from .arrangement import arrangement_residual
from .both_ways import settled_both_ways
from .places import choose_places, one_per_place, preferred_places_order
from .registration import Counterpart, RegistrationSettings, register_objects
from .scenemap import SceneMap, tps_fittable
from .selection import ArrangementTies, distinct, full_matches_first, matched_count, preferred_order
from .walls import WallTerm

ProgressFn = Callable[[float, str], None]
CheckFn = Callable[[], None]
UNMATCHABLE = 1e6


# ----------------------------------------------------------------------------------------
# the interpolated reference field and the cost's gradient
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Neighbours:
    """The reference keypoints nearest to some points: (M, k) indices, their positions and
    (read on first use, then kept while the set is reused) their features."""

    index: np.ndarray
    points: np.ndarray
    source: KeypointFeatures

    @cached_property
    def features(self) -> np.ndarray:
        return self.source.take(self.index)


@dataclass(frozen=True)
class InterpolatedField:
    """D_ref at any point: IDW of the keypoint features, w_j = 1 / (d_j^2 + h^2).

    The reference code weights by 1 / (d + 1e-6); softening by h keeps the
    gradient bounded near keypoints so that gradient descent is not steered by
    whichever single point happens to sit on a keypoint. The keypoint features
    are computed where they are first read. ``over`` reuses a keypoint scene's
    own search tree, which lives as long as the scene's keypoints, instead of
    building one per estimate (14 ms per warm estimate against a reference of
    1,000 objects).
    """

    points: np.ndarray      # (M, 3) reference keypoints
    features: KeypointFeatures   # (M, D) D_ref at the keypoints
    neighbours: int = 5
    softening: float = 0.05
    tree: cKDTree | None = field(default=None, repr=False, compare=False)   # over ``points``

    def __post_init__(self) -> None:
        if self.tree is None:
            object.__setattr__(self, "tree", cKDTree(self.points))

    @classmethod
    def over(cls, keypoints: KeypointScene, features: KeypointFeatures, neighbours: int,
             softening: float) -> "InterpolatedField":
        """The field interpolated over a scene's keypoints, searched with the scene's tree."""
        return cls(keypoints.points, features, neighbours, softening, keypoints.tree)

    def nearest(self, y: np.ndarray) -> Neighbours:
        """The keypoints nearest to each of the (M, 3) points."""
        k = min(self.neighbours, len(self.points))
        _, idx = self.tree.query(y, k=k)
        idx = idx.reshape(len(y), k)
        return Neighbours(idx, self.points[idx], self.features)

    def _weights(self, y: np.ndarray, near: Neighbours) -> tuple[np.ndarray, np.ndarray]:
        """IDW weights (M, k) and the offsets y - k_j (M, k, 3) they come from."""
        diff = y[:, None, :] - near.points
        return 1.0 / (np.einsum("mkc,mkc->mk", diff, diff) + self.softening ** 2), diff

    def value(self, y: np.ndarray) -> np.ndarray:
        near = self.nearest(y)
        w, _ = self._weights(y, near)
        return self._mix((w / w.sum(axis=1, keepdims=True)).astype(np.float32), near.index)

    def _mix(self, w: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """sum_j w_mj f(idx_mj), (M, D), as a sparse product: no (M, k, D) gather."""
        self.features.ensure(idx)
        m, k = idx.shape
        weights = csr_matrix((w.ravel(), idx.ravel(), np.arange(0, m * k + 1, k)),
                             shape=(m, len(self.points)))
        return weights @ self.features.values

    def cost_and_gradient(self, y: np.ndarray, target: np.ndarray, with_gradient: bool = True,
                          idx: Neighbours | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Per-point cost c = |f_t - g(y)| and dc/dy, for (M, 3) points and (N, D) targets,
        N dividing M: the targets repeat every N points (C candidates of N points).

        ``idx`` may pass neighbour sets found a few optimisation steps earlier: the
        points move a few centimetres per step, and the weights are always exact.
        """
        idx = self.nearest(y) if idx is None else idx
        w, diff = self._weights(y, idx)
        wsum = w.sum(axis=1, keepdims=True)
        mix = (w / wsum).astype(np.float32)
        n, dim = target.shape
        if not with_gradient:
            g = self._mix(mix, idx.index).reshape(-1, n, dim)
            e = target - g
            return np.sqrt(np.einsum("cnd,cnd->cn", e, e)).astype(np.float64).reshape(-1), None
        feats = idx.features                                         # (M, k, D)
        g = np.matmul(mix[:, None, :], feats)[:, 0]
        e = (target - g.reshape(-1, n, dim)).reshape(-1, dim)
        c = np.sqrt(np.einsum("md,md->m", e, e))
        # dg/dy = sum_j (f_j - g) (dw_j/dy)^T / W,  dw_j/dy = -2 w_j^2 (y - k_j)
        ef = np.matmul(feats, e[:, :, None])[:, :, 0] - np.einsum("md,md->m", e, g)[:, None]
        proj = ef / np.maximum(c, 1e-9)[:, None]
        grad = 2.0 * np.einsum("mk,mkc->mc", proj * w ** 2, diff) / wsum
        return c.astype(np.float64), grad


SURFACE_CANDIDATES = 4  # same-class keypoints kept per point between searches
SURFACE_SLACK = 0.25    # metres beyond the cap a candidate is kept: points move ~1-3 cm per step


@dataclass(frozen=True)
class SurfaceTerm:
    """Distance from a mapped RoI point to the nearest reference keypoint of its own class.

    An optional geometric term beside the descriptor cost (weight ``beta`` per
    metre, capped at ``cap``): it pins the map onto same-label surfaces where the
    descriptors alone leave it a few centimetres loose. Not in the paper; the
    preset's ``surface_weight`` = 0 turns it off.

    Like the interpolation's neighbours, the search can be reused for a few
    optimisation steps: ``candidates`` keeps each point's ``SURFACE_CANDIDATES``
    nearest same-class keypoints within ``cap + SURFACE_SLACK``, and the cost takes
    the nearest of them at the point's current position (exact when searched at
    that position).
    """

    points: np.ndarray              # (P, 3) reference keypoints of the RoI's classes, on objects
    members: dict[int, np.ndarray]  # class -> its rows of ``points``
    trees: dict[int, cKDTree]       # class -> tree over its rows
    classes: np.ndarray             # (N,) class of each RoI point
    beta: float
    cap: float

    @classmethod
    def of(cls, reference: KeypointScene, classes: np.ndarray, beta: float, cap: float) -> "SurfaceTerm":
        """The term for RoI points of ``classes`` (a class the reference lacks costs the cap)."""
        keep = reference.object_mask & np.isin(reference.classes, classes)
        return cls.over(reference.points[keep], reference.classes[keep], classes, beta, cap)

    @classmethod
    def over(cls, points: np.ndarray, point_classes: np.ndarray, classes: np.ndarray, beta: float,
             cap: float) -> "SurfaceTerm":
        """The term onto ``points`` (of ``point_classes``) for query points of ``classes``."""
        members = {int(c): np.flatnonzero(point_classes == c) for c in np.unique(point_classes)}
        return cls(points, members, {c: cKDTree(points[m]) for c, m in members.items()},
                   np.asarray(classes), beta, cap)

    def candidates(self, y: np.ndarray, count: int = SURFACE_CANDIDATES, slack: float = SURFACE_SLACK
                   ) -> "SurfaceNeighbours":
        """The ``count`` rows of ``points`` nearest to each of the (M, 3) points (C candidates
        of the N RoI points) within ``cap + slack``."""
        classes = np.tile(self.classes, len(y) // max(len(self.classes), 1))
        out = np.full((len(y), count), -1, dtype=np.int64)
        for c, tree in self.trees.items():
            sel = np.flatnonzero(classes == c)
            if len(sel) == 0:
                continue
            k = min(count, tree.n)
            d, j = tree.query(y[sel], k=k, distance_upper_bound=self.cap + slack)
            j = j.reshape(len(sel), k)
            out[sel, :k] = np.where(np.isfinite(d.reshape(len(sel), k)),
                                    self.members[c][np.minimum(j, tree.n - 1)], -1)
        return SurfaceNeighbours(self.points[np.maximum(out, 0)], out < 0)

    def cost_and_gradient(self, y: np.ndarray, near: "SurfaceNeighbours | None" = None
                          ) -> tuple[np.ndarray, np.ndarray]:
        """Per-point cost beta * min(d, cap) and its gradient, for (M, 3) points."""
        if len(self.points) == 0:
            return np.full(len(y), self.beta * self.cap), np.zeros_like(y)
        near = self.candidates(y, 1, 0.0) if near is None else near
        diff = y[:, None, :] - near.points
        squared = np.einsum("mkc,mkc->mk", diff, diff)
        squared[near.missing] = np.inf
        best = np.argmin(squared, axis=1)
        rows = np.arange(len(y))
        dist = np.sqrt(squared[rows, best])
        within = dist < self.cap
        cost = self.beta * np.where(within, dist, self.cap)
        grad = np.where(within[:, None], self.beta * diff[rows, best]
                        / np.maximum(dist, 1e-9)[:, None], 0.0)
        return cost, grad


@dataclass(frozen=True)
class SurfaceNeighbours:
    """Per point, the positions of its candidate same-class keypoints of a ``SurfaceTerm``
    (M, count, 3) and which of the ``count`` slots are empty (M, count), kept while the
    search is reused."""

    points: np.ndarray
    missing: np.ndarray


@dataclass(frozen=True)
class CostNeighbours:
    """The searches the cost reads for a set of points, reusable for a few steps."""

    field: Neighbours
    surface: SurfaceNeighbours | None   # SurfaceTerm.candidates, when the cost has the term


@dataclass(frozen=True)
class ContextTerm:
    """How well a map carries the RoI's surroundings onto reference objects of their labels.

    The descriptors see the surroundings only through neighbourhoods that the
    group's own members dominate. A symmetric group (a sofa and its table, a bed
    between two nightstands) then has a mirror-image map of nearly the same
    cost, and so does a copy of the group standing without its surroundings
    (a decoy). The objects around the RoI settle both: each context object's
    centroid is carried by the candidate's affine map and costs its horizontal
    distance to the nearest reference centroid of its label, capped at ``cap``
    and divided by it. A context object missing from the reference costs every
    candidate alike. The penalty is ``weight`` times the mean over context
    objects. It orders candidates from the start; a final map's cost carries it
    relative to the refined candidate that carries the context best among those
    that match the most RoI objects (``relative_penalty``), so a group moved
    into a room with other surroundings (every candidate equally off) is judged
    by Eq. 6 alone. Not in the paper (it is the paper's context, scored at
    object level).
    """

    centroids: np.ndarray                    # (K, 3) context objects of the target
    labels: tuple[str, ...]
    reference: dict[str, np.ndarray]         # label -> (n, 2) reference centroids
    weight: float
    cap: float
    walls: WallTerm | None = None            # the room's walls, scored beside the objects

    @classmethod
    def around(cls, target: KeypointScene, roi: list[int], reference: KeypointScene,
               radius: float, weight: float, cap: float) -> "ContextTerm":
        """The non-RoI target objects whose centroid lies within ``radius`` (horizontally)
        of some RoI keypoint."""
        roi_xy = np.concatenate([target.points_of(i)[:, :2] for i in roi])
        near = cKDTree(roi_xy)
        members = set(roi)
        others = [i for i in range(len(target.object_ids)) if i not in members]
        if others:
            d, _ = near.query(target.centroids[others, :2])
            others = [i for i, di in zip(others, d) if di <= radius]
        by_label: dict[str, list[np.ndarray]] = {}
        for j, label in enumerate(reference.labels):
            by_label.setdefault(label, []).append(reference.centroids[j, :2])
        return cls(target.centroids[others].reshape(-1, 3),
                   tuple(target.labels[i] for i in others),
                   {k: np.array(v) for k, v in by_label.items()}, weight, cap)

    def penalty(self, A: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(C,) penalty of C affine maps (A: (C, 3, 3), b: (C, 3)), walls included."""
        walls = np.zeros(len(A)) if self.walls is None else self.walls.penalty(A, b)
        if len(self.labels) == 0 or self.weight == 0:
            return walls
        y = (self.centroids @ A.transpose(0, 2, 1) + b[:, None, :])[..., :2]
        cost = np.ones(y.shape[:2])
        for k, label in enumerate(self.labels):
            ref = self.reference.get(label)
            if ref is not None:
                d = np.linalg.norm(y[:, k, None, :] - ref[None], axis=2).min(axis=1)
                cost[:, k] = np.minimum(d, self.cap) / self.cap
        return self.weight * cost.mean(axis=1) + walls


@dataclass(frozen=True)
class MapCost:
    """The per-point cost the map minimises: Eq. 5/6's descriptor distance (+ surface term)."""

    field: InterpolatedField
    features: np.ndarray            # (N, D) D_tgt at the RoI points
    surface: SurfaceTerm | None = None

    def nearest(self, y: np.ndarray) -> CostNeighbours:
        """The searches for warped RoI points y (C, N, 3), to pass to a few ``per_point`` calls."""
        flat = y.reshape(-1, 3)
        return CostNeighbours(self.field.nearest(flat),
                              None if self.surface is None else self.surface.candidates(flat))

    def per_point(self, y: np.ndarray, near: CostNeighbours | None = None, with_gradient: bool = True
                  ) -> tuple[np.ndarray, np.ndarray | None]:
        """Cost (C, N) and gradient (C, N, 3) for warped RoI points y (C, N, 3); ``near``
        from ``nearest`` a few steps earlier, else searched at y."""
        c, n = y.shape[:2]
        flat = y.reshape(-1, 3)
        cost, grad = self.field.cost_and_gradient(flat, self.features, with_gradient=with_gradient,
                                                  idx=None if near is None else near.field)
        if self.surface is not None:
            s_cost, s_grad = self.surface.cost_and_gradient(flat, None if near is None else near.surface)
            cost = cost + s_cost
            grad = None if grad is None else grad + s_grad
        return cost.reshape(c, n), None if grad is None else grad.reshape(c, n, 3)


# ----------------------------------------------------------------------------------------
# affine maps: A = R_z(yaw) diag(sigma) M, with M the identity or an x-mirror
# ----------------------------------------------------------------------------------------

def affine_matrix(yaw: np.ndarray, sigma: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """(C, 3, 3) A = R_z(yaw) diag(sigma) M for C candidates."""
    m = np.ones((len(yaw), 3))
    m[:, 0] = np.where(mirror, -1.0, 1.0)
    return rotation_z(yaw) * (sigma * m)[:, None, :]


@dataclass
class Candidates:
    """A batch of affine candidates (C of them), as arrays."""

    yaw: np.ndarray        # (C,)
    sigma: np.ndarray      # (C, 3) per-axis scale
    mirror: np.ndarray     # (C,) bool
    b: np.ndarray          # (C, 3)
    cost: np.ndarray       # (C,) Eq. 5/6 cost
    context: np.ndarray    # (C,) ContextTerm penalty (after refinement: minus the lowest)

    def A(self) -> np.ndarray:
        return affine_matrix(self.yaw, self.sigma, self.mirror)

    @property
    def rank(self) -> np.ndarray:
        """What candidates are ordered by: the cost plus the context penalty."""
        return self.cost + self.context

    def take(self, order: np.ndarray) -> "Candidates":
        return Candidates(self.yaw[order], self.sigma[order], self.mirror[order],
                          self.b[order], self.cost[order], self.context[order])

    def joined(self, other: "Candidates") -> "Candidates":
        """These candidates followed by ``other``'s."""
        return Candidates(*(np.concatenate([a, b]) for a, b in
                            zip((self.yaw, self.sigma, self.mirror, self.b, self.cost, self.context),
                                (other.yaw, other.sigma, other.mirror, other.b, other.cost,
                                 other.context))))

    def warp(self, points: np.ndarray) -> np.ndarray:
        """(C, N, 3) warped points."""
        return points @ self.A().transpose(0, 2, 1) + self.b[:, None, :]


def horizontal_radius(points: np.ndarray) -> float:
    """RMS horizontal distance to the centroid: a rotation-invariant object size."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    return float(np.sqrt(np.mean(np.sum(xy ** 2, axis=1))) + 1e-6)


def principal_yaw(points: np.ndarray) -> float:
    """Angle of the dominant horizontal axis of an object's points (defined modulo pi)."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    major = vecs[:, 1]
    return float(np.arctan2(major[1], major[0]))


def affine_pool(target: KeypointScene, roi: list[int], reference: KeypointScene,
                preset: Preset) -> Candidates:
    """Initial maps for every same-label object pair x yaws x mirrors (supplement A.2).

    The N_rot yaws are spaced uniformly, as in the paper, but offset so that the
    pair's principal horizontal axes align: rooms need not be axis-aligned with
    each other, and box-like objects then start exactly aligned.
    """
    steps = np.arange(preset.n_yaw) * (2 * np.pi / preset.n_yaw)
    mirrors = [False, True] if preset.mirrors else [False]
    dz = floor_height(reference.points) - floor_height(target.points)
    lo, hi = preset.init_scale_range
    shape: dict[int, tuple[float, float, np.ndarray]] = {}   # reference object -> radius, yaw, centre
    rows = []
    for i in roi:
        ti = target.points_of(i)
        ci, radius = ti.mean(axis=0), horizontal_radius(ti)
        src_yaw = {mirror: principal_yaw(ti * np.array([-1.0, 1.0, 1.0]) if mirror else ti)
                   for mirror in mirrors}
        for j in reference.objects_by_label.get(target.labels[i], ()):
            if j not in shape:
                rj = reference.points_of(j)
                shape[j] = horizontal_radius(rj), principal_yaw(rj), rj.mean(axis=0)
            r_radius, r_yaw, cj = shape[j]
            s = float(np.clip(r_radius / radius, lo, hi))
            for mirror in mirrors:
                for yaw in (r_yaw - src_yaw[mirror]) + steps:
                    rows.append((yaw, s, mirror, ci, cj))
    if not rows:
        return Candidates(np.zeros(0), np.zeros((0, 3)), np.zeros(0, bool), np.zeros((0, 3)),
                          np.zeros(0), np.zeros(0))
    yaw = np.array([r[0] for r in rows])
    sigma = np.array([[r[1], r[1], 1.0] for r in rows])
    mirror = np.array([r[2] for r in rows])
    A = affine_matrix(yaw, sigma, mirror)
    ci = np.array([r[3] for r in rows])
    cj = np.array([r[4] for r in rows])
    b = cj - np.einsum("cij,cj->ci", A, ci)
    b[:, 2] = dz          # height kept: floors are aligned, not centroids
    return Candidates(yaw, sigma, mirror, b, np.zeros(len(rows)), np.zeros(len(rows)))


def coarse_costs(cands: Candidates, roi_points: np.ndarray, cost: MapCost) -> np.ndarray:
    """Eq. 5 for every candidate (mean instead of sum, so costs compare across RoI sizes)."""
    per_point, _ = cost.per_point(cands.warp(roi_points), with_gradient=False)
    return per_point.mean(axis=1)


def merge_duplicates(cands: Candidates, roi_points: np.ndarray, distance: float) -> Candidates:
    """Keep the best ranked of candidates whose warped RoI points nearly coincide."""
    order = np.argsort(cands.rank, kind="stable")
    cands = cands.take(order)
    warped = cands.warp(roi_points)
    keep: list[int] = []
    for c in range(len(order)):
        if not keep or np.all(np.linalg.norm(warped[c] - warped[keep], axis=2).mean(axis=1) >= distance):
            keep.append(c)
    return cands.take(np.array(keep, dtype=int))


# ----------------------------------------------------------------------------------------
# outlier objects (supplement A.2)
# ----------------------------------------------------------------------------------------

MATCH_BATCH_ENTRIES = 1 << 18   # cost-matrix entries built at once by ``match_objects`` (memory bound)


def match_objects(warped_centroids: np.ndarray, roi_labels: list[str],
                  reference: KeypointScene, threshold: float) -> list[list[int | None]]:
    """Hungarian matching of warped RoI centroids to reference centroids, same label only,
    for C candidates at once ((C, K, 3) centroids).

    Returns, per candidate and RoI object, the matched reference object index or
    None (an outlier). Only reference objects of the RoI's labels enter the cost
    matrix, beside one prohibitive column per RoI object standing for all the
    others (they are interchangeable), so a large reference costs no more than
    its relevant part; the cost matrices of all candidates are built at once.
    """
    n_cands, n_roi = warped_centroids.shape[:2]
    groups = [reference.objects_by_label.get(label, np.zeros(0, dtype=np.int64)) for label in roi_labels]
    cols = np.unique(np.concatenate(groups)) if groups else np.zeros(0, dtype=np.int64)
    if len(cols) == 0:
        return [[None] * n_roi for _ in range(n_cands)]
    same = np.stack([np.isin(cols, g) for g in groups])                 # (RoI objects, columns)
    centroids = reference.centroids[cols][None, None, :, :]
    out: list[list[int | None]] = []
    step = max(1, MATCH_BATCH_ENTRIES // (n_roi * len(cols)))
    for start in range(0, n_cands, step):
        diff = warped_centroids[start:start + step, :, None, :] - centroids
        cost = np.full((len(diff), n_roi, len(cols) + n_roi), UNMATCHABLE)
        cost[:, :, :len(cols)] = np.where(same, np.sqrt(np.einsum("crkx,crkx->crk", diff, diff)),
                                          UNMATCHABLE)
        for matrix in cost:
            rows, chosen = linear_sum_assignment(matrix)
            match: list[int | None] = [None] * n_roi
            for r, c in zip(rows, chosen):
                if c < len(cols) and matrix[r, c] <= threshold:
                    match[r] = int(cols[c])
            out.append(match)
    return out


# ----------------------------------------------------------------------------------------
# Adam on the affine parameters and on free displacements
# ----------------------------------------------------------------------------------------

@dataclass
class Adam:
    """Adam state for one array of parameters (Kingma & Ba), elementwise learning rates."""

    lr: np.ndarray
    m: np.ndarray
    v: np.ndarray
    t: int = 0

    @classmethod
    def like(cls, x: np.ndarray, lr: np.ndarray | float) -> "Adam":
        return cls(np.broadcast_to(np.asarray(lr, float), x.shape).copy(),
                   np.zeros_like(x), np.zeros_like(x))

    def step(self, x: np.ndarray, grad: np.ndarray, b1: float = 0.9, b2: float = 0.999) -> np.ndarray:
        self.t += 1
        self.m = b1 * self.m + (1 - b1) * grad
        self.v = b2 * self.v + (1 - b2) * grad ** 2
        mhat = self.m / (1 - b1 ** self.t)
        vhat = self.v / (1 - b2 ** self.t)
        return x - self.lr * mhat / (np.sqrt(vhat) + 1e-8)


NEIGHBOUR_REFRESH = 4   # optimisation steps between kNN searches (points move ~1-3 cm per step)


@dataclass
class BestIterate:
    """Per candidate, the lowest cost a descent has met and its parameters.

    Adam's first steps move every parameter by about its learning rate whatever
    the gradient, so a candidate that starts at its optimum (an exact copy) is
    pushed off it and may not be back within the step budget; a descent returns
    its best iterate, not its last one.
    """

    cost: np.ndarray                  # (C,)
    params: tuple[np.ndarray, ...]    # each (C, ...)

    @classmethod
    def start(cls, *params: np.ndarray) -> "BestIterate":
        return cls(np.full(len(params[0]), np.inf), tuple(p.copy() for p in params))

    def offer(self, cost: np.ndarray, *params: np.ndarray) -> None:
        better = cost < self.cost
        self.cost = np.where(better, cost, self.cost)
        for kept, p in zip(self.params, params):
            kept[better] = p[better]


def _masked_mean_cost(cost_fn: MapCost, y: np.ndarray, weight: np.ndarray,
                      near: CostNeighbours | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Weighted mean cost per candidate and its gradient per point, y: (C, N, 3)."""
    cost, grad = cost_fn.per_point(y, near)
    norm = weight.sum(axis=1, keepdims=True)
    return (cost * weight).sum(axis=1) / norm[:, 0], grad * (weight / norm)[:, :, None]


def refine_affine(cands: Candidates, roi_points: np.ndarray, weight: np.ndarray,
                  cost_fn: MapCost, preset: Preset, check: CheckFn) -> Candidates:
    """Minimise Eq. 5 over yaw, translation and per-axis scale (mirror fixed) with Adam.

    Fitting only a farthest-point prefix of each object's points (25 of 50) was
    tried for speed and lost accuracy (paper PCP@0.25 0.851 -> 0.832, partial
    0.809 -> 0.751), as did 20 steps instead of 40 (partial 0.809 -> 0.771).
    The height scale sigma_z stays at 1 unless ``refine_height_scale``: floors are
    aligned, and a group-wide squash of heights lowered the cost without being
    right (validation group pairs, Bi-PCP@0.25 0.59 -> 0.66 with it fixed).
    """
    # the parameters of each candidate as one row: yaw, sigma (3), b (3)
    x = np.column_stack([cands.yaw, cands.sigma, cands.b])
    opt = Adam.like(x, np.repeat([preset.refine_lr_yaw, preset.refine_lr_scale,
                                  preset.refine_lr_translation], [1, 3, 3]))
    m = np.ones((len(x), 3))
    m[:, 0] = np.where(cands.mirror, -1.0, 1.0)
    lo, hi = preset.scale_bounds
    near = None
    best = BestIterate.start(x)
    for step in range(preset.refine_steps):
        if step % 10 == 0:
            check()
        yaw, sigma, b = x[:, 0], x[:, 1:4], x[:, 4:]
        R = rotation_z(yaw)
        A = R * (sigma * m)[:, None, :]
        y = roi_points @ A.transpose(0, 2, 1) + b[:, None, :]
        if step % NEIGHBOUR_REFRESH == 0:
            near = cost_fn.nearest(y)
        cost, g = _masked_mean_cost(cost_fn, y, weight, near)
        best.offer(cost, x)
        dA = g.transpose(0, 2, 1) @ roi_points                  # dC/dA
        dR = np.zeros_like(R)                                    # dR/dyaw
        dR[:, 0, 0], dR[:, 0, 1] = -R[:, 1, 0], -R[:, 0, 0]
        dR[:, 1, 0], dR[:, 1, 1] = R[:, 0, 0], -R[:, 1, 0]
        grad = np.empty_like(x)
        grad[:, 0] = np.einsum("cij,cij->c", dA, dR * (sigma * m)[:, None, :])
        grad[:, 1:4] = np.einsum("cij,cij->cj", dA, R * m[:, None, :])
        if not preset.refine_height_scale:
            grad[:, 3] = 0.0
        grad[:, 4:] = g.sum(axis=1)
        x = opt.step(x, grad)
        x[:, 1:4] = np.clip(x[:, 1:4], lo, hi)
    x = best.params[0]
    yaw, sigma, b = x[:, 0].copy(), x[:, 1:4].copy(), x[:, 4:].copy()
    out = Candidates(yaw, sigma, cands.mirror.copy(), b, cands.cost.copy(), cands.context.copy())
    out.cost, _ = _masked_mean_cost(cost_fn, out.warp(roi_points), weight)
    return out


def rigid_object_displacements(base: np.ndarray, owner: np.ndarray, weight: np.ndarray,
                               cost_fn: MapCost, preset: Preset, check: CheckFn) -> np.ndarray:
    """Per-object planar rigid motions on top of the affine map, minimising Eq. 6, (C, N, 3).

    Each RoI object k of candidate c turns by theta_ck about its warped centroid
    and shifts by t_ck; the displacement of its points is the difference to the
    affine image. Three parameters per object, fitted on all of its points, let a
    member that was moved and turned relative to the others (a chair pulled
    back, a nightstand turned) follow, where free per-point steps only inch along
    noisy gradients. The result starts the free displacements of
    ``optimise_displacements``. Not in the paper.
    """
    n_obj = int(owner.max()) + 1
    onehot = np.eye(n_obj)[owner]                                    # (N, K)
    count = np.maximum(onehot.sum(axis=0), 1.0)
    centre = onehot.T @ base / count[None, :, None]                  # (C, K, 3)
    rel = base - centre[:, owner]                                    # (C, N, 3)
    x = np.zeros((len(base), n_obj, 4))                              # per object: theta, t (3)
    opt = Adam.like(x, np.repeat([preset.object_lr_yaw, preset.object_lr_translation], [1, 3]))
    near = None
    best = BestIterate.start(base)
    for step in range(preset.object_steps):
        if step % 10 == 0:
            check()
        theta, shift = x[..., 0], x[..., 1:]
        c, s = np.cos(theta)[:, owner], np.sin(theta)[:, owner]      # (C, N)
        turned = np.stack([c * rel[..., 0] - s * rel[..., 1], s * rel[..., 0] + c * rel[..., 1],
                           rel[..., 2]], axis=2)
        y = centre[:, owner] + turned + shift[:, owner]
        if step % NEIGHBOUR_REFRESH == 0:
            near = cost_fn.nearest(y)
        cost, g = _masked_mean_cost(cost_fn, y, weight, near)
        best.offer(cost, y)
        d_turned = np.stack([-s * rel[..., 0] - c * rel[..., 1], c * rel[..., 0] - s * rel[..., 1]], axis=2)
        grad = np.empty_like(x)
        grad[..., 0] = np.sum(g[..., :2] * d_turned, axis=2) @ onehot
        grad[..., 1:] = onehot.T @ g
        grad[..., 3] = 0.0                                           # objects stay on their floor
        x = opt.step(x, grad)
    return best.params[0] - base


def optimise_displacements(base: np.ndarray, weight: np.ndarray, cost_fn: MapCost,
                           preset: Preset, check: CheckFn, start: np.ndarray | None = None
                           ) -> np.ndarray:
    """Free per-point displacements delta minimising Eq. 6 (supplement A.3), (C, N, 3).

    ``start`` is an initial displacement (the per-object rigid motions); the
    bound ``local_max_displacement`` applies to the free part on top of it.
    """
    start = np.zeros_like(base) if start is None else start
    free = np.zeros_like(base)
    opt = Adam.like(free, preset.local_lr)
    near = None
    best = BestIterate.start(free)
    for step in range(preset.local_steps):
        if step % 10 == 0:
            check()
        y = base + start + free
        if step % NEIGHBOUR_REFRESH == 0:
            near = cost_fn.nearest(y)
        cost, g = _masked_mean_cost(cost_fn, y, weight, near)
        best.offer(cost, free)
        # per-point steps: the mean's 1/N factor would only rescale Adam's moments
        free = opt.step(free, g)
        norm = np.linalg.norm(free, axis=2, keepdims=True)
        free *= np.minimum(1.0, preset.local_max_displacement / np.maximum(norm, 1e-12))
    return start + best.params[0]


# ----------------------------------------------------------------------------------------
# the whole estimation
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ReverseCost:
    """A map read backwards: how well its inverse carries the matched reference objects home.

    Eq. 5-6 score a map one way: the RoI points carried into the reference.
    Read backwards, the keypoints of the reference objects the map matched are
    carried by the inverse of its affine part (the thin-plate spline has no
    closed-form inverse) back into the target, where they should carry the
    descriptors of the RoI objects they land on (the interpolated target field,
    Eq. 5 with the scenes' roles swapped) and lie on the RoI objects of their
    class (the surface term, same weight and cap). The inverse estimate of a
    pair (Bi-PCP, paper §4.1) ranks the same correspondence by the same two
    directions with the roles swapped, so forward and inverse choices agree
    more often (issue 15, item 3). It also penalises a map that reaches a
    differently sized or arranged instance by squashing the region: read
    backwards, that squash is a stretch that carries the instance off the RoI
    (validation group-level pairs, planar scales of 0.65-0.9 on the wrongly
    chosen maps).

    The context is read backwards too (``context_of_map``): the objects around
    the matched reference objects, carried back by the same inverse, should
    land on target objects of their labels (``ContextTerm`` with the scenes'
    roles swapped, walls included when the preset weighs them). Read forwards only, a copy of the group
    that stands in open floor with no neighbours, or whose neighbours the
    target lacks, pays nothing for them; read backwards it pays what the
    inverse estimate would charge it (validation hard pairs, three draws of
    100: PCP@0.25 0.804 -> 0.804, 0.809 -> 0.820, 0.820 -> 0.828: two decoy
    pairs found, two deform pairs worse; group-level Bi-PCP 0.833 -> 0.838,
    0.821 -> 0.823). Not in the paper.
    """

    field: InterpolatedField        # D_tgt, interpolated over the target keypoints
    reference: KeypointScene
    reference_features: KeypointFeatures
    surface: SurfaceTerm | None     # onto P_RoI, the surfaces the keypoints should land on
    target: KeypointScene           # where the reference's surroundings are carried back to
    preset: Preset                  # the context term's radius, weight and cap, and the walls'

    def of_map(self, A: np.ndarray, b: np.ndarray, matched: list[int]) -> float:
        """Mean reverse cost of the map (A, b) over the keypoints of the ``matched``
        reference objects (0 when it matched none)."""
        if not matched:
            return 0.0
        index = self.reference.rows_of(matched)
        back = (self.reference.points[index] - b) @ np.linalg.inv(A).T
        surface = (None if self.surface is None
                   else replace(self.surface, classes=self.reference.classes[index]))
        cost = MapCost(self.field, self.reference_features.take(index), surface)
        per_point, _ = cost.per_point(back[None], with_gradient=False)
        return float(per_point.mean())

    def context_of_map(self, A: np.ndarray, b: np.ndarray, matched: list[int]) -> float:
        """Context penalty of the map (A, b) read backwards: the surroundings of the
        ``matched`` reference objects carried by the inverse affine map into the target
        (0 when it matched none)."""
        if not matched:
            return 0.0
        points = self.reference.points[self.reference.rows_of(matched)]
        term = context_term(self.reference, matched, points, self.target, self.preset)
        inverse = np.linalg.inv(A)
        return float(term.penalty(inverse[None], (-inverse @ b)[None])[0])


def ranked_costs(maps: list[SceneMap], matches: list[list[int | None]], reverse: "ReverseCost | None",
                 weight: float) -> np.ndarray:
    """What the final maps are ranked by: their cost plus ``weight`` times the reverse cost,
    its context penalty relative to the best of the most complete maps (as forwards)."""
    cost = np.array([m.cost for m in maps], dtype=float)
    if reverse is None or weight == 0 or not maps:
        return cost
    matched = [[j for j in match if j is not None] for match in matches]
    back = np.array([reverse.of_map(m.A, m.b, j) for m, j in zip(maps, matched)])
    context = np.array([reverse.context_of_map(m.A, m.b, j) for m, j in zip(maps, matched)])
    return cost + weight * (back + relative_penalty(context, np.array([len(j) for j in matched])))


@dataclass(frozen=True)
class MapProblem:
    """Everything the map estimation needs, features already computed."""

    target: KeypointScene
    reference: KeypointScene
    roi: list[int]                 # RoI object indices in the target
    roi_points: np.ndarray         # (N, 3) P_RoI
    roi_owner: np.ndarray          # (N,) position in ``roi`` of each point's object
    roi_features: np.ndarray       # (N, D) D_tgt(P_RoI)
    ref_field: InterpolatedField
    target_features: KeypointFeatures | None = None   # D_tgt at the target keypoints (reverse cost)

    @cached_property
    def roi_centroids(self) -> np.ndarray:
        """(K, 3) keypoint centroid of each RoI object."""
        return np.array([self.roi_points[self.roi_owner == k].mean(axis=0)
                         for k in range(len(self.roi))])

    def prefix(self, count: int) -> np.ndarray:
        """Indices of the first ``count`` RoI points of every object: its farthest-point
        sampling prefix (points are stored in sampling order), spread over the whole object."""
        start = np.searchsorted(self.roi_owner, self.roi_owner)     # owners are grouped, ascending
        return np.flatnonzero(np.arange(len(self.roi_owner)) - start < count)

    @cached_property
    def roi_classes(self) -> np.ndarray:
        """(N,) class of each RoI point."""
        return np.array([class_index(self.target.labels[self.roi[k]]) for k in self.roi_owner],
                        dtype=np.int64)

    def cost(self, preset: Preset) -> MapCost:
        classes = self.roi_classes
        surface = (SurfaceTerm.of(self.reference, classes, preset.surface_weight, preset.surface_cap)
                   if preset.surface_weight > 0 else None)
        return MapCost(self.ref_field, self.roi_features, surface)

    @cached_property
    def target_field(self) -> InterpolatedField:
        """D_tgt interpolated over the target keypoints, as ``ref_field`` over the reference's
        (needs ``target_features``)."""
        return InterpolatedField.over(self.target, self.target_features, self.ref_field.neighbours,
                                      self.ref_field.softening)

    def swapped(self, roi: list[int]) -> "MapProblem":
        """The problem with the scenes' roles swapped: reference objects ``roi`` (indices) are
        the region, the target is searched (needs ``target_features``)."""
        index, owner = self.reference.roi_rows(roi)
        features = self.ref_field.features
        return MapProblem(self.reference, self.target, roi, self.reference.points[index], owner,
                          features.take(index), self.target_field, features)

    def reverse(self, preset: Preset) -> "ReverseCost | None":
        """The cost of maps read backwards, or None (no target features, or switched off)."""
        if self.target_features is None or preset.reverse_weight == 0:
            return None
        field = self.target_field
        surface = (SurfaceTerm.over(self.roi_points, self.roi_classes, self.roi_classes,
                                    preset.surface_weight, preset.surface_cap)
                   if preset.surface_weight > 0 else None)
        return ReverseCost(field, self.reference, self.ref_field.features, surface, self.target,
                           preset)

    def context(self, preset: Preset) -> ContextTerm:
        return context_term(self.target, self.roi, self.roi_points, self.reference, preset)


def context_term(target: KeypointScene, roi: list[int], roi_points: np.ndarray,
                 reference: KeypointScene, preset: Preset) -> ContextTerm:
    """The preset's context term of the RoI objects ``roi`` of ``target`` (keypoints
    ``roi_points``) against ``reference``, walls included when the preset weighs them."""
    term = ContextTerm.around(target, roi, reference, preset.context_radius,
                              preset.context_weight, preset.context_cap)
    if preset.wall_weight == 0:
        return term
    return replace(term, walls=WallTerm.of(target, roi_points, reference,
                                           preset.wall_weight, preset.wall_cap))


def _warped_centroids(problem: MapProblem, cands: Candidates) -> np.ndarray:
    """(C, K, 3) the RoI objects' centroids under each candidate's affine map."""
    return problem.roi_centroids @ cands.A().transpose(0, 2, 1) + cands.b[:, None, :]


def _matches(problem: MapProblem, cands: Candidates, threshold: float) -> list[list[int | None]]:
    """Each candidate's matching of the RoI objects (``match_objects``)."""
    labels = [problem.target.labels[i] for i in problem.roi]
    return match_objects(_warped_centroids(problem, cands), labels, problem.reference, threshold)


def align_to_matches(cands: Candidates, src: np.ndarray, dst: np.ndarray, matched: np.ndarray
                     ) -> Candidates:
    """The candidates re-seated (yaw, planar translation) on their matched object centroids.

    2-D Procrustes with each candidate's mirror and scale fixed: the inlier
    objects found by the Hungarian matching pin the initial map down better than
    the one object pair it was generated from. ``src`` (K, 3) are the RoI
    centroids, ``dst`` (C, K, 3) each candidate's matched reference centroids and
    ``matched`` (C, K) which of them exist; a candidate with fewer than two
    matches stays as it is.
    """
    out = cands.take(np.arange(len(cands.cost)))
    seat = np.flatnonzero(matched.sum(axis=1) >= 2)
    if len(seat) == 0:
        return out
    m = np.ones((len(seat), 3))
    m[:, 0] = np.where(cands.mirror[seat], -1.0, 1.0)
    w = matched[seat].astype(np.float64)[:, :, None]
    u = (src[None] * (cands.sigma[seat] * m)[:, None, :])[..., :2]       # (S, K, 2)
    v = np.where(w > 0, dst[seat], 0.0)[..., :2]
    n = w.sum(axis=1)
    mu, mv = (w * u).sum(axis=1) / n, (w * v).sum(axis=1) / n
    cross = np.einsum("ski,skj->sij", w * (v - mv[:, None]), u - mu[:, None])   # sum dst src^T
    yaw = yaw_of(cross)
    out.yaw[seat] = yaw
    out.b[seat, :2] = mv - np.einsum("sij,sj->si", planar_rotation(yaw), mu)
    return out


def reseated(problem: MapProblem, cands: Candidates, preset: Preset) -> Candidates:
    """A copy of the candidates, each aligned to its matched centroids (where it has two)."""
    matches = _matches(problem, cands, preset.outlier_distance)
    matched = _matched(problem, matches)
    index = np.array([[j if j is not None else 0 for j in match] for match in matches],
                     dtype=np.int64).reshape(matched.shape)
    return align_to_matches(cands, problem.roi_centroids, problem.reference.centroids[index], matched)


def reseat_on_matches(problem: MapProblem, cands: Candidates, cost_fn: MapCost,
                      context: ContextTerm, preset: Preset) -> Candidates:
    """Every candidate aligned to its matched centroids joins the candidates; re-cost, merge.

    The aligned copy comes beside the original rather than instead of it:
    matched centroids that stand close together (a TV on its stand, sinks in a
    counter) pin the turn down worse than the object pair the original was
    generated from, and duplicates are merged anyway.
    """
    seated = reseated(problem, cands, preset)
    seated.cost = coarse_costs(seated, problem.roi_points, cost_fn)
    seated.context = context.penalty(seated.A(), seated.b)
    return merge_duplicates(cands.joined(seated), problem.roi_points, preset.duplicate_distance)


def required_inliers(n_roi: int, preset: Preset) -> int:
    """The fewest inlier objects a candidate needs: ``min_inliers`` (all of a smaller RoI)
    and more than half of the RoI."""
    return max(min(n_roi, preset.min_inliers), n_roi // 2 + 1)


def inlier_bound(problem: MapProblem, cands: Candidates, threshold: float) -> np.ndarray:
    """Per candidate, the RoI objects whose warped centroid has a reference object of its
    label within ``threshold``: at least as many as the matching finds inliers, (C,).

    A micrometre of slack keeps the bound safe from rounding differences."""
    reach = threshold + 1e-6
    warped = _warped_centroids(problem, cands)
    labels = [problem.target.labels[i] for i in problem.roi]
    count = np.zeros(len(cands.cost), dtype=np.int64)
    for label in set(labels):
        same = problem.reference.objects_by_label.get(label)
        if same is None:
            continue
        tree = cKDTree(problem.reference.centroids[same])
        for k in (k for k, other in enumerate(labels) if other == label):
            distance, _ = tree.query(warped[:, k], distance_upper_bound=2 * reach)
            count += distance <= reach
    return count


def could_host(problem: MapProblem, pool: Candidates, preset: Preset) -> np.ndarray:
    """Which candidates of the affine pool can pass outlier rejection, (C,) bool.

    Decided by the reference's label composition around each candidate, with no
    descriptor: a candidate whose inlier bound (as it stands and re-seated, the
    two versions the estimation keeps where two objects match) stays below
    ``required_inliers`` is rejected
    whatever its cost. Pruning these before the coarse cost means the
    reference features are computed only around places that could host the
    region (``KeypointFeatures`` computes what the cost reads), and their
    K_coarse slots go to candidates that can win.
    """
    bound = inlier_bound(problem, pool, preset.outlier_distance)
    if preset.align_matched_centroids:
        moved = np.flatnonzero(bound >= 2)
        if len(moved):
            bound[moved] = np.maximum(bound[moved], inlier_bound(
                problem, reseated(problem, pool.take(moved), preset), preset.outlier_distance))
    return bound >= required_inliers(len(problem.roi), preset)


def _inliers(problem: MapProblem, cands: Candidates, preset: Preset
             ) -> tuple[np.ndarray, list[list[int | None]], np.ndarray]:
    """Per candidate: inlier mask (C, n), the matched reference objects, and whether it is enough.

    A candidate needs ``min_inliers`` inlier objects (all of a smaller RoI) and
    more than half of the RoI: one shared object is no analogy.
    """
    matches = _matches(problem, cands, preset.outlier_distance)
    inl = _matched(problem, matches)
    return inl, matches, inl.sum(axis=1) >= required_inliers(len(problem.roi), preset)


def _select_for_refinement(problem: MapProblem, cands: Candidates, preset: Preset
                           ) -> tuple[Candidates, np.ndarray]:
    """Outlier rejection: keep the candidates with the most inlier objects (supplement A.2).

    This rule (``_inliers``), not the coarse cost cap, is what rejects a lone
    match, so the cap can stay loose enough for a group with a member missing,
    whose coarse cost still counts the missing member's points. Returns no
    candidate when none qualifies.
    """
    inl, _, enough = _inliers(problem, cands, preset)
    if not np.any(enough):
        return cands.take(np.zeros(0, dtype=int)), np.zeros((0, len(problem.roi_owner)))
    count = np.where(enough, inl.sum(axis=1), 0)
    order = np.lexsort((cands.rank, -count))
    best = count[order[0]]
    chosen = [o for o in order if count[o] == best]
    for o in order:                     # top up with the next inlier counts for top-K variety
        if len(chosen) >= preset.max_refined:
            break
        if o not in chosen and count[o] > 0:
            chosen.append(o)
    chosen = np.array(chosen[:preset.max_refined], dtype=int)
    return cands.take(chosen), _point_weight(problem, inl[chosen])


def _point_weight(problem: MapProblem, inl: np.ndarray) -> np.ndarray:
    """Per candidate and RoI point: 1 for points of inlier objects (all 1 when there is none)."""
    weight = inl[:, problem.roi_owner].astype(np.float64)
    weight[weight.sum(axis=1) == 0] = 1.0
    return weight


PER_PLACE = 2          # candidates refined per analogous place (e.g. the mirrored and the unmirrored variant)
VARIANT_MARGIN = 0.5   # ... the second only when its rank is this close to the place's first: still ambiguous


def _select_places(problem: MapProblem, cands: Candidates, preset: Preset, top_k: int
                   ) -> tuple[Candidates, np.ndarray, np.ndarray]:
    """Outlier rejection for every analogous place: up to ``PER_PLACE`` candidates per place.

    Candidates with enough inliers, most inliers first then by rank, are grouped
    into places by the reference objects they claim (``places.choose_places``),
    at most ``top_k`` places; a place's further candidate is refined only while
    its rank is within ``VARIANT_MARGIN`` of the place's first (a clearly worse
    variant never wins the refinement, and each costs as much as a place).
    Returns the candidates, their point weights and the place of each.
    """
    inl, matches, enough = _inliers(problem, cands, preset)
    count = np.where(enough, inl.sum(axis=1), 0)
    order = [int(o) for o in np.lexsort((cands.rank, -count)) if enough[o]]
    claims = [frozenset(j for j in match if j is not None) for match in matches]
    chosen = choose_places(claims, order, PER_PLACE, top_k)
    first: dict[int, float] = {}
    for c, p in chosen:
        first.setdefault(p, float(cands.rank[c]))
    chosen = [(c, p) for c, p in chosen if cands.rank[c] <= first[p] + VARIANT_MARGIN]
    index = np.array([c for c, _ in chosen], dtype=int)
    place = np.array([p for _, p in chosen], dtype=int)
    if len(index) == 0:
        return cands.take(index), np.zeros((0, len(problem.roi_owner))), place
    return cands.take(index), _point_weight(problem, inl[index]), place


def _best_per_place(cands: Candidates, place: np.ndarray, count: np.ndarray, preset: Preset
                    ) -> np.ndarray:
    """Indices of the refined candidate of each place and handedness, full matches first then
    the lowest rank (``count`` (C,) matched RoI objects), if under rho_valid; in that order.

    Both mirror images of a place go on, as in ``best_distinct``
    (``selection.distinct``): which one fits is the local stage's to tell, and
    the final selection keeps the better (validation every-place search,
    group-level Bi-PCP, five draws: 0.858, 0.839, 0.871, 0.791, 0.920 ->
    0.858, 0.838, 0.881, 0.811, 0.920; hard PCP 0.803, 0.797 -> 0.803, 0.807).
    When no place has one, the best candidate overall goes on (the local stage
    may still bring it under the threshold), as in ``best_distinct``.
    """
    order = full_matches_first(count, cands.rank)
    key = 2 * place + cands.mirror.astype(int)                  # a place and a handedness
    _, first = np.unique(key[order], return_index=True)        # each one's first in order
    winners = [int(c) for c in order[np.sort(first)]]
    valid = [c for c in winners if cands.rank[c] < preset.rho_valid] or winners[:1]
    return np.array(valid, dtype=int)


@dataclass(frozen=True)
class PhaseTimes:
    """Seconds spent in each phase of the estimation; a phase not reached took none."""

    affine: float = 0.0   # pool, coarse selection, outliers (supp. A.2)
    refine: float = 0.0   # affine refinement
    local: float = 0.0    # local displacements and the thin-plate spline (supp. A.3)
    both_ways: float = 0.0  # near ties estimated backwards (``both_ways``)


@dataclass(frozen=True)
class EstimatedMaps:
    """The top-K valid maps, best first (none: unmappable), what each is ranked by, and the
    time each phase took."""

    maps: list[SceneMap]
    times: PhaseTimes
    ranks: list[float] = field(default_factory=list)


def screened(problem: MapProblem, pool: Candidates, cost_fn: MapCost, per_object: int, keep: int
             ) -> Candidates:
    """The ``keep`` candidates of a large pool that fit the reference's geometry best: the
    surface term (``SurfaceTerm``) on a sparse subset of the RoI points (``per_object``
    farthest-point samples of each object) plus the context penalty. The pool as it
    is when it is no larger, ``per_object`` is 0 or the cost has no surface term.

    The coarse cost reads the reference features around every candidate, so on a
    large reference it is where nearly all of them are computed (at 1,000
    objects, 301 candidates read 11,193 of 11,343 features); sparser points still
    read most of them, as every turn of a candidate sweeps its host's
    surroundings. The screen reads none: where the RoI's objects land on no
    same-label surface and its surroundings on no same-label object, no
    descriptor will make the place win. Only the candidates it keeps (twice
    K_coarse by default) are costed by the descriptors: at 1,000 objects the
    field then computes 3,767 features instead of 11,343, and the maps were the
    same with and without the screen on 96 fixture estimates (120 to 1,000
    objects) and on 28 evaluation pairs whose references were grown into floors
    of 9 and of 17 rooms (132 and 242 objects, 56 estimates each; on the larger
    the screen acted in 29). Not in the paper.
    """
    if per_object <= 0 or len(pool.cost) <= keep or cost_fn.surface is None:
        return pool
    subset = problem.prefix(per_object)
    y = pool.warp(problem.roi_points[subset]).reshape(-1, 3)
    surface = replace(cost_fn.surface, classes=cost_fn.surface.classes[subset])
    fit = surface.cost_and_gradient(y)[0].reshape(len(pool.cost), -1).mean(axis=1)
    return pool.take(np.sort(np.argsort(fit + pool.context, kind="stable")[:keep]))


def select_affine(problem: MapProblem, preset: Preset, cost_fn: MapCost, context: ContextTerm, top_k: int,
                  places: bool) -> tuple[Candidates, np.ndarray, np.ndarray | None]:
    """Affine pool -> coarse cost -> K_coarse under the cap -> duplicates merged -> outliers (supp. A.2).

    Returns the candidates worth refining, their per-point inlier weights and,
    with ``places``, the place of each (``_select_places``); no candidate when
    no pair of labels matches or none survives.
    """
    pool = affine_pool(problem.target, problem.roi, problem.reference, preset)
    if preset.host_pruning:
        pool = pool.take(np.flatnonzero(could_host(problem, pool, preset)))
    none = np.zeros((0, len(problem.roi_owner)))
    if len(pool.cost) == 0:
        return pool, none, None
    wanted = preset.k_coarse * (top_k if places else 1)
    pool.context = context.penalty(pool.A(), pool.b)
    pool = screened(problem, pool, cost_fn, preset.screen_keypoints_per_object,
                    preset.screen_factor * wanted)
    pool.cost = coarse_costs(pool, problem.roi_points, cost_fn)
    keep = np.argsort(pool.rank, kind="stable")[:wanted]
    keep = keep[pool.cost[keep] < preset.coarse_max_cost]
    if len(keep) == 0:
        return pool.take(keep), none, None
    cands = merge_duplicates(pool.take(keep), problem.roi_points, preset.duplicate_distance)
    if preset.align_matched_centroids:
        cands = reseat_on_matches(problem, cands, cost_fn, context, preset)
    if places:
        return _select_places(problem, cands, preset, top_k)
    return (*_select_for_refinement(problem, cands, preset), None)


def estimate_maps(problem: MapProblem, preset: Preset, top_k: int, progress: ProgressFn, check: CheckFn,
                  places: bool = False) -> EstimatedMaps:
    """Affine selection -> refinement -> local displacements -> top-K valid maps (near ties
    settled both ways, ``both_ways``), timed per phase.

    With ``places`` the top-K are distinct analogous places (``places.py``): the
    coarse stage keeps K_coarse candidates per wanted map, every place gets its
    own refined candidates and one local stage (both handednesses), the valid
    maps' near ties are settled both ways, and then each place keeps its first
    map (``one_per_place``), so no two returned maps claim the same reference
    object. Settling them both ways there raised validation every-place
    group-level Bi-PCP@0.25 on six draws of 100 (seeds 21-26) from 0.870,
    0.844, 0.888, 0.839, 0.856, 0.866 to 0.895, 0.848, 0.901, 0.849, 0.875,
    0.871 (mean 0.860 -> 0.873), hard PCP@0.25 on four (seeds 7, 11, 14, 15)
    0.815 -> 0.823, 0.801 -> 0.803, 0.843 and 0.818 unchanged, paper-recipe
    0.873 unchanged; 13 of 100 group-level estimates had near ties (mean
    0.076 -> 0.110 s, median 0.065 -> 0.068 s).
    """
    start = time.perf_counter()
    cost_fn = problem.cost(preset)
    context = problem.context(preset)
    cands, weight, place = select_affine(problem, preset, cost_fn, context, top_k, places)
    affine = time.perf_counter() - start
    if len(cands.cost) == 0:
        return EstimatedMaps([], PhaseTimes(affine=affine))
    check()
    progress(0.45, "refining affine maps")

    start = time.perf_counter()
    cands = refine_affine(cands, problem.roi_points, weight, cost_fn, preset, check)
    matches = _matches(problem, cands, preset.outlier_distance)
    count = _matched(problem, matches).sum(axis=1)
    cands.context = relative_penalty(context.penalty(cands.A(), cands.b), count)
    refine = time.perf_counter() - start
    progress(0.7, "local displacements")

    start = time.perf_counter()
    order = (_best_per_place(cands, place, count, preset) if places
             else best_distinct(cands, count, problem.roi_points, problem.roi_classes, preset))
    cands, matches = cands.take(order), [matches[c] for c in order]
    weight = _point_weight(problem, _matched(problem, matches))
    base = cands.warp(problem.roi_points)
    offsets = (rigid_object_displacements(base, problem.roi_owner, weight, cost_fn, preset, check)
               if preset.object_steps > 0 else np.zeros_like(base))
    if preset.register_objects:
        offsets = _registered(problem, base + offsets, matches, preset) - base
    delta = (optimise_displacements(base, weight, cost_fn, preset, check, offsets)
             if preset.local_steps > 0 else offsets)
    maps = _final_maps(problem, cost_fn, cands, delta, weight, matches, preset)
    rank = ranked_costs(maps, matches, problem.reverse(preset), preset.reverse_weight)
    # every place orders its places full matches first, then by rank alone: settling
    # their near ties by the arrangement lowered validation group-level Bi-PCP
    # (0.895 -> 0.870, 0.791 -> 0.791; with full matches first, five draws: mean 0.856 -> 0.854)
    ties = (ArrangementTies(arrangement_residuals(problem, maps, matches), preset.arrangement_window,
                            preset.arrangement_margin)
            if preset.arrangement_window > 0 and not places else None)
    local = time.perf_counter() - start
    start = time.perf_counter()
    joint = preset.joint_window > 0 and problem.target_features is not None
    if places:      # every valid map, preferred first; one per place once near ties are settled
        chosen = [maps[i] for i in preferred_places_order(maps, preset.rho_valid, rank)]
    else:
        chosen = distinct_valid(maps, len(maps) if joint else top_k, preset, problem.roi_classes,
                                rank, ties)
    rank_of = {id(m): float(r) for m, r in zip(maps, rank)}
    if joint:
        progress(0.9, "near ties both ways")
        chosen = settled_both_ways(chosen, [rank_of[id(m)] for m in chosen],
                                   lambda matched: _inverse_maps(problem, preset, matched, check),
                                   preset.joint_window, preset.joint_candidates,
                                   preset.joint_round_trip)
    chosen = one_per_place(chosen, top_k) if places else chosen[:top_k]
    both_ways = time.perf_counter() - start
    return EstimatedMaps(chosen, PhaseTimes(affine, refine, local, both_ways),
                         [rank_of[id(m)] for m in chosen])


def _inverse_maps(problem: MapProblem, preset: Preset, matched: list[str], check: CheckFn
                  ) -> tuple[list[SceneMap], list[float]]:
    """The valid maps, and their ranks, of a plain estimate from the reference objects
    ``matched`` (ids) back into the target (``both_ways``)."""
    swapped = problem.swapped([problem.reference.index_of(j) for j in matched])
    estimated = estimate_maps(swapped, replace(preset, joint_window=0.0), preset.max_refined,
                              lambda fraction, phase: None, check)
    return estimated.maps, estimated.ranks


def relative_penalty(penalty: np.ndarray, count: np.ndarray) -> np.ndarray:
    """Context penalties relative to the best among the most complete candidates, >= 0.

    A candidate that leaves a member out may carry the surroundings better than
    every full match (it is free to turn the group); measured against it, the
    full matches would pay for a context that no full match can have.
    """
    best = penalty[count == count.max()].min()
    return np.maximum(penalty - best, 0.0)


def best_distinct(cands: Candidates, count: np.ndarray, roi_points: np.ndarray,
                  roi_classes: np.ndarray, preset: Preset) -> np.ndarray:
    """The refined candidates worth a local stage: every distinct one, best first.

    Best is ``selection.preferred_order`` on the rank (full matches before
    partial ones; ``count`` (C,) matched RoI objects), among those ranked below
    rho_valid (or the best one). All of them go on, whatever K: the local stage
    reorders candidates (it registers every matched object onto its
    counterpart), so keeping only the K + 1 best made the best map depend on
    how many maps were asked for (2 of 164 test estimates, group-level and hard
    pairs, returned another best map with K = 1 than with the front-ends'
    default K = 8). ``max_refined`` bounds their number. Distinct is
    ``selection.distinct``: the two mirror images of a small group lie closer
    than ``distinct_distance`` and both go on (a two-object group kept
    whichever ranked first by a per cent, one handedness forwards and the other
    backwards: 6 of 12 seeded cabinet-and-lamp pairs).
    """
    warped, A = cands.warp(roi_points), cands.A()
    order = preferred_order(count, cands.rank, A, warped, roi_classes, preset.tie_tolerance)
    order = order[cands.rank[order] < preset.rho_valid] if np.any(cands.rank < preset.rho_valid) \
        else order[:1]
    keep: list[int] = []
    for c in order:
        if all(distinct(warped[c], warped[k], A[c], A[k], preset.distinct_distance) for k in keep):
            keep.append(int(c))
    return np.array(keep, dtype=int)


def arrangement_residuals(problem: MapProblem, maps: list[SceneMap],
                          matches: list[list[int | None]]) -> np.ndarray:
    """(C,) each map's ``arrangement.arrangement_residual``: its matched RoI objects' keypoints
    against their counterparts' (inf for a map without matches)."""
    counterpart = _counterparts(problem, matches)
    out = np.full(len(maps), np.inf)
    for c, (m, match) in enumerate(zip(maps, matches)):
        matched = [(k, j) for k, j in enumerate(match) if j is not None]
        if matched:
            out[c] = arrangement_residual([problem.roi_points[problem.roi_owner == k] for k, _ in matched],
                                          [counterpart[j] for _, j in matched], m.A)
    return np.where(np.isnan(out), np.inf, out)


def _counterparts(problem: MapProblem, matches: list[list[int | None]]) -> dict[int, Counterpart]:
    """The reference objects any candidate matched, each as one ``Counterpart``."""
    matched = {j for match in matches for j in match if j is not None}
    return {j: Counterpart(problem.reference.points_of(j)) for j in sorted(matched)}


def _matched(problem: MapProblem, matches: list[list[int | None]]) -> np.ndarray:
    """(C, n) which RoI objects each candidate's matching puts on a reference object."""
    return np.array([[m is not None for m in match] for match in matches],
                    dtype=bool).reshape(len(matches), len(problem.roi))


def _registered(problem: MapProblem, mapped: np.ndarray, matches: list[list[int | None]],
                preset: Preset) -> np.ndarray:
    """Each candidate's mapped RoI points (C, N, 3), every matched object registered onto
    its counterpart's keypoints (``registration.register_objects``)."""
    settings = RegistrationSettings(scale_range=preset.register_scale_range)
    counterpart = _counterparts(problem, matches)
    out = np.empty_like(mapped)
    for c, match in enumerate(matches):
        out[c] = register_objects(mapped[c], problem.roi_owner,
                                  [None if j is None else counterpart[j] for j in match], settings)
    return out


def _final_maps(problem: MapProblem, cost_fn: MapCost, cands: Candidates, delta: np.ndarray,
                weight: np.ndarray, matches: list[list[int | None]], preset: Preset) -> list[SceneMap]:
    """Per candidate, fit the TPS to the inliers' displacements; keep it only if it lowers
    the cost.

    With registered objects the TPS is always kept: it carries each object onto
    its counterpart, which Eq. 6 judges poorly for two different shapes (the
    closing note of issue 4). A map's cost is Eq. 6 plus its (relative)
    context penalty; the TPS maps of all candidates are costed in one batch.
    """
    As, points = cands.A(), problem.roi_points
    local: dict[int, SceneMap] = {}
    for c in range(len(cands.cost)):
        inlier = weight[c] > 0
        if np.any(delta[c][inlier]) and tps_fittable(points[inlier]):
            local[c] = SceneMap(A=As[c], b=cands.b[c], control_points=points[inlier],
                                displacements=delta[c][inlier], smoothing=preset.tps_smoothing)
    fitted = list(local)
    mapped = {c: local[c].apply(points) for c in fitted}
    if fitted:
        per_point, _ = cost_fn.per_point(np.stack([mapped[c] for c in fitted]), with_gradient=False)
        local_cost = dict(zip(fitted, np.sum(per_point * weight[fitted], axis=1)
                              / np.sum(weight[fitted], axis=1)))
    out = []
    for c, match in enumerate(matches):
        keep_local = c in local and (preset.register_objects or local_cost[c] < cands.cost[c])
        if keep_local:
            control, shift = local[c].control_points, local[c].displacements
            cost, image = float(local_cost[c]), mapped[c]
        else:                                    # the affine map alone
            control, shift = np.zeros((0, 3)), np.zeros((0, 3))
            cost, image = float(cands.cost[c]), points @ As[c].T + cands.b[c]
        pairs = {problem.target.object_ids[problem.roi[k]]:
                 (problem.reference.object_ids[m] if m is not None else None)
                 for k, m in enumerate(match)}
        out.append(SceneMap(A=As[c], b=cands.b[c], control_points=control, displacements=shift,
                            smoothing=preset.tps_smoothing, cost=cost + float(cands.context[c]),
                            matches=pairs, roi_points=points.copy(), mapped_points=image))
    return out


def distinct_valid(maps: list[SceneMap], top_k: int, preset: Preset, roi_classes: np.ndarray,
                   rank: np.ndarray | None = None, ties: ArrangementTies | None = None
                   ) -> list[SceneMap]:
    """The top-K maps below rho_valid that are ``selection.distinct`` from every better one.

    Better is ``selection.preferred_order``: full matches first, then ``rank``
    (default: the cost; ``ranked_costs`` adds the reverse cost), near ties
    between interchangeable maps by orientation, and with ``ties`` (one
    residual per map) near ties by the group's arrangement. Validity is the
    cost's alone, the threshold's calibration. ``roi_classes`` (N,) is the
    class of each RoI point.
    """
    rank = np.array([m.cost for m in maps]) if rank is None else np.asarray(rank)
    keep = [i for i, m in enumerate(maps) if m.cost < preset.rho_valid]
    if not keep:
        return []
    valid = [maps[i] for i in keep]
    order = preferred_order(np.array([matched_count(m) for m in valid]),
                            rank[keep], np.stack([m.A for m in valid]),
                            np.stack([m.roi_points @ m.A.T + m.b for m in valid]), roi_classes,
                            preset.tie_tolerance,
                            None if ties is None else replace(ties, residual=ties.residual[keep]))
    chosen: list[SceneMap] = []
    for m in (valid[i] for i in order):
        if all(distinct(m.mapped_points, c.mapped_points, m.A, c.A, preset.distinct_distance)
               for c in chosen):
            chosen.append(m)
        if len(chosen) == top_k:
            break
    return chosen
