"""Keypoints and their features on disk: a cache shared by processes and sessions (paper §3.3).

The features of a scene's keypoints depend only on the keypoints (positions,
classes, owners, farthest-point ranks) and on the field (its config, weights
and backend), so ``feature_key`` hashes exactly those, and a room seen before
(in another Blender session, or by another job of a batch) costs a file read
instead of the field. One file per key, ``<key>.npz``, holds the computed rows
(``KeypointFeatures.rows``: indices and features), the key and the keypoint
count; no pickle (``np.load(allow_pickle=False)``).

The keypoints themselves are kept beside them (``keypoint_key``: the scene's
content, the budget, the label vocabulary and the sampling's version): a
reference of 1,000 objects takes 0.16 s to sample, a third of an estimate
whose features come from disk.

Safe for concurrent use: a file is written to a temporary file in the same
folder and renamed into place (``os.replace``), so readers see a whole file or
none; a file that fails to load or to validate is treated as absent (its rows
are recomputed and the file rewritten). Two processes adding rows to the same
key at once may lose one's additions, which costs only recomputation. The
folder is kept under ``limit_bytes`` by evicting the least recently used files
(a read refreshes a file's modification time).
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BadInput
from ..scene.keypoints import KeypointScene
from ..scene.labels import NUM_CLASSES

SUFFIX = ".npz"
TEMP_SUFFIX = ".tmp"
STALE_TEMP_S = 3600.0          # a temporary file this old was left by a crashed writer
DEFAULT_LIMIT_BYTES = 1 << 30


def feature_key(kp: KeypointScene, field_fingerprint: str) -> str:
    """What a keypoint scene's features depend on, as a hex digest."""
    return hashlib.sha256(f"{field_fingerprint}:{kp.fingerprint}".encode()).hexdigest()


def _touch(path: Path) -> None:
    """Mark a file as just used (the eviction goes by modification time); best effort."""
    try:
        os.utime(path)
    except OSError:
        pass


@dataclass(frozen=True)
class FeatureCache:
    """A folder of feature files with a size limit (least recently used files go first)."""

    folder: Path
    limit_bytes: int = DEFAULT_LIMIT_BYTES

    def __post_init__(self) -> None:
        object.__setattr__(self, "folder", Path(self.folder))

    @classmethod
    def at(cls, folder: str | os.PathLike, limit_bytes: int = DEFAULT_LIMIT_BYTES,
           what: str = "--cache-dir") -> "FeatureCache":
        """A cache in ``folder`` (created when missing); a path that is not a folder is a BadInput."""
        path = Path(folder).expanduser()
        if path.exists() and not path.is_dir():
            raise BadInput(f"{what}: '{path}' is not a folder")
        if limit_bytes < 0:
            raise BadInput(f"{what}: the size limit must not be negative, got {limit_bytes} bytes")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BadInput(f"{what}: cannot create '{path}' ({exc.strerror or exc})") from None
        return cls(path, int(limit_bytes))

    def path(self, key: str) -> Path:
        return self.folder / f"{key}{SUFFIX}"

    def load(self, key: str, count: int, dim: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The stored rows of ``key`` (indices, (n, dim) float32), or None when there is no
        valid file for it."""
        path = self.path(key)
        try:
            with np.load(path, allow_pickle=False) as data:
                stored_key, stored_count = str(data["key"]), int(data["count"])
                index, values = data["index"], data["values"]
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None
        if (stored_key != key or stored_count != count or index.ndim != 1
                or values.shape != (len(index), dim) or values.dtype != np.float32
                or not np.issubdtype(index.dtype, np.integer)
                or (len(index) and (index.min() < 0 or index.max() >= count))
                or not np.all(np.isfinite(values))):
            return None
        _touch(path)
        return index.astype(np.int64), values

    def save(self, key: str, count: int, index: np.ndarray, values: np.ndarray) -> None:
        """Store the rows of ``key``, with those already on disk, atomically; then evict.

        Raises OSError when the folder cannot be written.
        """
        stored = self.load(key, count, values.shape[1])
        if stored is not None:
            new = ~np.isin(stored[0], index)
            index = np.concatenate([index, stored[0][new]])
            values = np.concatenate([values, stored[1][new]])
        self._write(key, count=np.array(count), index=np.asarray(index, dtype=np.int64),
                    values=np.asarray(values, dtype=np.float32))

    def load_keypoints(self, key: str) -> tuple[KeypointScene, list[str]] | None:
        """The keypoint scene stored under ``key`` (``keypoint_key``) and its label warnings,
        or None when there is no valid file for it."""
        path = self.path(key)
        try:
            with np.load(path, allow_pickle=False) as data:
                if str(data["key"]) != key:
                    return None
                points, classes, owner, rank = (data[k] for k in ("points", "classes", "owner", "rank"))
                ids, labels, warnings = (data[k].tolist() for k in ("object_ids", "labels", "warnings"))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None
        m = len(points)
        if (points.shape != (m, 3) or not np.all(np.isfinite(points))
                or any(a.shape != (m,) or not np.issubdtype(a.dtype, np.integer)
                       for a in (classes, owner, rank))
                or len(ids) != len(labels) or not all(isinstance(x, str) for x in ids + labels + warnings)
                or (m and (owner.min() < -1 or owner.max() >= len(ids)
                           or classes.min() < 0 or classes.max() >= NUM_CLASSES))):
            return None
        _touch(path)
        kp = KeypointScene(points.astype(np.float64), classes.astype(np.int64), owner.astype(np.int64),
                           tuple(ids), tuple(labels), rank.astype(np.int64))
        return kp, warnings

    def save_keypoints(self, key: str, kp: KeypointScene, warnings: list[str]) -> None:
        """Store a keypoint scene and its label warnings under ``key``, atomically; then evict.

        Raises OSError when the folder cannot be written.
        """
        self._write(key, points=kp.points, classes=kp.classes, owner=kp.owner, rank=kp.rank,
                    object_ids=np.array(kp.object_ids, dtype=str), labels=np.array(kp.labels, dtype=str),
                    warnings=np.array(warnings, dtype=str))

    def _write(self, key: str, **arrays: np.ndarray) -> None:
        """Write ``<key>.npz`` (the key and ``arrays``) through a temporary file; then evict."""
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.folder, prefix=f".{key[:16]}.", suffix=TEMP_SUFFIX)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, key=np.array(key), **arrays)
            os.replace(tmp, self.path(key))
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        self.evict(keep=self.path(key))

    def evict(self, keep: Path | None = None) -> None:
        """Remove the least recently used files until the folder is within the limit, and
        temporary files left by crashed writers. ``keep`` (the file just written) stays."""
        now = time.time()
        files = []
        for entry in os.scandir(self.folder):
            try:
                info = entry.stat()
            except OSError:
                continue
            if entry.name.endswith(TEMP_SUFFIX):
                if now - info.st_mtime > STALE_TEMP_S:
                    Path(entry.path).unlink(missing_ok=True)
            elif entry.name.endswith(SUFFIX) and entry.is_file():
                files.append((info.st_mtime, info.st_size, Path(entry.path)))
        total = sum(size for _, size, _ in files)
        for _, size, path in sorted(files, key=lambda f: f[0]):
            if total <= self.limit_bytes:
                break
            if keep is not None and path == keep:
                continue
            try:
                path.unlink()
            except OSError:        # in use elsewhere (Windows) or already gone
                continue
            total -= size
