"""Keypoint features: computed where read, kept in memory and on disk (field/feature_cache.py)."""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os

import numpy as np
import pytest
from core_fixtures import run_core

from core import Estimator, FeatureCache, load_preset, write_scene
from core.errors import BadInput
from core.field.feature_cache import feature_key
from core.field.keypoint_features import KeypointFeatures
from core import estimator as estimator_module
from core.scene.keypoints import build_keypoint_scene, keypoint_key
from core.scene.scene import scene_fingerprint

ROI = ["Desk", "Chair", "Lamp"]


class CountingField:
    """A field that counts the queries it evaluates."""

    def __init__(self, field) -> None:
        self.field, self.queries = field, 0

    dim = property(lambda self: self.field.dim)
    fingerprint = property(lambda self: self.field.fingerprint)

    def describe(self, kp, queries):
        self.queries += len(queries)
        return self.field.describe(kp, queries)


@pytest.fixture(scope="module")
def preset():
    return load_preset("untrained")


def counting(preset, cache=None):
    field = CountingField(Estimator(preset).field)
    return Estimator(preset, field=field, feature_cache=cache), field


def same_maps(a, b, atol=0.0):
    assert a.status == b.status and len(a.maps) == len(b.maps)
    for m, n in zip(a.maps, b.maps):
        assert m.matches == n.matches
        np.testing.assert_allclose(m.mapped_points, n.mapped_points, atol=atol, rtol=0)


def test_features_are_computed_once_where_read():
    calls = []

    def describe(index):
        calls.append(np.array(index))
        return np.tile(index[:, None].astype(np.float32), (1, 2))

    f = KeypointFeatures.empty(10, 2, describe)
    assert np.array_equal(f.take(np.array([[3, 1], [3, 7]]))[..., 0], [[3, 1], [3, 7]])
    f.take(np.array([1, 2]))
    assert [c.tolist() for c in calls] == [[1, 3, 7], [2]] and f.evaluated == 4
    index, values = f.rows()
    assert index.tolist() == [1, 2, 3, 7] and values[:, 1].tolist() == [1, 2, 3, 7]
    with pytest.raises(ValueError, match="none can be computed"):
        KeypointFeatures(np.zeros((2, 2), np.float32), np.zeros(2, bool), None).take(np.array([0]))


def test_reference_features_only_near_places_that_could_host_the_region(pair, preset):
    """Far-away objects of other labels than the region's add keypoints, not field queries."""
    from core.data.synthetic import random_room
    from core.scene.sampling import derive_corners
    from core.scene.scene import Scene, SceneObject
    target, reference, _ = pair
    far = [SceneObject(o.id, o.label, o.points + [60.0, 0.0, 0.0])
           for o in random_room(40, np.random.default_rng(5), extent=12.0, prefix="far")
           if o.label not in ("chair", "lamp")]
    corners = derive_corners(reference.all_points())
    reference = Scene(reference.objects, corners, "small")
    big = Scene(reference.objects + tuple(far), corners, "big")
    small_est, small_field = counting(preset)
    big_est, big_field = counting(preset)
    a = small_est.estimate(target, reference, ROI)
    b = big_est.estimate(target, big, ROI)
    same_maps(a, b, atol=1e-4)
    assert big_field.queries == small_field.queries
    kp, _ = build_keypoint_scene(big)
    assert big_field.queries < 0.5 * len(kp.points)


def test_a_new_estimator_reads_the_keypoints_and_features_from_disk(tmp_path, pair, preset, monkeypatch):
    target, reference, _ = pair
    cache = FeatureCache.at(tmp_path / "cache")
    first, first_field = counting(preset, cache)
    a = first.estimate(target, reference, ROI, top_k=2)
    # the keypoints and the features of both rooms
    assert first_field.queries > 0 and len(list((tmp_path / "cache").glob("*.npz"))) == 4
    second, second_field = counting(preset, cache)
    sampled = []
    monkeypatch.setattr(estimator_module, "build_keypoint_scene",
                        lambda *args: sampled.append(args) or build_keypoint_scene(*args))
    b = second.estimate(target, reference, ROI, top_k=2)
    assert second_field.queries == 0 and sampled == []
    same_maps(a, b)
    # another region of the same rooms reads what is there and adds what is missing
    third, third_field = counting(preset, cache)
    third.estimate(target, reference, ["Desk", "Chair"], top_k=2)
    assert third_field.queries < first_field.queries


def test_a_corrupt_or_foreign_file_is_recomputed_and_replaced(tmp_path, pair, preset):
    target, reference, _ = pair
    cache = FeatureCache.at(tmp_path)
    est, field = counting(preset, cache)
    a = est.estimate(target, reference, ROI)
    kt, kr = (build_keypoint_scene(scene, preset.keypoints_per_object)[0] for scene in (target, reference))
    cache.path(feature_key(kt, field.fingerprint)).write_bytes(b"PK\x03\x04 not a zip")
    np.savez(cache.path(feature_key(kr, field.fingerprint)), key=np.array("another key"), count=np.array(3),
             index=np.arange(3), values=np.zeros((3, 4), np.float32))
    est, field = counting(preset, cache)
    b = est.estimate(target, reference, ROI)
    assert field.queries > 0
    same_maps(a, b, atol=1e-4)
    key = feature_key(kr, field.fingerprint)
    assert cache.load(key, len(kr.points), field.dim) is not None


def test_stored_keypoints_equal_sampled_ones_and_bad_files_are_resampled(tmp_path, pair, preset):
    target, reference, _ = pair
    cache = FeatureCache.at(tmp_path)
    budget = preset.keypoints_per_object
    key = keypoint_key(scene_fingerprint(reference), budget)
    assert keypoint_key(scene_fingerprint(target), budget) != key != keypoint_key(scene_fingerprint(reference), 20)
    kp, warnings = build_keypoint_scene(reference, budget)
    cache.save_keypoints(key, kp, warnings + ["a warning"])
    loaded, loaded_warnings = cache.load_keypoints(key)
    assert loaded_warnings == warnings + ["a warning"]
    assert (loaded.object_ids, loaded.labels) == (kp.object_ids, kp.labels)
    for name in ("points", "classes", "owner", "rank"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(kp, name))
    assert loaded.fingerprint == kp.fingerprint          # so its features are found too
    assert cache.load_keypoints("0" * 64) is None
    a = Estimator(preset, feature_cache=cache).estimate(target, reference, ROI)
    for damage in (b"PK\x03\x04 not a zip", None):
        if damage is None:                               # valid arrays that do not fit together
            np.savez(cache.path(key), key=np.array(key), points=kp.points, classes=kp.classes,
                     owner=kp.owner + 1000, rank=kp.rank, object_ids=np.array(kp.object_ids),
                     labels=np.array(kp.labels), warnings=np.array([], dtype=str))
        else:
            cache.path(key).write_bytes(damage)
        assert cache.load_keypoints(key) is None
        b = Estimator(preset, feature_cache=cache).estimate(target, reference, ROI)
        same_maps(a, b)
        assert cache.load_keypoints(key)[0].fingerprint == kp.fingerprint   # rewritten


def test_cache_never_unpickles(tmp_path):
    cache = FeatureCache.at(tmp_path)
    np.savez(cache.path("k"), key=np.array(["k"], dtype=object), count=np.array(2),
             index=np.arange(2), values=np.zeros((2, 3), np.float32))
    assert cache.load("k", 2, 3) is None


def test_least_recently_used_files_are_evicted(tmp_path):
    row = np.ones((1, 256), np.float32)
    cache = FeatureCache.at(tmp_path, limit_bytes=10**9)
    for i, key in enumerate("abc"):
        cache.save(key, 1, np.array([0]), row)
        os.utime(cache.path(key), (1000.0 + i, 1000.0 + i))
    assert cache.load("a", 1, 256) is not None            # a read makes "a" the most recent
    size = cache.path("a").stat().st_size
    small = FeatureCache(tmp_path, limit_bytes=3 * size)
    small.save("d", 1, np.array([0]), row)
    assert sorted(p.stem for p in tmp_path.glob("*.npz")) == ["a", "c", "d"]


def test_saving_merges_with_the_rows_on_disk(tmp_path):
    cache = FeatureCache.at(tmp_path)
    cache.save("k", 5, np.array([0, 3]), np.full((2, 2), 1.0, np.float32))
    cache.save("k", 5, np.array([3, 4]), np.full((2, 2), 2.0, np.float32))
    index, values = cache.load("k", 5, 2)
    assert dict(zip(index.tolist(), values[:, 0].tolist())) == {0: 1.0, 3: 2.0, 4: 2.0}
    assert not list(tmp_path.glob("*.tmp"))


def _writer(folder: str, seed: int) -> None:
    cache = FeatureCache(folder)
    rng = np.random.default_rng(seed)
    for _ in range(30):
        index = np.unique(rng.integers(0, 200, 50))
        cache.save("shared", 200, index, np.tile(index[:, None], (1, 8)).astype(np.float32))


def test_concurrent_writers_leave_a_valid_file(tmp_path):
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(str(tmp_path), s)) for s in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert all(p.exitcode == 0 for p in procs)
    index, values = FeatureCache(tmp_path).load("shared", 200, 8)
    assert len(index) and np.array_equal(values[:, 0], index.astype(np.float32))


def test_cache_dir_must_be_a_folder(tmp_path, pair):
    target, reference, _ = pair
    write_scene(target, tmp_path / "t.json")
    write_scene(reference, tmp_path / "r.json")
    (tmp_path / "file").write_text("x")
    with pytest.raises(BadInput, match="not a folder"):
        FeatureCache.at(tmp_path / "file")
    r = run_core("estimate", "--target", tmp_path / "t.json", "--reference", tmp_path / "r.json",
                 "--roi", "Desk,Chair", "--out", tmp_path / "out.json", "--cache-dir", tmp_path / "file")
    assert r.returncode == 2 and "--cache-dir" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out.json").exists()
    r = run_core("estimate", "--target", tmp_path / "t.json", "--reference", tmp_path / "r.json",
                 "--roi", "Desk,Chair", "--out", tmp_path / "out.json", "--cache-dir", tmp_path / "c",
                 "--preset", "untrained")
    assert r.returncode == 0, r.stderr
    assert len(list((tmp_path / "c").glob("*.npz"))) == 4        # keypoints and features of two scenes


def test_the_torch_backend_gives_the_same_maps_and_its_own_cache_files(tmp_path, pair):
    pytest.importorskip("torch")
    target, reference, _ = pair
    write_scene(target, tmp_path / "t.json")
    write_scene(reference, tmp_path / "r.json")
    results = {}
    for backend in ("numpy", "torch"):
        out = tmp_path / f"{backend}.json"
        r = run_core("estimate", "--target", tmp_path / "t.json", "--reference", tmp_path / "r.json",
                     "--roi", "Desk,Chair,Lamp", "--out", out, "--cache-dir", tmp_path / "c",
                     "--preset", "untrained", "--field-backend", backend)
        assert r.returncode == 0, r.stderr
        results[backend] = json.loads(out.read_text())
    # keypoints of two scenes (one file each, whatever the backend), features of two scenes x two backends
    assert len(list((tmp_path / "c").glob("*.npz"))) == 6
    numpy_maps, torch_maps = results["numpy"]["maps"], results["torch"]["maps"]
    assert [m["matches"] for m in numpy_maps] == [m["matches"] for m in torch_maps]
    for m, n in zip(numpy_maps, torch_maps):
        np.testing.assert_allclose(m["mapped_points"], n["mapped_points"], atol=1e-3, rtol=0)


def test_the_torch_backend_without_torch_is_one_bad_input_line(monkeypatch):
    from core.cli import estimator_options
    monkeypatch.setattr(estimator_options, "torch_available", lambda: False)
    with pytest.raises(BadInput, match="--field-backend torch: torch is not installed"):
        estimator_options.field_backend(argparse.Namespace(field_backend="torch"))
    assert estimator_options.field_backend(argparse.Namespace(field_backend="numpy")) == "numpy"
