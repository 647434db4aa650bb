"""The group's arrangement residual (mapping/arrangement.py) and the near ties it settles
(selection.preferred_order)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from core_fixtures import desk_pair, map_problem

import core.mapping.coarse_to_fine as ctf
from core.data.synthetic import RigidMotion, desk_group
from core.estimator import Estimator
from core.mapping.arrangement import arrangement_residual, fitted_similarity
from core.mapping.coarse_to_fine import arrangement_residuals
from core.mapping.registration import Counterpart
from core.mapping.selection import ArrangementTies, preferred_order
from core.preset import load_preset

MIRROR = np.diag([-1.0, 1.0, 1.0])


def residual(parts: list[np.ndarray], counterparts: list[np.ndarray], linear: np.ndarray) -> float:
    return arrangement_residual(parts, [Counterpart(q) for q in counterparts], linear)


@pytest.fixture(scope="module")
def group() -> list[np.ndarray]:
    """Desk, chair in front, lamp on one corner: an arrangement with one mirror image."""
    return [o.points for o in desk_group((0.0, 0.0), 0.0, np.random.default_rng(4))]


def test_a_moved_copy_fits_and_its_mirror_image_does_not(group):
    motion = RigidMotion(0.8, np.array([3.0, -1.0, 0.0]), False)
    copy = [motion.apply(p) for p in group]
    assert residual(group, copy, motion.matrix) < 1e-6
    # the same objects reached with the other handedness: the lamp lands on the wrong side
    assert residual(group, copy, motion.matrix @ MIRROR) > 0.05
    mirrored = RigidMotion(0.8, np.array([3.0, -1.0, 0.0]), True)
    assert residual(group, [mirrored.apply(p) for p in group], mirrored.matrix) < 1e-6


def test_the_scale_comes_from_the_centroids_and_a_moved_member_shows(group):
    """A copy 1.2 times larger fits (a similarity, its scale the centroids'); a member
    moved by 0.3 m costs centimetres."""
    centre = np.concatenate(group).mean(axis=0)
    larger = [centre + 1.2 * (p - centre) for p in group]
    assert residual(group, larger, np.eye(3)) < 1e-6
    assert fitted_similarity(group, [Counterpart(q) for q in larger], np.eye(3)).s == pytest.approx(1.2)
    moved = [group[0], group[1] + np.array([0.3, 0.0, 0.0]), group[2]]
    assert residual(group, moved, np.eye(3)) > 0.03
    assert residual([], [], np.eye(3)) == np.inf


def test_one_object_keeps_the_maps_turn(group):
    """A single matched object has no centroid pair to turn it: the fit starts from the
    map's own turn (and refines it on the points)."""
    motion = RigidMotion(2.0, np.array([1.0, 2.0, 0.0]), False)
    assert residual(group[:1], [motion.apply(group[0])], motion.matrix) < 1e-6


def test_residuals_of_estimated_maps_follow_their_matches():
    """On the desk pair (the reference a mirrored, moved copy of the target) the best map's
    matches fit exactly; the same map read with desk and chair swapped fits 0.3 m off, and
    without matches not at all."""
    target, reference, _ = desk_pair(0, 1.1, True)
    estimator = Estimator(load_preset(None))
    best = estimator.estimate(target, reference, ["Desk", "Chair", "Lamp"], top_k=1).maps[0]
    problem = map_problem(estimator, target, reference, ["Desk", "Chair", "Lamp"])
    truth = [problem.reference.index_of("ref_" + i) for i in ("Desk", "Chair", "Lamp")]
    swapped = [truth[1], truth[0], truth[2]]
    fit = arrangement_residuals(problem, [best, best, best], [truth, swapped, [None] * 3])
    assert fit[0] < 1e-6 and fit[1] > 0.1 and fit[2] == np.inf


def _order(cost, residual, count=(2, 2, 2), window=0.1, margin=0.005, ties=True):
    n = len(cost)
    images = np.stack([np.zeros((4, 3)) + 10.0 * c for c in range(n)])   # no two interchangeable
    arrangement = ArrangementTies(np.asarray(residual, float), window, margin) if ties else None
    return preferred_order(np.asarray(count), np.asarray(cost, float), np.stack([np.eye(3)] * n),
                           images, np.zeros(4, dtype=int), 0.03, arrangement).tolist()


def test_near_ties_go_to_the_arrangement():
    """Within the window (relative to the cost) the better fit comes first; beyond it,
    below the margin, with fewer matches or without the rule the rank decides; a map
    without matches (inf) never takes the place of one with them."""
    assert _order([10.0, 10.5, 13.0], [0.10, 0.08, 0.01]) == [1, 0, 2]
    assert _order([10.0, 11.5, 13.0], [0.10, 0.08, 0.01]) == [0, 1, 2]      # beyond the window
    assert _order([10.0, 10.5, 13.0], [0.10, 0.097, 0.01]) == [0, 1, 2]     # within the margin
    assert _order([10.0, 10.5, 13.0], [0.10, 0.08, 0.01], count=(2, 1, 1)) == [0, 1, 2]
    assert _order([10.0, 10.5, 13.0], [0.10, 0.08, 0.01], ties=False) == [0, 1, 2]
    assert _order([10.0, 10.5], [0.10, np.inf], count=(2, 2)) == [0, 1]
    assert _order([10.0, 10.5], [np.inf, np.inf], count=(2, 2)) == [0, 1]


def test_plain_top_k_settles_ties_by_the_arrangement_and_every_place_does_not(monkeypatch):
    """The wiring of estimate_maps: the residuals are computed for plain top-K with the
    rule on, and for neither every place nor a preset that switches it off."""
    target, reference, _ = desk_pair(0, 1.1, True)
    calls = []

    def counted(*args):
        calls.append(1)
        return arrangement_residuals(*args)

    monkeypatch.setattr(ctf, "arrangement_residuals", counted)
    roi = ["Desk", "Chair", "Lamp"]
    preset = load_preset(None)
    Estimator(preset).estimate(target, reference, roi, top_k=2)
    assert len(calls) == 1
    Estimator(preset).estimate(target, reference, roi, top_k=2, places=True)
    Estimator(dataclasses.replace(preset, arrangement_window=0.0)).estimate(target, reference, roi)
    assert len(calls) == 1
