"""Shapes in the canonical box frame, the primitives, OBJ / catalog reading, the library."""
from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from core.data.shapes import (
    SH3D_CATALOG_DIR,
    SHAPE_CACHE,
    SHAPE_SAMPLES,
    Shape,
    ShapeLibrary,
    aspect_feature,
    box_matrix,
    box_size,
    parse_properties,
    place_shape,
    read_obj,
    read_sh3d_catalog,
    sh3d_label,
    sh3d_to_canonical,
    to_canonical,
)
from core.errors import BadInput
from core.scene.labels import OTHER, VOCABULARY


@pytest.fixture(scope="module")
def primitives() -> ShapeLibrary:
    return ShapeLibrary.primitives()


def test_primitives_cover_the_vocabulary_in_the_unit_box(primitives):
    assert primitives.labels() == list(VOCABULARY)
    for label in primitives.labels():
        for shape in primitives.shapes_for(label):
            assert shape.label == label and shape.points.shape == (SHAPE_SAMPLES, 3)
            np.testing.assert_allclose(shape.points.min(axis=0), -0.5, atol=1e-9)
            np.testing.assert_allclose(shape.points.max(axis=0), 0.5, atol=1e-9)
            assert np.all(shape.aspect > 0)


def test_primitives_face_minus_y(primitives):
    """Chairs and sofas have their backs (the tall part) at +y, toilets their tank."""
    for label in ("chair", "sofa", "armchair", "toilet", "bed"):
        for shape in primitives.shapes_for(label):
            high = shape.points[shape.points[:, 2] > 0.3]
            assert high[:, 1].mean() > 0.1, shape.source


def test_place_shape_maps_the_unit_box_onto_the_placed_box(primitives):
    shape = primitives.shapes_for("desk")[0]
    size = np.array([1.4, 0.7, 0.75])
    points, matrix = place_shape(shape, size, (2.0, 1.0), np.pi / 2, floor_z=0.3, n_points=100)
    assert points.shape == (100, 3)
    np.testing.assert_allclose(box_size(matrix), size)
    np.testing.assert_allclose(to_canonical(points, matrix), shape.points[:100], atol=1e-12)
    assert points[:, 2].min() == pytest.approx(0.3) and points[:, 2].max() == pytest.approx(1.05)
    front = matrix[:3, :3] @ np.array([0.0, -0.5, 0.0])      # yaw pi/2 turns the front (-y) onto +x
    np.testing.assert_allclose(front / np.linalg.norm(front), [1.0, 0.0, 0.0], atol=1e-12)
    corners = np.array([[-0.5, -0.5, -0.5, 1.0], [0.5, 0.5, 0.5, 1.0]]) @ matrix.T
    np.testing.assert_allclose(np.sort(corners[:, 0]), [2.0 - 0.35, 2.0 + 0.35])
    np.testing.assert_allclose(np.sort(corners[:, 2]), [0.3, 1.05])


def test_place_shape_random_subset_is_reproducible(primitives):
    shape = primitives.shapes_for("bed")[0]
    a, _ = place_shape(shape, np.ones(3), (0, 0), 0.0, rng=np.random.default_rng(3))
    b, _ = place_shape(shape, np.ones(3), (0, 0), 0.0, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a, axis=0)) == len(a)


def test_box_matrix_is_rotation_times_scale():
    m = box_matrix(np.array([2.0, 1.0, 3.0]), (1.0, -1.0), 0.3, floor_z=0.5)
    r = m[:3, :3] / np.array([2.0, 1.0, 3.0])
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(m[:3, 3], [1.0, -1.0, 0.5 + 1.5])


def test_aspect_feature_ignores_scale():
    np.testing.assert_allclose(aspect_feature([1.0, 2.0, 0.5]), aspect_feature([3.0, 6.0, 1.5]), atol=1e-12)
    assert np.linalg.norm(aspect_feature([1, 1, 1]) - aspect_feature([1, 1, 2])) > 0.5


def test_nearest_and_similar_rank_by_aspect(primitives):
    tables = primitives.shapes_for("table")
    coffee = next(s for s in tables if s.source.endswith("/coffee"))
    ranked = primitives.nearest("table", coffee.aspect * 1.3, k=len(tables))
    assert ranked[0] is coffee and len(ranked) == len(tables)
    distances = [np.linalg.norm(aspect_feature(s.aspect) - aspect_feature(coffee.aspect)) for s in ranked]
    assert distances == sorted(distances)
    similar = primitives.similar(coffee, k=2)
    assert len(similar) == 2 and coffee not in similar
    rng = np.random.default_rng(0)
    assert {primitives.pick("table", coffee.aspect, rng, k=1) for _ in range(5)} == {coffee}
    assert primitives.nearest("no such label", np.ones(3)) == []
    with pytest.raises(KeyError):
        primitives.pick("no such label", np.ones(3), rng)


# ----------------------------------------------------------------------------------------
# OBJ and catalog reading
# ----------------------------------------------------------------------------------------

def test_read_obj_triangulates_polygons_and_resolves_indices():
    text = """# a quad and a triangle, with texture/normal references and a relative index
o part
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vn 0 0 1
f 1/1/1 2/1/1 3/1/1 4/1/1
v 0 0 1
f -1 1 2
s off
"""
    vertices, triangles = read_obj(text)
    assert vertices.shape == (5, 3)
    np.testing.assert_array_equal(triangles, [[0, 1, 2], [0, 2, 3], [4, 0, 1]])


@pytest.mark.parametrize("text, problem", [
    ("f 1 2 3\n", "no vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "does not exist"),
    ("v 0 0 x\nf 1 1 1\n", "three numbers"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 a\n", "non-integer"),
])
def test_read_obj_rejects_malformed_text(text, problem):
    with pytest.raises(BadInput, match=problem):
        read_obj(text, "model.obj")


def test_parse_properties():
    text = "# comment\n! also a comment\nname=Blend Swap\\\n  CC-BY\nprice = 12\nbill=10\\u20ac\nempty=\n"
    assert parse_properties(text) == {"name": "Blend SwapCC-BY", "price": "12", "bill": "10€", "empty": ""}


def test_sh3d_label_uses_name_categories_and_overrides():
    assert sh3d_label("Bedside table", "Bedroom") == "nightstand"
    assert sh3d_label("Sofa 2 seats", "Living room") == "sofa"
    assert sh3d_label("Double window 3 panes", "Doors and windows") == "window"
    assert sh3d_label("Table fan", "Miscellaneous") is None
    assert sh3d_label("Bench", "Exterior") is None
    assert sh3d_label("Knife", "Kitchen") is None        # the normaliser's "other"


def _box_obj(x0, y0, z0, x1, y1, z1, first=1) -> str:
    """An OBJ box (quads) in the Sweet Home 3D frame (y up, front +z)."""
    vs = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]
    quads = [(1, 2, 4, 3), (5, 7, 8, 6), (1, 5, 6, 2), (3, 4, 8, 7), (1, 3, 7, 5), (2, 6, 8, 4)]
    lines = [f"v {x} {y} {z}" for x, y, z in vs]
    lines += ["f " + " ".join(str(i + first - 1) for i in q) for q in quads]
    return "\n".join(lines) + "\n"


def write_catalog(path: Path, license_text: str = "Creative Commons Attribution 3.0 license") -> None:
    """A tiny .sh3f: a chair (backrest at the back, -z), a car and a ceiling lamp (skipped), a rotated window."""
    chair = _box_obj(-20, 40, -20, 20, 45, 20) + _box_obj(-20, 45, -20, 20, 90, -17, first=9)
    window = _box_obj(0, 0, 0, 100, 120, 10)
    props = f"""# catalog
name=Test catalog
license={license_text}
id#1=test#chair
name#1=Chair
category#1=Kitchen
model#1=/test/chair/chair.obj
width#1=40
depth#1=40
height#1=90
creator#1=Alice
id#2=test#car
name#2=Concept car
category#2=Vehicles
model#2=/test/car.obj
width#2=400
depth#2=200
height#2=150
creator#2=Bob
name#3=Double window 3 panes
category#3=Doors and windows
model#3=/test/window.obj
modelRotation#3=1 0 0 0 0 1 0 -1 0
width#3=100
depth#3=120
height#3=10
creator#3=Carol
name#4=Ceiling lamp
category#4=Lights
model#4=/test/car.obj
width#4=50
depth#4=50
height#4=30
elevation#4=240
creator#4=Dan
"""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("PluginFurnitureCatalog.properties", props.encode("latin-1"))
        z.writestr("test/chair/chair.obj", chair)
        z.writestr("test/car.obj", _box_obj(0, 0, 0, 1, 1, 1))
        z.writestr("test/window.obj", window)


def test_read_sh3d_catalog(tmp_path):
    path = tmp_path / "Test.sh3f"
    write_catalog(path)
    shapes = read_sh3d_catalog(path, samples=500)
    assert [s.label for s in shapes] == ["chair", "window"]
    chair, window = shapes
    np.testing.assert_allclose(chair.aspect, [0.4, 0.4, 0.9])
    assert chair.creator == "Alice" and chair.catalog == "Test catalog" and chair.name == "Chair"
    assert chair.source == "Test.sh3f:test/chair/chair.obj"
    np.testing.assert_allclose(chair.points.min(axis=0), -0.5, atol=1e-9)
    np.testing.assert_allclose(chair.points.max(axis=0), 0.5, atol=1e-9)
    backrest = chair.points[chair.points[:, 2] > 0.0]
    assert backrest[:, 1].min() > 0.4          # the back (SH3D -z) ends up at +y
    np.testing.assert_allclose(window.aspect, [1.0, 1.2, 0.1])


def test_sh3d_frame_and_model_rotation():
    """SH3D models are y-up facing +z; ours z-up facing -y. modelRotation applies first."""
    vertices = np.array([[0.0, 0.0, 0.0], [100.0, 120.0, 10.0]])
    np.testing.assert_allclose(sh3d_to_canonical(vertices, None), [[0, 0, 0], [100, -10, 120]])
    rotation = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])   # (x, y, z) -> (x, z, -y)
    turned = sh3d_to_canonical(vertices, rotation)
    np.testing.assert_allclose(np.ptp(turned, axis=0), [100, 120, 10])   # catalog width, depth, height


def test_read_sh3d_catalog_rejects_a_non_catalog(tmp_path):
    bad = tmp_path / "bad.sh3f"
    bad.write_text("not a zip")
    with pytest.raises(BadInput, match="bad.sh3f"):
        read_sh3d_catalog(bad)


def test_load_caches_catalog_shapes_and_merges_primitives(tmp_path, primitives):
    folder = tmp_path / SH3D_CATALOG_DIR
    folder.mkdir(parents=True)
    write_catalog(folder / "Test.sh3f")
    library = ShapeLibrary.load(tmp_path)
    assert (tmp_path / SHAPE_CACHE).is_file()
    chairs = library.shapes_for("chair")
    assert "Test.sh3f:test/chair/chair.obj" in [s.source for s in chairs]
    # one catalog chair is too few: the primitive chairs stay; beds come only from primitives
    assert len(chairs) == 1 + len(primitives.shapes_for("chair"))
    assert len(library.shapes_for("bed")) == len(primitives.shapes_for("bed"))
    assert [a["name"] for a in library.attributions()] == ["Chair", "Double window 3 panes"]
    (folder / "Test.sh3f").unlink()                       # the .npz alone is enough now
    again = ShapeLibrary.load(tmp_path)
    cached = next(s for s in again.shapes_for("chair") if s.source.startswith("Test.sh3f"))
    original = next(s for s in chairs if s.source.startswith("Test.sh3f"))
    np.testing.assert_array_equal(cached.points, original.points)   # the parse serves the stored points
    assert (cached.creator, cached.license) == (original.creator, original.license)


def test_load_without_catalogs_is_the_primitives(tmp_path, primitives):
    library = ShapeLibrary.load(tmp_path)
    assert len(library) == len(primitives) and not (tmp_path / SHAPE_CACHE).exists()
    assert library.attributions() == []


def test_cc0_models_need_no_attribution(tmp_path):
    folder = tmp_path / SH3D_CATALOG_DIR
    folder.mkdir(parents=True)
    write_catalog(folder / "Free.sh3f", license_text="Public domain")
    assert ShapeLibrary.load(tmp_path).attributions() == []


def test_shape_is_frozen(primitives):
    shape: Shape = primitives.shapes_for(OTHER)[0]
    with pytest.raises(AttributeError):
        shape.label = "bed"   # type: ignore[misc]
