"""Writing transfers into the reference room (paper §4.2: object placement and trajectory transfer).

The geometry is core's (``place_objects_by_maps``, ``transfer_path_by_map``);
this module turns their poses into Blender data:

- placement: each prop (an asset: its root and its parts) becomes linked
  duplicates (shared meshes, the parts under the root's duplicate as in the
  source) with the root at its new pose, then dropped onto the exact surface
  of its support asset by ray casts (``mathutils.bvhtree``) under its
  footprint, since the core only sees surface samples;
- path: the agent (an asset too: a rig brings its children and its action)
  becomes linked duplicates whose mover, the root object or the rig's root
  bone, is keyed along the mapped path at the same frames with the same key
  styles (core's ``transfer_path_by_map`` keeps it at its height above the
  reference floor), plus a poly curve showing the path. Its other animation
  (the other bones, scale, custom properties) comes along in a copy of its
  action.

Everything written lives in the reference room's results collection, tagged
with custom properties (``scene_analogy_result`` = kind, ``<kind>_part`` for
a duplicated part; ``scene_analogy_source`` = the source (the asset's root)
and ``scene_analogy_support`` = the support, as ID pointers, so renaming
either keeps the tags true; ``scene_analogy_place`` = the map, i.e. the
analogous place, it was written for); the caller removes the earlier results
of a source before writing again, so re-runs never pile up.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import bpy
import numpy as np
from mathutils import Matrix, Vector
from mathutils.bvhtree import BVHTree

from ..core import (
    Asset,
    Placement,
    Prop,
    Scene,
    SceneMap,
    TransferredPath,
    moved_points,
    path_headings,
    place_objects_by_maps,
    rotation_z,
)
from .export import RESULT_TAG, RoomExport, asset_surface, object_id, object_of
from .keyframes import (
    Motion,
    SampledPath,
    assign_action,
    clear_transform_keys,
    key_transform,
)
from .units import from_metres

SOURCE_TAG = "scene_analogy_source"
SUPPORT_TAG = "scene_analogy_support"
PLACE_TAG = "scene_analogy_place"
PLACEMENT, AGENT, PATH_CURVE = "placement", "agent", "path_curve"
PART_SUFFIX = "_part"  # the kind of a duplicated part: "placement_part", "agent_part"
DROP_REACH = 0.2      # metres above the placed bottom a support surface may still be found


@dataclass(frozen=True)
class Written:
    """One object write-back created, for reports."""

    name: str
    source: str
    kind: str
    support: str | None = None
    place: int = 0                            # the map (analogous place) it was written for
    warnings: tuple[str, ...] = ()
    matrix_world: np.ndarray | None = None    # placements: the pose
    frames: np.ndarray | None = None          # agents: keyframes and their locations
    points: np.ndarray | None = None

    def to_json(self) -> dict:
        out = {"name": self.name, "source": self.source, "kind": self.kind, "support": self.support,
               "map": self.place, "warnings": list(self.warnings)}
        for key in ("matrix_world", "frames", "points"):
            if getattr(self, key) is not None:
                out[key] = np.asarray(getattr(self, key)).tolist()
        return out


# ----------------------------------------------------------------------------------------
# the results collection
# ----------------------------------------------------------------------------------------

def source_of(obj: bpy.types.Object) -> bpy.types.Object | None:
    """The object a result was written from (files of earlier versions tagged it by name)."""
    tag = obj.get(SOURCE_TAG)
    return bpy.data.objects.get(tag) if isinstance(tag, str) else tag


def remove_results(collection: bpy.types.Collection, sources: Sequence[bpy.types.Object], kinds: set[str]) -> None:
    """Delete earlier results (every place, with their parts) of these sources and kinds, and data only they used."""
    wanted = {s.session_uid for s in sources}
    kinds = kinds | {k + PART_SUFFIX for k in kinds}
    for obj in list(collection.objects):
        source = source_of(obj)
        if obj.get(RESULT_TAG) in kinds and source is not None and source.session_uid in wanted:
            data = obj.data
            action = obj.animation_data.action if obj.animation_data else None
            bpy.data.objects.remove(obj)
            if isinstance(data, bpy.types.Curve) and data.users == 0:
                bpy.data.curves.remove(data)
            if action is not None and action.users == 0:
                bpy.data.actions.remove(action)


def _tag(obj: bpy.types.Object, kind: str, source: bpy.types.Object, place: int) -> None:
    obj[RESULT_TAG] = kind
    obj[SOURCE_TAG] = source
    obj[PLACE_TAG] = place


def duplicate_asset(root: bpy.types.Object, parts: Sequence[str], collection: bpy.types.Collection,
                    kind: str, place: int) -> bpy.types.Object:
    """Linked duplicates of an asset, the parts under the root's duplicate as in the source; returns the root's.

    The root's duplicate is free of its parent, constraints and animation;
    the parts keep theirs, and modifiers or constraints that pointed at a
    part of the asset (a rig's Armature modifier) point at its duplicate.
    """
    copies: dict[str, bpy.types.Object] = {}
    for name in parts:                       # root first, every parent before its children
        src = object_of(name)
        dup = src.copy()
        for key in (RESULT_TAG, SOURCE_TAG, SUPPORT_TAG, PLACE_TAG):
            if key in dup.keys():
                del dup[key]
        if src == root:
            dup.parent = None
            dup.constraints.clear()
            dup.animation_data_clear()
            _tag(dup, kind, src, place)
        else:
            dup.parent = copies[object_id(src.parent)]
            _tag(dup, kind + PART_SUFFIX, root, place)
        collection.objects.link(dup)
        copies[name] = dup
    for dup in copies.values():
        for item in (*dup.modifiers, *dup.constraints):
            for attribute in ("object", "target"):
                pointed = getattr(item, attribute, None)
                if isinstance(pointed, bpy.types.Object) and object_id(pointed) in copies:
                    setattr(item, attribute, copies[object_id(pointed)])
    return copies[object_id(root)]


# ----------------------------------------------------------------------------------------
# placement
# ----------------------------------------------------------------------------------------

def support_bvh(surface: tuple[np.ndarray, np.ndarray], footprint: np.ndarray) -> BVHTree | None:
    """The part of a support's world surface (vertices, triangles) over ``footprint``, for ray casts."""
    verts, tris = surface
    lo, hi = footprint.min(axis=0), footprint.max(axis=0)
    corners = verts[tris][:, :, :2]
    near = np.all((corners.max(axis=1) >= lo) & (corners.min(axis=1) <= hi), axis=1)
    if not near.any():
        return None
    used, local = np.unique(tris[near], return_inverse=True)
    return BVHTree.FromPolygons(verts[used].tolist(), local.reshape(-1, 3).tolist())


def drop_height(bvh: BVHTree, footprint: np.ndarray, bottom: float, reach: float = DROP_REACH) -> float | None:
    """Height of the highest surface hit by vertical rays under the footprint, below bottom + reach."""
    down = Vector((0.0, 0.0, -1.0))
    best = None
    for x, y in footprint:
        hit, _, _, _ = bvh.ray_cast(Vector((x, y, bottom + reach)), down, 2 * reach)
        if hit is not None and (best is None or hit.z > best):
            best = hit.z
    return best


def footprint_probes(points: np.ndarray) -> np.ndarray:
    """The xy centre and the four corners of the points' xy box, pulled in by 10 %."""
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    centre, half = (lo + hi) / 2, 0.9 * (hi - lo) / 2
    return np.array([centre] + [centre + half * s for s in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def _dropped(prop: Prop, placement: Placement, surface: tuple[np.ndarray, np.ndarray] | None
             ) -> tuple[np.ndarray, tuple[str, ...]]:
    """The placement's pose moved down (or up) onto the exact surface of its support, and its warnings."""
    matrix = placement.matrix_world.copy()
    warnings = list(placement.warnings)
    if surface is not None:
        points = moved_points(prop, placement.matrix_world)
        bottom = float(points[:, 2].min())
        probes = footprint_probes(points)
        bvh = support_bvh(surface, probes)
        height = drop_height(bvh, probes, bottom) if bvh is not None else None
        if height is not None:
            matrix[2, 3] += height - bottom
        else:
            warnings.append(f"no ray under '{prop.id}' hit its support '{placement.support}'")
    return matrix, tuple(warnings)


def place_props(maps: Sequence[tuple[int, SceneMap]], reference: RoomExport, target: Scene,
                props: Sequence[Asset], collection: bpy.types.Collection,
                depsgraph: bpy.types.Depsgraph) -> list[Written]:
    """Duplicates of the ``props`` assets placed by each (index, map) into ``collection``, on their supports.

    ``target`` and ``reference`` are the exported rooms (each prop's root is an
    object of ``target``); ``depsgraph`` evaluates the reference room. Every
    support surface is read before anything is written; every copy is tagged
    with its map's index. Poses are found in metres and written in the
    reference scene's units (``units``).
    """
    core_props = [Prop(a.root, target.get(a.root).matrix_world, target.get(a.root).points) for a in props]
    per_map = place_objects_by_maps([m for _, m in maps], reference.scene, core_props, target)
    supports = {p.support for placements in per_map for p in placements if p.support in reference.assets}
    surfaces = {s: asset_surface(reference.assets[s], depsgraph) for s in supports}
    to_world = from_metres(depsgraph.scene)
    written = []
    for (index, _), placements in zip(maps, per_map):
        for asset, prop, placement in zip(props, core_props, placements):
            metres, warnings = _dropped(prop, placement, surfaces.get(placement.support))
            matrix = to_world @ metres
            dup = duplicate_asset(object_of(asset.root), asset.parts, collection, PLACEMENT, index)
            support = object_of(placement.support) if placement.support is not None else None
            if support is not None:
                dup[SUPPORT_TAG] = support
            dup.matrix_world = Matrix(matrix.tolist())
            written.append(Written(dup.name, asset.root, PLACEMENT, placement.support, index, warnings, matrix))
    return written


# ----------------------------------------------------------------------------------------
# agent path
# ----------------------------------------------------------------------------------------

def mapped_rotations(sampled: SampledPath, moved: TransferredPath) -> np.ndarray:
    """The agent's new orientations: its own, turned by the change of heading at each frame."""
    turn = moved.headings - path_headings(sampled.origins)
    return np.stack([rotation_z(float(t)) @ r for t, r in zip(turn, sampled.rotations)])


def path_curve(name: str, points: np.ndarray, collection: bpy.types.Collection, source: bpy.types.Object,
               place: int) -> bpy.types.Object:
    """A poly curve through ``points``: the transferred path, visible in the viewport."""
    curve = bpy.data.curves.new(name, "CURVE")
    curve.dimensions = "3D"
    spline = curve.splines.new("POLY")
    spline.points.add(len(points) - 1)
    spline.points.foreach_set("co", np.column_stack([points, np.ones(len(points))]).ravel().astype(np.float32))
    obj = bpy.data.objects.new(name, curve)
    _tag(obj, PATH_CURVE, source, place)
    collection.objects.link(obj)
    return obj


def _pose(origin: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rotation * scale
    out[:3, 3] = origin
    return out


def _key_rig(agent: bpy.types.Object, bone: str, sampled: SampledPath, points: np.ndarray,
             rotations: np.ndarray, motion: Motion) -> None:
    """Key the rig's root bone along the path; the rig object stays where the first frame puts it.

    The duplicate is placed by the rigid motion that takes the root bone's
    first pose to its mapped first pose, so the rig and its root bone start
    as they do in the source, and every later pose of the bone is the mapped one.
    """
    wanted = [_pose(p, r, sampled.scale) for p, r in zip(points, rotations)]
    first = _pose(sampled.origins[0], sampled.rotations[0], sampled.scale)
    rig = wanted[0] @ np.linalg.inv(first) @ sampled.object_matrix
    clear_transform_keys(agent)
    agent.matrix_world = Matrix(rig.tolist())
    to_bone = np.linalg.inv(np.array(agent.data.bones[bone].matrix_local)) @ np.linalg.inv(rig)
    basis = np.stack([to_bone @ w for w in wanted])
    unit = basis[:, :3, :3] / np.linalg.norm(basis[:, :3, :3], axis=1, keepdims=True)
    key_transform(agent, sampled.frames, basis[:, :3, 3], unit, motion.styles, bone)


def write_agent(root: bpy.types.Object, parts: Sequence[str], motion: Motion, sampled: SampledPath,
                moved: TransferredPath, collection: bpy.types.Collection, place: int = 0) -> list[Written]:
    """The agent's duplicate moved along the mapped path (same frames, same key styles) and the path's curve,
    for map ``place``."""
    agent = duplicate_asset(root, parts, collection, AGENT, place)
    name = f"{root.name} Analogy Path {place + 1}"
    source = root.animation_data.action if root.animation_data else None
    action = source.copy() if source is not None else bpy.data.actions.new(name)
    action.name = name
    assign_action(agent, action, like=root if source is not None else None)
    rotations = mapped_rotations(sampled, moved)
    if motion.bone is None:
        agent.scale = sampled.scale.tolist()
        key_transform(agent, sampled.frames, moved.points, rotations, motion.styles)
    else:
        _key_rig(agent, motion.bone, sampled, moved.points, rotations, motion)
    curve = path_curve(name, moved.points, collection, root, place)
    notes = tuple(f"frames {f.from_frame}-{f.to_frame}: {f.reason}" for f in moved.fallbacks)
    return [Written(agent.name, root.name, AGENT, place=place, warnings=notes, frames=sampled.frames,
                    points=moved.points),
            Written(curve.name, root.name, PATH_CURVE, place=place)]
