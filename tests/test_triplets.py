"""Training triplets (S, S+, S-) and their paired query points (paper §3.2.1, supp. A.1)."""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import cKDTree

from core.data.procedural import generate_room
from core.data.shapes import Shape, ShapeLibrary, box_size, place_shape, to_canonical
from core.scene.scene import Scene, SceneObject
from core.field.descriptor import DescriptorField, load_field
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene
from core.train.triplets import (
    GRID,
    HARD_TRANSLATION,
    HARD_YAW,
    Triplet,
    context_focus,
    make_triplet,
    mirror_about,
    perturb_context,
    perturb_poses,
    triplet_stream,
)


@pytest.fixture(scope="module")
def shapes() -> ShapeLibrary:
    return ShapeLibrary.primitives()


@pytest.fixture(scope="module")
def room(shapes) -> Scene:
    return generate_room("living", np.random.default_rng(2), shapes)


@pytest.fixture(scope="module")
def triplet(room, shapes) -> Triplet:
    return make_triplet(room, shapes, np.random.default_rng(0), n_queries=400)


def _surface_count(t: Triplet) -> int:
    return len(t.queries) // 2


def test_triplet_arrays(triplet, room):
    assert triplet.queries.shape == triplet.queries_pos.shape == (400, 3)
    assert triplet.query_objects.shape == (400,)
    assert triplet.query_objects.min() >= 0 and triplet.query_objects.max() < len(room.objects)
    assert triplet.anchor is room
    for scene in (triplet.positive, triplet.negative):
        assert scene.ids == room.ids and [o.label for o in scene.objects] == [o.label for o in room.objects]
        np.testing.assert_array_equal(scene.corners, room.corners)


def test_positive_swaps_shapes_in_the_same_boxes(triplet, room):
    changed = 0
    for a, p in zip(room.objects, triplet.positive.objects):
        np.testing.assert_array_equal(p.matrix_world, a.matrix_world)
        assert len(p.points) == len(a.points)
        canonical = to_canonical(p.points, p.matrix_world)
        assert np.all(np.abs(canonical) <= 0.5 + 1e-9)
        changed += not np.allclose(np.sort(canonical, axis=0), np.sort(to_canonical(a.points, a.matrix_world), axis=0))
    assert changed >= len(room.objects) // 2


def test_positive_draws_among_the_nearest_aspects(room, shapes):
    """With K = 1 every object gets the model closest to its box's proportions."""
    t = make_triplet(room, shapes, np.random.default_rng(1), k=1)
    for a, p in zip(room.objects, t.positive.objects):
        nearest = shapes.nearest(a.label, box_size(a.matrix_world), k=1)[0]
        tree = cKDTree(nearest.points)
        distance, _ = tree.query(to_canonical(p.points, p.matrix_world))
        assert distance.max() < 1e-9, a.id


def test_negative_adds_bounded_planar_pose_noise(triplet, room):
    for a, n in zip(room.objects, triplet.negative.objects):
        shift = n.matrix_world[:3, 3] - a.matrix_world[:3, 3]
        assert np.all(np.abs(shift[:2]) <= 0.5) and shift[2] == pytest.approx(0.0)
        turn = n.matrix_world[:3, :3] @ np.linalg.inv(a.matrix_world[:3, :3])
        np.testing.assert_allclose(turn[2], [0, 0, 1], atol=1e-12)
        angle = np.arctan2(turn[1, 0], turn[0, 0])
        assert abs(angle) <= np.pi / 2 + 1e-12
        np.testing.assert_allclose(turn @ turn.T, np.eye(3), atol=1e-12)
        # the object moved rigidly: same canonical points, the box frame moved with them
        np.testing.assert_allclose(to_canonical(n.points, n.matrix_world), to_canonical(a.points, a.matrix_world),
                                   atol=1e-9)
    moved = [np.linalg.norm(n.matrix_world[:2, 3] - a.matrix_world[:2, 3]) for a, n in zip(room.objects, triplet.negative.objects)]
    assert np.mean(moved) > 0.1


def test_perturbation_scale_is_a_parameter(room):
    matrices = np.stack([o.matrix_world for o in room.objects])
    still = perturb_poses(room, matrices, np.random.default_rng(0), translation=0.0, yaw=0.0)
    for a, n in zip(room.objects, still.objects):
        np.testing.assert_allclose(n.points, a.points, atol=1e-12)


def test_context_triplet_keeps_the_focus_object_and_changes_its_surroundings(room, shapes):
    t = make_triplet(room, shapes, np.random.default_rng(3), n_queries=64, context_share=1.0)
    focus = int(t.query_objects[0])
    assert np.all(t.query_objects == focus)
    kept = {o.id: o for o in t.negative.objects}
    np.testing.assert_array_equal(kept[room.objects[focus].id].points, room.objects[focus].points)
    others = [o for o in room.objects if o.id != room.objects[focus].id]
    removed = [o for o in others if o.id not in kept]
    moved = [o for o in others if o.id in kept and not np.allclose(kept[o.id].points, o.points)]
    assert len(removed) + len(moved) == len(others) and removed and moved
    # the focus object has a neighbour within the field's radius, so the change is visible
    pts = room.objects[focus].points
    assert min(np.min(np.linalg.norm(pts[:, None] - o.points[None], axis=2)) for o in others) < 0.75


def test_context_perturbation_removes_with_the_given_probability(room):
    matrices = np.stack([o.matrix_world for o in room.objects])
    assert len(perturb_context(room, matrices, 0, np.random.default_rng(0), remove=1.0).objects) == 1
    whole = perturb_context(room, matrices, 0, np.random.default_rng(0), remove=0.0)
    assert whole.ids == room.ids


def test_no_focus_without_neighbours(shapes):
    lone = Scene((SceneObject("a", "chair", np.random.default_rng(0).uniform(0, 0.4, (50, 3))),
                  SceneObject("b", "chair", np.random.default_rng(1).uniform(5, 5.4, (50, 3)))))
    assert context_focus(lone, np.random.default_rng(0)) is None


def test_paper_triplets_by_default(room, shapes):
    t = make_triplet(room, shapes, np.random.default_rng(3), n_queries=64)
    assert t.negative.ids == room.ids and len(set(t.query_objects.tolist())) > 1


def test_grid_queries_are_cells_of_the_owner_box_and_coincide(triplet, room):
    s = _surface_count(triplet)
    grid, grid_pos, owners = triplet.queries[s:], triplet.queries_pos[s:], triplet.query_objects[s:]
    np.testing.assert_array_equal(grid, grid_pos)
    for q, i in zip(grid, owners):
        c = to_canonical(q[None], room.objects[i].matrix_world)[0]
        cell = (c + 0.5) * GRID - 0.5
        np.testing.assert_allclose(cell, np.round(cell), atol=1e-9)
        assert np.all(np.abs(c) < 0.5)


def test_surface_queries_are_near_the_surfaces_and_paired(triplet, room):
    s = _surface_count(triplet)
    owners = triplet.query_objects[:s]
    for q, q_pos, i in zip(triplet.queries[:s], triplet.queries_pos[:s], owners):
        anchor_distance = np.linalg.norm(room.objects[i].points - q, axis=1).min()
        positive_distance = np.linalg.norm(triplet.positive.objects[i].points - q_pos, axis=1).min()
        assert anchor_distance < 0.2 and positive_distance < 0.2
    offsets = [np.linalg.norm(room.objects[i].points - q, axis=1).min() for q, i in zip(triplet.queries[:s], owners)]
    assert 0.01 < np.median(offsets) < 0.08


def _single_shape_library(points: np.ndarray, labels: list[str]) -> ShapeLibrary:
    return ShapeLibrary(Shape(label, points, np.ones(3), "test", "test", "test") for label in labels)


def test_identical_shapes_match_point_to_point():
    """When S+ has the very same points, the Hungarian matching pairs each point with itself."""
    rng = np.random.default_rng(5)
    canonical = rng.uniform(-0.5, 0.5, (48, 3))
    library = _single_shape_library(canonical, ["chair", "table"])
    objects = []
    for k, (label, xy) in enumerate([("chair", (0.0, 0.0)), ("table", (2.0, 1.0))]):
        points, matrix = place_shape(library.shapes_for(label)[0], np.array([0.5, 0.6, 0.9]), xy, 0.4 * k,
                                     n_points=48)
        objects.append(SceneObject(f"{label}.001", label, points, matrix))
    scene = Scene(tuple(objects), None, "pair")
    t = make_triplet(scene, library, rng, n_queries=64, match_points=48)
    np.testing.assert_allclose(t.queries, t.queries_pos, atol=1e-9)
    for a, p in zip(scene.objects, t.positive.objects):
        np.testing.assert_allclose(p.points, a.points, atol=1e-12)


def test_shuffled_jittered_copy_is_matched_to_its_counterparts():
    """S+ holds the same surface samples, jittered and in another order: the matching recovers the pairs."""
    rng = np.random.default_rng(6)
    canonical = rng.uniform(-0.5, 0.5, (40, 3))
    copy = (canonical + rng.normal(0.0, 0.002, canonical.shape))[rng.permutation(40)]
    points, matrix = place_shape(Shape("box", canonical, np.ones(3), "a", "t", "t"), np.array([1.0, 2.0, 0.5]),
                                 (1.0, 1.0), 0.7, n_points=40)
    scene = Scene((SceneObject("box.001", "box", points, matrix),), None, "shuffled")
    library = ShapeLibrary([Shape("box", copy, np.ones(3), "b", "t", "t")])
    t = make_triplet(scene, library, rng, n_queries=60, match_points=40, near_surface=0.0, surface_share=1.0)
    gap = np.linalg.norm(to_canonical(t.queries_pos, matrix) - to_canonical(t.queries, matrix), axis=1)
    assert gap.max() < 0.02
    nearest_pair = cKDTree(canonical).query(canonical, k=2)[0][:, 1].min()
    assert nearest_pair > 0.02          # so a wrong pairing would show


def test_triplets_are_reproducible(room, shapes):
    a = make_triplet(room, shapes, np.random.default_rng(9))
    b = make_triplet(room, shapes, np.random.default_rng(9))
    np.testing.assert_array_equal(a.queries, b.queries)
    np.testing.assert_array_equal(a.queries_pos, b.queries_pos)
    for x, y in zip(a.negative.objects, b.negative.objects):
        np.testing.assert_array_equal(x.points, y.points)


def test_objects_without_a_box_frame_are_rejected(shapes):
    scene = Scene((SceneObject("chair.001", "chair", np.zeros((5, 3))),), None, "no boxes")
    with pytest.raises(ValueError, match="chair.001"):
        make_triplet(scene, shapes, np.random.default_rng(0))


def test_labels_without_shapes_keep_their_points(shapes):
    points, matrix = place_shape(shapes.shapes_for("chair")[0], np.array([0.5, 0.5, 0.9]), (0, 0), 0.0)
    scene = Scene((SceneObject("thing.001", "gizmo", points, matrix),), None, "unknown label")
    t = make_triplet(scene, shapes, np.random.default_rng(0), n_queries=8)
    np.testing.assert_array_equal(t.positive.objects[0].points, points)


def test_stream_draws_from_all_scenes(shapes):
    scenes = [generate_room(kind, np.random.default_rng(k), shapes) for k, kind in enumerate(("office", "bathroom"))]
    names = {t.anchor.name for t in itertools.islice(triplet_stream(scenes, shapes, seed=0, n_queries=16), 12)}
    assert len(names) == 2
    first = next(triplet_stream(scenes, shapes, seed=3, n_queries=16))
    again = next(triplet_stream(scenes, shapes, seed=3, n_queries=16))
    np.testing.assert_array_equal(first.queries, again.queries)
    with pytest.raises(ValueError):
        next(triplet_stream([], shapes, seed=0))


def test_positive_jitter_moves_objects_and_their_counterparts_together(room, shapes):
    """S+ rearranged by small pose noise: each counterpart keeps its place in its owner's box."""
    plain = make_triplet(room, shapes, np.random.default_rng(5), n_queries=200)
    jit = make_triplet(room, shapes, np.random.default_rng(5), n_queries=200,
                       positive_translation=0.2, positive_yaw=np.radians(20.0))
    np.testing.assert_array_equal(plain.queries, jit.queries)
    assert jit.positive.ids == plain.positive.ids
    shifts = []
    for i, (a, b) in enumerate(zip(plain.positive.objects, jit.positive.objects)):
        rows = jit.query_objects == i
        np.testing.assert_allclose(to_canonical(plain.queries_pos[rows], a.matrix_world),
                                   to_canonical(jit.queries_pos[rows], b.matrix_world), atol=1e-9)
        np.testing.assert_allclose(to_canonical(a.points, a.matrix_world),
                                   to_canonical(b.points, b.matrix_world), atol=1e-9)
        shifts.append(np.abs(b.matrix_world[:2, 3] - a.matrix_world[:2, 3]))
    assert 0.02 < np.max(shifts) <= 0.2
    np.testing.assert_allclose(jit.negative.objects[0].points, plain.negative.objects[0].points)


def _hard_triplets(room, shapes, count: int) -> list[Triplet]:
    rng = np.random.default_rng(11)
    return [make_triplet(room, shapes, rng, n_queries=64, hard_share=1.0) for _ in range(count)]


def test_hard_share_zero_keeps_the_paper_stream(room, shapes):
    """Without hard triplets the random stream (and so earlier runs) is unchanged."""
    a = make_triplet(room, shapes, np.random.default_rng(4), n_queries=64)
    b = make_triplet(room, shapes, np.random.default_rng(4), n_queries=64, hard_share=0.0)
    np.testing.assert_array_equal(a.queries, b.queries)
    for x, y in zip(a.negative.objects, b.negative.objects):
        np.testing.assert_array_equal(x.points, y.points)


def test_rearranged_hard_negative_moves_every_object_a_little(room, shapes):
    kinds = set()
    for t in _hard_triplets(room, shapes, 12):
        if len(set(t.query_objects.tolist())) == 1:        # a mirrored one
            kinds.add("mirrored")
            continue
        kinds.add("rearranged")
        assert t.negative.ids == room.ids
        for a, n in zip(room.objects, t.negative.objects):
            shift = np.abs(n.matrix_world[:2, 3] - a.matrix_world[:2, 3])
            assert np.all(shift <= HARD_TRANSLATION + 1e-9)
            turn = np.arctan2(*(n.matrix_world[:2, :2] @ np.linalg.inv(a.matrix_world[:2, :2]))[::-1, 0])
            assert abs(turn) <= HARD_YAW + 1e-9
    assert kinds == {"rearranged", "mirrored"}


def test_mirror_keeps_the_focus_box_and_reflects_the_rest(room):
    matrices = np.stack([o.matrix_world for o in room.objects])
    focus = context_focus(room, np.random.default_rng(0))
    mirrored = mirror_about(room, matrices, focus)
    centre, normal = matrices[focus, :3, 3], matrices[focus, :3, 0] / np.linalg.norm(matrices[focus, :3, 0])
    np.testing.assert_allclose(mirrored.objects[focus].matrix_world[:3, 3], centre, atol=1e-12)
    for a, m in zip(room.objects, mirrored.objects):
        # a reflection: distances kept, signed distance to the plane negated
        np.testing.assert_allclose((m.points - centre) @ normal, -((a.points - centre) @ normal), atol=1e-9)
        np.testing.assert_allclose(np.linalg.det(m.matrix_world[:3, :3]), -np.linalg.det(a.matrix_world[:3, :3]))
    np.testing.assert_allclose(mirror_about(mirrored, np.stack([o.matrix_world for o in mirrored.objects]),
                                            focus).objects[0].points, room.objects[0].points, atol=1e-9)


def test_mirrored_negative_is_the_field_at_the_mirror_image(room):
    """The field cannot tell a whole scene from its mirror image, so the mirrored negative at
    q is the original field at q's reflection: the other side of the focus object."""
    matrices = np.stack([o.matrix_world for o in room.objects])
    focus = context_focus(room, np.random.default_rng(0))
    mirrored = mirror_about(room, matrices, focus)
    field = DescriptorField(load_field(load_preset("untrained").field_path))
    centre, normal = matrices[focus, :3, 3], matrices[focus, :3, 0] / np.linalg.norm(matrices[focus, :3, 0])
    q = room.objects[focus].points[:20] + 0.01
    reflected = q - 2.0 * ((q - centre) @ normal)[:, None] * normal
    kp_room, _ = build_keypoint_scene(room, 50)
    kp_mirror, _ = build_keypoint_scene(mirrored, 50)
    np.testing.assert_allclose(field.describe(kp_mirror, q), field.describe(kp_room, reflected), atol=2e-5)
