"""Every analogous place: claims, the choice of places, distinct selections, --map-index parsing."""
from __future__ import annotations

import json

import numpy as np
import pytest
from core_fixtures import office_pair

from core import (
    BadInput,
    Estimator,
    SceneMap,
    claim_conflicts,
    claimed_objects,
    distinct_places,
    load_preset,
    parse_map_selection,
    require_distinct_places,
    resolve_map_selection,
)
from core.mapping.places import choose_places, one_per_place, preferred_places_order

ROI = ["Desk", "Chair", "Lamp"]


def a_map(cost: float, **matches: str | None) -> SceneMap:
    return SceneMap(A=np.eye(3), b=np.zeros(3), control_points=np.zeros((0, 3)),
                    displacements=np.zeros((0, 3)), cost=cost, matches=dict(matches))


def test_a_map_claims_its_matched_reference_objects_but_not_outliers():
    assert claimed_objects(a_map(0.1, Desk="Desk 1", Chair=None)) == {"Desk 1"}


def test_choose_places_groups_by_the_seed_claims_and_caps_places_and_members():
    claims = [frozenset(c) for c in ({"D0", "C0"}, {"D1", "C1"}, {"D0"}, {"D0", "C1"}, {"D0", "C0"},
                                      {"D2"}, set(), {"D3"})]
    chosen = choose_places(claims, order=range(len(claims)), per_place=2, max_places=3)
    # 2 joins place 0; 3 overlaps place 0's seed first (not a bridge to place 1) but place 0 is full;
    # 4 too; 5 seeds place 2; 6 claims nothing; 7 would be a fourth place
    assert chosen == [(0, 0), (1, 1), (2, 0), (5, 2)]


def test_distinct_places_keeps_the_cheapest_map_of_each_place_under_the_threshold():
    maps = [a_map(0.5, Desk="D1", Chair="C1"), a_map(0.1, Desk="D0", Chair="C0"),
            a_map(0.3, Desk="D0", Chair="C1"), a_map(0.7, Desk="D2", Chair="C2"),
            a_map(2.0, Desk="D3", Chair="C3")]
    assert [m.cost for m in distinct_places(maps, top_k=5, rho_valid=1.0)] == [0.1, 0.5, 0.7]
    assert [m.cost for m in distinct_places(maps, top_k=2, rho_valid=1.0)] == [0.1, 0.5]


def test_distinct_places_put_a_full_match_before_a_cheaper_partial_one():
    partial, full = a_map(0.2, Desk="D0", Chair=None), a_map(0.6, Desk="D1", Chair="C1")
    assert distinct_places([partial, full], top_k=5, rho_valid=1.0) == [full, partial]
    assert distinct_places([partial, full], top_k=1, rho_valid=1.0) == [full]
    assert distinct_places([partial, full], top_k=5, rho_valid=0.5) == [partial]


def test_conflicting_selection_is_refused_with_both_maps_and_the_shared_object():
    maps = [a_map(0.1, Desk="D0", Chair="C0"), a_map(0.2, Desk="D1"), a_map(0.3, Desk="D0", Chair="C0")]
    assert claim_conflicts(maps, [0, 1, 2])[0].objects == ("C0", "D0")
    require_distinct_places(maps, [0, 1])
    with pytest.raises(BadInput, match=r"map 1 and map 3 both claim 'C0', 'D0'"):
        require_distinct_places(maps, [1, 0, 2])
    with pytest.raises(BadInput, match=r"^--map-index 0 and --map-index 2 "):
        require_distinct_places(maps, [0, 2], name=lambda i: f"--map-index {i}")


@pytest.mark.parametrize("text, limit, expected", [("all", 3, None), (" ALL ", 1, None), ("0", 3, (0,)),
                                                   ("0,2, 1", 3, (0, 2, 1))])
def test_map_selection_parses(text, limit, expected):
    assert parse_map_selection(text, limit) == expected


@pytest.mark.parametrize("text, limit, message", [
    ("", 3, "'' is not a map index"), ("-1", 3, "'-1' is not a map index"), ("1,x", 3, "'x'"),
    ("0,0", 3, "map 0 is listed twice"), ("3", 3, r"map 3 can never be found: at most 3 maps are searched"),
    ("1", 1, r"at most 1 map is searched \(--top-k 1\)"),
])
def test_bad_map_selection_is_one_clear_error(text, limit, message):
    with pytest.raises(BadInput, match=message):
        parse_map_selection(text, limit)


def test_map_selection_is_resolved_against_the_maps_found():
    assert resolve_map_selection(None, 3) == (0, 1, 2)
    assert resolve_map_selection((2, 0), 3) == (2, 0)
    with pytest.raises(BadInput, match=r"map 2 is out of range \(2 maps found\)"):
        resolve_map_selection((0, 2), 2)


@pytest.fixture(scope="module")
def office():
    return office_pair()


def test_every_desk_corner_of_the_office_is_found_once_mirrored_or_not(office):
    target, reference, motions = office
    est = Estimator(load_preset()).estimate(target, reference, ROI, top_k=8, places=True)
    assert est.status == "mapped"
    places = sorted(int(next(iter(claimed_objects(m))).split()[-1]) for m in est.maps)
    assert places == [0, 1, 2, 3]
    for m in est.maps:
        k = int(m.matches["Desk"].split()[-1])
        assert m.matches == {name: f"{name} {k}" for name in ROI}
        assert (np.linalg.det(m.A) < 0) == motions[k].mirror
        error = np.linalg.norm(m.mapped_points - motions[k].apply(m.roi_points), axis=1)
        assert np.mean(error < 0.1) >= 0.9
    require_distinct_places(est.maps, range(len(est.maps)))
    assert [m.cost for m in est.maps] == sorted(m.cost for m in est.maps)


def test_places_are_capped_by_top_k_and_plain_top_k_repeats_a_place(office):
    target, reference, _ = office
    estimator = Estimator(load_preset())
    two = estimator.estimate(target, reference, ROI, top_k=2, places=True)
    assert len(two.maps) == 2 and not claim_conflicts(two.maps, [0, 1])
    # plain top-K ranks variants of a place after the other places (the reverse cost), but
    # asked for more maps than there are places it repeats one: why places mode exists
    plain = estimator.estimate(target, reference, ROI, top_k=6)
    assert len(plain.maps) > 4 and claim_conflicts(plain.maps, range(len(plain.maps)))


def test_cli_places_flag_gives_the_api_maps(office, tmp_path):
    from core_fixtures import run_core

    from core.scene.scene import scene_to_json

    target, reference, _ = office
    (tmp_path / "T.json").write_text(json.dumps(scene_to_json(target)))
    (tmp_path / "R.json").write_text(json.dumps(scene_to_json(reference)))
    done = run_core("estimate", "--target", tmp_path / "T.json", "--reference", tmp_path / "R.json",
                    "--roi", ",".join(ROI), "--top-k", "8", "--places", "--out", tmp_path / "out.json")
    assert done.returncode == 0, done.stderr
    api = Estimator(load_preset()).estimate(target, reference, ROI, top_k=8, places=True)
    assert [m["matches"] for m in json.loads((tmp_path / "out.json").read_text())["maps"]] == \
        [m.matches for m in api.maps]


def test_distinct_places_follow_the_ranking_and_skip_invalid_maps():
    def scene_map(cost: float, claim: str) -> SceneMap:
        return SceneMap(A=np.eye(3), b=np.zeros(3), control_points=np.zeros((0, 3)),
                        displacements=np.zeros((0, 3)), cost=cost, matches={"Desk": claim})

    a, b, c = scene_map(0.5, "d1"), scene_map(0.6, "d2"), scene_map(2.0, "d3")
    assert distinct_places([a, b, c], 3, 1.0) == [a, b]
    assert distinct_places([a, b, c], 3, 1.0, rank=[0.9, 0.7, 0.1]) == [b, a]
    assert distinct_places([a, b, c], 1, 1.0, rank=[0.9, 0.7, 0.1]) == [b]


def test_one_per_place_keeps_the_given_order_so_a_settled_near_tie_leads_its_place():
    """The every-place search settles near ties both ways on every valid map in the preferred
    order (``preferred_places_order``), then keeps one map per place in the order it was left:
    a mirror image moved to the front replaces its place's other handedness."""
    first, mirror = a_map(0.30, Desk="D0", Chair="C0"), a_map(0.31, Desk="D0", Chair="C0")
    other, partial = a_map(0.50, Desk="D1", Chair="C1"), a_map(0.10, Desk="D2", Chair=None)
    invalid = a_map(3.0, Desk="D3", Chair="C3")
    maps = [partial, other, mirror, first, invalid]
    order = preferred_places_order(maps, rho_valid=1.0)
    assert [maps[i] for i in order] == [first, mirror, other, partial]
    assert one_per_place([first, mirror, other, partial], top_k=8) == [first, other, partial]
    assert one_per_place([mirror, first, other, partial], top_k=8) == [mirror, other, partial]
    assert one_per_place([mirror, first, other, partial], top_k=2) == [mirror, other]
    assert distinct_places(maps, top_k=8, rho_valid=1.0) == [first, other, partial]
