"""Evaluation pairs (supplement C.3 and the hard set) on hand-built rooms of library shapes."""
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest

from core.data.shapes import ShapeLibrary, place_shape
from core.evaluate.harness import placement_reference
from core.evaluate.pairs import (
    GROUP,
    HARD,
    PROCEDURAL,
    FloorGrid,
    LibraryReshape,
    PairRecipe,
    box_symmetries,
    build_pairs,
    canonical_placement,
    finish_reference,
    most_similar_room,
    perturb_context,
    identical_instances,
    pseudo_ground_truth,
    round_trip_alternatives,
    select_group,
    support_of,
    transformed,
)
from core.geometry.rigid import planar_motion
from core.scene.labels import normalise_label
from core.scene.scene import Scene, SceneObject

LIBRARY = ShapeLibrary.primitives()
RESHAPE = LibraryReshape(LIBRARY, n_points=400)


def put(oid, label, size, xy, yaw=0.0, floor=0.0, seed=0):
    shape = LIBRARY.shapes_for(label)[0]
    pts, M = place_shape(shape, np.array(size, float), xy, yaw, floor, n_points=400,
                         rng=np.random.default_rng(seed))
    return SceneObject(oid, label, pts, M)


def corners(w, d, h=2.6):
    ring = np.array([[0, 0], [w, 0], [w, d], [0, d]], float)
    return np.vstack([np.hstack([ring, np.zeros((4, 1))]), np.hstack([ring, np.full((4, 1), h)])])


def bedroom(name, dx=0.0):
    objs = [put("bed", "bed", (1.6, 2.0, 0.6), (2.0 + dx, 1.05), seed=1),
            put("ns1", "nightstand", (0.5, 0.45, 0.55), (0.9 + dx, 0.3), seed=2),
            put("ns2", "nightstand", (0.5, 0.45, 0.55), (3.1 + dx, 0.3), seed=3),
            put("lamp", "lamp", (0.25, 0.25, 0.4), (0.9 + dx, 0.3), floor=0.55, seed=4),
            put("wardrobe", "wardrobe", (1.2, 0.6, 2.0), (5.2, 4.6), yaw=np.pi, seed=5),
            put("desk", "desk", (1.2, 0.6, 0.75), (5.3, 1.5), yaw=np.pi / 2, seed=6),
            put("chair", "chair", (0.5, 0.5, 0.9), (4.6, 1.5), yaw=-np.pi / 2, seed=7),
            put("plant", "plant", (0.4, 0.4, 0.8), (0.4, 4.5), seed=8)]
    return Scene(tuple(objs), corners(6.0, 5.0), name)


def living_room(name):
    objs = [put("sofa", "sofa", (2.2, 0.9, 0.8), (3.0, 0.5), seed=11),
            put("coffee", "table", (1.1, 0.6, 0.45), (3.0, 1.6), seed=12),
            put("tvstand", "tv stand", (1.6, 0.45, 0.5), (3.0, 4.7), yaw=np.pi, seed=13),
            put("tv", "tv", (1.2, 0.15, 0.7), (3.0, 4.7), yaw=np.pi, floor=0.5, seed=14),
            put("arm", "armchair", (0.8, 0.8, 0.8), (1.2, 2.2), yaw=-np.pi / 2, seed=15),
            put("shelf", "shelf", (0.9, 0.35, 1.8), (5.6, 2.5), yaw=np.pi / 2, seed=16),
            put("plant", "plant", (0.4, 0.4, 0.8), (0.5, 4.5), seed=17)]
    return Scene(tuple(objs), corners(6.0, 5.0), name)


ROOMS = [bedroom("bedroom A"), bedroom("bedroom B", dx=0.4), living_room("living A")]


def labels_of(scene, ids=None):
    objs = scene.objects if ids is None else [scene.get(i) for i in ids]
    return Counter(normalise_label(o.label) for o in objs)


@pytest.fixture(scope="module")
def pairs():
    counts = {"paper": 4, "common": 2, "none": 2, "deform": 2, "decoy": 2, "partial": 3,
              "naming": 2, "near-miss": 2}
    return build_pairs(ROOMS, RESHAPE, counts, seed=3)


def by_tag(pairs, tag):
    return [p for p in pairs if p.tag == tag]


def test_every_requested_pair_is_built(pairs):
    tags = Counter(p.tag for p in pairs)
    assert tags == {"paper": 4, "common": 2, "none": 2, "deform": 2, "decoy": 2, "partial": 3,
                    "naming": 2, "near-miss": 2}
    fams = Counter(p.family for p in pairs)
    assert fams[PROCEDURAL] == 4 and fams[GROUP] == 4 and fams[HARD] == 11


def test_generation_is_seeded():
    a = build_pairs(ROOMS, RESHAPE, {"paper": 2, "decoy": 1}, seed=5)
    b = build_pairs(ROOMS, RESHAPE, {"paper": 2, "decoy": 1}, seed=5)
    c = build_pairs(ROOMS, RESHAPE, {"paper": 2, "decoy": 1}, seed=6)
    for p, q in zip(a, b):
        assert p.roi_ids == q.roi_ids and p.matches == q.matches
        assert np.array_equal(p.reference.all_points(), q.reference.all_points())
    assert any(not np.array_equal(p.reference.all_points(), q.reference.all_points())
               for p, q in zip(a, c))


def test_paper_pairs_follow_the_recipe(pairs):
    for p in by_tag(pairs, "paper"):
        assert 2 <= len(p.roi_ids) <= 4 and p.mappable
        assert all(p.target.has(i) for i in p.roi_ids)
        # ids are neutral: nothing of the target's names survives
        assert all(o.id.startswith("obj_") for o in p.reference.objects)
        for roi_id, ref_id in p.matches.items():
            assert normalise_label(p.target.get(roi_id).label) == \
                normalise_label(p.reference.get(ref_id).label)
        # 400 FPS points per object requested; the objects carry 400
        assert len(p.eval_points) == 400 * len(p.roi_ids)
        assert p.ground_truth.shape == (8, len(p.eval_points), 3)
        assert np.all(np.isfinite(p.ground_truth))
        assert p.reference.corners is not None and len(p.reference.corners) == 8


def test_ground_truth_lies_on_the_matched_reference_objects(pairs):
    for p in by_tag(pairs, "paper") + by_tag(pairs, "deform"):
        for k, roi_id in enumerate(p.roi_ids):
            ref = p.reference.get(p.matches[roi_id]).points
            gt = p.ground_truth[0, p.eval_owner == k]
            # every ground-truth point is a point of the matched object
            d = np.min(np.linalg.norm(gt[:, None] - ref[None], axis=2), axis=1)
            assert d.max() < 1e-9


def test_pseudo_ground_truth_of_a_moved_copy_is_the_motion():
    obj = put("bed", "bed", (1.6, 2.0, 0.6), (1.0, 1.0), yaw=0.3)
    G = planar_motion(1.1, np.array([3.0, -1.0, 0.0]), mirror=True)
    copy = transformed(obj, G)
    gt = pseudo_ground_truth(obj, obj.points, copy)
    expected = obj.points @ G[:3, :3].T + G[:3, 3]
    assert np.allclose(gt[0], expected)
    # the other alternatives are the box's symmetric images: a table turned by 180 degrees
    assert not np.allclose(gt[1], expected)


def test_round_trips_may_land_on_an_identical_instance_and_nowhere_else():
    """A dining set's chairs are one asset: the lenient Bi-PCP counts a round trip onto
    the same place of another of them, never onto a chair of another size."""
    from core.evaluate.metrics import bijectivity_pcp, symmetric_pcp
    chair = put("c1", "chair", (0.5, 0.5, 0.9), (1.0, 1.0), yaw=0.2, seed=7)
    G = planar_motion(2.5, np.array([2.0, 0.5, 0.0]))
    twin = transformed(chair, G, "Chair.002")
    other = put("c3", "chair", (0.6, 0.45, 1.0), (4.0, 1.0), seed=7)
    table = put("t", "table", (1.2, 0.8, 0.75), (2.0, 2.0), seed=1)
    room = Scene((chair, table, twin, other))
    assert [o.id for o in identical_instances(room, "c1")] == ["c1", "Chair.002"]
    points, owner = chair.points[:60], np.zeros(60, dtype=int)
    alternatives = round_trip_alternatives(room, ("c1",), points, owner)
    assert np.array_equal(alternatives[0], points)
    on_twin = points @ G[:3, :3].T + G[:3, 3]
    assert any(np.allclose(a, on_twin) for a in alternatives)
    members = np.concatenate([chair.points, twin.points])
    assert all(np.min(np.linalg.norm(members[None] - a[:, None], axis=2), axis=1).max() < 1e-9
               for a in alternatives)
    assert bijectivity_pcp(on_twin, points, 0.25) == 0.0
    assert symmetric_pcp(on_twin, alternatives, owner, 0.25) == 1.0
    assert symmetric_pcp(other.points[:60], alternatives, owner, 0.25) == 0.0


def test_canonical_placement_of_a_moved_copy_is_the_motion_and_nan_without_a_counterpart():
    bed = put("bed", "bed", (1.6, 2.0, 0.6), (1.0, 1.0), yaw=0.3)
    stand = put("ns", "nightstand", (0.5, 0.45, 0.55), (2.2, 0.3), seed=2)
    G = planar_motion(-0.8, np.array([1.0, 2.0, 0.0]), mirror=True)
    target, reference = Scene((bed, stand)), Scene((transformed(bed, G, "B"),))
    points = np.concatenate([bed.points[:50], stand.points[:20]])
    owner = np.repeat([0, 1], [50, 20])
    placed = canonical_placement(target, ("bed", "ns"), reference, {"bed": "B", "ns": None},
                                 points, owner)
    assert np.allclose(placed[:50], bed.points[:50] @ G[:3, :3].T + G[:3, 3])
    assert np.isnan(placed[50:]).all()


def test_placement_yardstick_is_perfect_for_same_shapes_and_lower_for_reshaped_ones(pairs):
    same = [p for p in pairs if p.ground_truth is not None]
    refs = [placement_reference(p) for p in same]
    assert all(r is not None and 0.0 <= r.pcp[0.25] <= r.pcp_symmetric[0.25] <= 1.0 for r in refs)
    assert all(r.pcp[0.25] <= r.pcp[0.5] for r in refs)
    # reshaped counterparts: the one-to-one ground truth strays from the canonical place
    assert min(r.pcp[0.25] for r in refs) < 0.95
    assert placement_reference(by_tag(pairs, "common")[0]) is None      # no point ground truth
    bed = put("bed", "bed", (1.6, 2.0, 0.6), (1.0, 1.0), yaw=0.3)
    moved = transformed(bed, planar_motion(2.0, np.array([4.0, 1.0, 0.0])), "B")
    copy = replace(same[0], target=Scene((bed,)), reference=Scene((moved,)), roi_ids=("bed",),
                   matches={"bed": "B"}, eval_points=bed.points, eval_owner=np.zeros(400, int),
                   ground_truth=pseudo_ground_truth(bed, bed.points, moved))
    assert placement_reference(copy).pcp == {0.25: 1.0, 0.5: 1.0}


def test_box_symmetries_depend_on_the_footprint():
    assert len(box_symmetries(np.array([1.6, 2.0, 0.6]))) == 4
    assert len(box_symmetries(np.array([0.5, 0.5, 0.5]))) == 8


def test_deform_moves_members_relative_to_each_other(pairs):
    for p in by_tag(pairs, "deform"):
        a, b = p.roi_ids[:2]
        rel_t = np.linalg.inv(p.target.get(a).matrix_world) @ p.target.get(b).matrix_world
        ra, rb = (p.reference.get(p.matches[i]).matrix_world for i in (a, b))
        rel_r = np.linalg.inv(ra) @ rb
        # the relative pose changed: translation in a's box units, or orientation
        assert not np.allclose(rel_t, rel_r, atol=0.05)


def test_decoy_pairs_hold_a_second_copy(pairs):
    for p in by_tag(pairs, "decoy"):
        group = labels_of(p.target, p.roi_ids)
        ref = labels_of(p.reference)
        assert all(ref[label] >= 2 * n for label, n in group.items())


def test_partial_pairs_miss_or_add_a_member(pairs):
    for p in by_tag(pairs, "partial"):
        group = labels_of(p.target, p.roi_ids)
        missing = [i for i, m in p.matches.items() if m is None]
        if missing:
            assert len(missing) == 1 and p.mappable
            assert np.all(np.isnan(p.ground_truth[:, p.eval_owner == p.roi_ids.index(missing[0])]))
        else:
            # an unmatched object of a member's label stands beside the matched group
            matched = [p.reference.get(m) for m in p.matches.values()]
            beside = [o for o in p.reference.objects if o not in matched
                      and normalise_label(o.label) in group
                      and min(np.min(np.linalg.norm(o.points[:, None, :2] - m.points[None, :, :2],
                                                    axis=2)) for m in matched) <= 1.1]
            assert beside


def test_naming_pairs_rename_reference_labels(pairs):
    for p in by_tag(pairs, "naming"):
        for roi_id, ref_id in p.matches.items():
            tgt, ref = p.target.get(roi_id).label, p.reference.get(ref_id).label
            assert ref != tgt
            assert normalise_label(ref) == normalise_label(tgt)


def test_near_miss_and_none_pairs_share_at_most_one_label(pairs):
    for p in by_tag(pairs, "near-miss") + by_tag(pairs, "none"):
        assert not p.mappable and p.matches == {} and p.ground_truth is None
        shared = set(labels_of(p.target, p.roi_ids)) & set(labels_of(p.reference))
        assert len(shared) <= 1
    for p in by_tag(pairs, "near-miss"):
        # exactly one object of the group's labels is left: the surviving member
        group = set(labels_of(p.target, p.roi_ids))
        assert sum(normalise_label(o.label) in group for o in p.reference.objects) == 1


def test_context_perturbation_keeps_what_stands_on_objects_with_them():
    room = ROOMS[0]
    assert support_of(room.objects) == {"lamp": "ns1"}
    recipe = PairRecipe()
    for seed in range(12):
        out = {o.id: o for o in perturb_context(room.objects, {"bed"}, set(),
                                                np.random.default_rng(seed), recipe)}
        assert "bed" in out and np.array_equal(out["bed"].points, room.get("bed").points)
        assert ("lamp" in out) == ("ns1" in out)
        if "ns1" in out:   # the lamp moved exactly as its nightstand did
            T = out["ns1"].matrix_world @ np.linalg.inv(room.get("ns1").matrix_world)
            assert np.allclose(out["lamp"].matrix_world, T @ room.get("lamp").matrix_world)
        for oid, o in out.items():
            if oid not in ("bed", "lamp"):
                shift = np.linalg.norm(o.centroid[:2] - room.get(oid).centroid[:2])
                assert 0 < shift < 0.05 * np.sqrt(2) + 0.2   # jittered, never far
    # a kept lamp keeps its nightstand
    for seed in range(12):
        out = {o.id for o in perturb_context(room.objects, {"lamp"}, set(),
                                             np.random.default_rng(seed), recipe)}
        assert "ns1" in out


def test_common_group_pairs_transplant_the_group(pairs):
    for p in by_tag(pairs, "common"):
        assert p.mappable and p.ground_truth is None
        assert p.reference.name.split(":")[0] != p.target.name
        for roi_id, ref_id in p.matches.items():
            assert normalise_label(p.reference.get(ref_id).label) == \
                normalise_label(p.target.get(roi_id).label)


def test_select_group_takes_nearest_neighbours():
    room = ROOMS[0]
    rng = np.random.default_rng(0)
    groups = [select_group(room, rng, PairRecipe()) for _ in range(20)]
    assert sum(g is not None for g in groups) >= 10   # None: a seed with no neighbour in 2.5 m
    for group in (g for g in groups if g is not None):
        assert 2 <= len(group) <= 4 and len(set(group)) == len(group)
        seed = room.get(group[0]).centroid
        inside = max(np.linalg.norm(room.get(g).centroid - seed) for g in group)
        outside = [np.linalg.norm(o.centroid - seed) for o in room.objects if o.id not in group]
        assert inside <= min(outside) + 1e-9


def test_most_similar_room_compares_label_histograms():
    assert most_similar_room(ROOMS[0], ROOMS).name == "bedroom B"
    assert most_similar_room(ROOMS[2], ROOMS).name in {"bedroom A", "bedroom B"}


def test_floor_grid_free_positions_keep_clearance():
    room = ROOMS[0]
    ring = room.corners[:4, :2]
    grid = FloorGrid.of(ring, room.objects, 0.1)
    rng = np.random.default_rng(1)
    for _ in range(10):
        xy = grid.free_position(0.5, rng)
        assert xy is not None
        for o in room.objects:
            assert np.min(np.linalg.norm(o.points[:, :2] - xy, axis=1)) >= 0.5 - 0.1
        assert 0.4 <= xy[0] <= 5.6 and 0.4 <= xy[1] <= 4.6
    assert grid.collides(room.get("bed"))       # it is occupied by itself
    assert grid.free_position(4.0, rng) is None


def test_finish_reference_renames_and_moves():
    room = ROOMS[2]
    G = planar_motion(0.5, np.array([1.0, 2.0, 0.0]), mirror=True)
    ref, renamed = finish_reference(list(room.objects), room.corners, G,
                                    np.random.default_rng(0), "x")
    assert sorted(renamed) == sorted(room.ids)
    sofa = ref.get(renamed["sofa"])
    assert np.allclose(sofa.points, room.get("sofa").points @ G[:3, :3].T + G[:3, 3])
    assert np.linalg.det(sofa.matrix_world[:3, :3]) < 0
