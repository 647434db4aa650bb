"""The sparse keypoint representation of a scene fed to the descriptor field (paper §3.1).

Each object is reduced to a fixed budget of farthest-point-sampled surface
points (50 by default, supplement A.1) carrying its semantic class; the room
corners are scene points of their own class (index 0, "corner"). Labels are
normalised to the model vocabulary here, once, and unknown ones reported.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .labels import OTHER, class_index, labels_json, normalise_label, unknown_label_warnings
from .sampling import farthest_point_samplings
from .scene import Scene, size_warning


@dataclass(frozen=True)
class KeypointScene:
    """Keypoints of a scene: positions, class per point, owning object per point.

    Stored object by object in object order, the corners last (``object_starts``).
    """

    points: np.ndarray        # (M, 3) float64
    classes: np.ndarray       # (M,) int64, 0 = corner
    owner: np.ndarray         # (M,) int64 object index, -1 for corners
    object_ids: tuple[str, ...]
    labels: tuple[str, ...]   # vocabulary label per object
    rank: np.ndarray | None = None  # (M,) farthest-point-sampling order within the object

    def context(self, per_object: int) -> "KeypointScene":
        """The coarser scene of the first ``per_object`` FPS keypoints of each object.

        FPS prefixes are themselves farthest point samplings, so this is the same
        scene at a lower budget; corners are always kept. Memoised per budget.
        """
        cache = self.__dict__.setdefault("_contexts", {})
        if per_object not in cache:
            keep = (self.owner < 0) | (self.rank < per_object)
            cache[per_object] = KeypointScene(self.points[keep], self.classes[keep],
                                              self.owner[keep], self.object_ids, self.labels,
                                              self.rank[keep])
        return cache[per_object]

    @cached_property
    def fingerprint(self) -> str:
        """A digest of the keypoints: positions, classes, owners, farthest-point ranks."""
        h = hashlib.blake2b(digest_size=20)
        for arr in (self.points, self.classes, self.owner, self.rank):
            a = np.ascontiguousarray(arr)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
        return h.hexdigest()

    @cached_property
    def tree(self) -> cKDTree:
        return cKDTree(self.points)

    @cached_property
    def object_mask(self) -> np.ndarray:
        return self.owner >= 0

    @cached_property
    def object_starts(self) -> np.ndarray:
        """(n_objects + 1,) where each object's keypoints begin: they are stored object by
        object, so ``points[starts[i]:starts[i + 1]]`` are those of object i."""
        counts = np.bincount(self.owner[self.owner >= 0], minlength=len(self.object_ids))
        return np.concatenate([[0], np.cumsum(counts)])

    @cached_property
    def centroids(self) -> np.ndarray:
        """(n_objects, 3) keypoint centroid of each object."""
        out = np.zeros((len(self.object_ids), 3))
        for i in range(len(self.object_ids)):
            out[i] = self.points_of(i).mean(axis=0)
        return out

    @cached_property
    def objects_by_label(self) -> dict[str, np.ndarray]:
        """label -> the indices of its objects, ascending."""
        out: dict[str, list[int]] = {}
        for i, label in enumerate(self.labels):
            out.setdefault(label, []).append(i)
        return {label: np.array(index, dtype=np.int64) for label, index in out.items()}

    def rows_of(self, objects: Sequence[int]) -> np.ndarray:
        """The indices of the keypoints of ``objects``, object after object."""
        starts = self.object_starts
        return np.concatenate([np.arange(starts[i], starts[i + 1]) for i in objects]
                              or [np.zeros(0, dtype=np.int64)])

    def roi_rows(self, roi: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
        """The indices of P_RoI, the keypoints of the objects ``roi``, and per point the
        position of its object within ``roi``."""
        starts = self.object_starts
        counts = [starts[i + 1] - starts[i] for i in roi]
        return self.rows_of(roi), np.repeat(np.arange(len(roi), dtype=np.int64), counts)

    def points_of(self, index: int) -> np.ndarray:
        start, end = self.object_starts[index], self.object_starts[index + 1]
        return self.points[start:end]

    def index_of(self, object_id: str) -> int:
        return self.object_ids.index(object_id)


def build_keypoint_scene(scene: Scene, budget: int = 50) -> tuple[KeypointScene, list[str]]:
    """Keypoints of every object (FPS to ``budget``) plus the room corners; returns warnings too.

    Unknown labels become "other", with one warning per distinct label; a scene
    not measured in metres gets one too (``size_warning``, from the keypoints'
    extents: farthest point sampling picks an object's extremes first).
    """
    warnings = unknown_label_warnings((obj.id, obj.label) for obj in scene.objects)
    pts, classes, owner, labels, rank, sizes = [], [], [], [], [], []
    chosen = farthest_point_samplings([obj.points for obj in scene.objects], budget)
    for i, (obj, picks) in enumerate(zip(scene.objects, chosen)):
        label = normalise_label(obj.label) or OTHER
        kp = obj.points[picks]
        pts.append(kp)
        sizes.append(float(np.ptp(kp, axis=0).max()))
        classes.append(np.full(len(kp), class_index(label), dtype=np.int64))
        owner.append(np.full(len(kp), i, dtype=np.int64))
        rank.append(np.arange(len(kp), dtype=np.int64))
        labels.append(label)
    pts.append(np.asarray(scene.room_corners(), dtype=np.float64).reshape(-1, 3))
    classes.append(np.zeros(len(pts[-1]), dtype=np.int64))  # class 0: corner
    owner.append(np.full(len(pts[-1]), -1, dtype=np.int64))
    rank.append(np.zeros(len(pts[-1]), dtype=np.int64))
    kps = KeypointScene(points=np.concatenate(pts), classes=np.concatenate(classes),
                        owner=np.concatenate(owner), object_ids=tuple(scene.ids),
                        labels=tuple(labels), rank=np.concatenate(rank))
    units = size_warning(sizes, scene.name)
    return kps, warnings + ([units] if units else [])


KEYPOINTS_VERSION = 2   # of the sampling, the labelling rules, the warnings and the stored form: cached keypoints of another are never read


def keypoint_key(scene_digest: str, budget: int) -> str:
    """What a scene's keypoints depend on, as a hex digest: the scene's content
    (``scene.scene_fingerprint``), the budget, the label vocabulary and synonyms (they
    decide classes and labels) and ``KEYPOINTS_VERSION``."""
    h = hashlib.sha256(f"keypoints/{KEYPOINTS_VERSION}:{budget}:{scene_digest}:".encode())
    h.update(json.dumps(labels_json(), sort_keys=True).encode())
    return h.hexdigest()

