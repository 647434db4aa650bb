"""Files in other length units: a Unit Scale of 0.01 (centimetres, as files for game engines are
made) maps and transfers exactly as the same rooms in metres, also between scenes of different units."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.blender

CENTIMETRES = 100.0          # Blender units per metre in the converted files


def in_units(installed, objects, scene, per_metre: float) -> None:
    """Rebuild ``objects`` (roots and what they instance) at ``per_metre`` units per metre, and give
    ``scene`` the Unit Scale that says so: the same rooms as an artist working in those units has them.

    Roots are scaled about the origin; a collection instancer keeps its own size (its collection's
    objects are scaled instead, with the collection's offset); location keys scale with the roots.
    """
    import bpy
    from mathutils import Matrix

    compat = installed.module("scene_analogy_addon.compat")
    scale, inverse = Matrix.Scale(per_metre, 4), Matrix.Scale(1.0 / per_metre, 4)
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0 / per_metre
    instanced = {o.instance_collection for o in objects if o.instance_type == "COLLECTION"}
    for coll in instanced:
        coll.instance_offset = coll.instance_offset * per_metre
    roots = {o for o in objects if o.parent is None} | {o for c in instanced for o in c.all_objects
                                                        if o.parent is None}
    for obj in roots:
        obj.matrix_world = (scale @ obj.matrix_world @ inverse if obj.instance_type == "COLLECTION"
                            else scale @ obj.matrix_world)
    curves = {fc.as_pointer(): fc for obj in roots for fc in compat.id_fcurves(obj) if fc.data_path == "location"}
    for fc in curves.values():
        for key in fc.keyframe_points:
            for point in (key.co, key.handle_left, key.handle_right):
                point[1] *= per_metre
    bpy.context.view_layer.update()


def find_and_transfer(installed, truth: dict) -> dict:
    """Find, place the props and move the agent; what came out (and the preview's points), every
    length in metres."""
    import bpy

    assert bpy.ops.scene_analogy.find() == {"FINISHED"}
    assert bpy.ops.scene_analogy.transfer_objects(objects=",".join(truth["props"])) == {"FINISHED"}
    assert bpy.ops.scene_analogy.transfer_path(agent=truth["agent"]["name"]) == {"FINISHED"}
    settings = bpy.context.scene.scene_analogy
    reference = settings.reference_scene if settings.reference_mode == "SCENE" else bpy.context.scene
    roi, mapped = installed.module("scene_analogy_addon.preview")._map_points(settings, 0)
    out = {"cost": settings.maps[0].cost,
           "preview": (roi * bpy.context.scene.unit_settings.scale_length,
                       mapped * reference.unit_settings.scale_length)}
    source = bpy.context.scene
    frames = (source.frame_start, (source.frame_start + source.frame_end) // 2, source.frame_end)
    for obj in bpy.data.objects:
        if obj.get("scene_analogy_result") in ("placement", "agent"):
            scene = obj.users_scene[0]                 # evaluated at the source's frames, in its own scene
            track = []
            for frame in frames:
                scene.frame_set(frame)
                track.append(np.array(obj.matrix_world.translation) * scene.unit_settings.scale_length)
            out[obj.name] = (np.array(track), np.array(obj.dimensions) * scene.unit_settings.scale_length)
            scene.frame_set(frames[0])
    return out


def assert_same(metres: dict, other: dict) -> None:
    assert other["cost"] == pytest.approx(metres["cost"], rel=1e-5)
    assert sorted(other) == sorted(metres)
    assert len(metres) == 1 + 1 + 2 + 1          # cost, preview, the two props and the agent
    for name in set(metres) - {"cost"}:
        np.testing.assert_allclose(other[name][0], metres[name][0], atol=1e-4, err_msg=name)   # where
        np.testing.assert_allclose(other[name][1], metres[name][1], atol=1e-4, err_msg=name)   # how big


def reopen(rooms) -> None:
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(rooms.blend))
    settings = bpy.context.scene.scene_analogy
    settings.reference_collection = bpy.data.collections[rooms.truth["reference_collection"]]
    settings.target_collection = bpy.data.collections[rooms.truth["target_collection"]]
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj.name in rooms.truth["roi"])


def test_a_file_in_centimetres_maps_and_transfers_as_in_metres(installed, rooms):
    import bpy

    metres = find_and_transfer(installed, rooms.truth)
    reopen(rooms)
    in_units(installed, list(bpy.data.objects), bpy.context.scene, CENTIMETRES)
    assert max(bpy.data.objects["Desk Top"].dimensions) > 50                    # over 1 m, in centimetres
    assert_same(metres, find_and_transfer(installed, rooms.truth))


def test_a_reference_scene_in_other_units_gets_props_of_the_same_size_in_metres(installed, rooms):
    import bpy

    metres = find_and_transfer(installed, rooms.truth)
    reopen(rooms)
    room_b = bpy.data.collections[rooms.truth["reference_collection"]]
    other = bpy.data.scenes.new("Room B in centimetres")
    other.collection.children.link(room_b)
    bpy.context.scene.collection.children.unlink(room_b)
    in_units(installed, list(room_b.all_objects), other, CENTIMETRES)
    settings = bpy.context.scene.scene_analogy
    settings.reference_collection = None
    settings.reference_mode, settings.reference_scene = "SCENE", other
    assert_same(metres, find_and_transfer(installed, rooms.truth))


def test_a_centimetre_file_without_its_unit_scale_says_so_when_nothing_is_found(installed, rooms, tmp_path, capsys):
    import bpy

    in_units(installed, list(bpy.data.objects), bpy.context.scene, CENTIMETRES)
    bpy.context.scene.unit_settings.scale_length = 1.0                  # the unit forgotten
    blend = tmp_path / "rooms in centimetres.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "out"
    out.mkdir()
    truth = rooms.truth
    args = ["--input", str(blend), "--target-collection", truth["target_collection"], "--roi", ",".join(truth["roi"]),
            "--reference-collection", truth["reference_collection"], "--transfer-objects", ",".join(truth["props"]),
            "--out", str(out / "result.blend"), "--report", str(out / "report.json")]
    assert installed.module("scene_analogy_addon.batch").main(args) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: no analogy of Desk, Chair found") and "Unit Scale of 0.01" in err[-1], err
    assert list(out.iterdir()) == []
