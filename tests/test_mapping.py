"""Map estimation: known-map recovery with any weights, unmappable cases, TPS, top-K, cancel."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from core_fixtures import desk_pair, map_problem, office_pair

from core.bench.fixture import fixture as bench_fixture
from core.data.synthetic import RigidMotion, box_object, moved_copy, random_room
from core.estimator import Cancelled, Estimator
from core.field.descriptor import DescriptorField, FieldConfig
from core.field.keypoint_features import KeypointFeatures
from core.geometry.rigid import rotation_z
from core.mapping.coarse_to_fine import (
    _best_per_place,
    ranked_costs,
    ContextTerm,
    SURFACE_SLACK,
    best_distinct,
    BestIterate,
    Candidates,
    EstimatedMaps,
    InterpolatedField,
    MapCost,
    PhaseTimes,
    SurfaceTerm,
    affine_matrix,
    affine_pool,
    coarse_costs,
    could_host,
    distinct_valid,
    estimate_maps,
    refine_affine,
    relative_penalty,
    screened,
)
from core.mapping.scenemap import SceneMap
from core.mapping.selection import distinct, interchangeable, preferred_order
from core.mapping.walls import WallTerm, capped_wall_distance, wall_distance
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene
from core.scene.labels import NUM_CLASSES
from core.scene.sampling import farthest_point_sampling
from core.scene.scene import Scene, SceneObject

ROI = ["Desk", "Chair", "Lamp"]


def pcp(scene_map: SceneMap, truth: np.ndarray, alpha: float) -> float:
    return float(np.mean(np.linalg.norm(scene_map.mapped_points - truth, axis=1) < alpha))


@pytest.fixture(scope="module")
def estimator():
    return Estimator(load_preset("untrained"))


@pytest.mark.parametrize("seed,yaw,mirror", [(0, 1.1, True), (1, -2.4, False), (2, 0.4, True)])
def test_moved_mirrored_copy_is_mapped(estimator, seed, yaw, mirror):
    target, reference, motion = desk_pair(seed, yaw, mirror)
    est = estimator.estimate(target, reference, ROI, top_k=3)
    assert est.status == "mapped"
    best = est.maps[0]
    assert pcp(best, motion.apply(best.roi_points), 0.1) >= 0.95
    assert best.matches == {k: "ref_" + k for k in ROI}
    assert np.linalg.det(best.A) < 0 if mirror else np.linalg.det(best.A) > 0
    assert [m.cost for m in est.maps] == sorted(m.cost for m in est.maps)


def test_any_weights_work_for_exact_copies(pair):
    """The recovery rests on the field's invariance, not on what it learned."""
    from core.train.field_torch import seeded_field
    target, reference, motion = pair
    w = seeded_field(FieldConfig(num_classes=NUM_CLASSES, layers=2, heads=4, ff=64,
                                 out_dim=64), seed=11)
    est = Estimator(load_preset("untrained"), field=DescriptorField(w)).estimate(
        target, reference, ROI)
    assert est.status == "mapped"
    assert pcp(est.maps[0], motion.apply(est.maps[0].roi_points), 0.1) >= 0.95


def test_reference_without_roi_labels_is_unmappable(estimator, pair):
    target, reference, _ = pair
    stripped = Scene(tuple(o for o in reference.objects
                           if o.label not in {"desk", "chair", "lamp"}), None, "ref")
    est = estimator.estimate(target, stripped, ROI, top_k=3)
    assert est.status == "unmappable" and est.maps == []
    assert any("no object with a label" in w for w in est.warnings)


def test_strict_validity_threshold_makes_unmappable(pair):
    target, reference, _ = pair
    preset = dataclasses.replace(load_preset("untrained"), rho_valid=1e-6)
    assert Estimator(preset).estimate(target, reference, ROI).status == "unmappable"


def test_deterministic_and_reference_features_reused(estimator, pair):
    target, reference, _ = pair
    a = estimator.estimate(target, reference, ROI, top_k=2, seed=4)
    b = estimator.estimate(target, reference, ROI, top_k=2, seed=4)
    assert len(a.maps) == len(b.maps)
    for m, n in zip(a.maps, b.maps):
        assert np.array_equal(m.mapped_points, n.mapped_points) and m.cost == n.cost
    assert b.timing_s["features"] < a.timing_s["features"] + 1.0


def test_top_k_maps_are_distinct(estimator, pair):
    target, reference, _ = pair
    est = estimator.estimate(target, reference, ROI, top_k=4)
    for i, m in enumerate(est.maps):
        for n in est.maps[:i]:
            assert np.mean(np.linalg.norm(m.mapped_points - n.mapped_points, axis=1)) >= 0.3


def test_both_mirror_images_of_a_small_region_reach_the_local_stage():
    """Mirrored, a small region lies within distinct_distance of itself; it is another
    analogy all the same, in plain top-K and in every place, where a same-handed near-copy
    is not."""
    preset = dataclasses.replace(load_preset(None), rho_valid=1.0, distinct_distance=0.3)
    roi = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]])
    b = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.1, 0.0, 0.0]])
    cands = Candidates(np.zeros(3), np.ones((3, 3)), np.array([False, True, False]), b,
                       np.array([0.5, 0.55, 0.52]), np.zeros(3))
    count = np.full(3, 3)
    assert best_distinct(cands, count, roi, np.zeros(3, int), preset).tolist() == [0, 1]
    assert _best_per_place(cands, np.zeros(3, int), count, preset).tolist() == [0, 1]


def test_every_distinct_refined_candidate_reaches_the_local_stage():
    """The local stage reorders candidates, so none is cut by K: the best map must not
    depend on how many maps were asked for. Near-copies of a better candidate and
    candidates ranked above rho_valid stay out."""
    preset = dataclasses.replace(load_preset(None), rho_valid=1.0, distinct_distance=0.3)
    roi = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    shifts = np.array([[0, 0], [3, 0], [3.1, 0], [0, 3], [6, 0], [0, 6], [9, 0]], dtype=float)
    rank = np.array([0.5, 0.2, 0.25, 0.7, 0.4, 1.5, 0.9])
    n = len(rank)
    cands = Candidates(np.zeros(n), np.ones((n, 3)), np.zeros(n, bool),
                       np.column_stack([shifts, np.zeros(n)]), rank, np.zeros(n))
    keep = best_distinct(cands, np.full(n, 3), roi, np.zeros(3, int), preset)
    # 2 is 0.1 m from 1 (a near-copy); 5 is above rho_valid; the rest in rank order
    assert keep.tolist() == [1, 4, 0, 3, 6]


@pytest.mark.parametrize("places", [False, True])
def test_maps_do_not_depend_on_the_order_objects_are_listed_in(places):
    """A Blender collection or a scene file lists objects in any order: reversed lists
    give the same maps, also among four equally good copies of the group."""
    target, reference, _ = office_pair()
    estimator = Estimator(load_preset(None))

    def reversed_scene(scene: Scene) -> Scene:
        return Scene(scene.objects[::-1], scene.corners, scene.name)

    ours = estimator.estimate(target, reference, ROI, top_k=4, places=places)
    theirs = estimator.estimate(reversed_scene(target), reversed_scene(reference), ROI,
                                top_k=4, places=places)
    assert [m.matches for m in theirs.maps] == [m.matches for m in ours.maps]
    # the listing changes the order of float sums: the three copies agree within 1e-6 m,
    # a squashed alternative (cost 0.70 against 0.16, a flat optimum) within 0.2 mm
    for a, b in zip(theirs.maps, ours.maps):
        assert np.allclose(a.mapped_points, b.mapped_points, atol=1e-3)


def test_cancel_stops_estimation(estimator, pair):
    target, reference, _ = pair
    calls = []

    def cancel() -> bool:
        calls.append(1)
        return len(calls) > 2

    with pytest.raises(Cancelled):
        estimator.estimate(target, reference, ROI, cancel=cancel)


def test_progress_reported_in_order(estimator, pair):
    target, reference, _ = pair
    seen = []
    estimator.estimate(target, reference, ROI, progress=lambda f, phase: seen.append(f))
    assert seen[0] == 0.0 and seen[-1] == 1.0 and seen == sorted(seen)


def test_outlier_object_is_rejected(estimator, pair):
    """An RoI object whose label the reference lacks near the group maps to None."""
    target, reference, motion = pair
    sofa = SceneObject("Pouf", "ottoman", target.get("Desk").points + np.array([0.0, 1.2, 0.0]))
    target2 = Scene(target.objects + (sofa,), None, "t")
    est = estimator.estimate(target2, reference, ROI + ["Pouf"])
    assert est.status == "mapped"
    assert est.maps[0].matches["Pouf"] is None
    assert est.maps[0].matches["Desk"] == "ref_Desk"


def test_missing_member_still_maps_but_one_shared_object_does_not(pair):
    """Two of three members present: mapped, the missing one unmatched. One of three: unmappable."""
    target, reference, _ = pair
    estimator = Estimator(load_preset())

    def without(*ids: str) -> Scene:
        return Scene(tuple(o for o in reference.objects if o.id not in ids), None, "r")

    est = estimator.estimate(target, without("ref_Lamp"), ROI)
    assert est.status == "mapped"
    assert est.maps[0].matches == {"Desk": "ref_Desk", "Chair": "ref_Chair", "Lamp": None}
    desks = [o for o in reference.objects if o.label == "desk"]
    chairs_and_lamps = [o.id for o in reference.objects if o.label in ("chair", "lamp")]
    assert desks and estimator.estimate(target, without(*chairs_and_lamps), ROI).status == "unmappable"


def test_tps_reproduces_known_smooth_deformation():
    rng = np.random.default_rng(0)
    ctrl = rng.uniform(-1, 1, (200, 3))

    def bend(p: np.ndarray) -> np.ndarray:
        return np.stack([0.1 * np.sin(p[:, 1]), 0.05 * p[:, 0] ** 2, 0.02 * p[:, 0] * p[:, 1]], axis=1)

    m = SceneMap(A=np.eye(3), b=np.zeros(3), control_points=ctrl, displacements=bend(ctrl),
                 smoothing=1e-6)
    probe = rng.uniform(-0.8, 0.8, (300, 3))
    err = np.linalg.norm(m.apply(probe) - (probe + bend(probe)), axis=1)
    assert err.max() < 0.01
    smooth = dataclasses.replace(m, smoothing=0.5)
    err_s = np.linalg.norm(smooth.apply(probe) - (probe + bend(probe)), axis=1)
    assert err_s.mean() < 0.03          # lambda = 0.5 smooths but stays close
    jac = m.jacobian(probe[:5])
    assert jac.shape == (5, 3, 3)
    np.testing.assert_allclose(jac[:, 1, 0], 0.1 * probe[:5, 0], atol=0.02)  # d(bend_y)/dx


def test_object_rigid_stage_follows_a_member_moved_relative_to_the_group(pair):
    """Chair pulled 0.3 m and turned 25 degrees in the reference: per-object motions track it."""
    target, reference, motion = pair
    c, s = np.cos(np.radians(25.0)), np.sin(np.radians(25.0))
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def bend(points: np.ndarray) -> np.ndarray:
        centre = motion.apply(target.get("Chair").points).mean(axis=0)
        return (points - centre) @ turn.T + centre + np.array([0.3, 0.0, 0.0])

    bent = Scene(tuple(SceneObject(o.id, o.label, bend(o.points)) if o.id == "ref_Chair" else o
                       for o in reference.objects), None, "bent")
    chair = target.get("Chair").points
    truth = bend(motion.apply(chair))
    base = dataclasses.replace(load_preset("untrained"), rho_valid=np.inf, local_steps=0,
                               object_steps=0, register_objects=False)

    def chair_error(preset) -> float:
        best = Estimator(preset).estimate(target, bent, ROI).maps[0]
        return float(np.mean(np.linalg.norm(best.apply(chair) - truth, axis=1)))

    affine_only = chair_error(base)
    rigid = chair_error(dataclasses.replace(base, object_steps=40))
    registered = chair_error(dataclasses.replace(base, register_objects=True))
    assert rigid < 0.6 * affine_only, (affine_only, rigid)
    assert registered < 0.25 * affine_only, (affine_only, registered)


def _lounge(prefix: str, rng: np.random.Generator, decoy: bool) -> list[SceneObject]:
    """A sofa and its table (a mirror-symmetric pair), a lamp and a plant on one side only;
    with ``decoy`` a second sofa and table stand alone 6 m away."""
    objects = [box_object(f"{prefix}Sofa", "sofa", (0.0, 0.0), (2.0, 0.9, 0.8), 0.0, rng),
               box_object(f"{prefix}Table", "table", (0.0, 1.2), (1.0, 0.6, 0.45), 0.0, rng),
               box_object(f"{prefix}Lamp", "lamp", (2.3, 0.0), (0.3, 0.3, 1.5), 0.0, rng),
               box_object(f"{prefix}Plant", "plant", (2.2, 2.0), (0.4, 0.4, 0.9), 0.0, rng)]
    if decoy:
        objects += [box_object(f"{prefix}Sofa2", "sofa", (6.0, 0.0), (2.0, 0.9, 0.8), 0.0, rng),
                    box_object(f"{prefix}Table2", "table", (6.0, 1.2), (1.0, 0.6, 0.45), 0.0, rng)]
    return objects


def test_context_penalty_scores_the_surroundings():
    """Identity carries lamp and plant home (penalty 0); the x-mirror and a far shift do not."""
    rng = np.random.default_rng(0)
    scene = Scene(tuple(_lounge("", rng, decoy=True)), None, "s")
    kp, _ = build_keypoint_scene(scene, 50)
    roi = [kp.index_of("Sofa"), kp.index_of("Table")]
    term = ContextTerm.around(kp, roi, kp, radius=2.5, weight=1.5, cap=1.0)
    assert sorted(term.labels) == ["lamp", "plant"]          # the decoy is 4 m away: no context
    assert len(ContextTerm.around(kp, roi, kp, 1.0, 1.5, 1.0).labels) == 0
    mirror = np.diag([-1.0, 1.0, 1.0])
    A = np.stack([np.eye(3), mirror, np.eye(3)])
    b = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [6.0, 0.0, 0.0]])
    identity, mirrored, shifted = term.penalty(A, b)
    assert identity < 0.05
    assert mirrored > 1.0 and shifted == pytest.approx(1.5)
    assert np.all(dataclasses.replace(term, weight=0.0).penalty(A, b) == 0.0)


def test_symmetric_group_is_mapped_by_its_surroundings_not_onto_a_decoy():
    """Sofa + table (mirror-symmetric) in a room resampled, turned and with a lone copy of
    the pair: the map follows the lamp and plant, unmirrored, onto the true pair. Lamp and
    plant stand beyond the field's radius; with these samples the descriptors alone
    (context_weight 0) pick the lone copy, mirrored."""
    target = Scene(tuple(_lounge("", np.random.default_rng(21), decoy=False)), None, "t")
    motion = RigidMotion(0.7, np.array([3.0, -2.0, 0.0]), False)
    fresh = Scene(tuple(_lounge("ref_", np.random.default_rng(22), decoy=True)), None, "r")
    reference = moved_copy(fresh, motion, rename="")
    est = Estimator(load_preset()).estimate(target, reference, ["Sofa", "Table"])
    best = est.maps[0]
    assert best.matches == {"Sofa": "ref_Sofa", "Table": "ref_Table"}
    assert np.linalg.det(best.A) > 0
    assert pcp(best, motion.apply(best.roi_points), 0.25) >= 0.9


def test_interpolated_field_gradient_matches_finite_differences():
    rng = np.random.default_rng(4)
    feats = rng.normal(size=(60, 8))
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)
    interp = InterpolatedField(rng.uniform(0, 2, (60, 3)), KeypointFeatures.complete(feats))
    y = rng.uniform(0.3, 1.7, (10, 3))
    target = feats[rng.integers(60, size=10)]
    idx = interp.nearest(y)
    cost, grad = interp.cost_and_gradient(y, target, idx=idx)
    h = 1e-3                      # the weights are float32
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = h
        up, _ = interp.cost_and_gradient(y + step, target, with_gradient=False, idx=idx)
        down, _ = interp.cost_and_gradient(y - step, target, with_gradient=False, idx=idx)
        np.testing.assert_allclose(grad[:, axis], (up - down) / (2 * h), rtol=5e-3, atol=1e-4)


def test_interpolated_field_over_a_keypoint_scene_reuses_its_tree():
    """The estimator interpolates over the scene's own cached search tree (built once per
    scene's keypoints, not once per estimate); the values are those of a fresh tree."""
    target, _ = bench_fixture(10)
    kp, _ = build_keypoint_scene(target, 20)
    rng = np.random.default_rng(5)
    feats = KeypointFeatures.complete(rng.normal(size=(len(kp.points), 8)))
    shared = InterpolatedField.over(kp, feats, 5, 0.05)
    assert shared.tree is kp.tree
    assert InterpolatedField.over(kp, feats, 5, 0.05).tree is shared.tree
    y = kp.points[rng.choice(len(kp.points), 40)] + rng.normal(0, 0.05, (40, 3))
    np.testing.assert_array_equal(shared.value(y), InterpolatedField(kp.points, feats).value(y))


def test_best_iterate_keeps_the_lowest_cost_parameters_per_candidate():
    yaw, shift = np.zeros(3), np.zeros((3, 2))
    best = BestIterate.start(yaw, shift)
    for step, cost in enumerate([[3.0, 1.0, 2.0], [2.0, 4.0, 2.0], [5.0, 0.5, 1.0]]):
        best.offer(np.array(cost), yaw + step, shift + 10 * step)
    np.testing.assert_array_equal(best.cost, [2.0, 0.5, 1.0])
    np.testing.assert_array_equal(best.params[0], [1.0, 2.0, 2.0])
    np.testing.assert_array_equal(best.params[1][:, 0], [10.0, 20.0, 20.0])


def test_refining_a_candidate_at_its_optimum_does_not_move_it_off():
    """Adam's first steps push every parameter by its learning rate; the refinement
    returns its best iterate, so an exact copy stays where it started."""
    rng = np.random.default_rng(12)
    points = rng.uniform(0, 2, (400, 3))
    feats = np.sin(points @ rng.normal(size=(3, 16)) * 2.0)
    feats /= np.linalg.norm(feats, axis=1, keepdims=True)
    field = InterpolatedField(points, KeypointFeatures.complete(feats))
    roi = points[rng.choice(400, 60, replace=False)] * 0.9 + 0.1
    cost_fn = MapCost(field, field.value(roi))
    start = Candidates(np.zeros(1), np.ones((1, 3)), np.zeros(1, bool), np.zeros((1, 3)),
                       np.zeros(1), np.zeros(1))
    before, _ = cost_fn.per_point(start.warp(roi), with_gradient=False)
    refined = refine_affine(start, roi, np.ones((1, 60)), cost_fn, load_preset(), lambda: None)
    assert refined.cost[0] <= before.mean() + 1e-6
    np.testing.assert_allclose(refined.b, start.b)


def _surface_scene():
    rng = np.random.default_rng(8)
    objects = [box_object(f"{label}{i}", label, tuple(rng.uniform(0, 4, 2)), (0.6, 0.4, 0.7),
                          float(rng.uniform(0, np.pi)), rng)
               for i, label in enumerate(["table", "chair", "chair", "lamp"])]
    return build_keypoint_scene(Scene(tuple(objects), None, "s"), 30)[0]


def test_surface_term_matches_a_brute_force_nearest_same_class_keypoint():
    kp = _surface_scene()
    classes = np.repeat(kp.classes[kp.object_starts[[0, 1]]], 20)          # table, chair points
    classes = np.concatenate([classes, [NUM_CLASSES - 1] * 5])            # a class the scene lacks
    term = SurfaceTerm.of(kp, classes, beta=2.0, cap=1.0)
    rng = np.random.default_rng(9)
    y = rng.uniform(-0.5, 4.5, (2 * len(classes), 3))                     # two candidates
    cost, grad = term.cost_and_gradient(y)
    for m, c in enumerate(np.tile(classes, 2)):
        same = kp.points[(kp.classes == c) & kp.object_mask]
        d = np.linalg.norm(same - y[m], axis=1) if len(same) else np.array([np.inf])
        assert cost[m] == pytest.approx(2.0 * min(d.min(), 1.0))
        if d.min() < 1.0:
            np.testing.assert_allclose(grad[m], 2.0 * (y[m] - same[d.argmin()]) / d.min())
        else:
            assert not np.any(grad[m])


def test_surface_term_reuses_its_search_while_points_move_less_than_the_slack():
    kp = _surface_scene()
    classes = np.repeat(kp.classes[kp.object_starts[[0, 1, 3]]], 15)
    term = SurfaceTerm.of(kp, classes, beta=2.0, cap=1.0)
    rng = np.random.default_rng(10)
    y = rng.uniform(0, 4, (len(classes), 3))
    near = term.candidates(y)
    step = rng.normal(size=y.shape)
    moved = y + 0.02 * step / np.linalg.norm(step, axis=1, keepdims=True)   # 2 cm << slack
    assert SURFACE_SLACK > 0.02
    reused, reused_grad = term.cost_and_gradient(moved, near)
    fresh, fresh_grad = term.cost_and_gradient(moved)
    np.testing.assert_allclose(reused, fresh)
    np.testing.assert_allclose(reused_grad, fresh_grad)


# ----------------------------------------------------------------------------------------
# full matches first (issue 15): mirrored, rotated and partial copies of an asymmetric group
# ----------------------------------------------------------------------------------------

CORNER = ["Desk", "Chair", "Shelf"]


def _study_corner(prefix: str, rng: np.random.Generator, shelf: tuple[float, float, float]
                  ) -> list[SceneObject]:
    """A desk, its chair in front and a shelf to one side: no symmetry maps it onto itself."""
    return [box_object(f"{prefix}Desk", "desk", (0.0, 0.0), (1.4, 0.7, 0.75), 0.0, rng),
            box_object(f"{prefix}Chair", "chair", (0.0, -0.7), (0.5, 0.5, 0.9), 0.0, rng),
            box_object(f"{prefix}Shelf", "shelf", (1.3, 0.2), shelf, 0.0, rng)]


def _corner_pair(mirror: bool, drop: tuple[str, ...] = ()) -> tuple[Scene, Scene, RigidMotion]:
    """Target: the corner among other furniture. Reference: the corner moved (and mirrored)
    with a low, wide shelf instead of a tall one, other furniture around it; ``drop`` removes
    members. With the old ordering by cost alone, the proper rotation that leaves the
    shelf out (its points are the costly ones) beat the full mirrored match."""
    rng = np.random.default_rng(3)
    others = random_room(5, rng, extent=8.0, avoid=[(0.0, 0.0, 2.5)], prefix="t")
    target = Scene(tuple(_study_corner("", rng, (0.4, 1.0, 1.8)) + others), None, "t")
    motion = RigidMotion(2.0, np.array([5.0, 1.0, 0.0]), mirror)
    corner = [o for o in _study_corner("ref_", np.random.default_rng(4), (0.8, 0.4, 0.9))
              if o.id[len("ref_"):] not in drop]
    around = random_room(6, np.random.default_rng(9), extent=8.0, avoid=[(0.0, 0.0, 3.0)],
                         prefix="r")
    moved = moved_copy(Scene(tuple(corner + around)), motion, rename="")
    return target, moved, motion


@pytest.fixture(scope="module")
def default_estimator():
    return Estimator(load_preset())


@pytest.mark.parametrize("places", [False, True])
@pytest.mark.parametrize("mirror", [True, False])
def test_full_match_of_a_mirrored_or_rotated_group_wins(default_estimator, mirror, places):
    target, reference, motion = _corner_pair(mirror)
    best = default_estimator.estimate(target, reference, CORNER, top_k=3, places=places).maps[0]
    assert best.matches == {k: "ref_" + k for k in CORNER}
    assert (np.linalg.det(best.A) < 0) == mirror
    desk_and_chair = best.roi_points[:100]          # same shapes: the truth is the motion
    err = np.linalg.norm(best.apply(desk_and_chair) - motion.apply(desk_and_chair), axis=1)
    assert np.mean(err < 0.15) >= 0.9


def test_partial_match_is_kept_when_no_full_one_exists(default_estimator):
    target, reference, motion = _corner_pair(True, drop=("Shelf",))
    est = default_estimator.estimate(target, reference, CORNER)
    assert est.status == "mapped"
    assert est.maps[0].matches == {"Desk": "ref_Desk", "Chair": "ref_Chair", "Shelf": None}
    assert np.linalg.det(est.maps[0].A) < 0


def test_maps_are_ordered_full_matches_first():
    """A full match outranks a cheaper partial one; partial ones stay as alternatives."""
    def scene_map(cost: float, matched: int, offset: float) -> SceneMap:
        pts = np.zeros((4, 3)) + offset
        return SceneMap(A=np.eye(3), b=np.zeros(3), control_points=np.zeros((0, 3)),
                        displacements=np.zeros((0, 3)), cost=cost,
                        matches={f"o{i}": ("r" if i < matched else None) for i in range(3)},
                        roi_points=pts, mapped_points=pts)

    preset = load_preset()
    classes = np.zeros(4, dtype=int)
    partial, full, worse_full = scene_map(0.5, 2, 0.0), scene_map(0.8, 3, 1.0), scene_map(0.9, 3, 2.0)
    ordered = distinct_valid([partial, worse_full, full], 3, preset, classes)
    assert ordered == [full, worse_full, partial]
    assert distinct_valid([partial], 1, preset, classes) == [partial]
    too_costly = scene_map(preset.rho_valid + 1.0, 3, 3.0)
    assert distinct_valid([too_costly, partial], 1, preset, classes) == [partial]


def _table_and_chairs(rng: np.random.Generator, offset: float = 0.0, chair_b: float = 0.45
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Keypoints (50 per object, farthest point samples as the estimator takes them) of a
    table between two chairs, and their classes.

    With ``offset`` 0 and ``chair_b`` 0.45 the group is symmetric under both
    mirrors and the half turn; a shifted or larger second chair breaks that.
    """
    objects = [box_object("Table", "table", (0.0, 0.0), (1.2, 0.8, 0.75), 0.0, rng),
               box_object("ChairA", "chair", (0.0, -0.75), (0.45, 0.45, 0.9), 0.0, rng),
               box_object("ChairB", "chair", (offset, 0.75), (chair_b, chair_b, 0.9), 0.0, rng)]
    return (np.concatenate([o.points[farthest_point_sampling(o.points, 50)] for o in objects]),
            np.repeat([1, 2, 2], 50))


def _images(A: np.ndarray, points: np.ndarray) -> np.ndarray:
    return np.einsum("cij,nj->cni", A, points)


def test_mirror_images_of_a_symmetric_group_are_interchangeable():
    """The images of a map and of its composition with a symmetry of the group coincide as
    labelled point sets; a group that is not symmetric tells them apart."""
    mirror = np.diag([-1.0, 1.0, 1.0])
    for seed in range(5):
        rng = np.random.default_rng(seed)
        symmetric, classes = _table_and_chairs(rng)
        assert interchangeable(symmetric, symmetric @ mirror.T, classes)
        assert interchangeable(symmetric, -symmetric * np.array([1.0, 1.0, -1.0]), classes)
        assert not interchangeable(symmetric, symmetric + np.array([0.4, 0.0, 0.0]), classes)
        shifted, classes = _table_and_chairs(rng, offset=0.35)
        assert not interchangeable(shifted, shifted @ mirror.T, classes)
        larger, classes = _table_and_chairs(rng, chair_b=0.9)
        assert not interchangeable(larger, larger @ np.diag([1.0, -1.0, 1.0]).T, classes)


def test_near_ties_break_the_same_way_for_a_map_and_its_inverse():
    """Four maps of a symmetric group (two proper, two mirrored, a symmetry apart), costs
    within the tolerance in a different order each way: forward and inverse pick
    corresponding maps."""
    rng = np.random.default_rng(5)
    group, classes = _table_and_chairs(rng)
    turn = np.array([0.4, 0.4 + np.pi, 0.4, 0.4 + np.pi])
    mirror = np.array([False, False, True, True])
    forward = affine_matrix(turn, np.ones((4, 3)), mirror)
    inverse = np.linalg.inv(forward)
    reference = group @ forward[0].T                     # the group as the reference holds it
    count = np.full(4, 3)
    for _ in range(20):
        f_cost, i_cost = 0.6 + 0.01 * rng.random(4), 0.6 + 0.01 * rng.random(4)
        f = preferred_order(count, f_cost, forward, _images(forward, group), classes, 0.03)[0]
        i = preferred_order(count, i_cost, inverse, _images(inverse, reference), classes, 0.03)[0]
        assert f == i == 0                                # proper, the smaller turn
    far = np.array([0.9, 0.6, 0.9, 0.9])                  # outside the tolerance: cost decides
    images = _images(forward, group)
    assert preferred_order(count, far, forward, images, classes, 0.03)[0] == 1
    assert preferred_order(np.array([2, 3, 3, 3]), f_cost, forward, images, classes, 0.03)[0] == 1


def test_near_tie_between_maps_that_are_no_symmetry_apart_goes_by_cost():
    """A group that only looks symmetric (the second chair sits off the axis): its mirror
    image is another map, not a symmetry of it, so the cheaper map wins however close
    the costs are, mirrored or not."""
    rng = np.random.default_rng(6)
    group, classes = _table_and_chairs(rng, offset=0.35)
    A = affine_matrix(np.array([0.4, 0.4]), np.ones((2, 3)), np.array([False, True]))
    count = np.full(2, 3)
    for cost in (np.array([0.601, 0.600]), np.array([0.600, 0.601])):
        pick = preferred_order(count, cost, A, _images(A, group), classes, 0.03)[0]
        assert pick == int(np.argmin(cost))


def _dining(prefix: str, rng: np.random.Generator) -> list[SceneObject]:
    """A table between two like chairs: symmetric under a half turn and two mirrors."""
    return [box_object(f"{prefix}Table", "table", (0.0, 0.0), (1.2, 0.8, 0.75), 0.0, rng),
            box_object(f"{prefix}ChairA", "chair", (0.0, -0.75), (0.45, 0.45, 0.9), 0.0, rng),
            box_object(f"{prefix}ChairB", "chair", (0.0, 0.75), (0.45, 0.45, 0.9), np.pi, rng)]


@pytest.mark.parametrize("seed", [0, 1])
def test_forward_and_inverse_maps_of_a_symmetric_group_agree(default_estimator, seed):
    """Estimated both ways, the inverse map carries the forward map's image back home."""
    rng = np.random.default_rng(seed)
    target = Scene(tuple(_dining("", rng)), None, "t")
    motion = RigidMotion(0.5 + seed, np.array([3.0, 1.0, 0.0]), seed == 1)
    reference = moved_copy(Scene(tuple(_dining("", np.random.default_rng(seed + 40)))), motion)
    roi = ["Table", "ChairA", "ChairB"]
    forward = default_estimator.estimate(target, reference, roi).maps[0]
    inverse = default_estimator.estimate(reference, target, [forward.matches[k] for k in roi]).maps[0]
    back = inverse.apply(forward.mapped_points)
    assert np.mean(np.linalg.norm(back - forward.roi_points, axis=1) < 0.25) >= 0.9


def test_maps_of_either_handedness_are_distinct_however_close_their_images():
    points = np.random.default_rng(0).uniform(-0.3, 0.3, (20, 3))
    mirror = np.diag([1.0, -1.0, 1.0])
    assert not distinct(points, points + 0.1, np.eye(3), np.eye(3), 0.3)
    assert distinct(points, points + 0.4, np.eye(3), np.eye(3), 0.3)
    assert distinct(points, points @ mirror.T, np.eye(3), mirror, 0.3)
    assert not distinct(points, points + 0.1, mirror, 2 * mirror, 0.3)


def _cabinet_and_lamp(prefix: str, rng: np.random.Generator, jitter: float = 0.0) -> list[SceneObject]:
    """A cabinet with a lamp beside its front corner: no symmetry, and small enough that its
    two mirror images lie within ``distinct_distance`` of each other."""
    def moved() -> float:
        return float(rng.uniform(-jitter, jitter))
    return [box_object(f"{prefix}Cabinet", "cabinet", (moved(), moved()), (0.9, 0.45, 0.8), moved(), rng),
            box_object(f"{prefix}Lamp", "lamp", (0.8 + moved(), 0.3 + moved()), (0.3, 0.3, 1.5), 0.0, rng)]


@pytest.mark.parametrize("places", [False, True], ids=["top-k", "every-place"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_a_two_object_group_keeps_its_handedness_both_ways(default_estimator, seed, places):
    """Mirror images of a small group used to be merged before the local stage, keeping
    whichever ranked first by a per cent: forwards one handedness, backwards the other, and
    the round trip turned the cabinet over (seeds 0-3 of plain top-K; 6 of 12 seeds failed).
    The every-place search kept both, but chose between them by rank alone (seed 4; 11 of 12
    passed). Which handedness is the motion's, the registered boxes cannot always tell; both
    ways must agree."""
    rng = np.random.default_rng(seed)
    room = [box_object("Sofa", "sofa", (4.0, 3.0), (2.0, 0.9, 0.8), 0.5, rng),
            box_object("Table", "table", (3.0, -2.0), (1.2, 0.8, 0.75), 0.2, rng)]
    target = Scene(tuple(_cabinet_and_lamp("", rng) + room), None, "t")
    motion = RigidMotion(rng.uniform(0, 2 * np.pi), np.array([3.0, 1.0, 0.0]), bool(seed % 2))
    other = np.random.default_rng(seed + 100)
    bed = box_object("Bed", "bed", (-3.0, 2.0), (2.0, 1.6, 0.5), 0.3, other)
    reference = moved_copy(Scene(tuple(_cabinet_and_lamp("", other, 0.08) + [bed])), motion)
    roi = ["Cabinet", "Lamp"]
    top_k = 8 if places else 1
    forward = default_estimator.estimate(target, reference, roi, top_k=top_k, places=places).maps[0]
    assert forward.matches == {"Cabinet": "ref_Cabinet", "Lamp": "ref_Lamp"}
    inverse = default_estimator.estimate(reference, target, [forward.matches[k] for k in roi],
                                         top_k=top_k, places=places).maps[0]
    assert (np.linalg.det(forward.A) < 0) == (np.linalg.det(inverse.A) < 0)
    back = inverse.apply(forward.mapped_points)
    assert np.mean(np.linalg.norm(back - forward.roi_points, axis=1) < 0.25) >= 0.9


def test_wall_term_tells_a_counter_from_its_half_turn():
    """A counter with its back to a wall: the identity keeps every point's wall distance,
    a half turn about the counter's centre puts its front to the wall."""
    rng = np.random.default_rng(2)
    counter = box_object("Counter", "counter", (2.0, 0.35), (1.6, 0.6, 0.9), 0.0, rng)
    ring = np.array([[0.0, 0.0], [5.0, 0.0], [5.0, 4.0], [0.0, 4.0]])
    corners = np.vstack([np.c_[ring, np.zeros(4)], np.c_[ring, np.full(4, 2.5)]])
    kp, _ = build_keypoint_scene(Scene((counter,), corners, "kitchen"), 50)
    term = WallTerm.of(kp, kp.points_of(0), kp, weight=1.0, cap=1.0)
    half = rotation_z(np.array(np.pi))
    centre = kp.centroids[0]
    A = np.stack([np.eye(3), half])
    b = np.stack([np.zeros(3), centre - half @ centre])
    identity, turned = term.penalty(A, b)
    assert identity == pytest.approx(0.0, abs=1e-12) and turned > 0.2
    assert np.all(dataclasses.replace(term, weight=0.0).penalty(A, b) == 0.0)


def test_capped_wall_distance_measures_only_walls_within_reach_and_agrees_with_all():
    """A floor of many walls: culled by bounding boxes, the same capped distances."""
    rng = np.random.default_rng(5)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 60))
    ring = np.c_[np.cos(angles), np.sin(angles)] * rng.uniform(8, 12, (60, 1))
    segments = np.stack([ring, np.roll(ring, -1, axis=0)], axis=1)
    centres = rng.uniform(-11, 11, (40, 1, 2))
    y = centres + rng.normal(scale=0.5, size=(40, 30, 2))
    np.testing.assert_allclose(capped_wall_distance(y, segments, 1.0),
                               np.minimum(wall_distance(y, segments), 1.0))


def test_context_is_measured_against_the_most_complete_candidates():
    """A partial candidate with a better context does not make the full ones look worse."""
    penalty = np.array([0.4, 1.5, 1.6, 0.9])
    count = np.array([3, 4, 4, 2])
    np.testing.assert_allclose(relative_penalty(penalty, count), [0.0, 0.0, 0.1, 0.0])


def test_matching_on_the_roi_labels_alone_is_the_full_matching():
    """match_objects leaves other labels out of its cost matrix; the full one agrees."""
    from scipy.optimize import linear_sum_assignment

    from core.mapping.coarse_to_fine import UNMATCHABLE, match_objects
    rng = np.random.default_rng(11)
    labels = ["chair", "lamp", "desk", "bed", "sofa"]
    for trial in range(40):
        ref_labels = list(rng.choice(labels, size=int(rng.integers(1, 12))))
        objects = tuple(SceneObject(f"r{j}", lab, rng.uniform(0, 4, (5, 3)))
                        for j, lab in enumerate(ref_labels))
        kp, _ = build_keypoint_scene(Scene(objects))
        roi_labels = list(rng.choice(labels[:3], size=int(rng.integers(1, 5))))
        warped = rng.uniform(0, 4, (len(roi_labels), 3))
        cost = np.linalg.norm(warped[:, None] - kp.centroids[None], axis=2)
        same = np.array([[a == b for b in kp.labels] for a in roi_labels])
        cost = np.where(same, cost, UNMATCHABLE)
        rows, cols = linear_sum_assignment(cost)
        full = [None] * len(roi_labels)
        for r, c in zip(rows, cols):
            if cost[r, c] <= 1.5:
                full[r] = int(c)
        assert match_objects(warped[None], roi_labels, kp, 1.5) == [full], trial


def test_matching_many_candidates_in_pieces_is_matching_each_alone(monkeypatch):
    """match_objects builds the cost matrices of a batch piece by piece: same matches."""
    import core.mapping.coarse_to_fine as ctf
    rng = np.random.default_rng(12)
    labels = ["chair", "lamp", "desk"]
    objects = tuple(SceneObject(f"r{j}", labels[j % 3], rng.uniform(0, 4, (5, 3))) for j in range(9))
    kp, _ = build_keypoint_scene(Scene(objects))
    roi_labels = ["chair", "chair", "desk"]
    warped = rng.uniform(0, 4, (40, 3, 3))
    alone = [ctf.match_objects(w[None], roi_labels, kp, 1.5)[0] for w in warped]
    monkeypatch.setattr(ctf, "MATCH_BATCH_ENTRIES", 40)   # 3 x 6 entries each: two per piece
    assert ctf.match_objects(warped, roi_labels, kp, 1.5) == alone
    assert any(m != [None, None, None] for m in alone)


@pytest.fixture(scope="module")
def evaluation_like_pairs():
    from core.data.procedural import generate_room
    from core.data.shapes import ShapeLibrary
    from core.evaluate.pairs import LibraryReshape, build_pairs
    library = ShapeLibrary.primitives()
    rooms = [generate_room(kind, np.random.default_rng(i), library, name=f"{kind} {i}")
             for i, kind in enumerate(("bedroom", "office", "living", "bedroom"))]
    counts = {"paper": 2, "common": 1, "none": 1, "decoy": 1, "partial": 1, "near-miss": 1}
    return build_pairs(rooms, LibraryReshape(library), counts, seed=2)


def test_pruning_places_that_cannot_host_the_region_keeps_the_maps(evaluation_like_pairs):
    """Issue 16: the same maps with and without pruning, to float32 noise amplified by the
    optimisation (features computed in other batches differ in the last bits)."""
    preset = load_preset(None)
    pruned = Estimator(preset)
    full = Estimator(dataclasses.replace(preset, host_pruning=False), field=pruned.field)
    for pair in evaluation_like_pairs:
        a = pruned.estimate(pair.target, pair.reference, list(pair.roi_ids), top_k=3)
        b = full.estimate(pair.target, pair.reference, list(pair.roi_ids), top_k=3)
        assert a.status == b.status and len(a.maps) == len(b.maps), pair.name
        for m, n in zip(a.maps, b.maps):
            assert m.matches == n.matches, pair.name
            assert abs(m.cost - n.cost) < 1e-3, pair.name
            np.testing.assert_allclose(m.mapped_points, n.mapped_points, atol=1e-3, rtol=0)


def test_timings_come_back_with_the_maps(estimator, pair):
    """Every phase is timed, in the result file's order; phases never reached took 0 s."""
    target, reference, _ = pair
    est = estimator.estimate(target, reference, ROI)
    assert list(est.timing_s) == ["features", "affine", "refine", "local", "both_ways", "total"]
    assert est.timing_s["features"] >= 0   # 0 when an earlier test left the features cached
    assert all(est.timing_s[k] > 0 for k in ("affine", "refine", "local", "total"))
    assert est.timing_s["both_ways"] >= 0   # 0 without near ties to estimate backwards
    assert est.timing_s["total"] >= sum(est.timing_s[k] for k in ("affine", "refine", "local", "both_ways"))
    stripped = Scene(tuple(o for o in reference.objects if o.label not in {"desk", "chair", "lamp"}), None, "r")
    none = estimator.estimate(target, stripped, ROI)
    assert list(none.timing_s) == list(est.timing_s)
    assert none.timing_s["affine"] == none.timing_s["refine"] == none.timing_s["local"] == 0.0
    assert none.timing_s["both_ways"] == 0.0


def test_estimate_maps_returns_its_phase_times(estimator, pair):
    target, reference, _ = pair
    problem = map_problem(estimator, target, reference, ROI)
    out = estimate_maps(problem, estimator.preset, 1, lambda f, phase: None, lambda: None)
    assert isinstance(out, EstimatedMaps) and isinstance(out.times, PhaseTimes)
    assert len(out.maps) == 1 and min(out.times.affine, out.times.refine, out.times.local) > 0


def test_screening_keeps_the_best_coarse_candidates_of_a_large_pool():
    """The geometric screen (no descriptor) keeps every candidate the coarse cost would rank
    into K_coarse, on a reference of 300 objects."""
    estimator = Estimator(load_preset(None))
    preset = estimator.preset
    target, reference = bench_fixture(300)
    problem = map_problem(estimator, target, reference, ROI)
    cost_fn, context = problem.cost(preset), problem.context(preset)
    pool = affine_pool(problem.target, problem.roi, problem.reference, preset)
    pool = pool.take(np.flatnonzero(could_host(problem, pool, preset)))
    pool.context = context.penalty(pool.A(), pool.b)
    keep = preset.screen_factor * preset.k_coarse
    assert len(pool.cost) > keep                        # the screen acts
    kept = screened(problem, pool, cost_fn, preset.screen_keypoints_per_object, keep)
    assert len(kept.cost) == keep
    pool.cost = coarse_costs(pool, problem.roi_points, cost_fn)
    best = pool.take(np.argsort(pool.rank, kind="stable")[:preset.k_coarse])
    key = {(round(float(y), 9), round(float(bx), 9)) for y, bx in zip(kept.yaw, kept.b[:, 0])}
    assert all((round(float(y), 9), round(float(bx), 9)) in key for y, bx in zip(best.yaw, best.b[:, 0]))
    assert screened(problem, pool, cost_fn, 0, keep) is pool
    assert screened(problem, pool, cost_fn, 10, len(pool.cost)) is pool


def test_screening_a_large_pool_keeps_the_maps():
    """Issue 16: the same maps with and without the screen, to float32 noise amplified by the
    optimisation (features computed in other batches differ in the last bits)."""
    preset = load_preset(None)
    screening = Estimator(preset)
    full = Estimator(dataclasses.replace(preset, screen_keypoints_per_object=0), field=screening.field)
    target, reference = bench_fixture(300, seed=1)
    for roi in (ROI, ["Chair", "Lamp"]):
        a = screening.estimate(target, reference, roi, top_k=3)
        b = full.estimate(target, reference, roi, top_k=3)
        assert a.status == b.status and len(a.maps) == len(b.maps) > 0
        for m, n in zip(a.maps, b.maps):
            assert m.matches == n.matches and abs(m.cost - n.cost) < 1e-3
            np.testing.assert_allclose(m.mapped_points, n.mapped_points, atol=2e-3, rtol=0)


def test_screening_keeps_the_maps_of_evaluation_like_pairs_on_a_whole_floor(evaluation_like_pairs,
                                                                           monkeypatch):
    """The reference grown into a floor of ten more rooms, where the screen acts."""
    import core.mapping.coarse_to_fine as ctf
    from core.data.procedural import generate_room
    from core.data.shapes import ShapeLibrary
    library = ShapeLibrary.primitives()
    rooms = [generate_room(kind, np.random.default_rng(40 + i), library, name=f"floor {i}")
             for i, kind in enumerate(("office", "living", "bedroom", "kitchen", "bathroom") * 2)]
    extra = tuple(SceneObject(f"floor{k}_{o.id}", o.label, o.points + np.array([25.0 * (k + 1), 0.0, 0.0]))
                  for k, room in enumerate(rooms) for o in room.objects)
    preset = load_preset(None)
    screening = Estimator(preset)
    full = Estimator(dataclasses.replace(preset, screen_keypoints_per_object=0), field=screening.field)
    acted = []

    def counted(problem, pool, cost_fn, per_object, keep):
        out = screen(problem, pool, cost_fn, per_object, keep)
        acted.append(len(out.cost) < len(pool.cost))
        return out

    screen = ctf.screened
    monkeypatch.setattr(ctf, "screened", counted)
    for pair in evaluation_like_pairs:
        floor = Scene(tuple(pair.reference.objects) + extra, None, "floor")
        a = screening.estimate(pair.target, floor, list(pair.roi_ids), top_k=3)
        b = full.estimate(pair.target, floor, list(pair.roi_ids), top_k=3)
        assert a.status == b.status and len(a.maps) == len(b.maps), pair.name
        for m, n in zip(a.maps, b.maps):
            assert m.matches == n.matches and abs(m.cost - n.cost) < 1e-3, pair.name
            np.testing.assert_allclose(m.mapped_points, n.mapped_points, atol=2e-3, rtol=0)
    assert sum(acted) >= 3


def test_reverse_cost_prefers_the_true_motion_to_a_squash_or_a_shift(estimator):
    """Read backwards, the true motion carries the matched reference objects onto the RoI;
    the same motion squashed by 0.7 about the group (or shifted by 0.3 m) does not."""
    target, reference, motion = desk_pair(0, 1.1, True)
    problem = map_problem(estimator, target, reference, ROI)
    reverse = problem.reverse(estimator.preset)
    matched = [problem.reference.index_of("ref_" + k) for k in ROI]
    A, b = motion.matrix, motion.translation
    centre = problem.roi_points.mean(axis=0)
    squash = np.diag([0.7, 1.0, 1.0])
    A_squashed = A @ squash
    b_squashed = motion.apply(centre) - A_squashed @ centre
    true = reverse.of_map(A, b, matched)
    assert true < 0.5 * reverse.of_map(A_squashed, b_squashed, matched)
    assert true < 0.5 * reverse.of_map(A, b + np.array([0.3, 0.0, 0.0]), matched)
    assert reverse.of_map(A, b, []) == 0.0
    assert problem.reverse(dataclasses.replace(estimator.preset, reverse_weight=0.0)) is None


def test_reverse_cost_reads_the_surroundings_backwards(estimator):
    """The target: a sofa and its table (the RoI) with a lamp beside them. The reference:
    the same with a plant too, and 8 m away a lone copy of the pair with a plant. Read
    backwards, the map onto the furnished copy carries its lamp home and its plant onto
    nothing (half the context weight), the map onto the lone copy its plant onto nothing
    (the full weight); the final ranking adds the difference, relative to the better one.
    (Walls off: scenes without corners get walls around their objects' convex hull.)"""
    rng = np.random.default_rng(3)
    target = Scene(tuple(_lounge("", rng, decoy=False)[:3]), None, "t")
    lone = [box_object("ref_Sofa2", "sofa", (8.0, 0.0), (2.0, 0.9, 0.8), 0.0, rng),
            box_object("ref_Table2", "table", (8.0, 1.2), (1.0, 0.6, 0.45), 0.0, rng),
            box_object("ref_Plant2", "plant", (10.2, 2.0), (0.4, 0.4, 0.9), 0.0, rng)]
    reference = Scene(tuple(_lounge("ref_", rng, decoy=False) + lone), None, "r")
    problem = map_problem(estimator, target, reference, ["Sofa", "Table"])
    preset = dataclasses.replace(estimator.preset, wall_weight=0.0)    # objects only
    reverse = problem.reverse(preset)
    furnished = [problem.reference.index_of(i) for i in ("ref_Sofa", "ref_Table")]
    alone = [problem.reference.index_of(i) for i in ("ref_Sofa2", "ref_Table2")]
    A, home, away = np.eye(3), np.zeros(3), np.array([8.0, 0.0, 0.0])
    weight = preset.context_weight
    assert reverse.context_of_map(A, home, furnished) == pytest.approx(weight / 2, abs=0.02)
    assert reverse.context_of_map(A, away, alone) == pytest.approx(weight)
    assert reverse.context_of_map(A, home, []) == 0.0

    def scene_map(b: np.ndarray) -> SceneMap:
        return SceneMap(A=A, b=b, control_points=np.zeros((0, 3)), displacements=np.zeros((0, 3)),
                        cost=0.5, matches={}, roi_points=problem.roi_points,
                        mapped_points=problem.roi_points + b)

    rank = ranked_costs([scene_map(home), scene_map(away)], [furnished, alone], reverse, 1.0)
    descriptors = [reverse.of_map(A, home, furnished), reverse.of_map(A, away, alone)]
    context = [reverse.context_of_map(A, home, furnished), reverse.context_of_map(A, away, alone)]
    np.testing.assert_allclose(rank - descriptors, [0.5, 0.5 + context[1] - context[0]])


def test_final_maps_are_ranked_with_the_reverse_cost_and_validated_by_their_cost():
    def scene_map(cost: float, offset: float) -> SceneMap:
        pts = np.zeros((4, 3)) + offset
        return SceneMap(A=np.eye(3), b=np.zeros(3), control_points=np.zeros((0, 3)),
                        displacements=np.zeros((0, 3)), cost=cost, matches={"o": "r"},
                        roi_points=pts, mapped_points=pts)

    preset = load_preset()
    classes = np.zeros(4, dtype=int)
    cheap, dear = scene_map(0.5, 0.0), scene_map(0.6, 1.0)
    invalid = scene_map(preset.rho_valid + 0.1, 2.0)
    assert distinct_valid([cheap, dear], 2, preset, classes) == [cheap, dear]
    # the cheaper map carried home worse ranks second; validity stays the cost's
    assert distinct_valid([cheap, dear, invalid], 3, preset, classes,
                          np.array([0.9, 0.7, 0.0])) == [dear, cheap]
    assert ranked_costs([cheap, dear], [[0], [0]], None, 1.0).tolist() == [0.5, 0.6]
