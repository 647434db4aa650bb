"""Objects linked from a library file keep their own identity: a linked "Chair" beside a local
"Chair" (names are unique only within one file) is another object in every front-end."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.blender


LIBRARY_SCRIPT = """
import sys, bpy
import bmesh
path, *names = sys.argv[1:]
for name in names:
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=0.45)
    mesh = bpy.data.meshes.new(name)
    bm.to_mesh(mesh)
    obj = bpy.data.objects.new(name, mesh)
    obj.location = (7.5, 1.0, 0.225)
    bpy.context.scene.collection.objects.link(obj)
bpy.ops.wm.save_as_mainfile(filepath=path)
"""


def library_with(path, names: list[str]) -> None:
    """A .blend holding a box object for each of ``names``, made by another Blender process (with
    user folders of its own, so that it leaves the installed extension's alone)."""
    import os
    import subprocess
    import sys

    script = path.with_suffix(".py")
    script.write_text(LIBRARY_SCRIPT)
    users = path.parent / "library user folders"
    users.mkdir()
    done = subprocess.run([sys.executable, str(script), str(path), *names], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "BLENDER_USER_RESOURCES": str(users)})
    assert done.returncode == 0 and path.exists(), done.stdout + done.stderr


def link_objects(path, names: list[str], collection: str) -> list:
    import bpy

    with bpy.data.libraries.load(str(path), link=True) as (_, linked):
        linked.objects = list(names)
    for obj in linked.objects:
        bpy.data.collections[collection].objects.link(obj)
    return list(linked.objects)


def test_a_linked_object_named_like_a_local_one_is_another_object(installed, rooms_file, tmp_path):
    import bpy

    library = tmp_path / "props library.blend"
    library_with(library, ["Chair", "Book"])
    bpy.ops.wm.open_mainfile(filepath=str(rooms_file.blend))
    settings = bpy.context.scene.scene_analogy
    settings.reference_collection = bpy.data.collections["RoomB"]
    settings.target_collection = bpy.data.collections["RoomA"]
    [chair, book] = link_objects(library, ["Chair", "Book"], "RoomB")       # the reference's: a second chair
    assert chair.name == "Chair" and chair.library is not None and chair.name_full != "Chair"
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj.name in rooms_file.truth["roi"] and obj.library is None)
    assert bpy.ops.scene_analogy.find() == {"FINISHED"}      # the local Chair is the RoI's, not the reference's
    export = installed.module("scene_analogy_addon.export")
    room = export.export_room(list(bpy.data.collections["RoomB"].all_objects),
                              bpy.context.evaluated_depsgraph_get(), "RoomB")
    assert {chair.name_full, book.name_full} <= set(room.scene.ids)
    assert export.object_of(chair.name_full) == chair and export.object_of("Chair").library is None
    results = installed.module("scene_analogy_addon.results")
    assert results.stored_map(settings, 0).matches == {"Desk": "Writing Desk", "Chair": "Desk Chair"}
    assert bpy.ops.scene_analogy.transfer_objects(objects="Book,Laptop") == {"FINISHED"}   # the local Book
    placed = [o for o in bpy.data.objects if o.get("scene_analogy_result") == "placement"]
    assert sorted(o["scene_analogy_source"].name_full for o in placed) == ["Book", "Laptop"]
    expected = np.array(rooms_file.truth["props"]["Book"]["expected"])
    [copy] = [o for o in placed if o["scene_analogy_source"].name == "Book"]
    assert np.linalg.norm(np.array(copy.matrix_world.translation) - expected) < 0.15
