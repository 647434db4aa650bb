"""Room splits: deterministic, disjoint, cached in .npz files, offline without the downloads."""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from core.data.datasets import (
    PROCTHOR_METADATA,
    SPLITS,
    SplitSizes,
    build_rooms,
    load_rooms,
    procthor_split,
    read_rooms,
    room_kinds,
    save_rooms,
)
from core.data.prepare import main as prepare_main
from core.data.procedural import ROOM_KINDS
from core.data.sources import ASSET_FILE, METADATA_FILE

FIXTURES = Path(__file__).parent / "fixtures" / "procthor"
TINY = SplitSizes(train=6, val=3, test=3)


@pytest.fixture
def cache_with_procthor(tmp_path) -> Path:
    """A cache folder holding the hand-made AI2-THOR fixture where prepare_data puts the real one."""
    target = tmp_path / PROCTHOR_METADATA
    target.parent.mkdir(parents=True)
    shutil.copy(FIXTURES / METADATA_FILE, target)
    shutil.copy(FIXTURES / ASSET_FILE, target.with_name(ASSET_FILE))
    return tmp_path


def test_room_kinds():
    assert room_kinds() == ROOM_KINDS == ("living", "bedroom", "dining", "office", "kitchen", "bathroom")


def test_offline_splits_are_procedural_disjoint_and_cached(tmp_path):
    splits = {split: load_rooms(split, tmp_path, sizes=TINY) for split in SPLITS}
    assert [len(splits[s]) for s in SPLITS] == [6, 3, 3]
    names = [r.name for rooms in splits.values() for r in rooms]
    assert len(set(names)) == len(names)
    assert all(n.startswith("procedural/") for n in names)
    assert [r.name.split("/")[2] for r in splits["train"]] == list(ROOM_KINDS)
    first_points = {s: splits[s][0].objects[0].points for s in SPLITS}
    assert not np.allclose(first_points["val"][:5], first_points["test"][:5])   # different seed streams
    for split in SPLITS:
        assert (tmp_path / "rooms" / f"{split}.npz").is_file()


def test_cached_rooms_read_back_equal(tmp_path):
    built = load_rooms("val", tmp_path, sizes=TINY)
    again = load_rooms("val", tmp_path, sizes=TINY)
    assert [r.name for r in again] == [r.name for r in built]
    for a, b in zip(built, again):
        assert a.ids == b.ids and [o.label for o in a.objects] == [o.label for o in b.objects]
        np.testing.assert_array_equal(a.corners, b.corners)
        for x, y in zip(a.objects, b.objects):
            np.testing.assert_array_equal(x.matrix_world, y.matrix_world)
            np.testing.assert_array_equal(x.points, y.points)   # a rebuild serves the stored (float32) points


def test_splits_are_deterministic_and_rebuilt_when_stale(tmp_path):
    rooms = load_rooms("test", tmp_path, sizes=TINY)
    path = tmp_path / "rooms" / "test.npz"
    stamp = path.stat().st_mtime_ns
    fresh = build_rooms("test", tmp_path, TINY)
    for a, b in zip(rooms, fresh):
        for x, y in zip(a.objects, b.objects):
            np.testing.assert_allclose(x.points, y.points, atol=1e-5)
    assert load_rooms("test", tmp_path, sizes=TINY) and path.stat().st_mtime_ns == stamp   # served from the file
    bigger = load_rooms("test", tmp_path, sizes=SplitSizes(6, 3, 4))
    assert len(bigger) == 4 and path.stat().st_mtime_ns != stamp
    assert [r.name for r in bigger[:3]] == [r.name for r in rooms]       # room j of a split never changes


def test_procthor_rooms_join_the_split_their_name_hashes_to(cache_with_procthor):
    splits = {split: load_rooms(split, cache_with_procthor, sizes=TINY) for split in SPLITS}
    thor = {split: [r.name for r in rooms if not r.name.startswith("procedural/")] for split, rooms in splits.items()}
    everything = sorted(n for names in thor.values() for n in names)
    assert everything == ["bedrooms/00", "kitchens/00", "robothor/00"]
    for split, names in thor.items():
        assert all(procthor_split(n) == split for n in names)


def test_procthor_split_shares():
    names = [f"group/{i:03d}" for i in range(2000)]
    shares = {s: sum(procthor_split(n) == s for n in names) / len(names) for s in SPLITS}
    assert abs(shares["train"] - 0.8) < 0.03 and abs(shares["val"] - 0.1) < 0.02


def test_save_and_read_an_empty_split(tmp_path):
    save_rooms([], tmp_path / "empty.npz", "nothing")
    assert read_rooms(tmp_path / "empty.npz") == ([], "nothing")


def test_unknown_split_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="unknown split 'holdout'"):
        load_rooms("holdout", tmp_path, sizes=TINY)


def test_prepare_data_offline_builds_the_splits(tmp_path, capsys):
    assert prepare_main(["--cache", str(tmp_path), "--offline", "--train", "2", "--val", "1", "--test", "1"]) == 0
    out = capsys.readouterr().out
    assert '"procedural": 2' in out and '"sh3d_models": 0' in out
    assert sorted(p.name for p in (tmp_path / "rooms").iterdir()) == ["test.npz", "train.npz", "val.npz"]


def test_prepare_data_reports_a_failing_download(tmp_path, capsys, monkeypatch):
    """With pip cut off from every index the download fails with one line naming the step."""
    monkeypatch.setenv("PIP_CONFIG_FILE", os.devnull)
    monkeypatch.setenv("PIP_NO_INDEX", "1")
    monkeypatch.delenv("PIP_FIND_LINKS", raising=False)
    monkeypatch.delenv("PIP_EXTRA_INDEX_URL", raising=False)
    assert prepare_main(["--cache", str(tmp_path), "--train", "1", "--val", "1", "--test", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("core.data: downloading the procthor wheel:")
