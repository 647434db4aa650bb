"""Blender objects -> the keypoint scene of paper §3.1 (``core.scene.Scene``), one object per asset.

Each piece of furniture becomes ``(P_i, l_i)``: what a user thinks of as one
object is often a hierarchy (an Empty or mesh root with child meshes, any
depth), a collection instance or a set of geometry-nodes instances, so the
room's objects are first grouped into assets by ``core.group_assets`` (or,
when the user asks for it, each object alone). An asset's points are
sampled uniformly by area over all its parts' *evaluated* surfaces in world
space (modifiers, parents, constraints and instances included); its label is
the root's (the user's, else what its names, its instanced collection or its
asset catalog and tags say, else its parts' names); its matrix is the root's.
Objects named as room structure (floor, walls, ceiling) give the room corners
``C`` (the outline of the structure and of the objects' boxes) instead of
being objects; anything without a surface is skipped and reported.

Geometry is read once per unique geometry, keyed by the geometry itself
(the mesh datablock shared by linked duplicates and instances, an object's own
evaluated mesh when modifiers make it its own, each geometry-nodes instance's
mesh), never by the instancer. Reading uses the evaluated data in place
(``foreach_get`` of attributes into numpy, no ``to_mesh()`` copy for meshes)
and keeps only the samples, so memory stays flat however heavy the room. A
mesh whose only modifiers are Subdivision Surface is sampled on its cage:
the subdivided surface lies within millimetres of a modelled cage, and
Blender computes it on the CPU only when asked (GPU subdivision leaves no CPU
mesh), at up to seconds per mesh. Ray casts onto supports use the exact
surface (``asset_surface``).

The user's label and the "leave out" flag are plain custom properties of the
object, so scripts and files can set them without the extension.
"""
from __future__ import annotations

import time
import zlib
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import bpy
import numpy as np

from ..core import (
    ASSETS,
    OBJECTS,
    SURFACE_SAMPLES,
    Asset,
    Node,
    Scene,
    SceneObject,
    check_scene,
    derive_corners,
    every_object_alone,
    fan_triangles,
    group_assets,
    normalise_label,
    normalise_text,
    sample_surface,
    transform_points,
    triangle_areas,
)
from .compat import evaluated_data_id
from .units import to_metres

RESULT_TAG = "scene_analogy_result"          # custom property on everything write-back creates
LABEL_PROPERTY = "scene_analogy_label"       # custom property: the user's label for an object
IGNORE_PROPERTY = "scene_analogy_ignore"     # custom property: leave the object out of both rooms
STRUCTURE_WORDS = frozenset({"floor", "ground", "wall", "walls", "ceiling"})
SURFACE_TYPES = frozenset({"MESH", "CURVE", "SURFACE", "FONT", "META"})   # object types with a surface
GROUPINGS = (ASSETS, OBJECTS)
PROGRESS_INTERVAL_S = 0.1

Progress = Callable[[float, str], None]      # (fraction done, phase), as the estimator reports it


@dataclass(frozen=True)
class Skipped:
    """An object that did not become a scene object, and why."""

    name: str
    reason: str

    def __str__(self) -> str:
        return f"'{self.name}' skipped: {self.reason}"


@dataclass(frozen=True)
class RoomExport:
    """A room as the estimator sees it, plus what was left out and which objects make each asset."""

    scene: Scene
    skipped: tuple[Skipped, ...]
    structure: tuple[str, ...]                      # names of the objects used as room structure
    assets: dict[str, tuple[str, ...]] = field(default_factory=dict)   # root -> its parts, root first

    def root_of(self, name: str) -> str | None:
        """The root of the asset ``name`` belongs to (None: in no asset of this room)."""
        return next((root for root, parts in self.assets.items() if name in parts), None)


# ----------------------------------------------------------------------------------------
# what an object is: structure, labels, flags
# ----------------------------------------------------------------------------------------

def object_id(obj: bpy.types.Object) -> str:
    """An object's id in the exported rooms: its name, with its library's when it is linked
    (``name_full``: a name is unique only within one file, so a linked "Chair" and a local
    one are two objects; for local objects this is the plain name)."""
    return obj.name_full


def object_of(oid: str) -> bpy.types.Object | None:
    """The object whose ``object_id`` is ``oid``, else the one named ``oid`` (a name typed by
    a user, local objects first); None: there is none."""
    obj = bpy.data.objects.get(oid)
    if obj is not None and obj.name_full == oid:
        return obj
    return next((o for o in bpy.data.objects if o.name_full == oid), obj)


def is_result(obj: bpy.types.Object) -> bool:
    """Whether ``obj`` was written by an earlier transfer (never part of a room)."""
    return RESULT_TAG in obj.keys()


def is_structure(obj: bpy.types.Object) -> bool:
    """Floor, walls and ceiling: meshes recognised by the words of their name.

    A name that also names furniture ("Floor Lamp", "Wall Cabinet") or an
    object the user labelled is furniture, not structure.
    """
    if obj.type != "MESH" or LABEL_PROPERTY in obj.keys() or normalise_label(obj.name) is not None:
        return False
    return bool(STRUCTURE_WORDS & set(normalise_text(obj.name).split()))


def _asset_metadata(obj: bpy.types.Object) -> list[str]:
    """Catalog name and tags of the asset the object is, or instances (marked or linked assets)."""
    names = []
    sources = [obj]
    if obj.instance_type == "COLLECTION" and obj.instance_collection is not None:
        sources.append(obj.instance_collection)
    for source in sources:
        data = source.asset_data
        if data is not None:
            names.append(data.catalog_simple_name)
            names.extend(tag.name for tag in data.tags)
    return [n for n in names if n]


def label_candidates(obj: bpy.types.Object) -> list[str]:
    """Names that may say what an object is, most specific first."""
    names = [obj.name]
    if obj.data is not None:
        names.append(obj.data.name)
    if obj.instance_type == "COLLECTION" and obj.instance_collection is not None:
        names.append(obj.instance_collection.name)
    if obj.override_library is not None and obj.override_library.reference is not None:
        names.append(obj.override_library.reference.name)
    return names + _asset_metadata(obj)


def suggest_label(obj: bpy.types.Object) -> str | None:
    """The first vocabulary entry the object, its data, instanced collection or asset metadata names."""
    return next((label for label in map(normalise_label, label_candidates(obj)) if label is not None), None)


def user_label(obj: bpy.types.Object) -> str:
    """The label the user gave the object ('' when none)."""
    return str(obj.get(LABEL_PROPERTY, "")).strip()


def is_ignored(obj: bpy.types.Object) -> bool:
    return bool(obj.get(IGNORE_PROPERTY, False))


def own_label(obj: bpy.types.Object) -> str | None:
    """The vocabulary entry the object's own label or names give (None: none)."""
    text = user_label(obj)
    return normalise_label(text) if text else suggest_label(obj)


def label_text(obj: bpy.types.Object, asset: Asset | None = None) -> str:
    """The label given to the estimator for the asset rooted at ``obj``.

    The user's label, else the asset's (root, then parts), else what the
    root's collections are called, else the root's name itself.
    """
    if user_label(obj):
        return user_label(obj)
    label = asset.label if asset is not None else suggest_label(obj)
    if label is None:
        label = next((normalise_label(c.name) for c in obj.users_collection if normalise_label(c.name)), None)
    return label or obj.name


# ----------------------------------------------------------------------------------------
# assets
# ----------------------------------------------------------------------------------------

def room_nodes(objects: Sequence[bpy.types.Object]) -> list[Node]:
    """The room's objects as the asset rule sees them (parents outside the room count as none)."""
    ids = {object_id(o) for o in objects}

    def parent_in_room(o: bpy.types.Object) -> str | None:
        parent = None if o.parent is None else object_id(o.parent)
        return parent if parent in ids else None

    return [Node(object_id(o), parent_in_room(o), own_label(o),
                 separate=bool(user_label(o)) or o.asset_data is not None
                 or (o.instance_type == "COLLECTION" and o.instance_collection is not None),
                 structure=is_structure(o),
                 instanced=o.parent is not None and o.parent.instance_type in {"VERTS", "FACES"})
            for o in objects]


def room_assets(objects: Sequence[bpy.types.Object], grouping: str = ASSETS) -> list[Asset]:
    """The assets of a room (``grouping`` ASSETS), or each object alone (OBJECTS)."""
    if grouping not in GROUPINGS:
        raise ValueError(f"grouping must be one of {GROUPINGS}, got {grouping!r}")
    nodes = room_nodes([o for o in objects if not is_result(o)])
    return group_assets(nodes) if grouping == ASSETS else every_object_alone(nodes)


def _has_geometry(obj: bpy.types.Object) -> bool:
    return obj.type in SURFACE_TYPES or (obj.instance_type == "COLLECTION" and obj.instance_collection is not None)


# ----------------------------------------------------------------------------------------
# reading evaluated geometry
# ----------------------------------------------------------------------------------------

def _subdivision_only(obj: bpy.types.Object) -> bool:
    """Whether every active modifier of a mesh object is a Subdivision Surface (it has a cage to sample)."""
    active = [m for m in obj.modifiers if m.show_viewport]
    return (obj.type == "MESH" and bool(active) and all(m.type == "SUBSURF" for m in active)
            and obj.data.shape_keys is None)


def _shares_mesh(obj: bpy.types.Object) -> bool:
    """Whether the object's evaluated surface is its mesh datablock's (no modifier, shape key or deform)."""
    return (not any(m.show_viewport for m in obj.modifiers) and obj.data.shape_keys is None
            and obj.parent_type in {"OBJECT", "BONE", "VERTEX", "VERTEX_3"})


def _geometry_key(inst: bpy.types.DepsgraphObjectInstance) -> tuple[str, int]:
    """Instances with the same key show the same local geometry (the cache key of ``_read``)."""
    obj = inst.object
    original = obj.original
    if obj.type == "MESH":
        if _subdivision_only(original):
            return "CAGE", original.data.session_uid
        if inst.is_instance and inst.parent.original == original:
            return "GN", evaluated_data_id(obj.data)       # geometry made by the instancer's nodes
        if _shares_mesh(original):
            return "ME", evaluated_data_id(obj.data)
    return "OB", original.session_uid


def mesh_arrays(mesh: bpy.types.Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float32 in the mesh's own space and triangles (T, 3), read in bulk."""
    if len(mesh.vertices) == 0 or len(mesh.polygons) == 0:          # no position or corner attributes
        return np.zeros((0, 3), dtype=np.float32), np.zeros((0, 3), dtype=np.int64)
    verts = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.attributes["position"].data.foreach_get("vector", verts)
    corners = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.attributes[".corner_vert"].data.foreach_get("value", corners)
    starts = np.empty(len(mesh.polygons), dtype=np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    sizes = np.diff(np.append(starts, len(corners)))
    return verts.reshape(-1, 3), fan_triangles(corners, sizes)


def _surface_arrays(obj: bpy.types.Object, exact: bool) -> tuple[np.ndarray, np.ndarray]:
    """An evaluated object's surface in its own space (the cage of a subdivided mesh unless ``exact``)."""
    if obj.type == "MESH":
        if not exact and _subdivision_only(obj.original):
            return mesh_arrays(obj.original.data)
        return mesh_arrays(obj.data)
    mesh = obj.to_mesh()       # curves, text, surfaces, metaballs: no mesh of their own to read
    try:
        return mesh_arrays(mesh)
    finally:
        obj.to_mesh_clear()


@dataclass(frozen=True)
class _Samples:
    """Surface samples of one geometry in its own space, and its area."""

    points: np.ndarray
    area: float


def _read(obj: bpy.types.Object, count: int, seed: int) -> _Samples | None:
    """``count`` samples of an evaluated object's surface (None: no faces); seeded by the geometry itself."""
    verts, tris = _surface_arrays(obj, exact=False)
    if len(verts) == 0 or len(tris) == 0:
        return None
    areas = triangle_areas(verts, tris).astype(np.float64)
    rng = np.random.default_rng([seed, zlib.crc32(verts.tobytes()), len(tris)])
    return _Samples(sample_surface(verts, tris, count, rng, areas), float(areas.sum()))


def _area_scale(matrix: np.ndarray) -> float:
    """How a transform scales areas (exact for uniform scale)."""
    return abs(float(np.linalg.det(matrix[:3, :3]))) ** (2.0 / 3.0)


def _apportion(weights: np.ndarray, total: int) -> np.ndarray:
    """``total`` split in proportion to ``weights`` (largest remainders), summing to ``total``."""
    share = weights / weights.sum() * total
    counts = np.floor(share).astype(np.int64)
    counts[np.argsort(counts - share, kind="stable")[: total - counts.sum()]] += 1
    return counts


@dataclass
class _Gathered:
    samples: dict[tuple[str, int], _Samples | None] = field(default_factory=dict)
    instances: dict[str, list[tuple[tuple[str, int], np.ndarray]]] = field(default_factory=dict)
    matrices: dict[str, np.ndarray] = field(default_factory=dict)   # evaluated matrix_world per root
    seen: set[str] = field(default_factory=set)                     # objects met in the depsgraph

    def points(self, root: str, count: int) -> np.ndarray | None:
        """The asset's world-space points: ``count`` spread over its instances by their area."""
        found = [(self.samples[k], m) for k, m in self.instances.get(root, ())]
        if not found:
            return None
        areas = np.array([s.area * _area_scale(m) for s, m in found])
        if areas.sum() <= 0:
            return np.concatenate([transform_points(s.points, m) for s, m in found])
        quotas = _apportion(areas, count)
        return np.concatenate([transform_points(s.points[:q], m) for (s, m), q in zip(found, quotas) if q])


def _gather(depsgraph: bpy.types.Depsgraph, root_of: dict[str, str], count: int, seed: int,
            progress: Progress | None, phase: str) -> _Gathered:
    """Samples of every unique geometry the wanted objects show, and where each instance puts them
    (world matrices into metres)."""
    out = _Gathered()
    metres = to_metres(depsgraph.scene)
    last = time.perf_counter()
    hidden: dict[str, bool] = {}
    for inst in depsgraph.object_instances:
        original = (inst.parent if inst.is_instance else inst.object).original
        owner = object_id(original)
        root = root_of.get(owner)
        if root is None:
            continue
        if owner not in hidden:                # hidden in the view layer (the eye): not in the room as seen
            hidden[owner] = not original.visible_get(view_layer=depsgraph.view_layer)
        if hidden[owner]:
            continue
        out.seen.add(owner)
        if not inst.is_instance and owner == root:
            out.matrices[root] = metres @ np.array(inst.matrix_world, dtype=np.float64)
        if inst.object.type not in SURFACE_TYPES:
            continue
        key = _geometry_key(inst)
        if key not in out.samples:
            out.samples[key] = _read(inst.object, count, seed)
            if progress is not None and time.perf_counter() - last > PROGRESS_INTERVAL_S:
                progress(len(out.seen) / len(root_of), phase)
                last = time.perf_counter()
        if out.samples[key] is not None:
            out.instances.setdefault(root, []).append((key, metres @ np.array(inst.matrix_world, dtype=np.float64)))
    return out


def _structure_points(objects: Iterable[bpy.types.Object], depsgraph: bpy.types.Depsgraph) -> np.ndarray:
    """The structure objects' vertices in metres."""
    pts = []
    metres = to_metres(depsgraph.scene)
    for obj in objects:
        obj_eval = obj.evaluated_get(depsgraph)
        verts, _ = _surface_arrays(obj_eval, exact=False)
        pts.append(transform_points(verts.astype(np.float64), metres @ np.array(obj_eval.matrix_world)))
    return np.concatenate(pts) if pts else np.zeros((0, 3))


def _box_corners(points: np.ndarray) -> np.ndarray:
    """The 8 corners of the points' axis-aligned box (what an object adds to the room's outline)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def asset_surface(parts: Sequence[str], depsgraph: bpy.types.Depsgraph) -> tuple[np.ndarray, np.ndarray]:
    """The exact evaluated surface of an asset's parts in world space, in metres: vertices (V, 3),
    triangles (T, 3)."""
    wanted = set(parts)
    metres = to_metres(depsgraph.scene)
    verts, tris, offset = [], [], 0
    for inst in depsgraph.object_instances:
        owner = object_id((inst.parent if inst.is_instance else inst.object).original)
        if owner not in wanted or inst.object.type not in SURFACE_TYPES:
            continue
        v, t = _surface_arrays(inst.object, exact=True)
        verts.append(transform_points(v.astype(np.float64), metres @ np.array(inst.matrix_world, dtype=np.float64)))
        tris.append(t + offset)
        offset += len(v)
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(verts), np.concatenate(tris)


# ----------------------------------------------------------------------------------------
# a room
# ----------------------------------------------------------------------------------------

def _skip_reason(asset: Asset, objects: dict[str, bpy.types.Object], gathered: _Gathered) -> str | None:
    """Why an asset has no points (None: it has)."""
    if asset.root in gathered.instances:
        return None
    parts = [objects[p] for p in asset.parts]
    if not any(_has_geometry(p) for p in parts):
        return f"not a mesh ({objects[asset.root].type.lower()})"
    if not any(object_id(p) in gathered.seen for p in parts):
        return "not visible (hidden, or in an excluded collection)"
    return "has no faces"


def export_room(objects: Sequence[bpy.types.Object], depsgraph: bpy.types.Depsgraph, name: str,
                samples: int = SURFACE_SAMPLES.default, seed: int = 0,
                ignore: frozenset[str] = frozenset(), honour_marks: bool = True, grouping: str = ASSETS,
                progress: Progress | None = None) -> RoomExport:
    """The room made of ``objects`` as a ``Scene``: one object per asset with points and label, and corners.

    Assets holding an object named in ``ignore`` are left out, and (with
    ``honour_marks``) those whose root is marked to be ignored, as are parts
    marked to be ignored. ``progress`` hears how far the export is, about ten
    times a second while unique geometries are read, and once at the end.
    """
    objects = [o for o in objects if not is_result(o)]
    by_name = {object_id(o): o for o in objects}
    assets = room_assets(objects, grouping)
    structure = [o for o in objects if is_structure(o) and object_id(o) not in ignore
                 and not (honour_marks and is_ignored(o))]
    skipped: list[Skipped] = []
    kept: list[Asset] = []
    for asset in assets:
        root = by_name[asset.root]
        if ignore & set(asset.parts) or (honour_marks and is_ignored(root)):
            skipped.append(Skipped(asset.root, "marked to be ignored"))
        else:
            kept.append(asset)
    root_of = {part: a.root for a in kept for part in a.parts
               if part == a.root or not (honour_marks and is_ignored(by_name[part]))}
    phase = f"exporting {name}"
    gathered = _gather(depsgraph, root_of, samples, seed, progress, phase)
    scene_objects = []
    for asset in kept:
        reason = _skip_reason(asset, by_name, gathered)
        if reason is not None:
            skipped.append(Skipped(asset.root, reason))
            continue
        root = by_name[asset.root]
        matrix = gathered.matrices.get(asset.root)
        if matrix is None:                     # a hidden root whose parts are visible
            matrix = to_metres(depsgraph.scene) @ np.array(root.matrix_world, dtype=np.float64)
        scene_objects.append(SceneObject(asset.root, label_text(root, asset), gathered.points(asset.root, samples),
                                         matrix))
    corners = None
    if structure:
        everything = [_structure_points(structure, depsgraph)] + [_box_corners(o.points) for o in scene_objects]
        corners = derive_corners(np.concatenate(everything))
    if progress is not None:
        progress(1.0, phase)
    return RoomExport(check_scene(Scene(tuple(scene_objects), corners, name), f"room '{name}'"), tuple(skipped),
                      tuple(object_id(o) for o in structure), {a.root: a.parts for a in assets})
