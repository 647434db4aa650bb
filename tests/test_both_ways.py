"""Near ties settled by estimating the analogy both ways (core/mapping/both_ways.py)."""
from __future__ import annotations

import numpy as np

from core.estimator import Estimator
from core.mapping.both_ways import joint_rank, round_trip, settled_both_ways, tied_with_first
from core.mapping.coarse_to_fine import estimate_maps
from core.mapping.scenemap import SceneMap
from core.preset import load_preset

from core_fixtures import map_problem

ROI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.5], [1.0, 2.0, 0.2]])
MIRROR = np.diag([1.0, -1.0, 1.0])


def affine_map(A: np.ndarray, b: np.ndarray, matched: int = 2, points: np.ndarray = ROI,
               names: tuple[str, str] = ("a", "b")) -> SceneMap:
    """An affine-only map of ``points`` whose first ``matched`` objects have counterparts."""
    return SceneMap(A=A, b=b, control_points=np.zeros((0, 3)), displacements=np.zeros((0, 3)),
                    matches={n: (f"ref_{n}" if i < matched else None) for i, n in enumerate(names)},
                    roi_points=points, mapped_points=points @ A.T + b)


def inverse_of(m: SceneMap) -> SceneMap:
    A = np.linalg.inv(m.A)
    return affine_map(A, -A @ m.b, points=m.mapped_points, names=("ref_a", "ref_b"))


def turn(degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_near_ties_are_the_preferred_map_and_maps_as_complete_within_the_window():
    maps = [affine_map(np.eye(3), np.zeros(3)), affine_map(turn(90), np.zeros(3)),
            affine_map(turn(180), np.zeros(3), matched=1), affine_map(MIRROR, np.zeros(3)),
            affine_map(turn(45), np.zeros(3))]
    rank = [1.0, 1.08, 1.01, 1.2, 1.09]
    assert tied_with_first(maps, rank, 0.1, 3) == [0, 1, 4]      # one fewer match; beyond the window
    assert tied_with_first(maps, rank, 0.1, 2) == [0, 1]
    assert tied_with_first(maps, rank, 0.0, 3) == [0]
    assert tied_with_first([], [], 0.1, 3) == []


def test_round_trip_is_zero_for_an_exact_inverse_and_measures_the_miss():
    forward = affine_map(turn(30), np.array([2.0, 1.0, 0.0]))
    assert round_trip(forward, inverse_of(forward)) < 1e-9
    mirrored = affine_map(MIRROR, np.zeros(3), points=forward.mapped_points)
    assert round_trip(forward, mirrored) > 0.5


def test_joint_rank_adds_the_best_consistent_inverse_and_is_inf_without_one():
    forward = affine_map(turn(30), np.array([2.0, 1.0, 0.0]))
    exact, shifted = inverse_of(forward), affine_map(np.eye(3), np.array([5.0, 0.0, 0.0]))
    assert joint_rank(forward, 1.0, [shifted, exact], [0.5, 0.9], 0.3) == 1.0 + 0.9
    assert joint_rank(forward, 1.0, [shifted], [0.5], 0.3) == float("inf")


def test_forward_and_inverse_settle_a_near_tie_alike():
    """Each direction alone prefers another analogy; ranked by the sum of both ways' ranks,
    both pick the same one (its inverse)."""
    proper = affine_map(turn(90), np.array([3.0, 0.0, 0.0]))
    mirrored = affine_map(turn(90) @ MIRROR, np.array([3.0, 2.0, 0.0]))
    forward_rank = {id(proper): 1.0, id(mirrored): 0.97}
    inverses = [inverse_of(proper), inverse_of(mirrored)]
    inverse_rank = {id(inverses[0]): 0.95, id(inverses[1]): 1.0}

    def backwards(candidates: list[SceneMap], ranks: dict[int, float]):
        return lambda matched: (candidates, [ranks[id(m)] for m in candidates])

    def ordered(maps: list[SceneMap], ranks: dict[int, float]) -> list[SceneMap]:
        return sorted(maps, key=lambda m: ranks[id(m)])

    forwards = ordered([proper, mirrored], forward_rank)
    assert forwards[0] is mirrored                        # the forward estimate alone
    settled = settled_both_ways(forwards, [forward_rank[id(m)] for m in forwards],
                                backwards(inverses, inverse_rank), 0.1, 3, 0.3)
    assert settled[0] is proper and settled[1] is mirrored
    backs = ordered(inverses, inverse_rank)
    assert backs[0] is inverses[0]
    settled_back = settled_both_ways(backs, [inverse_rank[id(m)] for m in backs],
                                     backwards([proper, mirrored], forward_rank), 0.1, 3, 0.3)
    assert settled_back[0] is inverses[0]
    assert round_trip(settled[0], settled_back[0]) < 1e-9


def test_maps_stay_as_they_are_without_a_near_tie_or_a_consistent_inverse():
    first = affine_map(np.eye(3), np.zeros(3))
    second = affine_map(MIRROR, np.array([0.0, 2.0, 0.0]))
    calls: list[list[str]] = []

    def nowhere(matched: list[str]):
        calls.append(matched)
        return [affine_map(np.eye(3), np.array([9.0, 0.0, 0.0]))], [0.1]

    assert settled_both_ways([first, second], [1.0, 1.5], nowhere, 0.1, 3, 0.3) == [first, second]
    assert calls == []                                   # no near tie: nothing estimated
    assert settled_both_ways([first, second], [1.0, 1.05], nowhere, 0.1, 3, 0.3) == [first, second]
    assert calls == [["ref_a", "ref_b"], ["ref_a", "ref_b"]]


def test_the_swapped_problem_maps_the_matched_reference_objects_back(pair):
    """``MapProblem.swapped`` is the inverse estimate's problem: its best map carries the
    forward map's images of the RoI back onto the RoI."""
    target, reference, _ = pair
    estimator = Estimator(load_preset(None))
    problem = map_problem(estimator, target, reference, ["Desk", "Chair", "Lamp"])
    forward = estimate_maps(problem, estimator.preset, 1, lambda f, phase: None, lambda: None)
    assert len(forward.maps) == 1 and len(forward.ranks) == 1
    best = forward.maps[0]
    matched = [problem.reference.index_of(j) for j in best.matches.values() if j is not None]
    backward = estimate_maps(problem.swapped(matched), estimator.preset, 1, lambda f, phase: None,
                             lambda: None)
    assert backward.maps and round_trip(best, backward.maps[0]) < estimator.preset.distinct_distance
