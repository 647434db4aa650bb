"""Found maps stored on the scene, and read back as ``core.SceneMap`` with today's names.

A run's maps (paper §3.3; one per analogous place, ascending cost) are kept in
the scene settings: each map's JSON, and, as ID pointers, the RoI, the target
room's objects, the reference room and every match. Pointers follow renames,
undo and saving and reloading, so write-back keeps working after any of them;
a map read back has its ``matches`` rewritten with the objects' current
names. An object deleted since is left out (a pointer may still hold it as
an orphan until the file is saved: it is in no collection).
"""
from __future__ import annotations

import hashlib
import json
from typing import Sequence

import bpy

from ..core import BadInput, Estimate, SceneMap, scene_map_from_json
from .export import object_id
from .rooms import Room


def _alive(obj: bpy.types.Object | None) -> bool:
    return obj is not None and len(obj.users_collection) > 0


def store(settings, estimate: Estimate, roi: Sequence[bpy.types.Object], target: Sequence[bpy.types.Object],
          reference: bpy.types.Collection | bpy.types.Scene, objects: dict[str, bpy.types.Object],
          extra_warnings: Sequence[str], seconds: float) -> None:
    """Replace the stored results of ``settings`` (a scene's ``scene_analogy``) with ``estimate``.

    ``objects`` resolves the estimate's object ids (the names at export time) to objects.
    """
    settings.maps.clear()
    for m in estimate.maps:
        item = settings.maps.add()
        item.cost = float(m.cost)
        item.map_json = json.dumps(m.to_json())
        item.matched = sum(v is not None for v in m.matches.values())
        for source, target_id in m.matches.items():
            match = item.matches.add()
            match.source, match.source_name = objects.get(source), source
            match.target = objects.get(target_id) if target_id is not None else None
    settings.active_map = 0
    settings.status = estimate.status
    for field, chosen in ((settings.result_roi, roi), (settings.result_target, target)):
        field.clear()
        for obj in chosen:
            field.add().obj = obj
    is_scene = isinstance(reference, bpy.types.Scene)
    settings.result_kind = "SCENE" if is_scene else "COLLECTION"
    settings.result_scene = reference if is_scene else None
    settings.result_collection = None if is_scene else reference
    settings.result_key = digest(m.map_json for m in settings.maps)
    settings.warnings = json.dumps(list(extra_warnings) + list(estimate.warnings))
    settings.timing_s = float(seconds)


def digest(texts) -> str:
    """A content key of the stored maps: the same maps, the same key, in any session."""
    h = hashlib.sha1()
    for text in texts:
        h.update(text.encode())
        h.update(b"\0")
    return h.hexdigest()


def has_maps(settings) -> bool:
    return settings.status == "mapped" and len(settings.maps) > 0


def _require_maps(settings) -> None:
    if not has_maps(settings):
        raise BadInput("no map yet: run Find analogy first" if not settings.status
                       else "the last Find analogy found no map")


def current_matches(item) -> dict[str, str | None]:
    """A stored map's matches with the objects' current names (None: an outlier or a deleted object)."""
    return {(object_id(m.source) if m.source is not None else m.source_name):
            (object_id(m.target) if _alive(m.target) else None) for m in item.matches}


def stored_map(settings, index: int) -> SceneMap:
    """Map ``index``, re-created from its stored JSON with today's names in its matches."""
    _require_maps(settings)
    if not 0 <= index < len(settings.maps):
        raise BadInput(f"map {index + 1} does not exist (the last run found {len(settings.maps)})")
    item = settings.maps[index]
    data = json.loads(item.map_json)
    data["matches"] = current_matches(item)
    return scene_map_from_json(data, f"stored map {index + 1}")


def stored_maps(settings) -> list[SceneMap]:
    _require_maps(settings)
    return [stored_map(settings, i) for i in range(len(settings.maps))]


def checked(settings) -> list[int]:
    """The maps ticked to be dressed ("Dress" checkboxes), best first."""
    return [i for i, item in enumerate(settings.maps) if item.use]


def stored_reference(settings) -> Room:
    """The reference room of the stored maps, by its current name."""
    if not settings.result_kind:
        raise BadInput("no map yet: run Find analogy first")
    block = settings.result_scene if settings.result_kind == "SCENE" else settings.result_collection
    if block is None:
        raise BadInput("the reference room of the stored maps was deleted: run Find analogy again")
    return Room.of(block, settings.id_data)


def stored_objects(settings, field: str) -> list[bpy.types.Object]:
    """The stored objects (``result_roi`` or ``result_target``) still in the file."""
    return [item.obj for item in getattr(settings, field) if _alive(item.obj)]


def warnings(settings) -> list[str]:
    return json.loads(settings.warnings) if settings.warnings else []
