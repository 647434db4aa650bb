"""The two rooms of a scene analogy: the target around the region of interest and the reference.

A room is a collection of the current scene or a whole other scene of the
file (rooms are often kept in separate scenes). ``Room`` names one for the
length of an action; what outlives an action (the stored results) holds ID
pointers (``results``). Each room has a depsgraph to evaluate its objects in
(another scene's is built on demand through a context override) and a
results collection for write-back.

What a room is made of — one rule, for the panel, the batch and every
transfer alike, so the same file gives the same maps in every front-end:
every object of the room, except what an earlier transfer wrote
(``export.is_result``) and the objects marked "leave out"
(``export.IGNORE_PROPERTY``, the panel's checkbox; ``export.export_room``
applies it). Nothing else is left out implicitly: props and agents about to
be transferred take part unless they are marked, whichever front-end runs.
"""
from __future__ import annotations

from dataclasses import dataclass

import bpy

from ..core import BadInput
from .export import RESULT_TAG, is_result, object_id

RESULTS_SUFFIX = "Analogy Results"


@dataclass(frozen=True)
class Room:
    """A room by name: ``kind`` is "COLLECTION" (a collection of ``scene``) or "SCENE"."""

    kind: str
    name: str
    scene: str

    @staticmethod
    def of(block: bpy.types.Collection | bpy.types.Scene, scene: bpy.types.Scene) -> "Room":
        """The room that is collection ``block`` of ``scene``, or the scene ``block`` itself."""
        if isinstance(block, bpy.types.Scene):
            return Room("SCENE", block.name, block.name)
        return Room("COLLECTION", block.name, scene.name)

    def label(self) -> str:
        return f"collection '{self.name}'" if self.kind == "COLLECTION" else f"scene '{self.name}'"

    def bpy_scene(self) -> bpy.types.Scene:
        scene = bpy.data.scenes.get(self.scene)
        if scene is None:
            raise BadInput(f"scene '{self.scene}' of the {self.label()} no longer exists")
        return scene

    def block(self) -> bpy.types.Collection | bpy.types.Scene:
        """The ID that is the room: its collection, or its scene."""
        if self.kind == "SCENE":
            return self.bpy_scene()
        coll = bpy.data.collections.get(self.name)
        if coll is None:
            raise BadInput(f"{self.label()} no longer exists")
        return coll

    def root(self) -> bpy.types.Collection:
        """The collection holding the room's objects."""
        block = self.block()
        return block.collection if isinstance(block, bpy.types.Scene) else block

    def objects(self) -> list[bpy.types.Object]:
        """The room's objects, without anything an earlier transfer wrote."""
        return [o for o in self.root().all_objects if not is_result(o)]

    def depsgraph(self, context: bpy.types.Context) -> bpy.types.Depsgraph:
        scene = self.bpy_scene()
        if scene == context.scene:
            return context.evaluated_depsgraph_get()
        with context.temp_override(scene=scene, view_layer=scene.view_layers[0]):
            return context.evaluated_depsgraph_get()


def in_scene(scene: bpy.types.Scene, collection: bpy.types.Collection) -> bool:
    """Whether ``collection`` is linked into ``scene`` (at any depth)."""
    return collection in scene.collection.children_recursive


def _pickable(settings, collection: bpy.types.Collection, other: bpy.types.Collection | None) -> bool:
    return in_scene(settings.id_data, collection) and not collection.get(RESULT_TAG) and collection != other


def pickable_reference(settings, collection: bpy.types.Collection) -> bool:
    """Reference picker poll: collections of the settings' scene, not results, not the target room."""
    return _pickable(settings, collection, settings.target_collection)


def pickable_target(settings, collection: bpy.types.Collection) -> bool:
    """Target picker poll: collections of the settings' scene, not results, not the reference room."""
    return _pickable(settings, collection, settings.reference_collection)


def pickable_scene(settings, scene: bpy.types.Scene) -> bool:
    """Reference scene poll: any other scene of the file."""
    return scene != settings.id_data


def _checked_collection(context: bpy.types.Context, collection: bpy.types.Collection, what: str
                        ) -> bpy.types.Collection:
    if not in_scene(context.scene, collection):
        raise BadInput(f"the {what} collection '{collection.name}' is not in scene '{context.scene.name}': "
                       "link it into the scene or choose another")
    return collection


def reference_room(context: bpy.types.Context) -> Room:
    """The reference room chosen in the panel settings."""
    settings = context.scene.scene_analogy
    if settings.reference_mode == "SCENE":
        if settings.reference_scene is None:
            raise BadInput("choose the reference scene first")
        if settings.reference_scene == context.scene:
            raise BadInput("the reference scene must be another scene than this one")
        return Room.of(settings.reference_scene, context.scene)
    if settings.reference_collection is None:
        raise BadInput("choose the reference collection first")
    return Room.of(_checked_collection(context, settings.reference_collection, "reference"), context.scene)


def target_objects(context: bpy.types.Context, reference: Room) -> list[bpy.types.Object]:
    """The target room: the chosen collection, else this scene without the reference room."""
    settings = context.scene.scene_analogy
    if settings.target_collection is not None:
        target = _checked_collection(context, settings.target_collection, "target")
        if reference.kind == "COLLECTION" and target.name == reference.name:
            raise BadInput(f"the target and the reference are the same collection '{target.name}'")
        return [o for o in target.all_objects if not is_result(o)]
    excluded = set()
    if reference.kind == "COLLECTION" and reference.scene == context.scene.name:
        excluded = {object_id(o) for o in reference.root().all_objects}
    return [o for o in context.scene.objects if object_id(o) not in excluded and not is_result(o)]


def results_collection(room: Room) -> bpy.types.Collection:
    """The room's collection of transfer results, created (tagged) inside the room when missing."""
    parent = room.root()
    for child in parent.children:
        if child.get(RESULT_TAG):
            return child
    coll = bpy.data.collections.new(f"{room.name} {RESULTS_SUFFIX}")
    coll[RESULT_TAG] = True
    parent.children.link(coll)
    return coll
