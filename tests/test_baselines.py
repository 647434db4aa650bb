"""The object-level baselines and the hand-crafted field on hand-built rooms."""
from collections import Counter

import numpy as np
import pytest

from core.estimator import Estimator
from core.evaluate.baselines import (
    RigidLabelMatcher,
    SceneGraphMatcher,
    connected_subsets,
    equal_cost_assignments,
    jaccard,
    relation_graph,
    rigid_icp,
    summarise,
)
from core.field.handcrafted import HandcraftedField
from core.geometry.rigid import fit_similarity
from core.geometry.rigid import planar_rotation as yaw_matrix
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene
from core.scene.scene import Scene, SceneObject


def box_object(oid, label, center, size, yaw=0.0, n=300, seed=0):
    """Surface points of an upright box standing on z = center[2] - size[2] / 2."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-0.5, 0.5, (n, 3))
    face = rng.integers(0, 3, n)
    u[np.arange(n), face] = np.sign(rng.uniform(-1, 1, n)) * 0.5
    R = np.eye(3)
    R[:2, :2] = yaw_matrix(yaw)
    M = np.eye(4)
    M[:3, :3] = R @ np.diag(size)
    M[:3, 3] = center
    return SceneObject(oid, label, u @ M[:3, :3].T + M[:3, 3], M)


def bedroom():
    objs = [box_object("bed", "Bed", [0, 0, 0.25], [2.0, 1.6, 0.5], seed=1),
            box_object("ns_l", "nightstand", [-0.2, 1.15, 0.25], [0.5, 0.5, 0.5], seed=2),
            box_object("ns_r", "nightstand", [-0.2, -1.15, 0.25], [0.5, 0.5, 0.5], seed=3),
            box_object("lamp", "lamp", [-0.2, 1.15, 0.7], [0.2, 0.2, 0.4], seed=4),
            box_object("desk", "desk", [2.5, 2.0, 0.375], [1.2, 0.6, 0.75], seed=5),
            box_object("chair", "chair", [2.5, 1.4, 0.45], [0.5, 0.5, 0.9], seed=6),
            box_object("wardrobe", "wardrobe", [3.0, -1.5, 1.0], [1.0, 0.6, 2.0], seed=7)]
    return Scene(tuple(objs), name="bedroom")


def moved(scene, yaw, t, mirror, prefix="R_"):
    """The scene under a rigid motion about +Z, mirrored in x first when ``mirror``."""
    G = np.eye(4)
    G[:2, :2] = yaw_matrix(yaw) @ (np.diag([-1.0, 1.0]) if mirror else np.eye(2))
    G[:3, 3] = t
    objs = [SceneObject(prefix + o.id, o.label, o.points @ G[:3, :3].T + G[:3, 3],
                        G @ o.matrix_world) for o in scene.objects]
    return Scene(tuple(objs), name="moved"), G


def apply_G(G, pts):
    return pts @ G[:3, :3].T + G[:3, 3]


ROI = ["bed", "ns_l", "ns_r", "lamp"]   # the lamp tells the two nightstands apart


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("method", [RigidLabelMatcher(), SceneGraphMatcher()],
                         ids=["rigid", "graph"])
def test_baselines_map_a_moved_copy(method, mirror):
    target = bedroom()
    ref, G = moved(target, yaw=0.7, t=[4.0, -2.0, 0.0], mirror=mirror)
    est = method.estimate(target, ref, ROI)
    assert est.status == "mapped"
    smap = est.maps[0]
    assert smap.matches == {"bed": "R_bed", "ns_l": "R_ns_l", "ns_r": "R_ns_r",
                            "lamp": "R_lamp"}
    pts = np.concatenate([target.get(i).points for i in ROI])
    err = np.linalg.norm(smap.apply(pts) - apply_G(G, pts), axis=1)
    assert np.mean(err <= 0.1) >= 0.95
    assert np.allclose(smap.mapped_points, smap.apply(smap.roi_points))


@pytest.mark.parametrize("method", [RigidLabelMatcher(), SceneGraphMatcher()],
                         ids=["rigid", "graph"])
def test_baselines_report_unmappable_without_shared_labels(method):
    target = bedroom()
    ref = Scene((box_object("t", "toilet", [0, 0, 0.4], [0.4, 0.6, 0.8]),
                 box_object("s", "sink", [1, 0, 0.4], [0.5, 0.4, 0.8])))
    est = method.estimate(target, ref, ROI)
    assert est.status == "unmappable" and est.maps == []
    assert est.roi == ROI


def test_rigid_matcher_rejects_a_poor_fit():
    target = bedroom()
    # same labels, but the nightstands stand 2 m from the bed: no single similarity fits
    ref = Scene((box_object("b", "bed", [0, 0, 0.25], [2.0, 1.6, 0.5]),
                 box_object("n1", "nightstand", [0, 3.5, 0.25], [0.5, 0.5, 0.5]),
                 box_object("n2", "nightstand", [4.0, -3.0, 0.25], [0.5, 0.5, 0.5])))
    est = RigidLabelMatcher().estimate(target, ref, ROI)
    assert est.status == "unmappable"


def test_rigid_matcher_accepts_naming_variants():
    target = bedroom()
    ref, G = moved(target, yaw=-1.2, t=[1.0, 1.0, 0.0], mirror=False)
    names = {"R_bed": "Double Bed.002", "R_ns_l": "NightStand", "R_ns_r": "bedside table"}
    ref = Scene(tuple(SceneObject(o.id, names.get(o.id, o.label), o.points, o.matrix_world)
                      for o in ref.objects))
    est = RigidLabelMatcher().estimate(target, ref, ROI)
    assert est.maps[0].matches == {"bed": "R_bed", "ns_l": "R_ns_l", "ns_r": "R_ns_r",
                            "lamp": "R_lamp"}


def test_fit_similarity_recovers_a_mirrored_similarity():
    rng = np.random.default_rng(0)
    src = rng.normal(size=(5, 3))
    Q = yaw_matrix(0.4) @ np.diag([-1.0, 1.0])
    A = np.eye(3) * 1.3
    A[:2, :2] = 1.3 * Q
    dst = src @ A.T + [1.0, 2.0, 0.5]
    sim = fit_similarity(src, dst, mirror=True)
    assert np.allclose(sim(src), dst, atol=1e-9)
    assert sim.s == pytest.approx(1.3)
    # the proper fit cannot explain a mirror
    assert not np.allclose(fit_similarity(src, dst, mirror=False)(src), dst, atol=1e-3)


def test_rigid_icp_aligns_a_turned_object():
    obj = box_object("b", "bed", [0, 0, 0.25], [2.0, 1.0, 0.5], n=400)
    turned = box_object("b", "bed", [0.1, -0.05, 0.25], [2.0, 1.0, 0.5], yaw=0.15, n=400, seed=9)
    icp = rigid_icp(obj.points, turned.points)
    # corners of the canonical box map onto the turned box's corners
    corners = np.array([[1.0, 0.5, 0.0], [-1.0, -0.5, 0.0]])
    R = np.eye(3)
    R[:2, :2] = yaw_matrix(0.15)
    expected = corners @ R.T + [0.1, -0.05, 0.0]
    assert np.allclose(icp(corners), expected, atol=0.05)


def test_relation_graph_finds_support_and_adjacency():
    scene = bedroom()
    objs = summarise(scene)
    graph = relation_graph(objs)
    idx = {o.id: i for i, o in enumerate(objs)}
    assert graph.edges[(idx["lamp"], idx["ns_l"])] == "supported by"
    assert graph.edges[(idx["ns_l"], idx["lamp"])] == "supports"
    assert graph.edges[(idx["ns_l"], idx["bed"])] == "adjacent"
    assert graph.edges[(idx["desk"], idx["chair"])] == "adjacent"
    assert (idx["bed"], idx["wardrobe"]) not in graph.edges   # 1.5 m apart


def test_connected_subsets_of_a_path():
    objs = summarise(Scene(tuple(box_object(f"o{i}", "box", [i * 0.6, 0, 0.1], [0.2, 0.2, 0.2])
                                 for i in range(4))))
    graph = relation_graph(objs)           # a path o0 - o1 - o2 - o3 (gaps 0.4 m: "near")
    subsets = connected_subsets(graph, 3, limit=100)
    assert set(subsets) == {(0,), (1,), (2,), (3,), (0, 1), (1, 2), (2, 3), (0, 1, 2), (1, 2, 3)}


def test_equal_cost_assignments_lists_every_optimum():
    cost = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    found = {tuple(c) for _, c in equal_cost_assignments(cost, 5)}
    assert found == {(0, 1), (1, 0)}
    tall = np.array([[0.0, 1.0], [0.0, 0.0], [1.0, 1.0]])
    assert [(tuple(r), tuple(c)) for r, c in equal_cost_assignments(tall, 5)] == [((0, 1), (0, 1))]
    assert len(equal_cost_assignments(np.zeros((6, 6)), 5)) == 1      # too large: one optimum


def test_scene_graph_matcher_does_not_depend_on_object_order():
    """Two desk corners with the same relations: the one arranged like the RoI wins,
    however the reference lists its objects (a tie used to go to the first listed)."""
    roi = [box_object("desk", "desk", [0, 0, 0.375], [1.2, 0.6, 0.75], seed=1),
           box_object("chair", "chair", [0, 0.5, 0.45], [0.5, 0.5, 0.9], seed=2)]
    like = [box_object("desk_a", "desk", [5, 0, 0.375], [1.2, 0.6, 0.75], seed=3),
            box_object("chair_a", "chair", [5, 0.5, 0.45], [0.5, 0.5, 0.9], seed=4)]
    unlike = [box_object("desk_b", "desk", [0, 5, 0.375], [1.2, 0.6, 0.75], seed=5),
              box_object("chair_b", "chair", [0.75, 5.45, 0.45], [0.5, 0.5, 0.9], seed=6)]
    target = Scene(tuple(roi))
    found = []
    for objects in (unlike + like, like + unlike, like[::-1] + unlike[::-1]):
        est = SceneGraphMatcher().estimate(target, Scene(tuple(objects)), ["desk", "chair"])
        found.append(est.maps[0].matches)
    assert found == [{"desk": "desk_a", "chair": "chair_a"}] * 3


def test_jaccard_on_multisets():
    assert jaccard(Counter("aab"), Counter("ab")) == pytest.approx(2 / 3)
    assert jaccard(Counter(), Counter()) == 1.0
    assert jaccard(Counter("a"), Counter("b")) == 0.0


def test_handcrafted_field_is_invariant_and_discriminative():
    target = bedroom()
    ref, G = moved(target, yaw=2.1, t=[3.0, 1.0, 0.0], mirror=True)
    field = HandcraftedField()
    kt, _ = build_keypoint_scene(target)
    kr, _ = build_keypoint_scene(ref)
    q = np.array([[0.0, 0.0, 0.6], [-0.2, 1.15, 0.6], [2.5, 1.7, 0.5], [10.0, 10.0, 10.0]])
    dt = field.describe(kt, q)
    dr = field.describe(kr, apply_G(G, q))
    assert dt.shape == (4, field.dim)
    assert np.allclose(np.linalg.norm(dt, axis=1), 1.0, atol=1e-6)
    assert np.allclose(dt, dr, atol=1e-5)            # rigid motion + mirror invariance
    assert dt[3, -1] == pytest.approx(1.0)            # empty neighbourhood: the constant part
    assert float(dt[1] @ dt[2]) < 0.9                 # by the lamp vs by the chair differ


def test_handcrafted_field_maps_a_moved_copy_through_our_estimation():
    target = bedroom()
    ref, G = moved(target, yaw=0.7, t=[4.0, -2.0, 0.0], mirror=True)
    est = Estimator(load_preset(None), field=HandcraftedField()).estimate(target, ref, ROI)
    assert est.status == "mapped"
    assert est.maps[0].matches == {i: "R_" + i for i in ROI}
    pts = np.concatenate([target.get(i).points for i in ROI])
    err = np.linalg.norm(est.maps[0].apply(pts) - apply_G(G, pts), axis=1)
    assert np.mean(err <= 0.1) >= 0.95
