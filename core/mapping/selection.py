"""The order in which candidate maps are preferred (supplement A.2's selection, made explicit).

Three rules beyond the paper's "lowest cost":

* **Full matches first.** A map that puts every RoI object on a reference
  object of its label comes before any map that leaves members out, whatever
  their costs, mirrors included: a partial map's cost is averaged over fewer
  objects and so is not comparable. Partial maps stay, after the full ones,
  for when no full one exists (a member missing from the reference).
* **Consistent choices for symmetric groups.** A symmetric group (a table
  between two chairs, a bed between nightstands) has several maps that send
  it onto the same place, differing only by a symmetry of the group: their
  images of the RoI coincide as labelled point sets (``interchangeable``), and
  their costs differ by noise. The forward and the inverse estimate of a
  pair (the bijectivity metric, §4.1) must pick the same one of them, and
  their costs are not comparable at that level: the same analogy costs a few
  per cent more or less estimated one way than the other (``tie_tolerance``).
  So among interchangeable maps within ``tie_tolerance`` (relative) of the
  best one with as many matches, a proper map comes before a mirrored one and
  then the smaller turn before the larger: handedness and the size of the
  turn are the same for a map and its inverse. Maps whose images differ are
  not a symmetry of each other, and the cost decides between them however
  close it is: a group that only looks symmetric (two chairs of different
  shapes beside a table) has one right mirror image, proper or not.
* **Near ties go to the arrangement.** Maps with as many matches whose ranks
  lie within ``arrangement_window`` (relative) of the preferred one are
  scored alike by the descriptors and the surroundings, within what the same
  analogy costs estimated one way or the other. Among them the one whose
  matched objects one planar similarity fits best (``arrangement``) comes
  first when it fits better by more than ``arrangement_margin`` metres: the
  pair of chairs of a dining set that the group was copied from, the mirror
  image of a desk corner that puts the shelf on the right side. The fit reads
  the same for a map and its inverse, so the forward and the inverse
  estimate settle such ties alike (validation group-level pairs, two draws
  of 40: Bi-PCP@0.25 0.838 -> 0.870 and 0.823 -> 0.856; hard pairs, three
  draws of 100: 0.804 -> 0.804, 0.820 -> 0.824, 0.828 -> 0.837). Plain
  top-K only: the search for every place (``places.py``) orders its places
  full matches first and then by rank alone, where this rule did worse on
  validation.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .scenemap import SceneMap


def matched_count(scene_map: SceneMap) -> int:
    """How many RoI objects the map puts on a reference object of their label."""
    return sum(m is not None for m in scene_map.matches.values())


def turn_angle(A: np.ndarray) -> float:
    """|yaw| in [0, pi] of the planar part of A (its first column's direction)."""
    return float(abs(np.arctan2(A[1, 0], A[0, 0])))


def orientation_key(A: np.ndarray) -> tuple[bool, float]:
    """Proper before mirrored, then the smaller turn (invariant under inversion)."""
    return bool(np.linalg.det(A) < 0), round(turn_angle(A), 6)


def _nearest_distance(points: np.ndarray, others: np.ndarray, k: int = 1) -> np.ndarray:
    """Per point, the distance to its k-th nearest point of ``others``."""
    d, _ = cKDTree(others).query(points, k=k)
    return d if k == 1 else d[:, k - 1]


def interchangeable(a: np.ndarray, b: np.ndarray, classes: np.ndarray) -> bool:
    """Do two images (N, 3) of the RoI points coincide as labelled point sets?

    They do when, for every class, the mean distance from a point of either
    image to the nearest point of its class in the other is within the
    keypoint spacing (the mean distance from a point of ``a`` to its nearest
    neighbour of its class): one surface sampled twice, the points permuted by
    a symmetry of the group. Two farthest-point samplings of one surface lie
    about half the spacing apart; a group moved by more than its spacing, or a
    member placed or shaped differently, lies farther.
    """
    for c in np.unique(classes):
        pa, pb = a[classes == c], b[classes == c]
        if len(pa) < 2:
            continue
        spacing = _nearest_distance(pa, pa, k=2).mean()
        across = np.concatenate([_nearest_distance(pa, pb), _nearest_distance(pb, pa)]).mean()
        if across > spacing:
            return False
    return True


def distinct(image_a: np.ndarray, image_b: np.ndarray, A_a: np.ndarray, A_b: np.ndarray,
             distance: float) -> bool:
    """Are two maps different analogies? Their images (N, 3) of the RoI points lie at least
    ``distance`` apart on average, or one map is mirrored and the other not (linear parts
    ``A_a``, ``A_b``): the two mirror images of a small group lie closer than that, and which
    one it is decides where every object's points land."""
    if (np.linalg.det(A_a) < 0) != (np.linalg.det(A_b) < 0):
        return True
    return bool(np.mean(np.linalg.norm(image_a - image_b, axis=1)) >= distance)


@dataclass(frozen=True)
class ArrangementTies:
    """Near ties settled by the arrangement residual (``mapping.arrangement``)."""

    residual: np.ndarray        # (C,) metres, inf for a candidate without matches (never nan)
    window: float               # relative rank gap within which candidates are near ties
    margin: float               # metres by which a better fit must beat the preferred one


def full_matches_first(count: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Indices of C candidates, most matches (``count`` (C,)) first, then the lowest
    ``rank`` (C,), then the lower index: the first rule and the order it falls back on."""
    return np.lexsort((np.asarray(rank, dtype=float), -np.asarray(count)))


def preferred_order(count: np.ndarray, cost: np.ndarray, A: np.ndarray, images: np.ndarray,
                    classes: np.ndarray, tie_tolerance: float,
                    arrangement: ArrangementTies | None = None) -> np.ndarray:
    """Indices of C candidates, most preferred first.

    ``count`` (C,) matched objects, ``cost`` (C,) what they are ranked by,
    ``A`` (C, 3, 3) their linear parts, ``images`` (C, N, 3) their affine
    images of the RoI points, ``classes`` (N,) the points' classes.
    Repeatedly: among the remaining candidates with the most matches, those
    within ``tie_tolerance`` (relative) of the lowest cost whose image is
    ``interchangeable`` with its image are tied, and the tie goes by
    ``orientation_key``; then, with ``arrangement``, a remaining candidate with
    as many matches within its window of that pick whose residual is lower by
    more than its margin takes the place (the lowest residual).
    """
    remaining = list(full_matches_first(count, cost))
    out: list[int] = []
    while remaining:
        head = remaining[0]
        limit = cost[head] + tie_tolerance * abs(cost[head])
        tied = [c for c in remaining if c == head or (
            count[c] == count[head] and cost[c] <= limit
            and interchangeable(images[head], images[c], classes))]
        pick = min(tied, key=lambda c: (orientation_key(A[c]), cost[c]))
        if arrangement is not None:
            pick = settled_by_arrangement(pick, remaining, count, cost, arrangement)
        out.append(int(pick))
        remaining.remove(pick)
    return np.array(out, dtype=int)


def near_ties(pick: int, candidates: Sequence[int], count: Sequence[int], cost: Sequence[float],
              window: float) -> list[int]:
    """``pick`` and, in their order, the ``candidates`` with as many matches (``count``) whose
    ``cost`` lies within ``window`` (relative) of the pick's."""
    reach = cost[pick] + window * abs(cost[pick])
    return [pick] + [c for c in candidates
                     if c != pick and count[c] == count[pick] and cost[c] <= reach]


def settled_by_arrangement(pick: int, candidates: list[int], count: np.ndarray, cost: np.ndarray,
                           ties: ArrangementTies) -> int:
    """``pick``, or among its ``near_ties`` in ``candidates`` within the window the one of
    lowest residual, when that beats the pick's by more than the margin."""
    near = near_ties(pick, candidates, count, cost, ties.window)
    best = min(near, key=lambda c: (ties.residual[c], cost[c]))
    return best if ties.residual[best] < ties.residual[pick] - ties.margin else pick

