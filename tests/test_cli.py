"""``python -m core``: the contract's verbs on real files, and every bad-input case (docs/formats.md §1-4)."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
from core_fixtures import run_core

from core.scene.scene import parse_id_list, scene_to_json

HAND_WRITTEN = {
    "format": "scene-analogy.scene/1",
    "name": "tiny",
    "objects": [
        {"id": "Sofa.001", "label": "Couch", "points": [[1.2, 0.4, 0.3], [1.3, 0.5, 0.4]],
         "matrix_world": [[1, 0, 0, 1.2], [0, 1, 0, 0.4], [0, 0, 1, 0], [0, 0, 0, 1]]},
        {"id": "Table", "label": "coffee table", "points": [[2.0, 1.0, 0.4]], "extra": "ignored"},
    ],
}


def write(path, data) -> str:
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return str(path)


@pytest.fixture(scope="module")
def files(tmp_path_factory, pair):
    d = tmp_path_factory.mktemp("cli")
    target, reference, motion = pair
    t = write(d / "T.json", scene_to_json(target))
    r = write(d / "R.json", scene_to_json(reference))
    out = d / "RESULT.json"
    res = run_core("estimate", "--target", t, "--reference", r, "--roi", "Desk,Chair,Lamp",
                   "--top-k", "2", "--out", out)
    assert res.returncode == 0, res.stderr
    return d, t, r, out, motion


def test_estimate_writes_contract_result(files):
    d, t, r, out, motion = files
    data = json.loads(out.read_text())
    assert data["format"] == "scene-analogy.result/1" and data["status"] == "mapped"
    assert data["roi"] == ["Desk", "Chair", "Lamp"]
    m = data["maps"][0]
    assert m["matches"] == {"Desk": "ref_Desk", "Chair": "ref_Chair", "Lamp": "ref_Lamp"}
    roi, mapped = np.array(m["roi_points"]), np.array(m["mapped_points"])
    assert np.mean(np.linalg.norm(mapped - motion.apply(roi), axis=1) < 0.1) >= 0.95
    assert set(data["timing_s"]) >= {"features", "affine", "local", "total"}
    assert np.array(m["affine"]["A"]).shape == (3, 3)
    costs = [x["cost"] for x in data["maps"]]
    assert costs == sorted(costs)


def test_estimate_is_deterministic(files):
    d, t, r, out, _ = files
    out2 = d / "again.json"
    assert run_core("estimate", "--target", t, "--reference", r, "--roi", "Desk,Chair,Lamp",
                    "--top-k", "2", "--out", out2).returncode == 0
    a, b = json.loads(out.read_text()), json.loads(out2.read_text())
    a.pop("timing_s"), b.pop("timing_s")
    assert a == b


def test_apply_reproduces_mapped_points_and_open_space(files):
    d, _, _, out, motion = files
    data = json.loads(out.read_text())
    roi = data["maps"][0]["roi_points"]
    free = [[3.0, 3.0, 1.0], [5.5, 4.5, 0.2]]
    pts = write(d / "P.json", {"points": roi + free})
    q = d / "Q.json"
    res = run_core("apply", "--result", out, "--points", pts, "--out", q)
    assert res.returncode == 0, res.stderr
    mapped = np.array(json.loads(q.read_text())["points"])
    np.testing.assert_allclose(mapped[:len(roi)], data["maps"][0]["mapped_points"], atol=1e-9)
    assert np.linalg.norm(mapped[len(roi):] - motion.apply(np.array(free)), axis=1).max() < 0.2
    empty = write(d / "E.json", {"points": []})
    assert run_core("apply", "--result", out, "--points", empty, "--out", d / "EQ.json").returncode == 0
    assert json.loads((d / "EQ.json").read_text()) == {"points": []}


def test_hand_written_scene_runs(tmp_path):
    t = write(tmp_path / "t.json", HAND_WRITTEN)
    res = run_core("estimate", "--target", t, "--reference", t, "--roi", "Sofa.001",
                   "--out", tmp_path / "o.json")
    assert res.returncode == 0, res.stderr
    data = json.loads((tmp_path / "o.json").read_text())
    assert data["status"] in ("mapped", "unmappable")
    if data["status"] == "mapped":
        assert data["maps"][0]["matches"]["Sofa.001"] == "Sofa.001"


def test_labels_verb():
    res = run_core("labels")
    assert res.returncode == 0
    data = json.loads(res.stdout)
    assert "sofa" in data["vocabulary"] and data["synonyms"]["couch"] == "sofa"


def test_unknown_label_is_a_warning(tmp_path):
    scene = json.loads(json.dumps(HAND_WRITTEN))
    scene["objects"][1]["label"] = "gizmo"
    t = write(tmp_path / "t.json", scene)
    res = run_core("estimate", "--target", t, "--reference", t, "--roi", "Sofa.001",
                   "--out", tmp_path / "o.json")
    assert res.returncode == 0, res.stderr
    warnings = json.loads((tmp_path / "o.json").read_text())["warnings"]
    assert "label 'gizmo' of object 'Table' is not in the vocabulary; treated as 'other'" in warnings


def _obj(**overrides):
    base = {"id": "A", "label": "chair", "points": [[0.0, 0.0, 0.0]]}
    base.update(overrides)
    return {k: v for k, v in base.items() if v is not ...}


BAD_SCENES = [
    ("wrong format", {"format": "scene/0", "objects": []}, "'format'"),
    ("missing format", {"objects": []}, "'format'"),
    ("objects missing", {"format": "scene-analogy.scene/1"}, "'objects'"),
    ("missing id", {"format": "scene-analogy.scene/1", "objects": [_obj(id=...)]}, "'id'"),
    ("missing label", {"format": "scene-analogy.scene/1", "objects": [_obj(label=...)]}, "object 'A': 'label'"),
    ("missing points", {"format": "scene-analogy.scene/1", "objects": [_obj(points=...)]}, "object 'A': 'points' is missing"),
    ("empty points", {"format": "scene-analogy.scene/1", "objects": [_obj(points=[])]}, "object 'A': 'points' is empty"),
    ("short point", {"format": "scene-analogy.scene/1", "objects": [_obj(points=[[0, 1]])]}, "object 'A': 'points'[0]"),
    ("string coordinate", {"format": "scene-analogy.scene/1", "objects": [_obj(points=[[0, "1", 2]])]}, "object 'A'"),
    ("non-finite", '{"format": "scene-analogy.scene/1", "objects": [{"id": "A", "label": "chair", "points": [[0, NaN, 0]]}]}', "non-finite"),
    ("infinite", '{"format": "scene-analogy.scene/1", "objects": [{"id": "A", "label": "chair", "points": [[0, 1e999, 0]]}]}', "object 'A'"),
    ("duplicate id", {"format": "scene-analogy.scene/1", "objects": [_obj(), _obj()]}, "object 'A': duplicate id"),
    ("bad matrix", {"format": "scene-analogy.scene/1", "objects": [_obj(matrix_world=[[1, 0], [0, 1]])]}, "object 'A': 'matrix_world'"),
    ("bad corners", {"format": "scene-analogy.scene/1", "corners": [[0, 0]], "objects": [_obj()]}, "'corners'"),
    ("not json", "{not json", "not valid JSON"),
    ("top level list", [], "top level"),
]


@pytest.mark.parametrize("name,content,needle", BAD_SCENES, ids=[b[0] for b in BAD_SCENES])
def test_bad_scene_exits_2_with_one_line_and_no_output(tmp_path, name, content, needle):
    bad = write(tmp_path / "bad.json", content)
    good = write(tmp_path / "good.json", HAND_WRITTEN)
    out = tmp_path / "out.json"
    res = run_core("estimate", "--target", good, "--reference", bad, "--roi", "Sofa.001", "--out", out)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert "bad.json" in lines[0] and needle in lines[0]
    assert not out.exists() and list(tmp_path.iterdir()) == sorted(tmp_path.iterdir()) and \
        {p.name for p in tmp_path.iterdir()} == {"bad.json", "good.json"}


@pytest.mark.parametrize("args,needle", [
    (["--roi", "Nope"], "object 'Nope'"),
    (["--roi", ""], "no object ids"),
    (["--roi", "Sofa.001", "--top-k", "0"], "--top-k"),
    (["--roi", "Sofa.001", "--preset", "nonexistent"], "no preset named 'nonexistent'"),
])
def test_bad_arguments_exit_2(tmp_path, args, needle):
    good = write(tmp_path / "good.json", HAND_WRITTEN)
    res = run_core("estimate", "--target", good, "--reference", good, *args, "--out", tmp_path / "o.json")
    assert res.returncode == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o.json").exists()


@pytest.mark.parametrize("preset,needle", [
    ({"name": "p", "field_kind": "hnadcrafted"}, "unknown field_kind 'hnadcrafted'"),
    ({"name": "p", "field_kind": "network"}, "needs its weight file (field_file)"),
    ({"name": "p", "field_kind": "network", "field_file": "nope.npz"}, "field weight file not found"),
])
def test_a_preset_naming_a_bad_field_exits_2_naming_it(tmp_path, preset, needle):
    good = write(tmp_path / "good.json", HAND_WRITTEN)
    bad = tmp_path / "mine.json"
    bad.write_text(json.dumps(preset))
    res = run_core("estimate", "--target", good, "--reference", good, "--roi", "Sofa.001",
                   "--preset", bad, "--out", tmp_path / "o.json")
    assert res.returncode == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.stderr and not (tmp_path / "o.json").exists()


def test_the_trained_network_preset_runs_beside_the_hand_crafted_default(tmp_path):
    good = write(tmp_path / "good.json", HAND_WRITTEN)
    results = {}
    for preset in ("default", "trained"):
        out = tmp_path / f"{preset}.json"
        res = run_core("estimate", "--target", good, "--reference", good, "--roi", "Sofa.001",
                       "--preset", preset, "--out", out)
        assert res.returncode == 0, res.stderr
        results[preset] = json.loads(out.read_text())
    assert [r["preset"] for r in results.values()] == ["default", "trained"]
    assert all(r["status"] == "mapped" for r in results.values())
    assert results["default"]["maps"][0]["cost"] != results["trained"]["maps"][0]["cost"]


def test_missing_file_and_missing_argument(tmp_path):
    res = run_core("estimate", "--target", tmp_path / "nope.json", "--reference", tmp_path / "nope.json",
                   "--roi", "A", "--out", tmp_path / "o.json")
    assert res.returncode == 2 and "nope.json: file not found" in res.stderr
    res = run_core("estimate", "--target", "x.json")
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def test_apply_rejects_unmappable_and_bad_index(tmp_path, files):
    d, _, _, out, _ = files
    pts = write(tmp_path / "P.json", {"points": [[0, 0, 0]]})
    unm = write(tmp_path / "U.json", {"format": "scene-analogy.result/1", "status": "unmappable", "maps": []})
    res = run_core("apply", "--result", unm, "--points", pts, "--out", tmp_path / "Q.json")
    assert res.returncode == 2 and "unmappable" in res.stderr
    res = run_core("apply", "--result", out, "--map-index", "7", "--points", pts, "--out", tmp_path / "Q.json")
    assert res.returncode == 2 and "out of range" in res.stderr
    bad_pts = write(tmp_path / "B.json", {"points": [[0, 0]]})
    res = run_core("apply", "--result", out, "--points", bad_pts, "--out", tmp_path / "Q.json")
    assert res.returncode == 2 and "B.json" in res.stderr
    assert not (tmp_path / "Q.json").exists()


def test_roi_id_escaping():
    assert parse_id_list(r"Desk,Chair\,left,Lamp") == ["Desk", "Chair,left", "Lamp"]
    assert parse_id_list("A") == ["A"]


def test_a_scene_in_centimetres_is_named_in_a_warning(tmp_path):
    from dataclasses import replace

    from core_fixtures import desk_pair

    target, reference, _ = desk_pair()
    in_cm = replace(reference, objects=tuple(replace(o, points=o.points * 100.0) for o in reference.objects))
    outputs = {}
    for name, ref in (("metres", reference), ("centimetres", in_cm)):
        t, r = write(tmp_path / "t.json", scene_to_json(target)), write(tmp_path / f"{name}.json", scene_to_json(ref))
        res = run_core("estimate", "--target", t, "--reference", r, "--roi", "Desk,Chair",
                       "--out", tmp_path / f"{name}.out.json")
        assert res.returncode == 0, res.stderr
        outputs[name] = json.loads((tmp_path / f"{name}.out.json").read_text())
    assert outputs["metres"]["status"] == "mapped"
    assert not any("measures in metres" in w for w in outputs["metres"]["warnings"])
    [warning] = [w for w in outputs["centimetres"]["warnings"] if "measures in metres" in w]
    assert re.match(r"scene 'reference' has objects \d+ m across", warning), warning
    assert "Unit Scale of 0.01" in warning
