"""Source rooms for training and evaluation, split by room into train / val / test.

The paper generates its training triplets from 3D-FRONT rooms and evaluates
on held-out ones (§4, supp. A.1). Here the rooms are our procedurally
furnished ones (``core.rooms``) plus, when the data cache holds them, the
AI2-THOR rooms of PyPI ``procthor`` (``core.sources``), with Sweet Home 3D
shapes where the cache holds the catalogs (primitives otherwise). The split is
by room and deterministic: procedural rooms of each split come from their
own seed stream, AI2-THOR rooms are assigned by a hash of their name (80 / 10
/ 10 %). The ``test`` split is held out: nothing in it is seen in training.

Built splits are cached in ``<cache>/rooms/<split>.npz`` (no pickle); the
file records what it was built from (sizes, seed, source files and a digest
of the code that builds rooms) and is rebuilt when that changes.
"""
from __future__ import annotations

import hashlib
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .. import folders
from ..scene import labels, languages, sampling
from ..scene.scene import Scene, SceneObject
from . import procedural, shapes, sources
from .fingerprint import code_fingerprint
from .procedural import ROOM_KINDS, generate_room
from .shapes import SH3D_CATALOG_DIR, ShapeLibrary
from .sources import METADATA_FILE, procthor_rooms

SPLITS: tuple[str, ...] = ("train", "val", "test")
PROCTHOR_SHARES = (0.8, 0.1)          # train, val; the rest is test
PROCTHOR_METADATA = Path("procthor") / METADATA_FILE
ROOMS_DIR = "rooms"
_BUILT_BY = (sys.modules[__name__], procedural, sources, shapes, sampling, labels, languages)


@dataclass(frozen=True)
class SplitSizes:
    """Procedural rooms per split (the AI2-THOR rooms come on top when cached)."""

    train: int = 1000
    val: int = 120
    test: int = 240

    def of(self, split: str) -> int:
        return int(getattr(self, split))


def room_kinds() -> tuple[str, ...]:
    """The kinds of procedural rooms (living, bedroom, dining, office, kitchen, bathroom)."""
    return ROOM_KINDS


def default_cache_dir() -> Path:
    """The git-ignored ``cache/`` folder at the repository root."""
    return folders.CACHE


def procthor_split(name: str) -> str:
    """The split an AI2-THOR room belongs to: a fixed function of its name."""
    u = int.from_bytes(hashlib.sha256(name.encode()).digest()[:8], "little") / 2.0 ** 64
    return "train" if u < PROCTHOR_SHARES[0] else "val" if u < sum(PROCTHOR_SHARES) else "test"


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"unknown split '{split}'; expected one of {', '.join(SPLITS)}")


def procedural_rooms(split: str, count: int, shapes: ShapeLibrary, seed: int = 0) -> list[Scene]:
    """``count`` generated rooms of a split, kinds in turn, each from its own seed."""
    _check_split(split)
    rooms = []
    for j in range(count):
        kind = ROOM_KINDS[j % len(ROOM_KINDS)]
        rng = np.random.default_rng([seed, SPLITS.index(split), j])
        rooms.append(generate_room(kind, rng, shapes, name=f"procedural/{split}/{kind}/{j:04d}"))
    return rooms


def build_rooms(split: str, cache_dir: Path, sizes: SplitSizes, seed: int = 0) -> list[Scene]:
    """The rooms of ``split`` from what ``cache_dir`` holds (primitives and generator only when empty)."""
    shapes = ShapeLibrary.load(cache_dir)
    rooms = procedural_rooms(split, sizes.of(split), shapes, seed)
    metadata = cache_dir / PROCTHOR_METADATA
    if metadata.is_file():
        rooms += [r for r in procthor_rooms(metadata, shapes, seed) if procthor_split(r.name) == split]
    return rooms


def _provenance(split: str, cache_dir: Path, sizes: SplitSizes, seed: int) -> str:
    """What a split file is built from; a different value means the file is stale."""
    parts = [code_fingerprint(*_BUILT_BY), split, repr(sorted(asdict(sizes).items())), f"seed={seed}"]
    sources = [*sorted((cache_dir / SH3D_CATALOG_DIR).glob("*.sh3f")), cache_dir / PROCTHOR_METADATA]
    for source in sources:
        parts.append(f"{source.name}:{source.stat().st_size if source.is_file() else 'absent'}")
    return ";".join(parts)


def save_rooms(rooms: list[Scene], path: Path, provenance: str) -> None:
    """Rooms as flat arrays in one ``.npz`` (written to a temporary file, then renamed)."""
    objects = [o for r in rooms for o in r.objects]
    corners = [np.asarray(r.corners, dtype=np.float64).reshape(-1, 3) for r in rooms]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    try:
        np.savez(tmp, provenance=np.array(provenance),
                 names=np.array([r.name for r in rooms], dtype=str),
                 object_counts=np.array([len(r.objects) for r in rooms], dtype=np.int64),
                 corner_counts=np.array([len(c) for c in corners], dtype=np.int64),
                 corners=np.concatenate(corners) if corners else np.zeros((0, 3)),
                 ids=np.array([o.id for o in objects], dtype=str),
                 labels=np.array([o.label for o in objects], dtype=str),
                 matrices=np.stack([o.matrix_world for o in objects]) if objects else np.zeros((0, 4, 4)),
                 point_counts=np.array([len(o.points) for o in objects], dtype=np.int64),
                 points=(np.concatenate([o.points for o in objects]).astype(np.float32)
                         if objects else np.zeros((0, 3), np.float32)))
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def read_rooms(path: Path) -> tuple[list[Scene], str]:
    """Rooms and provenance of a split file written by ``save_rooms``."""
    with np.load(path, allow_pickle=False) as data:
        provenance = str(data["provenance"])
        names, labels, ids = data["names"].tolist(), data["labels"].tolist(), data["ids"].tolist()
        object_counts, corner_counts = data["object_counts"], data["corner_counts"]
        corners, matrices = data["corners"], data["matrices"]
        point_counts, points = data["point_counts"], data["points"].astype(np.float64)
    point_starts = np.concatenate([[0], np.cumsum(point_counts)])
    objects = [SceneObject(ids[i], labels[i], points[point_starts[i]:point_starts[i + 1]], matrices[i])
               for i in range(len(ids))]
    object_starts = np.concatenate([[0], np.cumsum(object_counts)])
    corner_starts = np.concatenate([[0], np.cumsum(corner_counts)])
    rooms = [Scene(tuple(objects[object_starts[r]:object_starts[r + 1]]),
                   corners[corner_starts[r]:corner_starts[r + 1]], names[r]) for r in range(len(names))]
    return rooms, provenance


def load_rooms(split: str, cache_dir: Path | str | None = None, *, sizes: SplitSizes | None = None,
               seed: int = 0) -> list[Scene]:
    """The rooms of ``split`` ("train", "val" or "test"), from ``<cache>/rooms/<split>.npz``.

    Built (and cached) when the file is missing or stale, and then read back:
    the file keeps points as float32, so the rooms of a rebuild are the ones
    every later load serves (an evaluation run that rebuilt its rooms scored
    33 of 1,312 records differently from the runs after it). ``cache_dir``
    defaults to the repository's ``cache/`` folder; without downloads there
    the rooms are procedural with primitive shapes, so this works offline.
    """
    _check_split(split)
    cache_dir = default_cache_dir() if cache_dir is None else Path(cache_dir)
    sizes = sizes or SplitSizes()
    provenance = _provenance(split, cache_dir, sizes, seed)
    path = cache_dir / ROOMS_DIR / f"{split}.npz"
    if path.is_file():
        rooms, stored = read_rooms(path)
        if stored == provenance:
            return rooms
    save_rooms(build_rooms(split, cache_dir, sizes, seed), path, provenance)
    return read_rooms(path)[0]
