"""Manifest batches: validation, shards, resumable runs in parallel processes (docs/formats.md §9)."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np
import pytest
from core_fixtures import office_pair, run_core

from core import read_json, write_scene
from core.batch.manifest import MANIFEST_FORMAT, Shard, read_manifest
from core.batch.pool import FAILED, THREAD_VARIABLES, JobOutcome, run_jobs, threads_per_process
from core.errors import BadInput
from core.scene.scene import Scene


@pytest.fixture(scope="module")
def rooms(tmp_path_factory, pair):
    """Scene files, a props file and a path file, next to which manifests are written."""
    d = tmp_path_factory.mktemp("batch")
    target, reference, motion = pair
    write_scene(target, d / "T.json")
    write_scene(reference, d / "R.json")
    write_scene(Scene(tuple(o for o in reference.objects if o.label not in ("desk", "chair", "lamp")),
                      None, "nodesk"),
                d / "NODESK.json")
    desk = target.get("Desk").points
    top = desk[np.argmax(desk[:, 2])]
    pose = np.eye(4)
    pose[:3, 3] = top + [0.0, 0.0, 0.05]
    cube = np.array([[x, y, z] for x in (-.05, .05) for y in (-.05, .05) for z in (-.05, .05)])
    (d / "O.json").write_text(json.dumps({"objects": [
        {"id": "Book", "matrix_world": pose.tolist(), "points": (cube + pose[:3, 3]).tolist()}]}))
    chair = target.get("Chair").points.mean(axis=0)
    (d / "P.json").write_text(json.dumps({"frames": [1, 10, 20], "points": [
        (chair + [dx, 0.0, 0.0]).tolist() for dx in (-0.4, 0.0, 0.4)]}))
    (d / "out").mkdir()
    return d


def job(name, reference="R.json", **extra):
    return {"id": name, "target": "T.json", "reference": reference, "roi": ["Desk", "Chair", "Lamp"],
            "out": f"out/{name}.result.json", **extra}


def manifest(folder, jobs, name="jobs.json", **top):
    path = folder / name
    path.write_text(json.dumps({"format": MANIFEST_FORMAT, "defaults": {"preset": "untrained"},
                                "jobs": jobs, **top}))
    return path


@pytest.mark.parametrize("edit, needle", [
    (lambda m: m.update(format="x"), "'format'"),
    (lambda m: m.update(jobs={}), "'jobs' is missing or not a list"),
    (lambda m: m["jobs"][1].pop("roi"), "jobs[1] ('b'): 'roi' is missing"),
    (lambda m: m["jobs"][1].update(roi="Desk,Chair"), "'roi' must be a non-empty list"),
    (lambda m: m["jobs"][1].update(id="a"), "job id 'a' is used twice"),
    (lambda m: m["jobs"][1].update(out="out/a.result.json"), "written by two jobs"),
    (lambda m: m["jobs"][1].update(out="T.json"), "both an input and an output"),
    (lambda m: m["jobs"][1].update(target="MISSING.json"), "'target' file 'MISSING.json' not found"),
    (lambda m: m["jobs"][1].update(out="nowhere/b.json"), "output folder"),
    (lambda m: m["jobs"][1].update(top_k=True), "'top_k' must be an integer from 1 to 32"),
    (lambda m: m["jobs"][1].update(top_k=33), "'top_k' must be an integer from 1 to 32"),
    (lambda m: m["jobs"][1].update(seed=-1), "'seed' must be an integer from 0 to 2147483647"),
    (lambda m: m["defaults"].update(places="yes"), "'places' must be true or false"),
    (lambda m: m["jobs"][1].update(preset="nope"), "no preset named 'nope'"),
    (lambda m: m["defaults"].update(speed=3), "unknown setting 'speed'"),
    (lambda m: m["jobs"][1].update(transfers=[{"objects": "O.json", "path": "P.json", "out": "out/x"}]),
     "exactly one of 'objects' or 'path'"),
    (lambda m: m["jobs"][1].update(transfers=[{"path": "P.json", "out": "out/x", "mode": "fly"}]),
     "'mode' must be one of direct, planned"),
    (lambda m: m["jobs"][1].update(transfers=[{"objects": "O.json", "out": "out/x", "map_index": -1}]),
     "'map_index' must be a non-negative integer"),
    (lambda m: m["jobs"][1].update(transfers=[{"path": "P.json", "out": "out/x", "agent_radius": 0}]),
     "'agent_radius' must be a number from 0.01 to 10.0"),
])
def test_bad_manifests_are_one_clear_error(rooms, edit, needle):
    data = {"format": MANIFEST_FORMAT, "defaults": {}, "jobs": [job("a"), job("b")]}
    edit(data)
    path = rooms / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(BadInput) as err:
        read_manifest(path)
    assert needle in str(err.value) and str(path) in str(err.value)


def test_bad_manifest_on_the_command_line_exits_2_and_runs_nothing(rooms):
    path = manifest(rooms, [job("a"), job("b", reference="MISSING.json")], name="bad-cli.json")
    r = run_core("batch", "--manifest", path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "MISSING.json" in r.stderr and not (rooms / "out" / "a.result.json").exists()
    for shard in ("0/2", "3/2", "1-2", "a/b"):
        r = run_core("batch", "--manifest", manifest(rooms, [job("a")], name="one.json"), "--shard", shard)
        assert r.returncode == 2 and "--shard" in r.stderr


def test_shards_split_the_jobs_and_cover_them_once():
    jobs = list(range(10))
    shards = [Shard.parse(f"{k}/3").select(jobs) for k in (1, 2, 3)]
    assert shards[0] == [0, 3, 6, 9] and shards[1] == [1, 4, 7]
    assert sorted(sum(shards, [])) == jobs
    assert Shard.parse("1/1").select(jobs) == jobs


def test_batch_runs_in_processes_resumes_and_reruns_what_changed(rooms):
    jobs = [job("mapped", top_k=2, transfers=[{"objects": "O.json", "out": "out/mapped.placed.json"},
                                              {"path": "P.json", "out": "out/mapped.path.json",
                                               "mode": "direct"}]),
            job("nodesk", reference="NODESK.json",
                transfers=[{"objects": "O.json", "out": "out/nodesk.placed.json"}]),
            job("plain", seed=3)]
    path = manifest(rooms, jobs, name="run.json")
    report = rooms / "out" / "report.json"
    r = run_core("batch", "--manifest", path, "--jobs", "2", "--report", report,
                 "--cache-dir", rooms / "cache")
    assert r.returncode == 0, r.stderr
    data = read_json(report)
    assert data["format"] == "scene-analogy.manifest-report/1"
    assert [(j["id"], j["status"]) for j in data["jobs"]] == [
        ("mapped", "done"), ("nodesk", "unmappable"), ("plain", "done")]
    result = read_json(rooms / "out" / "mapped.result.json")
    assert result["format"] == "scene-analogy.result/1" and result["status"] == "mapped"
    assert read_json(rooms / "out" / "mapped.placed.json")["objects"][0]["id"] == "Book"
    assert len(read_json(rooms / "out" / "mapped.path.json")["points"]) == 3
    assert read_json(rooms / "out" / "nodesk.result.json")["status"] == "unmappable"
    assert not (rooms / "out" / "nodesk.placed.json").exists()
    assert list((rooms / "cache").glob("*.npz"))
    # the same maps as the estimate verb
    single = rooms / "out" / "single.json"
    assert run_core("estimate", "--target", rooms / "T.json", "--reference", rooms / "R.json",
                    "--roi", "Desk,Chair,Lamp", "--top-k", "2", "--preset", "untrained",
                    "--out", single).returncode == 0
    for m, n in zip(result["maps"], read_json(single)["maps"]):
        assert m["matches"] == n["matches"]
        np.testing.assert_allclose(m["mapped_points"], n["mapped_points"], atol=1e-3)
    # a second run skips everything; a changed input reruns its job only
    r = run_core("batch", "--manifest", path, "--jobs", "2", "--report", report)
    assert [j["status"] for j in read_json(report)["jobs"]] == ["skipped"] * 3
    later = os.stat(rooms / "out" / "plain.result.json").st_mtime + 5
    os.utime(rooms / "P.json", (later, later))      # read by the first job only
    r = run_core("batch", "--manifest", path, "--report", report)
    assert r.returncode == 0, r.stderr
    assert [j["status"] for j in read_json(report)["jobs"]] == ["done", "skipped", "skipped"]


def test_places_jobs_give_every_place_once_as_estimate_places(tmp_path):
    """"places": true (here from the defaults) gives every analogous place, as
    ``estimate --places`` and the Blender batch do: on an office of four desk corners,
    four maps that claim no reference object twice, where the same job with "places":
    false (plain top-6, the default) repeats a corner."""
    target, reference, _ = office_pair()
    write_scene(target, tmp_path / "T.json")
    write_scene(reference, tmp_path / "R.json")
    (tmp_path / "out").mkdir()
    roi = ["Desk", "Chair", "Lamp"]
    jobs = [{"id": name, "target": "T.json", "reference": "R.json", "roi": roi, "top_k": 6,
             "out": f"out/{name}.json", **extra}
            for name, extra in (("places", {}), ("plain", {"places": False}))]
    path = tmp_path / "places.json"
    path.write_text(json.dumps({"format": MANIFEST_FORMAT, "defaults": {"places": True}, "jobs": jobs}))
    assert [j.places for j in read_manifest(path).jobs] == [True, False]
    r = run_core("batch", "--manifest", path)
    assert r.returncode == 0, r.stderr
    single = tmp_path / "out" / "single.json"
    assert run_core("estimate", "--target", tmp_path / "T.json", "--reference", tmp_path / "R.json",
                    "--roi", ",".join(roi), "--top-k", "6", "--places", "--out", single).returncode == 0
    places = read_json(tmp_path / "out" / "places.json")["maps"]
    assert [m["matches"] for m in places] == [m["matches"] for m in read_json(single)["maps"]]

    def claims(maps: list[dict]) -> list[str]:
        return [v for m in maps for v in m["matches"].values() if v is not None]

    assert len(places) == 4 and len(set(claims(places))) == len(claims(places))
    plain = read_json(tmp_path / "out" / "plain.json")["maps"]
    assert len(plain) > 4 and len(set(claims(plain))) < len(claims(plain))


def test_a_failing_job_does_not_stop_the_others(rooms):
    (rooms / "BROKEN.json").write_text("{not json")
    path = manifest(rooms, [job("broken", reference="BROKEN.json"), job("fine")], name="mixed.json")
    r = run_core("batch", "--manifest", path, "--jobs", "2")
    assert r.returncode == 4
    assert "job 'broken'" in r.stderr and "BROKEN.json" in r.stderr
    assert (rooms / "out" / "fine.result.json").exists()
    assert not (rooms / "out" / "broken.result.json").exists()


def test_shard_runs_only_its_jobs(rooms):
    path = manifest(rooms, [job(f"s{i}") for i in range(3)], name="sharded.json")
    r = run_core("batch", "--manifest", path, "--shard", "2/2")
    assert r.returncode == 0, r.stderr
    assert [p.name for p in sorted((rooms / "out").glob("s*.result.json"))] == ["s1.result.json"]


@dataclass(frozen=True)
class Named:
    id: str


def _crash(job):
    if job.id == "crash":
        os._exit(3)
    return JobOutcome(job.id, "done")


def _crashing_worker():
    return _crash


def test_a_dead_worker_process_fails_its_job_only():
    outcomes = run_jobs([Named(i) for i in ("a", "crash", "b", "c")], _crashing_worker, processes=2)
    assert [(o.id, o.status) for o in outcomes] == [
        ("a", "done"), ("crash", FAILED), ("b", "done"), ("c", "done")]
    assert "ended unexpectedly" in outcomes[1].message


def _threads(job):
    return JobOutcome(job.id, "done", message=",".join(os.environ.get(v, "-") for v in THREAD_VARIABLES))


def _threads_worker():
    return _threads


def test_worker_processes_share_the_cores_out_and_the_caller_keeps_its_settings(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "7")                  # the caller's own choice stands
    outcomes = run_jobs([Named("a"), Named("b")], _threads_worker, processes=2)
    share = str(threads_per_process(2))
    assert {o.message for o in outcomes} == {f"{share},{share},7"}
    assert "OPENBLAS_NUM_THREADS" not in os.environ and os.environ["MKL_NUM_THREADS"] == "7"
