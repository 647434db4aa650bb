"""The hand-crafted context descriptor field: the default preset's field (paper §4's "3D point feature field" baseline, made a field of its own).

The paper's baseline interpolates pre-trained Vector Neuron point features and
runs them through the map estimation. We have no pre-trained point network, so
the descriptor is hand-crafted from the same ingredients the learned field of
Eq. 1 sees: the scene keypoints within r of the query, their distances and
their classes. For each class c the distances |q - p| / r of the neighbours of
class c are soft-binned (linear interpolation between bin centres) into a
histogram; the histograms are concatenated, square-rooted (a Hellinger
embedding, so one crowded class does not drown the others), extended by a
small constant component (so an empty neighbourhood still has a unit
descriptor) and L2-normalised. Like the learned field it depends only on
distances and labels, so it is invariant to rigid motions and mirrors of the
whole scene. With ``semantic`` off every neighbour counts as one class: the
distance-only ablation (supplement B.2).

Through our map estimation it scored as well as the trained network on the
validation rooms, slightly better on average (``presets/MODEL_CARD.md``), so
the default preset uses it and the network is the preset ``trained``. It
implements the field protocol the estimator accepts:
``describe(kp, queries) -> (Q, D)`` unit rows, in numpy alone.
"""
from __future__ import annotations

import hashlib
from dataclasses import astuple, dataclass

import numpy as np

from ..scene.keypoints import KeypointScene
from ..scene.labels import NUM_CLASSES


@dataclass(frozen=True)
class HandcraftedField:
    """Label-wise soft distance histograms within ``radius`` of the query."""

    radius: float = 0.75
    bins: int = 8
    max_neighbours: int = 64     # the nearest ones: a deterministic cap, as in the learned field
    num_classes: int = NUM_CLASSES
    empty_weight: float = 0.1
    semantic: bool = True         # off: every neighbour is counted as one class

    @property
    def dim(self) -> int:
        return self.num_classes * self.bins + 1

    @property
    def fingerprint(self) -> str:
        return hashlib.sha256(repr((type(self).__name__, astuple(self))).encode()).hexdigest()

    def describe(self, kp: KeypointScene, queries: np.ndarray) -> np.ndarray:
        q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        hist = np.zeros((len(q), self.num_classes * self.bins))
        k = min(self.max_neighbours, len(kp.points))
        if k and len(q):
            dist, idx = kp.tree.query(q, k=k, distance_upper_bound=self.radius)
            dist, idx = dist.reshape(len(q), k), idx.reshape(len(q), k)
            valid = np.isfinite(dist)
            rows = np.broadcast_to(np.arange(len(q))[:, None], dist.shape)[valid]
            cls = kp.classes[idx[valid]] if self.semantic else np.zeros(int(valid.sum()), dtype=np.int64)
            position = dist[valid] / self.radius * (self.bins - 1)
            low = np.floor(position).astype(np.int64)
            frac = position - low
            high = np.minimum(low + 1, self.bins - 1)
            np.add.at(hist, (rows, cls * self.bins + low), 1.0 - frac)
            np.add.at(hist, (rows, cls * self.bins + high), frac)
        out = np.concatenate([np.sqrt(hist), np.full((len(q), 1), self.empty_weight)], axis=1)
        return (out / np.linalg.norm(out, axis=1, keepdims=True)).astype(np.float32)
