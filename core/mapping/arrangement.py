"""The group's arrangement: how well one planar similarity carries the matched objects home.

Eq. 5-6 and the context terms score a map by descriptors and surroundings.
Between two maps that those score alike, what tells them apart is often the
arrangement of the group itself: which chair pair of a dining set, which
mirror image of a desk corner the group was copied from. The surroundings of
a group moved into another room say nothing there, and the cost of one
analogy estimated one way and the other differs by several per cent (the
bijectivity metric, paper §4.1: the forward and the inverse estimate must
settle such near ties alike). The arrangement residual reads the same either
way, up to the scale (it is measured in the counterpart's frame): one planar
similarity of the map's handedness is fitted to the matched objects (Umeyama
on their centroids; the scale stays the one found there, so the fit cannot
shrink the group onto itself; a single object keeps scale 1 and starts from
the map's turn), refined on their points by a few nearest-point iterations
(turn and translation), and the residual is the mean over the matched
objects of the symmetric mean nearest-point distance to the counterpart. The
rigid label matcher ranks every hypothesis by a similar fit (a similarity on
the centroids, then the same-label distance; ``evaluate.baselines``); here
it only settles near ties (``selection.preferred_order``). Not in the paper.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial import cKDTree

from ..geometry.rigid import Similarity, fit_similarity, orthogonal_part
from .registration import Counterpart

ITERATIONS = 5          # nearest-point refinements of the similarity


def _centroids(parts: Sequence[np.ndarray]) -> np.ndarray:
    return np.stack([p.mean(axis=0) for p in parts])


def fitted_similarity(parts: Sequence[np.ndarray], counterparts: Sequence[Counterpart],
                      linear: np.ndarray, iterations: int = ITERATIONS) -> Similarity:
    """The planar similarity, of the handedness of ``linear`` (a map's 3 x 3 linear part),
    that carries the objects ``parts`` ((n, 3) points each) onto their ``counterparts`` (in
    correspondence); with one object its turn starts as the map's own."""
    mirror = bool(np.linalg.det(linear[:2, :2]) < 0)
    sim = fit_similarity(_centroids(parts), _centroids([q.points for q in counterparts]), mirror,
                         fallback=orthogonal_part(linear[:2, :2]))
    scale = (sim.s, sim.s)
    src = np.concatenate(parts)
    for _ in range(iterations):
        dst = np.concatenate([q.points[q.tree.query(sim(p))[1]] for p, q in zip(parts, counterparts)])
        sim = fit_similarity(src, dst, mirror, scale_range=scale, fallback=sim.Q)
    return sim


def arrangement_residual(parts: Sequence[np.ndarray], counterparts: Sequence[Counterpart],
                         linear: np.ndarray) -> float:
    """Mean over the objects of the symmetric mean nearest-point distance (metres) between
    each object carried by ``fitted_similarity`` and its counterpart; inf without objects."""
    if not parts:
        return float("inf")
    sim = fitted_similarity(parts, counterparts, linear)
    out = []
    for p, q in zip(parts, counterparts):
        moved = sim(p)
        there, _ = q.tree.query(moved)
        back, _ = cKDTree(moved).query(q.points)
        out.append(0.5 * (there.mean() + back.mean()))
    return float(np.mean(out))
