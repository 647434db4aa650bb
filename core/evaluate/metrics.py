"""Scene-map metrics of paper §4.1 ("Metrics") and supplement C.4.

Every metric is a small pure function of point arrays; the harness
(``core.evaluate``) composes them per pair.

* **PCP@alpha** (percentage of correct points): the fraction of RoI points p
  whose image F(p) lies within alpha of its pseudo ground truth p_gt.
* **Symmetry-lenient PCP**: the same, but each RoI object may be scored against
  any symmetry of its canonical box (a table turned by 180 degrees is not a
  wrong answer for a symmetric table). Reported beside PCP, never instead.
* **Bijectivity PCP**: the fraction of RoI points with |F^-1(F(p)) - p| <= alpha,
  where F^-1 is estimated by re-running the method with the scenes swapped.
* **Chamfer accuracy@alpha**: per pair, 1 when the mean over RoI objects of the
  Chamfer distance between the mapped object F(P_i) and the reference object it
  lands on is <= alpha; for a pair without a common group, 1 exactly when the
  method outputs no map.

Chamfer distance. The supplement (Eq. C.1) writes CD(X, Y) as a *sum* over
both point sets of nearest-neighbour distances. A sum grows with the number of
points and cannot be compared with a threshold in metres, so we divide it by
its number of terms:
``CD(X, Y) = (sum_x min_y |x - y| + sum_y min_x |y - x|) / (|X| + |Y|)``,
the mean unsquared nearest-neighbour distance over the points of both sets, in
metres and independent of the sampling density. (Summing the two one-sided
means instead doubles the value: with every kept object replaced by another
shape of its label, even an exact box-to-box map then sits at 0.1-0.17 m, on
the 0.15 threshold, and the metric measures shape dissimilarity rather than
the map.)

Semantic check. The reference object P_i^match is the reference object whose
centroid is nearest the centroid of F(P_i) (supplement C.4). Unlike the public
reference code, whose "semantic" variant compared a colour column and so
equalled the plain metric, the match counts only when its label equals the RoI
object's label; otherwise that object's Chamfer distance is infinite and the
pair fails at every threshold.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree


def _points(a: np.ndarray) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).reshape(-1, 3)


def correct_fraction(predicted: np.ndarray, expected: np.ndarray, alpha: float) -> float:
    """Fraction of rows with |predicted - expected| <= alpha (PCP and Bi-PCP share this)."""
    p, e = _points(predicted), _points(expected)
    if p.shape != e.shape:
        raise ValueError(f"point arrays differ in shape: {p.shape} vs {e.shape}")
    if len(p) == 0:
        raise ValueError("no points to score")
    return float(np.mean(np.linalg.norm(p - e, axis=1) <= alpha))


def pcp(mapped: np.ndarray, ground_truth: np.ndarray, alpha: float) -> float:
    """PCP@alpha = 1/|P| sum_p 1[|F(p) - p_gt| <= alpha] (paper §4.1)."""
    return correct_fraction(mapped, ground_truth, alpha)


def symmetric_pcp(mapped: np.ndarray, ground_truth_alternatives: np.ndarray,
                  owner: np.ndarray, alpha: float) -> float:
    """Symmetry-lenient PCP: each object scored against its best box-symmetric ground truth.

    ``ground_truth_alternatives`` is (G, N, 3): alternative pseudo ground truths,
    one per symmetry of the objects' canonical boxes (the identity first), or,
    for the lenient bijectivity PCP, per identical instance and symmetry;
    ``owner`` (N,) says which object each point belongs to. The choice of
    symmetry is made per object, so the points of one object stay consistent.
    """
    m = _points(mapped)
    alts = np.asarray(ground_truth_alternatives, dtype=np.float64)
    own = np.asarray(owner)
    if alts.ndim != 3 or alts.shape[1:] != m.shape or own.shape != (len(m),):
        raise ValueError("ground truth alternatives must be (G, N, 3) with an owner per point")
    correct = np.linalg.norm(alts - m[None], axis=2) <= alpha          # (G, N)
    total = 0
    for obj in np.unique(own):
        sel = own == obj
        total += int(correct[:, sel].sum(axis=1).max())
    return total / len(m)


def bijectivity_pcp(round_trip: np.ndarray, points: np.ndarray, alpha: float) -> float:
    """Bi-PCP@alpha = 1/|P| sum_p 1[|F^-1(F(p)) - p| <= alpha] (paper §4.1)."""
    return correct_fraction(round_trip, points, alpha)


def chamfer_distance(x: np.ndarray, y: np.ndarray) -> float:
    """Two-sided Chamfer distance divided by its number of terms, in metres (module docstring)."""
    a, b = _points(x), _points(y)
    if len(a) == 0 or len(b) == 0:
        raise ValueError("Chamfer distance of an empty point set")
    ab = cKDTree(b).query(a)[0].sum()
    ba = cKDTree(a).query(b)[0].sum()
    return float((ab + ba) / (len(a) + len(b)))


@dataclass(frozen=True)
class ReferenceObject:
    """What the Chamfer metric needs of a reference object: label, points, centroid."""

    label: str | None
    points: np.ndarray

    @property
    def centroid(self) -> np.ndarray:
        return _points(self.points).mean(axis=0)


def landing_object(mapped_object: np.ndarray, reference: Sequence[ReferenceObject]) -> int:
    """Index of the reference object whose centroid is nearest the mapped object's centroid."""
    if not reference:
        raise ValueError("the reference scene has no objects")
    centroids = np.stack([r.centroid for r in reference])
    c = _points(mapped_object).mean(axis=0)
    return int(np.argmin(np.linalg.norm(centroids - c, axis=1)))


def semantic_chamfer(mapped_objects: Sequence[np.ndarray], labels: Sequence[str | None],
                     reference: Sequence[ReferenceObject]) -> float:
    """Mean over RoI objects of CD(F(P_i), P_i^match), infinite on a label mismatch.

    ``mapped_objects[i]`` are the mapped points F(P_i) of RoI object i and
    ``labels[i]`` its (normalised) label. An unknown label (None) never matches.
    """
    if len(mapped_objects) != len(labels) or not mapped_objects:
        raise ValueError("one label per mapped object, at least one object")
    total = 0.0
    for pts, label in zip(mapped_objects, labels):
        match = reference[landing_object(pts, reference)]
        if label is None or match.label != label:
            return float("inf")
        total += chamfer_distance(pts, match.points)
    return total / len(mapped_objects)


def chamfer_accuracy(mean_chamfer: float | None, mappable: bool, mapped: bool,
                     alpha: float) -> float:
    """Chamfer accuracy of one pair (supplement C.4).

    For a pair with a common group: 1 when the method output a map whose mean
    semantic Chamfer distance is <= alpha. For a pair without one: 1 exactly
    when no map was output. ``mean_chamfer`` is None when there is no map.
    """
    if not mappable:
        return 0.0 if mapped else 1.0
    if not mapped or mean_chamfer is None:
        return 0.0
    return 1.0 if mean_chamfer <= alpha else 0.0
