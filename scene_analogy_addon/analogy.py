"""The extension's actions, shared by the operators (UI) and the headless batch.

``prepare_find`` checks the selection and exports both rooms (main thread,
bpy), ``job.run`` / ``job.AnalogyJob`` estimate the maps (any thread, no bpy),
``apply_outcome`` stores them on the scene. ``transfer_props`` and
``transfer_agent`` write placements and paths (paper §4.2) with the chosen
maps: once per map, each copy in its own analogous place ("dress every
place"), all in the caller's one undo step. Objects are assets (``export``):
selecting any part of a piece of furniture, a prop or an agent selects the
whole of it, its root. Every user-facing problem is a ``core.BadInput``
raised *before* anything is changed.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Sequence

import bpy

from ..core import (
    DEFAULT_MODE,
    OTHER,
    SURFACE_SAMPLES,
    Agent,
    AgentPath,
    Asset,
    BadInput,
    Scene,
    SceneMap,
    normalise_label,
    require_distinct_places,
    transfer_path_by_map,
)
from . import results
from .export import (
    Progress,
    RoomExport,
    Skipped,
    export_room,
    is_result,
    label_text,
    object_id,
    object_of,
    own_label,
    room_assets,
)
from .job import CANCELLED, DONE, ERROR, JobError, Outcome, Request
from .keyframes import agent_motion, sample_world_poses
from .rooms import Room, reference_room, results_collection, target_objects
from .units import metres_per_unit, points_from_metres
from .writeback import (
    AGENT,
    PATH_CURVE,
    PLACEMENT,
    Written,
    place_props,
    remove_results,
    write_agent,
)


@dataclass(frozen=True)
class Options:
    """Run settings that do not live in the scene (preferences, batch flags); checked by core's ranges."""

    surface_samples: int = SURFACE_SAMPLES.default
    preset: str | None = None
    cache_dir: str | None = None      # feature cache folder (preferences.user_cache_folder)

    def __post_init__(self) -> None:
        SURFACE_SAMPLES.check(self.surface_samples)


@dataclass(frozen=True)
class Prepared:
    """A checked "Find analogy" request, with what is needed to store its outcome.

    IDs are kept as ``session_uid``s (stable across renames and undo while the
    job runs), never as Python references to Blender data.
    """

    request: Request
    scene_uid: int                 # the scene whose settings receive the results
    reference: Room
    reference_uid: int             # the reference collection or scene
    roi: list[str]
    target: list[str]              # every object of the target room (assets are re-exported whole)
    uids: dict[str, int]           # object id in the exported scenes -> session_uid
    notes: list[str] = field(default_factory=list)   # skipped objects and similar


def _labels(export: RoomExport, ids: Sequence[str]) -> set[str]:
    return {normalise_label(export.scene.get(i).label) or OTHER for i in ids}


def _roi_objects(selected: Sequence[bpy.types.Object], reference: Room) -> list[bpy.types.Object]:
    if not selected:
        raise BadInput("nothing is selected: select the objects of the region of interest")
    in_reference = {object_id(o) for o in reference.objects()}
    stray = [o.name for o in selected if object_id(o) in in_reference]
    if stray:
        raise BadInput(f"'{stray[0]}' belongs to the reference {reference.label()}: "
                       "select the region of interest in the other room")
    return [o for o in selected if not is_result(o)]


def _roi_roots(target: RoomExport, selected: Sequence[bpy.types.Object]) -> tuple[list[str], list[str]]:
    """The assets the selection picks (roots, in selection order) and notes on what cannot be mapped."""
    roots = list(dict.fromkeys(target.root_of(object_id(o)) or object_id(o) for o in selected))
    roi = [r for r in roots if target.scene.has(r)]
    notes = [str(s) for s in target.skipped if s.name in roots]
    notes += [f"'{n}' skipped: room structure, used for the room corners" for n in target.structure if n in roots]
    return roi, notes


def _share(progress: Progress | None, start: float, end: float) -> Progress | None:
    """``progress`` for one step that covers [start, end] of the whole."""
    if progress is None:
        return None
    return lambda fraction, phase: progress(start + (end - start) * fraction, phase)


def prepare_find(context: bpy.types.Context, selected: Sequence[bpy.types.Object],
                 options: Options = Options(), progress: Progress | None = None) -> Prepared:
    """Check the selection and export target and reference rooms; raises ``BadInput`` on any problem.

    The rooms are made by the one rule of ``rooms`` (marked objects and earlier
    results left out), whichever front-end calls; the selection picks the
    assets any of its objects belong to. ``progress`` hears how far the two
    exports are.
    """
    settings = context.scene.scene_analogy
    reference = reference_room(context)
    roi_objects = _roi_objects(selected, reference)
    room = {object_id(o): o for o in target_objects(context, reference)}
    room.update({object_id(o): o for o in roi_objects})
    depsgraph = context.evaluated_depsgraph_get()
    target = export_room(list(room.values()), depsgraph, context.scene.name, options.surface_samples,
                         settings.seed, grouping=settings.grouping, progress=_share(progress, 0.0, 0.5))
    roi, notes = _roi_roots(target, roi_objects)
    if not roi:
        raise BadInput("the selection has no mesh objects to map" + (f" ({'; '.join(notes)})" if notes else ""))
    reference_objects = reference.objects()
    ref = export_room(reference_objects, reference.depsgraph(context), reference.name,
                      options.surface_samples, settings.seed, grouping=settings.grouping,
                      progress=_share(progress, 0.5, 1.0))
    if not ref.scene.objects:
        raise BadInput(f"the reference {reference.label()} has no mesh objects")
    roi_labels = _labels(target, roi)
    if not roi_labels & _labels(ref, ref.scene.ids):
        raise BadInput(f"no object of the reference {reference.label()} shares a label with the region "
                       f"of interest ({', '.join(sorted(roi_labels))}); check the labels in the panel")
    request = Request(target.scene, ref.scene, tuple(roi), settings.top_k, settings.seed, options.preset,
                      cache_dir=options.cache_dir)
    uids = {object_id(o): o.session_uid for o in (*room.values(), *reference_objects)}
    return Prepared(request, context.scene.session_uid, reference, reference.block().session_uid,
                    roi, list(room), uids, notes)


def _by_uid(blocks) -> dict[int, bpy.types.ID]:
    return {b.session_uid: b for b in blocks}


def apply_outcome(prepared: Prepared, outcome: Outcome) -> list[str]:
    """Store a finished estimate on its scene; returns the warnings to report.

    Raises ``BadInput`` when the job failed on bad input, ``JobError`` when it
    failed by a bug; a cancelled job changes nothing.
    """
    if outcome.state == CANCELLED:
        return []
    if outcome.state == ERROR:
        raise JobError(outcome.message)
    if outcome.state != DONE:
        raise BadInput(outcome.message)
    scene = _by_uid(bpy.data.scenes).get(prepared.scene_uid)
    if scene is None:
        raise BadInput("the scene was removed while the maps were estimated")
    blocks = {**_by_uid(bpy.data.collections), **_by_uid(bpy.data.scenes)}
    reference = blocks.get(prepared.reference_uid)
    if reference is None:
        raise BadInput(f"the reference {prepared.reference.label()} was removed while the maps were estimated")
    live = _by_uid(bpy.data.objects)
    objects = {name: live[uid] for name, uid in prepared.uids.items() if uid in live}
    estimate = outcome.estimate
    results.store(scene.scene_analogy, estimate, [objects[n] for n in prepared.roi if n in objects],
                  [objects[n] for n in prepared.target if n in objects], reference, objects,
                  prepared.notes, outcome.seconds)
    return prepared.notes + list(estimate.warnings)


# ----------------------------------------------------------------------------------------
# write-back
# ----------------------------------------------------------------------------------------

def assets_of(objects: Sequence[bpy.types.Object], pool: Sequence[bpy.types.Object], grouping: str) -> list[Asset]:
    """The assets (among ``pool``, grouped by ``grouping``) the ``objects`` belong to, each once."""
    by_part = {p: a for a in room_assets(pool, grouping) for p in a.parts}
    found: dict[str, Asset] = {}
    for obj in objects:
        asset = by_part.get(object_id(obj)) or Asset(object_id(obj), (object_id(obj),), own_label(obj))
        found.setdefault(asset.root, asset)
    return list(found.values())


def _hierarchy(obj: bpy.types.Object) -> list[bpy.types.Object]:
    """The whole parent hierarchy ``obj`` is in: its topmost ancestor and everything below it."""
    top = obj
    while top.parent is not None:
        top = top.parent
    return [top, *top.children_recursive]


@dataclass(frozen=True)
class _Rooms:
    target: Scene          # the target room of the stored result, plus the objects to transfer
    reference: RoomExport
    room: Room
    moved: list[Asset]     # the assets to transfer
    skipped: tuple[Skipped, ...]


def _export_rooms(context: bpy.types.Context, extra: Sequence[bpy.types.Object], options: Options) -> _Rooms:
    """Both rooms of the stored result, exported again (objects may have moved since), and the
    assets of ``extra`` (the objects to transfer, given by any of their parts)."""
    settings = context.scene.scene_analogy
    room = results.stored_reference(settings)
    depsgraph = context.evaluated_depsgraph_get()
    stored = results.stored_objects(settings, "result_target")
    pool = list({object_id(o): o for o in (*stored, *(h for e in extra for h in _hierarchy(e)))}.values())
    moved = assets_of(extra, pool, settings.grouping)
    parts = {p for a in moved for p in a.parts}
    target = export_room([o for o in stored if object_id(o) not in parts], depsgraph, context.scene.name,
                         options.surface_samples, settings.seed, grouping=settings.grouping)
    props = export_room([object_of(p) for a in moved for p in a.parts], depsgraph, context.scene.name,
                        options.surface_samples, settings.seed, honour_marks=False, grouping=settings.grouping)
    reference = export_room(room.objects(), room.depsgraph(context), room.name,
                            options.surface_samples, settings.seed, grouping=settings.grouping)
    combined = Scene(target.scene.objects + props.scene.objects, target.scene.corners, target.scene.name)
    return _Rooms(combined, reference, room, moved, props.skipped)


def chosen_maps(settings, maps: Sequence[int] | None = None) -> list[tuple[int, SceneMap]]:
    """The maps to dress (default: the checked ones), checked to be distinct places.

    Raises ``BadInput`` before anything changes: no map found, none chosen, an
    index out of range, or two chosen maps claiming one reference object.
    """
    stored = results.stored_maps(settings)
    indices = results.checked(settings) if maps is None else list(maps)
    if not indices:
        raise BadInput("no map is checked: tick 'Dress' for the places to dress in the Results list")
    for i in indices:
        if not 0 <= i < len(stored):
            raise BadInput(f"map {i + 1} does not exist (the last run found {len(stored)})")
    require_distinct_places(stored, indices)
    return [(i, stored[i]) for i in indices]


def _check_movable(rooms: _Rooms) -> None:
    """Every asset to transfer is outside the reference room and exported; else ``BadInput``."""
    in_reference = {object_id(o) for o in rooms.room.objects()}
    for asset in rooms.moved:
        if in_reference & set(asset.parts):
            raise BadInput(f"'{asset.root}' is already in the reference {rooms.room.label()}")
        if not rooms.target.has(asset.root):
            reason = next((s.reason for s in rooms.skipped if s.name == asset.root), "not exportable")
            raise BadInput(f"'{asset.root}' cannot be transferred: {reason}")


def transfer_props(context: bpy.types.Context, props: Sequence[bpy.types.Object],
                   options: Options = Options(), maps: Sequence[int] | None = None) -> list[Written]:
    """Linked duplicates of the ``props`` assets (given by any of their parts) in the reference room, once
    per chosen map (default: the checked).

    Earlier results of these props are replaced; each copy rests on the support
    found in its own place.
    """
    settings = context.scene.scene_analogy
    chosen = chosen_maps(settings, maps)
    if not props:
        raise BadInput("no props given: select the objects to transfer (e.g. the books on the desk)")
    rooms = _export_rooms(context, props, options)
    _check_movable(rooms)
    collection = results_collection(rooms.room)
    remove_results(collection, [object_of(a.root) for a in rooms.moved], {PLACEMENT})
    return place_props(chosen, rooms.reference, rooms.target, rooms.moved, collection,
                       rooms.room.depsgraph(context))


def transfer_agent(context: bpy.types.Context, agent: bpy.types.Object, mode: str = DEFAULT_MODE,
                   options: Options = Options(), maps: Sequence[int] | None = None) -> list[Written]:
    """The agent (given by any of its parts) in the reference room per chosen map, following the mapped path.

    Whatever animates it (keys, an animated parent, a path to follow, a rig's
    root bone, ``keyframes.agent_motion``) is sampled in world space; each
    duplicate keeps the source's frames and key styles.
    """
    settings = context.scene.scene_analogy
    chosen = chosen_maps(settings, maps)
    rooms = _export_rooms(context, [agent], options)
    _check_movable(rooms)
    [asset] = rooms.moved
    root = object_of(asset.root)
    motion = agent_motion(context.scene, root)
    sampled = sample_world_poses(context.scene, root, motion).rescaled(metres_per_unit(context.scene))
    target = rooms.target.without([asset.root])
    if not any(target.has(object_id(o)) for o in results.stored_objects(settings, "result_roi")):
        raise BadInput("the region of interest of the stored maps is gone from the file")
    walk = AgentPath(tuple(sampled.frames.tolist()), sampled.origins)
    size = Agent.of_points(rooms.target.get(asset.root).points)
    moved = [(index, transfer_path_by_map(walk, target, rooms.reference.scene, scene_map, mode, size, settings.seed))
             for index, scene_map in chosen]
    collection = results_collection(rooms.room)
    remove_results(collection, [root], {AGENT, PATH_CURVE})
    reference = rooms.room.bpy_scene()                           # written in its units
    in_reference = sampled.rescaled(1.0 / metres_per_unit(reference))
    return [w for index, path in moved
            for w in write_agent(root, asset.parts, motion, in_reference,
                                 replace(path, points=points_from_metres(reference, path.points)),
                                 collection, index)]


def label_report(context: bpy.types.Context, objects: Sequence[bpy.types.Object]) -> list[tuple[str, str, str | None]]:
    """(asset root, label text used, vocabulary entry or None when unknown) per asset of ``objects``."""
    settings = context.scene.scene_analogy
    rows = []
    for asset in assets_of(objects, list(context.scene.objects), settings.grouping):
        text = label_text(object_of(asset.root), asset)
        rows.append((asset.root, text, normalise_label(text)))
    return rows
