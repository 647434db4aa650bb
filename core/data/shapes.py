"""Object shapes in their canonical box frame, for source rooms and training triplets.

Paper §3.2.1 and supplement A.1 build the positive scene S+ by swapping every
object for another model of the same label, "sampled from the top-K (=100)
list of objects having the most similar aspect ratios", rescaled into the
original object's box with the same pose. This module holds those models:

- ``Shape``: surface samples of one model in the unit canonical box
  ``[-0.5, 0.5]^3`` (x width, y depth, z height, bottom at z = -0.5, the
  model's front facing -y, as Blender's front view sees it), its original size
  in metres and its provenance (creator, licence).
- ``place_shape``: a shape put into a box on the floor (or on a support); the
  returned ``matrix_world`` maps the unit canonical box onto the placed box
  (rotation about z times ``diag(size)``, then a translation), so the inverse
  of an object's ``matrix_world`` gives its canonical box frame.
- ``ShapeLibrary``: the shapes per vocabulary label and the aspect-ratio
  neighbour lists. Two sources: parametric primitives built here (boxes,
  frusta and spheres: beds with headboards, chairs with backs, tables with
  legs, ...; a few variants per label, every vocabulary label covered), and the
  Sweet Home 3D furniture catalogs (Debian ``sweethome3d-furniture``, CC0 and
  CC-BY 3.0 models) read from the data cache (``python -m core.data``).

The catalogs are zip files of Wavefront OBJ models. numpy and scipy have no
OBJ reader and no well-kept small one exists, so ``read_obj`` parses the
minimal subset needed for surface sampling (``v`` and ``f`` lines, polygons
fan-triangulated, texture and normal indices ignored). Sampled points are
cached in an ``.npz`` (no pickle) so that loading the library takes
milliseconds.
"""
from __future__ import annotations

import hashlib
import re
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from ..errors import BadInput
from ..geometry.rigid import homogeneous, rotation_z, transform_points
from ..scene import labels, languages, sampling
from ..scene.labels import OTHER, VOCABULARY, normalise_label
from ..scene.sampling import fan_triangles, sample_surface
from .fingerprint import code_fingerprint

SHAPE_SAMPLES = 2048          # surface samples stored per shape (canonical frame)
POINTS_PER_OBJECT = 256       # surface points an object of a generated scene carries
ASPECT_NEIGHBOURS = 100       # K of "top-K most similar aspect ratios" (§3.2.1)
MIN_CATALOG_MODELS = 3        # labels with fewer catalog models also get the primitives
SH3D_ROOT = Path("sweethome3d")                      # where the .deb is unpacked in the cache
SH3D_PACKAGE_FOLDER = Path("usr") / "share" / "sweethome3d" / "furniture"   # catalogs inside the .deb
SH3D_CATALOG_DIR = SH3D_ROOT / SH3D_PACKAGE_FOLDER
SHAPE_CACHE = Path("shapes") / "sh3d.npz"
_MIN_EXTENT = 0.01            # metres: flatter boxes are treated as 1 cm thick
_SKIPPED_CATEGORIES = frozenset({"Characters", "Exterior", "Vehicles", "Staircases"})
_MAX_ELEVATION_CM = 100.0     # models the catalog mounts higher (ceiling lights, wall cabinets) are skipped

# Catalog model names that the label normaliser places wrongly (``"Double window
# 3 panes"`` reads as a pan) or that name no indoor object of their label
# (``"Table fan"``, ``"Seat Leon"`` is a car). ``None`` drops the model.
_SH3D_NAME_LABELS: dict[str, str | None] = {
    "Sofa 2 seats": "sofa", "Sofa 3 seats": "sofa", "Chair with cushion": "chair",
    "Double French window 3 panes": "window", "Double French window small panes": "window",
    "Double window 3 panes": "window", "Double window 4 panes": "window",
    "Quadruple French window 3 panes": "window", "Quadruple French window small panes": "window",
    "Double door with panes": "door", "Dresser with drawers": "dresser",
    "Television cabinet": "tv stand", "Desk table": "desk", "Apple iBook": "laptop",
    "Apple iMac 1998": "computer", "Apple iMac 2004": "computer",
    "Shower head and faucet": "shower", "Plant box": "plant",
    "Table fan": None, "Table tennis": None, "Table tennis bat": None, "Football table": None,
    "Pool table": None, "Seat Leon": None, "Wall lamp artwork": None,
    "Intercom with screen": None, "Screen": None, "Cup cake": None,
    "Plate, glass and cutlery": None, "Plate, glasses and cutlery": None,
    "Basketball net": None, "Doll house": None, "Garden faucet": None,
    "Electric water heater": None, "Gaz water heater": None, "Fork lift": None,
    "Knife stand": None, "Flower box": None, "Letters box": None, "Cosmetics pot": None,
    "Utensils pot": None, "Air mattress": None, "Range hood": None,
}


@dataclass(frozen=True, eq=False)
class Shape:
    """One object model: surface samples in the unit canonical box and provenance."""

    label: str            # vocabulary label (core.labels)
    points: np.ndarray    # (N, 3) surface samples in [-0.5, 0.5]^3, front facing -y
    aspect: np.ndarray    # (3,) original width, depth, height in metres
    source: str           # "primitive:<label>/<variant>" or "<catalog file>:<model path>"
    creator: str
    license: str
    name: str = ""        # model name in its catalog
    catalog: str = ""     # catalog name (empty for primitives)


# ----------------------------------------------------------------------------------------
# the canonical box frame
# ----------------------------------------------------------------------------------------

def box_matrix(size: np.ndarray, center_xy: Sequence[float], yaw: float,
               floor_z: float = 0.0) -> np.ndarray:
    """The 4x4 map from the unit canonical box to a box of ``size`` standing at ``floor_z``."""
    size = np.asarray(size, dtype=np.float64)
    return homogeneous(rotation_z(yaw) * size[None, :], (center_xy[0], center_xy[1], floor_z + 0.5 * size[2]))


def box_size(matrix_world: np.ndarray) -> np.ndarray:
    """(3,) size of the box a ``matrix_world`` places the unit canonical box into."""
    return np.linalg.norm(np.asarray(matrix_world)[:3, :3], axis=0)


def inverse_3x3(m: np.ndarray) -> np.ndarray:
    """Inverse of a 3x3 matrix by its adjugate (no LAPACK call: tiny matrices, called often)."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(m, dtype=np.float64).tolist()
    co = (e * i - f * h, f * g - d * i, d * h - e * g)
    det = a * co[0] + b * co[1] + c * co[2]
    if det == 0.0:
        raise ValueError("the box frame is singular (a zero box extent)")
    return np.array([[co[0], c * h - b * i, b * f - c * e],
                     [co[1], a * i - c * g, c * d - a * f],
                     [co[2], b * g - a * h, a * e - b * d]]) / det


def to_canonical(points: np.ndarray, matrix_world: np.ndarray) -> np.ndarray:
    """World points in the canonical box frame of ``matrix_world`` (its inverse applied)."""
    m = np.asarray(matrix_world, dtype=np.float64)
    return (np.asarray(points) - m[:3, 3]) @ inverse_3x3(m[:3, :3]).T


def place_shape(shape: Shape, size: np.ndarray, center_xy: Sequence[float], yaw: float,
                floor_z: float = 0.0, n_points: int = POINTS_PER_OBJECT,
                rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``shape`` rescaled into a box of ``size`` at ``center_xy``, turned by ``yaw`` about z.

    Returns ``(points, matrix_world)``: ``n_points`` world surface points (the
    shape's first samples, or a random subset with ``rng``) and the 4x4 map
    from the unit canonical box to the placed box, whose bottom is at ``floor_z``.
    """
    matrix = box_matrix(size, center_xy, yaw, floor_z)
    count = min(n_points, len(shape.points))
    if rng is None:
        chosen = shape.points[:count]
    else:
        chosen = shape.points[rng.choice(len(shape.points), count, replace=False)]
    return transform_points(chosen, matrix), matrix


def normalise_to_unit_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(canonical points in [-0.5, 0.5]^3, bounding-box size) of points in any frame."""
    low, high = points.min(axis=0), points.max(axis=0)
    size = np.maximum(high - low, 1e-9)
    return (points - 0.5 * (low + high)) / size, high - low


def aspect_feature(size: np.ndarray) -> np.ndarray:
    """Scale-free description of box proportions: centred log extents (..., 3)."""
    logs = np.log(np.maximum(np.asarray(size, dtype=np.float64), _MIN_EXTENT))
    return logs - logs.mean(axis=-1, keepdims=True)


# ----------------------------------------------------------------------------------------
# meshes for the primitives: x width, y depth (front at -y), z up, bottom at z = 0
# ----------------------------------------------------------------------------------------

Mesh = tuple[np.ndarray, np.ndarray]   # (V, 3) vertices, (T, 3) triangles

_BOX_TRIANGLES = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                           [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])


def _box(x0: float, y0: float, z0: float, x1: float, y1: float, z1: float) -> Mesh:
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=np.float64)
    return v, _BOX_TRIANGLES


def _centred_box(cx: float, cy: float, z0: float, sx: float, sy: float, z1: float) -> Mesh:
    return _box(cx - sx / 2, cy - sy / 2, z0, cx + sx / 2, cy + sy / 2, z1)


def _frustum(cx: float, cy: float, z0: float, z1: float, r0: float, r1: float,
             caps: tuple[bool, bool] = (True, True), segments: int = 20,
             axis: str = "z") -> Mesh:
    """A (truncated) cone from z0 to z1 along ``axis``; with ``axis="y"``, ``cy`` is its height."""
    a = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(a), np.sin(a)], axis=1)
    v = [np.column_stack([ring * r0, np.full(segments, z0)]),
         np.column_stack([ring * r1, np.full(segments, z1)])]
    i = np.arange(segments)
    j = (i + 1) % segments
    t = [np.column_stack([i, j, segments + j]), np.column_stack([i, segments + j, segments + i])]
    n = 2 * segments
    for cap, z, offset in ((caps[0], z0, 0), (caps[1], z1, segments)):
        if cap:
            v.append(np.array([[0.0, 0.0, z]]))
            t.append(np.column_stack([np.full(segments, n), offset + i, offset + j]))
            n += 1
    verts = np.concatenate(v)
    if axis == "y":   # cross-section in x/z, centred at x = cx, z = cy
        verts = verts[:, [0, 2, 1]] + (cx, 0.0, cy)
    else:
        verts += (cx, cy, 0.0)
    return verts, np.concatenate(t)


def _sphere(cx: float, cy: float, cz: float, rx: float, ry: float, rz: float,
            segments: int = 12) -> Mesh:
    polar = np.linspace(0.0, np.pi, segments // 2 + 1)
    azimuth = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    p, a = np.meshgrid(polar, azimuth, indexing="ij")
    v = np.column_stack([(np.sin(p) * np.cos(a)).ravel() * rx + cx,
                         (np.sin(p) * np.sin(a)).ravel() * ry + cy,
                         np.cos(p).ravel() * rz + cz])
    rows, cols = p.shape
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols), indexing="ij")
    q0 = (r * cols + c).ravel()
    q1 = (r * cols + (c + 1) % cols).ravel()
    q2 = q1 + cols
    q3 = q0 + cols
    return v, np.concatenate([np.column_stack([q0, q1, q2]), np.column_stack([q0, q2, q3])])


def _merge(parts: Iterable[Mesh]) -> Mesh:
    verts, tris, offset = [], [], 0
    for v, t in parts:
        verts.append(v)
        tris.append(t + offset)
        offset += len(v)
    return np.concatenate(verts), np.concatenate(tris)


def _legs(w: float, d: float, top: float, t: float = 0.04, inset: float = 0.02) -> list[Mesh]:
    xs = (-w / 2 + inset, w / 2 - inset - t)
    ys = (-d / 2 + inset, d / 2 - inset - t)
    return [_box(x, y, 0.0, x + t, y + t, top) for x in xs for y in ys]


def _slab_on_legs(w: float, d: float, h: float, thick: float = 0.04, leg: float = 0.05) -> list[Mesh]:
    return [_centred_box(0, 0, h - thick, w, d, h), *_legs(w, d, h - thick, leg)]


def _block(w: float, d: float, h: float, plinth: float = 0.08, recess: float = 0.04) -> list[Mesh]:
    """A storage body on a recessed plinth, with a thin top."""
    return [_centred_box(0, recess / 2, 0.0, w - 2 * recess, d - recess, plinth),
            _centred_box(0, 0, plinth, w, d, h - 0.02), _centred_box(0, 0, h - 0.02, w, d, h)]


def _block_on_legs(w: float, d: float, h: float, leg: float = 0.15) -> list[Mesh]:
    return [_centred_box(0, 0, leg, w, d, h), *_legs(w, d, leg, 0.04, 0.03)]


# Each builder takes (w, d, h) in metres and returns mesh parts.
Builder = Callable[[float, float, float], list[Mesh]]


def _bed_legs(w, d, h):
    return [_centred_box(0, -0.04, 0.12, w, d - 0.08, 0.32), _centred_box(0, -0.05, 0.32, w - 0.04, d - 0.12, 0.52),
            _box(-w / 2, d / 2 - 0.08, 0.0, w / 2, d / 2, h), *_legs(w, d - 0.08, 0.12, 0.06),
            _centred_box(-w / 4, d / 2 - 0.3, 0.52, w / 2 - 0.15, 0.35, 0.62),
            _centred_box(w / 4, d / 2 - 0.3, 0.52, w / 2 - 0.15, 0.35, 0.62)]


def _bed_platform(w, d, h):
    return [_centred_box(0, 0, 0.0, w, d - 0.1, 0.3), _centred_box(0, -0.05, 0.3, w - 0.06, d - 0.16, 0.5),
            _box(-w / 2, d / 2 - 0.1, 0.0, w / 2, d / 2, h), _box(-w / 2, -d / 2, 0.0, w / 2, -d / 2 + 0.06, 0.45),
            _centred_box(0, d / 2 - 0.3, 0.5, w - 0.3, 0.35, 0.6)]


def _chair(w, d, h, seat=0.45):
    post = 0.04
    return [_centred_box(0, 0, seat - 0.04, w, d, seat), *_legs(w, d, seat - 0.04, post, 0.0),
            _box(-w / 2, d / 2 - post, seat, -w / 2 + post, d / 2, h),
            _box(w / 2 - post, d / 2 - post, seat, w / 2, d / 2, h),
            _box(-w / 2, d / 2 - 0.03, seat + 0.2, w / 2, d / 2, h)]


def _chair_slats(w, d, h, seat=0.46):
    parts = [_centred_box(0, 0, seat - 0.05, w, d, seat), *_legs(w, d, seat - 0.05, 0.035, 0.01)]
    for z in (seat + 0.12, seat + 0.26, h - 0.06):
        parts.append(_box(-w / 2, d / 2 - 0.03, z, w / 2, d / 2, z + 0.06))
    parts += [_box(-w / 2, d / 2 - 0.04, seat, -w / 2 + 0.04, d / 2, h),
              _box(w / 2 - 0.04, d / 2 - 0.04, seat, w / 2, d / 2, h)]
    return parts


def _office_chair(w, d, h, seat=0.48):
    return [_frustum(0, 0, 0.0, 0.06, w / 2, w / 2, segments=10), _frustum(0, 0, 0.06, seat - 0.08, 0.03, 0.03),
            _centred_box(0, 0, seat - 0.08, w, d - 0.05, seat), _box(-w / 2 + 0.05, d / 2 - 0.06, seat + 0.05, w / 2 - 0.05, d / 2, h)]


def _armchair(w, d, h, legs=0.1, arm=0.15, seat=0.42):
    parts = [_centred_box(0, 0, legs, w, d, seat - 0.1), _centred_box(0, -0.05, seat - 0.1, w - 2 * arm, d - 0.2, seat),
             _box(-w / 2, d / 2 - 0.2, legs, w / 2, d / 2, h),
             _box(-w / 2, -d / 2, legs, -w / 2 + arm, d / 2, seat + 0.2), _box(w / 2 - arm, -d / 2, legs, w / 2, d / 2, seat + 0.2)]
    if legs > 0:
        parts += _legs(w, d, legs, 0.05, 0.03)
    return parts


def _sofa(w, d, h, legs=0.08, arm=0.2, seats=3):
    inner = w - 2 * arm
    parts = [_centred_box(0, 0, legs, w, d, 0.3), _box(-w / 2, d / 2 - 0.22, legs, w / 2, d / 2, h)]
    for k in range(seats):
        x0 = -inner / 2 + k * inner / seats
        parts.append(_box(x0 + 0.01, -d / 2, 0.3, x0 + inner / seats - 0.01, d / 2 - 0.22, 0.44))
    if arm > 0:
        parts += [_box(-w / 2, -d / 2, legs, -w / 2 + arm, d / 2, 0.6), _box(w / 2 - arm, -d / 2, legs, w / 2, d / 2, 0.6)]
    if legs > 0:
        parts += _legs(w, d, legs, 0.05, 0.05)
    return parts


def _pedestal_table(w, d, h):
    r = min(w, d) / 2
    return [_frustum(0, 0, h - 0.04, h, r, r), _frustum(0, 0, 0.03, h - 0.04, 0.06, 0.06),
            _frustum(0, 0, 0.0, 0.03, 0.3 * r + 0.1, 0.3 * r + 0.1)]


def _table_shelf(w, d, h):
    return [*_slab_on_legs(w, d, h, 0.04, 0.05), _centred_box(0, 0, 0.12, w - 0.04, d - 0.04, 0.15)]


def _desk_pedestal(w, d, h):
    return [_centred_box(0, 0, h - 0.03, w, d, h), _box(w / 2 - 0.42, -d / 2 + 0.02, 0.0, w / 2 - 0.02, d / 2 - 0.02, h - 0.03),
            _box(-w / 2 + 0.02, -d / 2 + 0.02, 0.0, -w / 2 + 0.05, d / 2 - 0.02, h - 0.03),
            _box(-w / 2 + 0.05, d / 2 - 0.04, 0.3, w / 2 - 0.42, d / 2 - 0.02, h - 0.03)]


def _desk_panel(w, d, h):
    return [_centred_box(0, 0, h - 0.03, w, d, h), _box(-w / 2, -d / 2, 0.0, -w / 2 + 0.04, d / 2, h - 0.03),
            _box(w / 2 - 0.04, -d / 2, 0.0, w / 2, d / 2, h - 0.03), _box(-w / 2, d / 2 - 0.03, 0.35, w / 2, d / 2, h - 0.03)]


def _shelf(w, d, h, boards=5):
    t = 0.025
    parts = [_box(-w / 2, -d / 2, 0.0, -w / 2 + t, d / 2, h), _box(w / 2 - t, -d / 2, 0.0, w / 2, d / 2, h),
             _box(-w / 2, d / 2 - 0.01, 0.0, w / 2, d / 2, h)]
    for z in np.linspace(0.0, h - t, boards):
        parts.append(_box(-w / 2, -d / 2, z, w / 2, d / 2, z + t))
    return parts


def _wardrobe(w, d, h):
    return [*_block(w, d, h - 0.05), _centred_box(0, 0, h - 0.05, w, d, h)]


def _counter(w, d, h):
    return [_box(-w / 2, -d / 2 + 0.06, 0.0, w / 2, d / 2, 0.1), _box(-w / 2, -d / 2 + 0.02, 0.1, w / 2, d / 2, h - 0.04),
            _centred_box(0, 0, h - 0.04, w, d, h)]


def _stool(w, d, h):
    return [_frustum(0, 0, h - 0.05, h, w / 2, w / 2), *_legs(w * 0.8, d * 0.8, h - 0.05, 0.03, 0.0),
            _centred_box(0, 0, 0.25, w * 0.8, 0.03, 0.28), _centred_box(0, 0, 0.25, 0.03, d * 0.8, 0.28)]


def _floor_lamp(w, d, h):
    r = min(w, d) / 2
    return [_frustum(0, 0, 0.0, 0.03, r * 0.6, r * 0.6), _frustum(0, 0, 0.03, h - 0.3, 0.015, 0.015),
            _frustum(0, 0, h - 0.35, h, r, r * 0.7, caps=(False, False))]


def _table_lamp(w, d, h):
    r = min(w, d) / 2
    return [_frustum(0, 0, 0.0, h * 0.45, r * 0.5, r * 0.35), _frustum(0, 0, h * 0.45, h, r, r * 0.65, caps=(False, True))]


def _desk_lamp(w, d, h):
    return [_frustum(0, d / 2 - w / 2, 0.0, 0.03, w / 2, w / 2), _box(-0.01, d / 2 - w / 2 - 0.01, 0.03, 0.01, d / 2 - w / 2 + 0.01, h - 0.05),
            _box(-0.01, -d / 2 + 0.05, h - 0.06, 0.01, d / 2 - w / 2, h - 0.04), _frustum(0, -d / 2 + 0.06, h - 0.14, h - 0.04, 0.07, 0.03)]


def _tv(w, d, h, foot=0.08):
    return [_centred_box(0, 0, foot, w, min(d, 0.06), h), _centred_box(0, 0, 0.0, w * 0.35, d, 0.02),
            _centred_box(0, 0, 0.02, 0.06, 0.03, foot)]


def _wall_tv(w, d, h):
    return [_centred_box(0, 0, 0.0, w, d, h)]


def _tv_stand(w, d, h):
    t = 0.03
    return [_centred_box(0, 0, h - t, w, d, h), _centred_box(0, 0, 0.05, w, d, 0.05 + t),
            _box(-w / 2, -d / 2, 0.0, -w / 2 + t, d / 2, h), _box(w / 2 - t, -d / 2, 0.0, w / 2, d / 2, h),
            _box(-t / 2, -d / 2, 0.05, t / 2, d / 2, h), _box(-w / 2, d / 2 - 0.01, 0.05, w / 2, d / 2, h)]


def _toilet(w, d, h):
    return [_frustum(0, -d / 2 + w / 2, 0.0, 0.38, w * 0.3, w / 2), _centred_box(0, -d / 2 + w / 2, 0.38, w, w, 0.42),
            _box(-w / 2, d / 2 - 0.2, 0.35, w / 2, d / 2, h), _box(-0.12, -d / 2 + w / 2, 0.0, 0.12, d / 2 - 0.2, 0.38)]


def _bathtub(w, d, h, t=0.06):
    return [_centred_box(0, 0, 0.0, w, d, 0.08), _box(-w / 2, -d / 2, 0.08, w / 2, -d / 2 + t, h),
            _box(-w / 2, d / 2 - t, 0.08, w / 2, d / 2, h), _box(-w / 2, -d / 2, 0.08, -w / 2 + t, d / 2, h),
            _box(w / 2 - t, -d / 2, 0.08, w / 2, d / 2, h)]


def _bathtub_on_feet(w, d, h, feet=0.1):
    shell = [(v + (0.0, 0.0, feet), t) for v, t in _bathtub(w, d, h - feet)]
    return shell + _legs(w, d, feet, 0.05, 0.1)


def _vanity(w, d, h):
    return [*_block(w, d, h - 0.06), _box(-w / 2, -d / 2, h - 0.06, w / 2, d / 2, h),
            _frustum(0, -0.02, h - 0.18, h - 0.06, 0.12, min(w, d) / 2 - 0.06, caps=(True, False))]


def _pedestal_sink(w, d, h):
    return [_frustum(0, 0.05, 0.0, h - 0.2, 0.1, 0.07), _centred_box(0, 0, h - 0.2, w, d, h)]


def _fridge(w, d, h):
    return [_centred_box(0, 0.02, 0.0, w, d - 0.04, h), _box(-w / 2, -d / 2, 0.02, w / 2, -d / 2 + 0.04, h * 0.62),
            _box(-w / 2, -d / 2, h * 0.63, w / 2, -d / 2 + 0.04, h), _box(w / 2 - 0.08, -d / 2 - 0.0, h * 0.45, w / 2 - 0.05, -d / 2 + 0.01, h * 0.8)]


def _stove(w, d, h):
    parts = [*_block(w, d - 0.05, h - 0.02), _box(-w / 2, d / 2 - 0.05, 0.0, w / 2, d / 2, h + 0.1)]
    for x in (-w / 4, w / 4):
        for y in (-d / 5, d / 6):
            parts.append(_frustum(x, y, h - 0.02, h, 0.08, 0.08))
    return parts


def _washer(w, d, h):
    return [*_block(w, d - 0.02, h, plinth=0.04), _frustum(0, h * 0.45, -d / 2, -d / 2 + 0.03, 0.2, 0.2, axis="y")]


def _box_appliance(w, d, h):
    return [_centred_box(0, 0, 0.0, w, d, h)]


def _fireplace(w, d, h):
    t = 0.25
    return [_box(-w / 2, -d / 2 + 0.05, 0.0, -w / 2 + t, d / 2, h - 0.1), _box(w / 2 - t, -d / 2 + 0.05, 0.0, w / 2, d / 2, h - 0.1),
            _box(-w / 2, -d / 2 + 0.05, h * 0.6, w / 2, d / 2, h - 0.1), _box(-w / 2, d / 2 - 0.05, 0.0, w / 2, d / 2, h),
            _centred_box(0, 0, h - 0.1, w, d, h), _centred_box(0, 0.05, 0.0, w, d - 0.1, 0.04)]


def _radiator(w, d, h):
    fins = max(int(w / 0.06), 2)
    return [_box(x, -d / 2, 0.1, x + 0.03, d / 2, h) for x in np.linspace(-w / 2, w / 2 - 0.03, fins)] + \
           [_box(-w / 2, -0.01, 0.0, -w / 2 + 0.03, 0.01, 0.1), _box(w / 2 - 0.03, -0.01, 0.0, w / 2, 0.01, 0.1)]


def _frame(w, d, h, bars=1):
    t = 0.06
    parts = [_box(-w / 2, -d / 2, 0.0, w / 2, d / 2, t), _box(-w / 2, -d / 2, h - t, w / 2, d / 2, h),
             _box(-w / 2, -d / 2, 0.0, -w / 2 + t, d / 2, h), _box(w / 2 - t, -d / 2, 0.0, w / 2, d / 2, h),
             _box(-w / 2, -0.005, 0.0, w / 2, 0.005, h)]
    for x in np.linspace(-w / 2, w / 2, bars + 2)[1:-1]:
        parts.append(_box(x - t / 4, -d / 2, 0.0, x + t / 4, d / 2, h))
    return parts


def _plant(w, d, h, pot=0.3):
    r = min(w, d) / 2
    return [_frustum(0, 0, 0.0, h * pot, r * 0.5, r * 0.65), _frustum(0, 0, h * pot, h * 0.55, 0.02, 0.02),
            _sphere(0, 0, h * (0.5 + pot) / 2 + h * 0.25, r, r, h * (1 - pot) / 2)]


def _bin(w, d, h):
    return [_frustum(0, 0, 0.0, h, min(w, d) * 0.42, min(w, d) / 2, caps=(True, False))]


def _open_box(w, d, h):
    return _bathtub(w, d, h, t=0.015)


def _cylinder(w, d, h):
    return [_frustum(0, 0, 0.0, h, min(w, d) / 2, min(w, d) / 2)]


def _bottle(w, d, h):
    r = min(w, d) / 2
    return [_frustum(0, 0, 0.0, h * 0.6, r, r), _frustum(0, 0, h * 0.6, h * 0.75, r, r * 0.35),
            _frustum(0, 0, h * 0.75, h, r * 0.35, r * 0.35)]


def _bowl(w, d, h):
    return [_frustum(0, 0, 0.0, h, min(w, d) * 0.3, min(w, d) / 2, caps=(True, False))]


def _ball(w, d, h):
    return [_sphere(0, 0, h / 2, w / 2, d / 2, h / 2)]


def _pot(w, d, h):
    r = min(d, w * 0.6) / 2
    return [_frustum(-w / 2 + r, 0, 0.0, h, r, r, caps=(True, False)), _box(-w / 2 + 2 * r, -0.015, h - 0.03, w / 2, 0.015, h)]


def _laptop(w, d, h):
    return [_centred_box(0, 0, 0.0, w, d, 0.02), _box(-w / 2, d / 2 - 0.02, 0.02, w / 2, d / 2, h)]


def _monitor(w, d, h):
    return [_centred_box(0, 0, 0.0, w * 0.4, d, 0.02), _centred_box(0, d / 4, 0.02, 0.05, 0.03, h * 0.3),
            _centred_box(0, 0, h * 0.25, w, 0.04, h)]


def _mirror(w, d, h):
    return [_centred_box(0, 0, 0.0, w, d, h), _centred_box(0, -d / 2, 0.03, w - 0.06, 0.002, h - 0.03)]


def _slab(w, d, h):
    return [_centred_box(0, 0, 0.0, w, d, h)]


# Primitive variants per vocabulary label: (variant name, builder, nominal w, d, h in metres).
_PRIMITIVES: dict[str, tuple[tuple[str, Builder, tuple[float, float, float]], ...]] = {
    "bed": (("double", _bed_legs, (1.6, 2.1, 1.0)), ("platform", _bed_platform, (1.8, 2.15, 0.9)),
            ("single", _bed_legs, (0.95, 2.05, 0.9))),
    "nightstand": (("legs", lambda w, d, h: _block_on_legs(w, d, h, 0.12), (0.45, 0.4, 0.55)),
                   ("plinth", _block, (0.5, 0.42, 0.6)), ("table", _table_shelf, (0.42, 0.42, 0.5))),
    "wardrobe": (("two door", _wardrobe, (1.2, 0.6, 2.0)), ("wide", _wardrobe, (1.8, 0.6, 2.2)),
                 ("legs", lambda w, d, h: _block_on_legs(w, d, h, 0.12), (0.9, 0.55, 1.9))),
    "cabinet": (("low", _block, (0.8, 0.45, 0.9)), ("tall", _block, (0.6, 0.42, 1.8)),
                ("legs", _block_on_legs, (1.0, 0.45, 0.8))),
    "dresser": (("plinth", _block, (1.2, 0.5, 0.8)), ("legs", _block_on_legs, (1.0, 0.48, 0.9)),
                ("tall", _block, (0.8, 0.48, 1.2))),
    "shelf": (("bookcase", _shelf, (0.9, 0.35, 1.8)), ("low", lambda w, d, h: _shelf(w, d, h, 3), (1.2, 0.35, 0.8)),
              ("tall narrow", lambda w, d, h: _shelf(w, d, h, 6), (0.6, 0.3, 2.0))),
    "desk": (("legs", _slab_on_legs, (1.4, 0.7, 0.75)), ("pedestal", _desk_pedestal, (1.5, 0.75, 0.75)),
             ("panel", _desk_panel, (1.2, 0.6, 0.74))),
    "table": (("dining", _slab_on_legs, (1.6, 0.9, 0.75)), ("round", _pedestal_table, (1.1, 1.1, 0.75)),
              ("coffee", _table_shelf, (1.1, 0.6, 0.42)), ("side", _slab_on_legs, (0.5, 0.5, 0.55)),
              ("square dining", _slab_on_legs, (0.9, 0.9, 0.75))),
    "counter": (("base unit", _counter, (0.6, 0.6, 0.9)), ("wide unit", _counter, (1.2, 0.62, 0.9)),
                ("island", _counter, (1.8, 0.9, 0.92))),
    "chair": (("four leg", _chair, (0.45, 0.5, 0.9)), ("slats", _chair_slats, (0.46, 0.52, 0.95)),
              ("office", _office_chair, (0.6, 0.6, 1.0))),
    "armchair": (("legs", _armchair, (0.8, 0.85, 0.85)),
                 ("block", lambda w, d, h: _armchair(w, d, h, legs=0.0, arm=0.2), (0.9, 0.9, 0.8)),
                 ("lounge", lambda w, d, h: _armchair(w, d, h, arm=0.1, seat=0.38), (0.75, 0.9, 0.75))),
    "sofa": (("three seat", _sofa, (2.1, 0.9, 0.85)), ("armless", lambda w, d, h: _sofa(w, d, h, arm=0.0, seats=2), (1.7, 0.85, 0.8)),
             ("two seat", lambda w, d, h: _sofa(w, d, h, legs=0.0, arm=0.25, seats=2), (1.6, 0.9, 0.9))),
    "stool": (("four leg", _stool, (0.4, 0.4, 0.65)), ("bar", _stool, (0.38, 0.38, 0.78)),
              ("drum", _cylinder, (0.35, 0.35, 0.45))),
    "ottoman": (("square", _slab, (0.6, 0.6, 0.42)), ("round", _cylinder, (0.55, 0.55, 0.42))),
    "bench": (("legs", lambda w, d, h: _slab_on_legs(w, d, h, 0.05, 0.05), (1.2, 0.4, 0.45)),
              ("block", _slab, (1.0, 0.4, 0.45))),
    "lamp": (("floor", _floor_lamp, (0.4, 0.4, 1.6)), ("table", _table_lamp, (0.3, 0.3, 0.5)),
             ("desk", _desk_lamp, (0.18, 0.35, 0.45))),
    "tv": (("on foot", _tv, (1.2, 0.22, 0.75)), ("wall", _wall_tv, (1.3, 0.06, 0.75)),
           ("small", _tv, (0.8, 0.18, 0.52))),
    "monitor": (("stand", _monitor, (0.55, 0.2, 0.45)), ("wide", _monitor, (0.7, 0.22, 0.5))),
    "tv stand": (("open", _tv_stand, (1.6, 0.45, 0.5)), ("legs", _block_on_legs, (1.4, 0.42, 0.55)),
                 ("low", _block, (1.8, 0.4, 0.45))),
    "computer": (("tower", _box_appliance, (0.2, 0.45, 0.45)),),
    "laptop": (("open", _laptop, (0.34, 0.24, 0.22)),),
    "keyboard": (("slab", _slab, (0.45, 0.15, 0.03)),),
    "phone": (("slab", _slab, (0.08, 0.16, 0.01)),),
    "toilet": (("floor", _toilet, (0.4, 0.7, 0.8)), ("compact", _toilet, (0.38, 0.62, 0.75))),
    "bathtub": (("built in", _bathtub, (1.7, 0.75, 0.55)), ("short", _bathtub, (1.5, 0.72, 0.5)),
                ("feet", _bathtub_on_feet, (1.6, 0.8, 0.65))),
    "shower": (("tray and glass", lambda w, d, h: [_centred_box(0, 0, 0, w, d, 0.08), _box(-w / 2, d / 2 - 0.01, 0.08, w / 2, d / 2, h),
                                                   _box(-w / 2, -d / 2, 0.08, -w / 2 + 0.01, d / 2, h)], (0.9, 0.9, 2.0)),),
    "sink": (("vanity", _vanity, (0.6, 0.45, 0.85)), ("pedestal", _pedestal_sink, (0.55, 0.45, 0.85)),
             ("double vanity", _vanity, (1.2, 0.5, 0.85))),
    "mirror": (("wall", _mirror, (0.6, 0.03, 0.8)),),
    "towel": (("rail", lambda w, d, h: [_box(-w / 2, -d / 2, 0.0, w / 2, d / 2, h * 0.9), _box(-w / 2, -d / 2, h * 0.9, w / 2, d / 2, h)],
               (0.6, 0.06, 0.5)),),
    "refrigerator": (("two door", _fridge, (0.7, 0.7, 1.8)), ("wide", _fridge, (0.9, 0.72, 1.8)),
                     ("under counter", _box_appliance, (0.6, 0.6, 0.85))),
    "stove": (("range", _stove, (0.6, 0.6, 0.9)), ("wide", _stove, (0.9, 0.62, 0.92))),
    "microwave": (("box", _box_appliance, (0.5, 0.4, 0.3)),),
    "dishwasher": (("under counter", lambda w, d, h: _block(w, d, h, plinth=0.1), (0.6, 0.6, 0.85)),),
    "washer": (("front loader", _washer, (0.6, 0.6, 0.85)),),
    "kitchen appliance": (("box", _box_appliance, (0.3, 0.25, 0.35)), ("round", _cylinder, (0.2, 0.2, 0.3))),
    "fireplace": (("mantel", _fireplace, (1.4, 0.45, 1.1)),),
    "radiator": (("fins", _radiator, (0.8, 0.1, 0.6)),),
    "door": (("frame", lambda w, d, h: _frame(w, d, h, 0), (0.9, 0.06, 2.05)),),
    "window": (("frame", _frame, (1.2, 0.1, 1.2)),),
    "curtain": (("panel", _slab, (1.5, 0.08, 2.2)),),
    "rug": (("flat", _slab, (2.0, 1.4, 0.01)),),
    "plant": (("bush", _plant, (0.45, 0.45, 1.0)), ("tall", lambda w, d, h: _plant(w, d, h, 0.2), (0.4, 0.4, 1.6)),
              ("small", _plant, (0.25, 0.25, 0.4))),
    "painting": (("framed", lambda w, d, h: _frame(w, d, h, 0), (0.8, 0.03, 0.6)),),
    "clock": (("wall", lambda w, d, h: [_frustum(0, h / 2, -d / 2, d / 2, h / 2, h / 2, axis="y")], (0.3, 0.05, 0.3)),),
    "vase": (("frustum", _bowl, (0.2, 0.2, 0.35)), ("bottle", _bottle, (0.15, 0.15, 0.4))),
    "decoration": (("figure", lambda w, d, h: [_centred_box(0, 0, 0, w, d, h * 0.2), _sphere(0, 0, h * 0.6, w / 3, d / 3, h * 0.4)],
                    (0.2, 0.2, 0.3)),),
    "pillow": (("cushion", _ball, (0.5, 0.15, 0.4)),),
    "trash can": (("round", _bin, (0.3, 0.3, 0.45)), ("box", _open_box, (0.35, 0.28, 0.5))),
    "book": (("slab", _slab, (0.15, 0.22, 0.03)),),
    "box": (("closed", _slab, (0.4, 0.3, 0.3)),),
    "basket": (("open", _open_box, (0.5, 0.35, 0.3)),),
    "bottle": (("bottle", _bottle, (0.08, 0.08, 0.3)),),
    "cup": (("cup", lambda w, d, h: _bowl(w, d, h), (0.08, 0.08, 0.1)),),
    "plate": (("disc", _cylinder, (0.26, 0.26, 0.02)),),
    "bowl": (("bowl", _bowl, (0.2, 0.2, 0.08)),),
    "cookware": (("pot", _pot, (0.45, 0.25, 0.15)),),
    "toy": (("ball", _ball, (0.25, 0.25, 0.25)),),
    OTHER: (("box", _slab, (0.3, 0.3, 0.3)),),
}


def primitive_shape(label: str, variant: str, builder: Builder, size: tuple[float, float, float],
                    rng: np.random.Generator, samples: int = SHAPE_SAMPLES) -> Shape:
    """Surface samples of one parametric primitive, normalised into the unit box."""
    vertices, triangles = _merge(builder(*size))
    canonical, _ = normalise_to_unit_box(sample_surface(vertices, triangles, samples, rng))
    return Shape(label=label, points=canonical, aspect=np.asarray(size, dtype=np.float64),
                 source=f"primitive:{label}/{variant}", creator="scene-analogy", license="same as this project",
                 name=f"{label} ({variant})")


# ----------------------------------------------------------------------------------------
# Sweet Home 3D catalogs
# ----------------------------------------------------------------------------------------

_UNICODE_ESCAPE = re.compile(r"\\u([0-9a-fA-F]{4})")


def parse_properties(text: str) -> dict[str, str]:
    """A Java ``.properties`` file as a dict (continuation lines, ``\\uXXXX`` escapes)."""
    out: dict[str, str] = {}
    logical: list[str] = []
    for raw in text.splitlines():
        line = raw.lstrip() if not logical else raw.strip()
        if not logical and (not line or line[0] in "#!"):
            continue
        if line.endswith("\\") and not line.endswith("\\\\"):
            logical.append(line[:-1])
            continue
        logical.append(line)
        entry = "".join(logical)
        logical = []
        match = re.match(r"((?:[^=:\s\\]|\\.)+)\s*[=:\s]\s*(.*)$", entry)
        if match is None:
            continue
        value = _UNICODE_ESCAPE.sub(lambda m: chr(int(m.group(1), 16)), match.group(2))
        out[match.group(1)] = value.replace("\\\\", "\\")
    return out


def read_obj(text: str, source: str = "OBJ") -> Mesh:
    """Vertices and triangles of a Wavefront OBJ text: ``v`` and ``f`` lines only.

    Polygons are fan-triangulated; ``a/b/c`` vertex references keep the vertex
    index; negative (relative) indices count back from the vertices read so
    far. Anything malformed is a ``BadInput`` naming ``source``.
    """
    lines = text.splitlines()
    is_vertex = np.fromiter((ln.startswith("v ") or ln.startswith("v\t") for ln in lines), bool, len(lines))
    is_face = np.fromiter((ln.startswith("f ") or ln.startswith("f\t") for ln in lines), bool, len(lines))
    vertex_rows = [lines[i].split()[1:4] for i in np.flatnonzero(is_vertex)]
    if not vertex_rows:
        raise BadInput(f"{source}: no vertices")
    try:
        vertices = np.array(vertex_rows, dtype=np.float64)
    except ValueError:
        raise BadInput(f"{source}: a 'v' line does not hold three numbers") from None
    if vertices.ndim != 2 or vertices.shape[1] != 3 or not np.all(np.isfinite(vertices)):
        raise BadInput(f"{source}: a 'v' line does not hold three finite numbers")
    face_lines = np.flatnonzero(is_face)
    if len(face_lines) == 0:
        raise BadInput(f"{source}: no faces")
    seen_before = np.cumsum(is_vertex)[face_lines]           # vertices defined above each face
    rows = [re.sub(r"/\S*", "", lines[i]).split()[1:] for i in face_lines]
    counts = np.fromiter(map(len, rows), np.int64, len(rows))
    try:
        flat = np.array([tok for row in rows for tok in row], dtype=np.int64)
    except ValueError:
        raise BadInput(f"{source}: an 'f' line holds a non-integer vertex index") from None
    owner_seen = np.repeat(seen_before, counts)
    flat = np.where(flat < 0, owner_seen + flat, flat - 1)
    if np.any(flat < 0) or np.any(flat >= len(vertices)):
        raise BadInput(f"{source}: a face refers to a vertex that does not exist")
    return vertices, fan_triangles(flat, counts)


def sh3d_label(name: str, category: str) -> str | None:
    """The vocabulary label of a catalog model, or None for models the rooms do not use."""
    if category in _SKIPPED_CATEGORIES:
        return None
    label = _SH3D_NAME_LABELS[name] if name in _SH3D_NAME_LABELS else normalise_label(name)
    return None if label in (None, OTHER) else label


def sh3d_to_canonical(vertices: np.ndarray, rotation: np.ndarray | None) -> np.ndarray:
    """Sweet Home 3D model frame (y up, front +z) to ours (z up, front -y): (x, y, z) -> (x, -z, y)."""
    if rotation is not None:
        vertices = vertices @ rotation.T
    return np.column_stack([vertices[:, 0], -vertices[:, 2], vertices[:, 1]])


def _seed_of(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def read_sh3d_catalog(path: Path, samples: int = SHAPE_SAMPLES) -> list[Shape]:
    """Shapes of the models of one ``.sh3f`` catalog whose name maps to a vocabulary label.

    Models the catalog places more than 1 m above the floor (ceiling lamps,
    wall cabinets, hoods) are skipped: the rooms' objects stand on the floor
    or on furniture.
    """
    try:
        archive = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile) as exc:
        raise BadInput(f"{path}: not a readable Sweet Home 3D catalog ({exc})") from None
    with archive:
        try:
            props = parse_properties(archive.read("PluginFurnitureCatalog.properties").decode("latin-1"))
        except KeyError:
            raise BadInput(f"{path}: no PluginFurnitureCatalog.properties inside") from None
        catalog = props.get("name", path.stem)
        license_text = props.get("license", "")
        members = set(archive.namelist())
        shapes = []
        indices = sorted(int(k.split("#")[1]) for k in props if re.fullmatch(r"model#\d+", k))
        for i in indices:
            name, category = props.get(f"name#{i}", ""), props.get(f"category#{i}", "")
            label = sh3d_label(name, category)
            model = props[f"model#{i}"].lstrip("/")
            mounted = float(props.get(f"elevation#{i}", "0")) > _MAX_ELEVATION_CM
            if label is None or mounted or model not in members:
                continue
            where = f"{path.name}:{model}"
            vertices, triangles = read_obj(archive.read(model).decode("latin-1"), where)
            rotation = None
            if f"modelRotation#{i}" in props:
                rotation = np.array(props[f"modelRotation#{i}"].split(), dtype=np.float64).reshape(3, 3)
            vertices = sh3d_to_canonical(vertices, rotation)
            points = sample_surface(vertices, triangles, samples, np.random.default_rng(_seed_of(where)))
            if len(points) < samples:
                continue   # a model without surface area
            canonical, _ = normalise_to_unit_box(points)
            size = np.array([float(props[f"{k}#{i}"]) for k in ("width", "depth", "height")]) / 100.0
            shapes.append(Shape(label=label, points=canonical, aspect=size, source=where,
                                creator=props.get(f"creator#{i}", ""), license=license_text,
                                name=name, catalog=catalog))
    return shapes


def _shape_cache_key() -> str:
    return code_fingerprint(sys.modules[__name__], sampling, labels, languages)


def _save_shapes(shapes: Sequence[Shape], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, version=np.array(_shape_cache_key()),
             points=np.stack([s.points for s in shapes]).astype(np.float32),
             aspect=np.stack([s.aspect for s in shapes]),
             **{k: np.array([getattr(s, k) for s in shapes], dtype=str)
                for k in ("label", "source", "creator", "license", "name", "catalog")})
    tmp.replace(path)


def _load_shapes(path: Path) -> list[Shape] | None:
    """Shapes from the ``.npz`` cache, or None when it is missing or was made by other code."""
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as data:
        if str(data["version"]) != _shape_cache_key():
            return None
        points = data["points"].astype(np.float64)
        fields = {k: data[k].tolist() for k in ("label", "source", "creator", "license", "name", "catalog")}
        aspect = data["aspect"]
    return [Shape(label=fields["label"][i], points=points[i], aspect=aspect[i], source=fields["source"][i],
                  creator=fields["creator"][i], license=fields["license"][i], name=fields["name"][i],
                  catalog=fields["catalog"][i]) for i in range(len(points))]


# ----------------------------------------------------------------------------------------
# the library
# ----------------------------------------------------------------------------------------

class ShapeLibrary:
    """Shapes per vocabulary label, with aspect-ratio neighbour queries (§3.2.1)."""

    def __init__(self, shapes: Iterable[Shape]):
        by_label: dict[str, list[Shape]] = {}
        for shape in shapes:
            by_label.setdefault(shape.label, []).append(shape)
        self._by_label = {k: tuple(v) for k, v in by_label.items()}
        self._features = {k: aspect_feature(np.stack([s.aspect for s in v])) for k, v in self._by_label.items()}

    @classmethod
    def primitives(cls, seed: int = 0) -> "ShapeLibrary":
        """The parametric fallback shapes: a few variants for every vocabulary label."""
        rng = np.random.default_rng(seed)
        return cls(primitive_shape(label, variant, builder, size, rng)
                   for label, variants in _PRIMITIVES.items() for variant, builder, size in variants)

    @classmethod
    def load(cls, cache_dir: Path | str) -> "ShapeLibrary":
        """Sweet Home 3D models from the data cache, merged with primitives where they are few.

        Reads ``<cache>/shapes/sh3d.npz`` when present; otherwise parses the
        catalogs under ``<cache>/sweethome3d/...``, writes that file and reads it
        back (float32 points), so a parse gives the shapes every later load gives. Labels
        with fewer than ``MIN_CATALOG_MODELS`` catalog models also get the
        primitives. Without catalogs this is ``primitives()``.
        """
        cache_dir = Path(cache_dir)
        catalog = _load_shapes(cache_dir / SHAPE_CACHE)
        if catalog is None:
            paths = sorted((cache_dir / SH3D_CATALOG_DIR).glob("*.sh3f"))
            catalog = [s for p in paths for s in read_sh3d_catalog(p)]
            if catalog:
                _save_shapes(catalog, cache_dir / SHAPE_CACHE)
                catalog = _load_shapes(cache_dir / SHAPE_CACHE)
        counts: dict[str, int] = {}
        for s in catalog:
            counts[s.label] = counts.get(s.label, 0) + 1
        fallback = cls.primitives()
        extra = [s for label in fallback.labels() if counts.get(label, 0) < MIN_CATALOG_MODELS
                 for s in fallback.shapes_for(label)]
        return cls([*catalog, *extra])

    def __len__(self) -> int:
        return sum(len(v) for v in self._by_label.values())

    def labels(self) -> list[str]:
        return [label for label in VOCABULARY if label in self._by_label]

    def shapes_for(self, label: str) -> list[Shape]:
        return list(self._by_label.get(label, ()))

    def nearest_indices(self, label: str, size: np.ndarray, k: int = ASPECT_NEIGHBOURS) -> np.ndarray:
        """Indices into ``shapes_for(label)`` of the ``k`` closest box proportions, nearest first."""
        features = self._features.get(label)
        if features is None:
            return np.zeros(0, dtype=np.int64)
        distance = np.linalg.norm(features - aspect_feature(size), axis=1)
        return np.argsort(distance, kind="stable")[:k]

    def nearest(self, label: str, size: np.ndarray, k: int = ASPECT_NEIGHBOURS) -> list[Shape]:
        shapes = self._by_label.get(label, ())
        return [shapes[i] for i in self.nearest_indices(label, size, k)]

    def similar(self, shape: Shape, k: int = ASPECT_NEIGHBOURS) -> list[Shape]:
        """The ``k`` other shapes of ``shape``'s label with the most similar aspect ratio."""
        ranked = self.nearest(shape.label, shape.aspect, k + 1)
        return [s for s in ranked if s is not shape][:k]

    def pick(self, label: str, size: np.ndarray, rng: np.random.Generator,
             k: int = ASPECT_NEIGHBOURS) -> Shape:
        """A random shape among the ``k`` of ``label`` closest to the proportions of ``size``."""
        candidates = self.nearest_indices(label, size, k)
        if len(candidates) == 0:
            raise KeyError(f"no shape for label '{label}'")
        return self._by_label[label][int(candidates[rng.integers(len(candidates))])]

    def attributions(self) -> list[dict[str, str]]:
        """Creator, catalog, licence and model name of every CC-BY model in the library."""
        return [{"name": s.name, "creator": s.creator, "catalog": s.catalog, "license": s.license,
                 "source": s.source}
                for v in self._by_label.values() for s in v if "Attribution" in s.license]
