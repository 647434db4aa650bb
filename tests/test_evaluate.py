"""A tiny end-to-end run of the evaluation: pairs, every kind of method, tables, figures."""
import json
from dataclasses import replace

import numpy as np
import pytest

from core.data.procedural import generate_room
from core.data.shapes import ShapeLibrary
from core.evaluate.harness import PairScore
from core.evaluate.methods import EveryPlace, build_methods, validity_accuracy, without_semantics
from core.evaluate.report import REFERENCE_NAME
from core.evaluate.run import main, run
from core.field.descriptor import DescriptorField, load_field
from core.field.handcrafted import HandcraftedField
from core.preset import load_preset
from core.scene.keypoints import build_keypoint_scene


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    library = ShapeLibrary.primitives()
    rooms = [generate_room(kind, np.random.default_rng(i), library, name=f"{kind} {i}")
             for i, kind in enumerate(("bedroom", "bedroom", "office", "living"))]
    methods = build_methods(load_preset("untrained"), ["rigid", "graph", "ours"])
    out = tmp_path_factory.mktemp("results")
    counts = {"paper": 1, "common": 1, "none": 1, "decoy": 1, "near-miss": 1}
    written = run(rooms, library, counts, methods, seed=0, out=out, command="test",
                  rooms_note="4 generated rooms")
    return out, written, methods


def test_writes_table_json_and_figures(results):
    out, written, methods = results
    names = {p.name for p in written}
    assert {"evaluation.md", "evaluation.json", "time_vs_reference_size.png"} <= names
    assert any(n.startswith("pair_paper") for n in names)
    for p in written:
        assert p.is_file() and p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.stat().st_size < 300_000
    md = (out / "evaluation.md").read_text()
    for m in methods:
        assert f"| {m.name} |" in md
    assert "PCP 0.25" in md and "Chamfer acc. 0.15" in md and "Sym. PCP 0.25" in md
    assert "Lenient Bi-PCP 0.25" in md
    # the yardstick closes the PCP tables (paper, hard, by variation, both symmetric ones),
    # never in bold: it is not a method
    yard = [line for line in md.splitlines() if line.startswith(f"| {REFERENCE_NAME} |")]
    assert len(yard) == 5 and not any("**" in line.replace(REFERENCE_NAME, "") for line in yard)


def test_json_holds_tables_and_pair_records(results):
    out, _, methods = results
    data = json.loads((out / "evaluation.json").read_text())
    assert data["format"] == "scene-analogy.evaluation/1"
    assert data["config"]["pairs_built"] == {"paper": 1, "common": 1, "none": 1, "decoy": 1,
                                             "near-miss": 1}
    assert len(data["pairs"]) == 5 * len(methods)
    proc = data["tables"]["procedural"]
    assert [r["method"] for r in proc] == [m.name for m in methods]
    for row in proc:
        for v in (*row["pcp"].values(), *row["chamfer_accuracy"].values()):
            assert 0.0 <= v <= 1.0
        assert row["median_time_s"] > 0
    # the yardstick on the pairs with point ground truth (paper and decoy here)
    assert data["reference"]["procedural"]["pairs"] == 1 and data["reference"]["group"] is None
    assert {r["tag"] for r in data["reference_pairs"]} == {"paper", "decoy"}
    assert 0.0 < data["reference"]["hard"]["pcp"]["0.25"] <= 1.0
    # group-level pairs have no point ground truth: PCP is not defined there
    assert all(v is None for r in data["tables"]["group"] for v in r["pcp"].values())
    # a lenient round trip counts everything a strict one does, and more
    for rec in data["pairs"]:
        if rec["bi_pcp"] is not None:
            assert all(rec["bi_pcp_lenient"][a] >= rec["bi_pcp"][a] for a in ("0.25", "0.5"))
    # the unmappable pairs are scored by status alone
    for rec in data["pairs"]:
        if not rec["mappable"]:
            assert rec["pcp"] is None and rec["bi_pcp"] is None
            assert rec["chamfer_accuracy"]["0.15"] == (1.0 if rec["status"] == "unmappable" else 0.0)


def test_without_semantics_zeroes_only_the_semantic_table():
    w = load_field(load_preset("untrained").field_path)
    z = without_semantics(DescriptorField(w)).weights
    assert not np.any(z.arrays["sem.table"]) and np.any(w.arrays["sem.table"])
    assert all(np.array_equal(z.arrays[k], w.arrays[k]) for k in w.arrays if k != "sem.table")


def test_the_hand_crafted_field_without_semantics_sees_every_neighbour_as_one_class(pair):
    kp, _ = build_keypoint_scene(pair[0])
    one_class = replace(kp, classes=np.zeros_like(kp.classes))
    blind = without_semantics(HandcraftedField())
    queries = kp.points[::7]
    assert np.array_equal(blind.describe(kp, queries), HandcraftedField().describe(one_class, queries))
    assert not np.array_equal(blind.describe(kp, queries), HandcraftedField().describe(kp, queries))
    assert blind.fingerprint != HandcraftedField().fingerprint


@pytest.mark.parametrize("preset, rows", [
    ("default", ["Ours, trained network field", "Ours, untrained network field", "Ours"]),
    ("trained", ["3D point feature field (hand-crafted)", "Ours, untrained network field", "Ours"]),
])
def test_each_other_field_gets_a_row_and_ours_is_not_repeated(preset, rows):
    methods = build_methods(load_preset(preset), ["handcrafted", "trained", "untrained", "ours"])
    assert [m.name for m in methods] == rows
    ours = methods[-1]
    assert ours.method.preset.field_kind == load_preset(preset).field_kind
    assert "so that row is not repeated" in ours.note
    others = [m.method.field for m in methods[:-1]]
    assert all(f.fingerprint != ours.method.field.fingerprint for f in others)


def test_every_place_row_asks_as_the_blender_panel_does():
    """The row scores the best of every analogous place at the front-ends' K, the request
    the Blender panel and batch make; the harness's top_k=1 does not narrow it."""
    from core.options import TOP_K

    calls = []

    class Recorder:
        def estimate(self, target, reference, roi_ids, top_k=1, seed=0, places=False):
            calls.append((top_k, seed, places))
            return "estimate"

    assert EveryPlace(Recorder()).estimate(None, None, ["Desk"], top_k=1, seed=5) == "estimate"
    assert calls == [(TOP_K.default, 5, True)]
    row = next(m for m in build_methods(load_preset("untrained"), ["places"]))
    assert isinstance(row.method, EveryPlace) and "every place" in row.name


def test_cli_rejects_an_unknown_method(capsys):
    assert main(["--methods", "rigid,nonsense", "--out", "/nonexistent/x"]) == 2
    assert "unknown method 'nonsense'" in capsys.readouterr().err


def _score(mappable, cost, ca):
    return PairScore("m", "p", "procedural", "paper", mappable, "mapped", cost, 0.1, 5, None,
                     None, None, None, {0.15: ca, 0.2: ca}, {}, None)


def test_validity_accuracy_drops_maps_at_the_threshold():
    scores = [_score(True, 0.2, 1.0), _score(True, 0.4, 1.0), _score(True, 0.3, 0.0),
              _score(False, 0.6, 0.0), _score(False, None, 1.0)]
    # rho 0.5: three mappable kept (2 right), the unmappable pair with a 0.6 map rejected
    assert validity_accuracy(scores, 0.5) == pytest.approx(4 / 5)
    # rho 0.25: only the 0.2 map is kept
    assert validity_accuracy(scores, 0.25) == pytest.approx(3 / 5)
    # rho 1.0: the unmappable pair's 0.6 map now counts as a false positive
    assert validity_accuracy(scores, 1.0) == pytest.approx(3 / 5)


@pytest.mark.slow
def test_cli_quick_run_writes_results(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()            # an empty cache: procedural test rooms with primitive shapes
    out = tmp_path / "results"
    assert main(["--quick", "--methods", "rigid,graph", "--cache", str(cache),
                 "--out", str(out)]) == 0
    data = json.loads((out / "evaluation.json").read_text())
    assert [r["method"] for r in data["tables"]["procedural"]] == \
        ["Scene graph matching", "Rigid label matcher"]
    assert (out / "evaluation.md").is_file() and (out / "figures").is_dir()


@pytest.mark.parametrize("name", ["nope", "presets/default.json"])
def test_calibrate_preset_refuses_what_is_not_a_bundled_preset_and_writes_nothing(name):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    before = {p.name: p.read_bytes() for p in (root / "presets").glob("*.json")}
    res = subprocess.run([sys.executable, str(root / "tools" / "calibrate_preset.py"), name],
                         capture_output=True, text=True, cwd=root)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [
        f"error: no bundled preset named '{name}' (available: default, trained, untrained)"]
    assert {p.name: p.read_bytes() for p in (root / "presets").glob("*.json")} == before
