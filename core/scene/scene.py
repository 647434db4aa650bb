"""The scene model of paper §3.1: S = (O, C), objects with points and labels plus corners.

A scene is a set of objects ``(P_i, l_i)`` (surface points and a semantic
label) and the room's corner points ``C``. This module holds the data classes
and the ``scene-analogy.scene/1`` file format (docs/formats.md §1) with full
validation: every problem is a ``BadInput`` naming the file, the object and
what is wrong.
"""
from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from ..errors import BadInput
from ..geometry.polygon import floor_height
from ..jsonio import read_json, write_json_atomic
from .sampling import derive_corners

SCENE_FORMAT = "scene-analogy.scene/1"
MAX_COORDINATE = 1e6   # metres: a larger coordinate is no room (and overflows the estimator's squares)
METRIC_OBJECT_SIZE = (0.05, 10.0)   # metres: where the middle object's largest side lies in a room


@dataclass(frozen=True)
class SceneObject:
    """One object: a unique id, a free-text label, surface points in world space."""

    id: str
    label: str
    points: np.ndarray  # (N, 3) float64, world coordinates
    matrix_world: np.ndarray | None = None  # (4, 4) pose, may be improper

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)


@dataclass(frozen=True)
class Scene:
    """A room: its objects and, when known, its corner points (floor and ceiling ring)."""

    objects: tuple[SceneObject, ...]
    corners: np.ndarray | None = None  # (M, 3) or None: derived by sampling.derive_corners
    name: str = ""
    _index: dict[str, int] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_index", {o.id: i for i, o in enumerate(self.objects)})

    @property
    def ids(self) -> list[str]:
        return [o.id for o in self.objects]

    def has(self, object_id: str) -> bool:
        return object_id in self._index

    def get(self, object_id: str) -> SceneObject:
        return self.objects[self._index[object_id]]

    def subset(self, ids: Iterable[str]) -> "Scene":
        keep = set(ids)
        return Scene(tuple(o for o in self.objects if o.id in keep), self.corners, self.name)

    def without(self, ids: Iterable[str]) -> "Scene":
        drop = set(ids)
        return Scene(tuple(o for o in self.objects if o.id not in drop), self.corners, self.name)

    def all_points(self) -> np.ndarray:
        if not self.objects:
            return np.zeros((0, 3))
        return np.concatenate([o.points for o in self.objects], axis=0)

    def room_corners(self) -> np.ndarray:
        """The corner points C: as given, else derived from the objects (none for an empty scene)."""
        if self.corners is not None:
            return self.corners
        points = self.all_points()
        return derive_corners(points) if len(points) else np.zeros((0, 3))

    def floor_height(self) -> float:
        """The floor: the lowest corner when corners are known, else the lowest object point."""
        known = self.corners is not None and len(self.corners) > 0
        return floor_height(self.corners if known else self.all_points())


def size_warning(sizes: Sequence[float], name: str) -> str | None:
    """A warning when a scene named ``name`` whose objects measure ``sizes`` (each the
    largest side of its box) does not look measured in metres, else None.

    The field's radius, the map's accuracy and every distance of the
    estimator are in metres (paper §3). A room's middle object is a chair, a
    table, a bed: 0.3-2 m. Beyond ``METRIC_OBJECT_SIZE`` the coordinates are
    most likely centimetres or millimetres (or kilometres), and no map will be
    found.
    """
    if len(sizes) == 0:
        return None
    size = float(np.median(sizes))
    low, high = METRIC_OBJECT_SIZE
    if low <= size <= high:
        return None
    scene = f"scene {name!r}" if name else "a scene"
    return (f"{scene} has objects {size:.3g} m across (the middle one): the estimator measures in metres; "
            "for coordinates in centimetres give the scene a Unit Scale of 0.01 (Blender: Scene Properties "
            "> Units) or convert them to metres")


def scene_fingerprint(scene: Scene) -> str:
    """A digest of everything a scene holds (ids, labels, points, poses, corners)."""
    h = hashlib.blake2b(digest_size=20)
    for o in scene.objects:
        h.update(f"{len(o.id)}:{o.id}{len(o.label)}:{o.label}".encode())
        h.update(np.ascontiguousarray(o.points, dtype=np.float64).tobytes())
        h.update(b"-" if o.matrix_world is None else np.asarray(o.matrix_world, dtype=np.float64).tobytes())
    h.update(b"-" if scene.corners is None else np.asarray(scene.corners, dtype=np.float64).tobytes())
    return h.hexdigest()


# ----------------------------------------------------------------------------------------
# validation helpers
# ----------------------------------------------------------------------------------------

def _where(source: str, obj: str | None) -> str:
    return f"{source}: object '{obj}'" if obj is not None else source


def checked_points(points: np.ndarray, where: str, what: str) -> np.ndarray:
    """(N, 3) ``points`` when every coordinate is finite and within ``MAX_COORDINATE``, else a ``BadInput``."""
    finite = np.isfinite(points).all(axis=1)
    bounded = np.abs(np.where(np.isfinite(points), points, 0.0)).max(axis=1, initial=0.0) <= MAX_COORDINATE
    if not (finite & bounded).all():
        row = int(np.flatnonzero(~(finite & bounded))[0])
        problem = ("contains a non-finite number" if not finite[row]
                   else f"has a coordinate beyond ±{MAX_COORDINATE:,.0f} m")
        raise BadInput(f"{where}: '{what}'[{row}] {problem}")
    return points


def checked_matrix(matrix: np.ndarray, where: str, what: str = "matrix_world") -> np.ndarray:
    """A 4x4 ``matrix`` when every entry is finite and within ``MAX_COORDINATE``, else a ``BadInput``."""
    if not np.all(np.isfinite(matrix)):
        raise BadInput(f"{where}: '{what}' contains a non-finite number")
    if np.abs(matrix).max() > MAX_COORDINATE:
        raise BadInput(f"{where}: '{what}' has an entry beyond ±{MAX_COORDINATE:,.0f}")
    return matrix


def check_scene(scene: Scene, source: str) -> Scene:
    """``scene`` when all its points, poses and corners are finite and bounded (for scenes built in memory).

    ``read_scene`` checks the same while it reads a file.
    """
    for o in scene.objects:
        checked_points(o.points, _where(source, o.id), "points")
        if o.matrix_world is not None:
            checked_matrix(np.asarray(o.matrix_world), _where(source, o.id))
    if scene.corners is not None:
        checked_points(np.asarray(scene.corners).reshape(-1, 3), source, "corners")
    return scene


def _floats(value: Any, where: str, what: str) -> np.ndarray:
    """Nested lists of numbers as a float array; an integer too large for a float is a ``BadInput``."""
    try:
        return np.asarray(value, dtype=np.float64)
    except OverflowError:
        raise BadInput(f"{where}: '{what}' has a number beyond ±{MAX_COORDINATE:,.0f}") from None


def point_array(value: Any, source: str, obj: str | None, what: str,
                allow_empty: bool = False) -> np.ndarray:
    """Validate a list of [x, y, z] numbers and return it as an (N, 3) float array."""
    where = _where(source, obj)
    if not isinstance(value, (list, tuple)):
        raise BadInput(f"{where}: '{what}' must be a list of [x, y, z] points")
    if not value and not allow_empty:
        raise BadInput(f"{where}: '{what}' is empty (at least one point is required)")
    for i, p in enumerate(value):
        if (not isinstance(p, (list, tuple)) or len(p) != 3
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p)):
            raise BadInput(f"{where}: '{what}'[{i}] is not a point of three numbers")
    return checked_points(_floats(value, where, what).reshape(-1, 3), where, what)


def matrix_array(value: Any, source: str, obj: str | None, what: str = "matrix_world") -> np.ndarray:
    """Validate a 4x4 row-major matrix of finite numbers."""
    where = _where(source, obj)
    if (not isinstance(value, (list, tuple)) or len(value) != 4
            or not all(isinstance(r, (list, tuple)) and len(r) == 4 for r in value)
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) for r in value for c in r)):
        raise BadInput(f"{where}: '{what}' must be a 4x4 matrix of numbers")
    return checked_matrix(_floats(value, where, what), where, what)


def _object_from_json(entry: Any, index: int, source: str) -> SceneObject:
    if not isinstance(entry, dict):
        raise BadInput(f"{source}: objects[{index}] is not a JSON object")
    oid = entry.get("id")
    if not isinstance(oid, str) or not oid:
        raise BadInput(f"{source}: objects[{index}]: 'id' is missing or not a non-empty string")
    label = entry.get("label")
    if not isinstance(label, str) or not label.strip():
        raise BadInput(f"{source}: object '{oid}': 'label' is missing or not a non-empty string")
    if "points" not in entry:
        raise BadInput(f"{source}: object '{oid}': 'points' is missing")
    points = point_array(entry["points"], source, oid, "points")
    matrix = None
    if entry.get("matrix_world") is not None:
        matrix = matrix_array(entry["matrix_world"], source, oid)
    return SceneObject(oid, label, points, matrix)


def scene_from_json(data: Any, source: str) -> Scene:
    """Build a validated ``Scene`` from parsed ``scene-analogy.scene/1`` JSON."""
    if not isinstance(data, dict):
        raise BadInput(f"{source}: top level must be a JSON object")
    fmt = data.get("format")
    if fmt != SCENE_FORMAT:
        raise BadInput(f"{source}: 'format' is {fmt!r}, expected '{SCENE_FORMAT}'")
    name = data.get("name", "")
    if not isinstance(name, str):
        raise BadInput(f"{source}: 'name' must be a string")
    raw_objects = data.get("objects")
    if not isinstance(raw_objects, list):
        raise BadInput(f"{source}: 'objects' is missing or not a list")
    objects = [_object_from_json(e, i, source) for i, e in enumerate(raw_objects)]
    seen: set[str] = set()
    for o in objects:
        if o.id in seen:
            raise BadInput(f"{source}: object '{o.id}': duplicate id")
        seen.add(o.id)
    corners = None
    if data.get("corners") is not None:
        corners = point_array(data["corners"], source, None, "corners")
    return Scene(tuple(objects), corners, name)


def scene_to_json(scene: Scene) -> dict[str, Any]:
    out: dict[str, Any] = {"format": SCENE_FORMAT, "name": scene.name}
    if scene.corners is not None:
        out["corners"] = np.asarray(scene.corners).tolist()
    objs = []
    for o in scene.objects:
        entry: dict[str, Any] = {"id": o.id, "label": o.label, "points": o.points.tolist()}
        if o.matrix_world is not None:
            entry["matrix_world"] = np.asarray(o.matrix_world).tolist()
        objs.append(entry)
    out["objects"] = objs
    return out


def read_scene(path: str | os.PathLike) -> Scene:
    """Read and validate a scene file; raises ``BadInput`` naming the file."""
    return scene_from_json(read_json(path), str(path))


def write_scene(scene: Scene, path: str | os.PathLike) -> None:
    write_json_atomic(path, scene_to_json(scene))


def parse_id_list(text: str) -> list[str]:
    """Split a comma-separated id list where ``\\,`` is a literal comma (docs/formats.md §2)."""
    ids: list[str] = []
    current: list[str] = []
    i = 0
    while i < len(text):
        ch = text[i]
        if ch == "\\" and i + 1 < len(text) and text[i + 1] == ",":
            current.append(",")
            i += 2
            continue
        if ch == ",":
            ids.append("".join(current))
            current = []
        else:
            current.append(ch)
        i += 1
    ids.append("".join(current))
    return [s for s in (x.strip() for x in ids) if s]


def resolve_ids(scene: Scene, ids: Sequence[str], source: str, what: str = "--roi") -> list[str]:
    """Check that every id names an object of ``scene``; unknown ids are a ``BadInput``."""
    if not ids:
        raise BadInput(f"{what}: no object ids given")
    missing = [i for i in ids if not scene.has(i)]
    if missing:
        raise BadInput(f"{source}: object '{missing[0]}' named in {what} is not in the scene")
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if list(ids).count(i) > 1)
        raise BadInput(f"{what}: object '{dup}' is listed twice")
    return list(ids)
