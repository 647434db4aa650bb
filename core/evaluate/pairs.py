"""Evaluation scene pairs: paper §4.1 ("Datasets"), supplement C.3, and a hard set.

Procedurally generated pairs (supplement C.3). From a held-out room pick a seed
object with probability proportional to its size and its nearest objects: the
group (2-4 objects) is the region of interest. The reference is made from the
same room: every other object is removed with p = 0.5 or jittered (U(+-5 cm)
in x and y, U(+-10 deg) yaw); 2-5 objects of the room with the most similar
label histogram are added at collision-free floor positions of an occupancy
grid; every kept object is replaced by another shape of the same label in the
same box; a random global rigid motion about +Z (mirrored with p = 0.5) is
applied; objects are shuffled and renamed so no id gives the answer away.

Pseudo ground truth (supplement C.3): the RoI points are 400 farthest-point
samples of each RoI object; each is assigned to a point of the matching
reference object by Hungarian matching in the objects' canonical box frames
(``inv(matrix_world)``, scaled to metres by the target box). For the
symmetry-lenient PCP the matching is repeated for every symmetry of the box
(180-degree turn, x / y mirror; quarter turns too for square footprints).

Round trips (the bijectivity PCP) are scored strictly, back onto the point
itself, and, beside that, leniently (``round_trip_alternatives``): back onto
the same place of any identical instance of its object in the same room (same
label and canonical box extents: copies of one asset, such as the chairs of a
dining set), under any symmetry of the box. A group taken from a room with
several identical instances of it has that many equally valid inverse maps.

Group-level pairs (like the paper's manually collected pairs): the group is
transplanted into another room at the pose of that room's object of the seed
label, with small relative jitter; about one pair in six gets a reference
without the group ("none"), which must come out unmappable. They carry object
matches only, no point ground truth.

Hard set, each pair tagged with its variation:

* ``deform``: the group's members are moved 0.2-0.4 m and turned 15-30 deg
  each, so no single rigid motion fits;
* ``decoy``: a second copy of the group stands in open floor away from walls
  and furniture; the true group keeps its neighbours (none removed);
* ``partial``: one member is missing in the reference, or an extra object of a
  member's label stands beside the group;
* ``naming``: reference labels written the ways people write them;
* ``near-miss``: the reference keeps one member of the group and drops every
  other object of the group's labels: it shares one object, hence at most one
  label, with the group and has no arrangement of it (must come out
  unmappable).
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np
from scipy.ndimage import binary_erosion, distance_transform_edt
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from ..data.shapes import (
    POINTS_PER_OBJECT,
    ShapeLibrary,
    box_size,
    place_shape,
    to_canonical,
)
from ..geometry.grid import Grid
from ..geometry.polygon import floor_ring, in_convex_hull, stands_on
from ..geometry.rigid import planar_motion, transform_points
from ..scene.labels import normalise_label
from ..scene.sampling import farthest_point_sampling
from ..scene.scene import Scene, SceneObject

PROCEDURAL, GROUP, HARD = "procedural", "group", "hard"
HARD_TAGS = ("deform", "decoy", "partial", "naming", "near-miss")
GROUP_TAGS = ("common", "none")

Reshape = Callable[[SceneObject, np.random.Generator], SceneObject]
"""Another shape of the object's label in the object's box (same pose, new points)."""


@dataclass(frozen=True)
class LibraryReshape:
    """``Reshape`` by the shape library: a random shape of the label among those of the
    nearest box proportions, put into the object's box (the training positives' recipe)."""

    library: ShapeLibrary
    n_points: int = POINTS_PER_OBJECT

    def __call__(self, obj: SceneObject, rng: np.random.Generator) -> SceneObject:
        label = normalise_label(obj.label)
        if obj.matrix_world is None or label is None or not self.library.shapes_for(label):
            return obj
        M = np.asarray(obj.matrix_world, dtype=np.float64)
        size = box_size(M)
        shape = self.library.pick(label, size, rng)
        yaw = float(np.arctan2(M[1, 0], M[0, 0]))
        points, matrix = place_shape(shape, size, M[:2, 3], yaw, M[2, 3] - size[2] / 2,
                                     self.n_points, rng)
        return SceneObject(obj.id, obj.label, points, matrix)


@dataclass(frozen=True)
class ScenePair:
    """One evaluation pair: map ``roi_ids`` of ``target`` into ``reference``."""

    name: str
    family: str                         # PROCEDURAL | GROUP | HARD
    tag: str                            # "paper", a GROUP_TAGS or a HARD_TAGS entry
    target: Scene
    reference: Scene
    roi_ids: tuple[str, ...]
    matches: dict[str, str | None]      # ground-truth group match; {} without a common group
    eval_points: np.ndarray             # (N, 3) 400 FPS points per RoI object
    eval_owner: np.ndarray              # (N,) index into roi_ids
    ground_truth: np.ndarray | None     # (G, N, 3) per box symmetry, identity first; NaN: none
    round_trip_alternatives: np.ndarray | None = None   # (G, N, 3), see round_trip_alternatives

    @property
    def mappable(self) -> bool:
        return any(v is not None for v in self.matches.values())


@dataclass(frozen=True)
class PairRecipe:
    """The numbers of supplement C.3 and of the hard variations."""

    group_sizes: tuple[int, ...] = (2, 3, 4)
    group_radius: float = 2.5            # m: farther neighbours do not join the group
    p_remove: float = 0.5
    jitter_translation: float = 0.05     # m
    jitter_yaw: float = np.radians(10.0)
    added: tuple[int, int] = (2, 5)
    grid_cell: float = 0.1               # m, occupancy grid
    clearance: float = 0.05              # m kept free around an added object
    eval_points: int = 400
    deform_shift: tuple[float, float] = (0.2, 0.4)
    deform_yaw: tuple[float, float] = (np.radians(15.0), np.radians(30.0))
    decoy_context: float = 1.5           # m: neighbours of the true group are never removed
    decoy_clearance: float = 0.5         # m free around the decoy copy
    group_jitter: float = 0.1            # m, relative jitter of a transplanted group
    group_jitter_yaw: float = np.radians(10.0)
    attempts: int = 30


# ----------------------------------------------------------------------------------------
# object geometry
# ----------------------------------------------------------------------------------------

def object_pose(obj: SceneObject) -> np.ndarray:
    """The object's matrix_world, or the axis-aligned box of its points when it has none."""
    if obj.matrix_world is not None:
        return np.asarray(obj.matrix_world, dtype=np.float64)
    low, high = obj.points.min(axis=0), obj.points.max(axis=0)
    M = np.diag(np.append(np.maximum(high - low, 1e-3), 1.0))
    M[:3, 3] = (low + high) / 2
    return M


def box_center(obj: SceneObject) -> np.ndarray:
    return object_pose(obj)[:3, 3]


def canonical_metric(obj: SceneObject, points: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Points in the object's canonical box frame, multiplied by ``scale`` (metres)."""
    return to_canonical(points, object_pose(obj)) * scale


def object_size(obj: SceneObject) -> float:
    """Volume of the object's extent in its own box frame."""
    ext = np.ptp(canonical_metric(obj, obj.points, box_size(object_pose(obj))), axis=0)
    return float(np.prod(np.maximum(ext, 0.01)))


def transformed(obj: SceneObject, T: np.ndarray, new_id: str | None = None) -> SceneObject:
    """The object moved by the 4x4 transform T (points and pose)."""
    M = None if obj.matrix_world is None else T @ obj.matrix_world
    return SceneObject(new_id or obj.id, obj.label, transform_points(obj.points, T), M)


def rests_on_floor(obj: SceneObject, floor_z: float, tolerance: float = 0.05) -> bool:
    return bool(obj.points[:, 2].min() <= floor_z + tolerance)


def supported_by(upper: SceneObject, lower: SceneObject, tolerance: float = 0.05) -> bool:
    """upper stands on lower: bottom at lower's top, centre above lower's footprint."""
    return upper is not lower and stands_on(upper.points, lower.points, tolerance)


def footprint_radius(obj: SceneObject) -> float:
    """Largest horizontal distance from the box centre to the object's points."""
    return float(np.max(np.linalg.norm(obj.points[:, :2] - box_center(obj)[:2], axis=1)))


# ----------------------------------------------------------------------------------------
# occupancy grid of the floor
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FloorGrid:
    """Occupancy of the floor: cells inside the room and cells covered by an object."""

    grid: Grid
    inside: np.ndarray        # (H, W) bool
    occupied: np.ndarray      # (H, W) bool

    @classmethod
    def of(cls, ring: np.ndarray, objects: Sequence[SceneObject], cell: float) -> "FloorGrid":
        """The grid over the floor polygon ``ring`` and one cell around it, with ``objects`` on it."""
        low, high = ring.min(axis=0) - cell, ring.max(axis=0) + cell
        grid = Grid(low, cell, tuple(np.ceil((high - low) / cell).astype(int)[::-1] + 1))
        floor = cls(grid, grid.polygon_mask(ring), np.zeros(grid.shape, bool))
        for o in objects:
            floor = floor.with_object(o)
        return floor

    @property
    def centres(self) -> np.ndarray:
        return self.grid.centres()

    def footprint(self, obj: SceneObject) -> np.ndarray:
        """(H, W) cells whose centre lies under the object (2-D hull of its points)."""
        xy = obj.points[:, :2]
        mask = np.zeros(self.grid.shape, bool)
        window = self.grid.window(xy.min(axis=0), xy.max(axis=0))
        if window is None:
            return mask
        centres = self.centres[window]
        cells = in_convex_hull(xy, centres.reshape(-1, 2)).reshape(centres.shape[:2])
        if not cells.any():   # a thin object: the cells its points fall in
            idx = self.grid.index(xy)
            idx = idx[self.grid.on_grid(idx)]
            mask[idx[:, 0], idx[:, 1]] = True
            return mask
        mask[window] = cells
        return mask

    def with_object(self, obj: SceneObject) -> "FloorGrid":
        return replace(self, occupied=self.occupied | self.footprint(obj))

    def with_disc(self, xy: np.ndarray, radius: float) -> "FloorGrid":
        disc = np.linalg.norm(self.centres - np.asarray(xy)[None, None], axis=-1) <= radius
        return replace(self, occupied=self.occupied | disc)

    def collides(self, obj: SceneObject) -> bool:
        """Whether the object's footprint, one cell eroded (touching is allowed), hits anything."""
        core = binary_erosion(self.footprint(obj))
        return bool(np.any(core & (self.occupied | ~self.inside)))

    def clearance(self) -> np.ndarray:
        """Distance in metres from each free cell to the nearest wall or occupied cell."""
        return distance_transform_edt(self.inside & ~self.occupied) * self.grid.cell

    def free_position(self, radius: float, rng: np.random.Generator) -> np.ndarray | None:
        """A random cell centre with at least ``radius`` of free floor around it, or None."""
        ok = np.argwhere(self.clearance() >= radius)
        if len(ok) == 0:
            return None
        i, j = ok[rng.integers(len(ok))]
        return self.centres[i, j]


# ----------------------------------------------------------------------------------------
# the steps of supplement C.3
# ----------------------------------------------------------------------------------------

def select_group(room: Scene, rng: np.random.Generator, recipe: PairRecipe,
                 eligible: Callable[[SceneObject], bool] = lambda o: True) -> list[str] | None:
    """Seed object with probability proportional to size, plus its nearest objects."""
    objs = [o for o in room.objects if eligible(o)]
    if len(objs) < 2:
        return None
    size = np.array([object_size(o) for o in objs])
    seed = objs[rng.choice(len(objs), p=size / size.sum())]
    k = int(rng.choice(recipe.group_sizes)) - 1
    d = np.array([np.linalg.norm(o.centroid - seed.centroid) for o in objs])
    order = [i for i in np.argsort(d, kind="stable") if objs[i] is not seed
             and d[i] <= recipe.group_radius][:k]
    if not order:
        return None
    return [seed.id] + [objs[i].id for i in order]


def jitter_motion(obj: SceneObject, rng: np.random.Generator, recipe: PairRecipe) -> np.ndarray:
    """Pose perturbation of a context object: U(+-5 cm) in x, y and U(+-10 deg) yaw."""
    shift = np.append(rng.uniform(-recipe.jitter_translation, recipe.jitter_translation, 2), 0.0)
    yaw = rng.uniform(-recipe.jitter_yaw, recipe.jitter_yaw)
    return planar_motion(yaw, shift, pivot=box_center(obj))


def support_of(objects: Sequence[SceneObject]) -> dict[str, str]:
    """id -> id of the object it stands on, for objects standing on another one."""
    out = {}
    for o in objects:
        base = next((b for b in objects if supported_by(o, b)), None)
        if base is not None:
            out[o.id] = base.id
    return out


def perturb_context(objects: Sequence[SceneObject], keep: set[str], protect: set[str],
                    rng: np.random.Generator, recipe: PairRecipe) -> list[SceneObject]:
    """Objects outside ``keep``: removed with p (never those in ``protect``) or jittered.

    What stands on another object shares its fate: it goes when its support is
    removed and moves with it when it is jittered; supports of kept objects stay.
    """
    base_of = support_of(objects)
    protect = protect | {base_of[k] for k in keep if k in base_of}
    motion: dict[str, np.ndarray | None] = {}      # None: removed
    def depth(oid: str) -> int:
        return 0 if oid not in base_of else 1 + depth(base_of[oid])

    for o in sorted(objects, key=lambda o: depth(o.id)):        # supports first
        base = base_of.get(o.id)
        if o.id in keep:
            motion[o.id] = np.eye(4)
        elif base is not None and base in motion:
            motion[o.id] = motion[base]
        elif o.id not in protect and rng.random() < recipe.p_remove:
            motion[o.id] = None
        else:
            motion[o.id] = jitter_motion(o, rng, recipe)
    return [transformed(o, motion[o.id]) for o in objects if motion[o.id] is not None]


def label_histogram(scene: Scene) -> Counter:
    return Counter(normalise_label(o.label) for o in scene.objects)


def most_similar_room(room: Scene, rooms: Sequence[Scene]) -> Scene:
    """The other room whose label histogram has the largest cosine similarity to ``room``'s."""
    h = label_histogram(room)

    def cosine(other: Scene) -> float:
        g = label_histogram(other)
        dot = sum(h[k] * g[k] for k in h)
        return dot / np.sqrt(sum(v * v for v in h.values()) * sum(v * v for v in g.values()))

    others = [r for r in rooms if r is not room]
    return max(others, key=cosine)


def add_objects(objects: list[SceneObject], ring: np.ndarray, donors: Sequence[SceneObject],
                count: int, rng: np.random.Generator, recipe: PairRecipe, floor_z: float,
                grid: FloorGrid | None = None) -> list[SceneObject]:
    """Up to ``count`` donor objects at random collision-free floor positions, random yaw."""
    grid = grid or FloorGrid.of(ring, objects, recipe.grid_cell)
    added: list[SceneObject] = []
    for donor_index in rng.permutation(len(donors)):
        if len(added) >= count:
            break
        donor = donors[donor_index]
        xy = grid.free_position(footprint_radius(donor) + recipe.clearance, rng)
        if xy is None:
            continue
        c = box_center(donor)
        shift = np.array([xy[0] - c[0], xy[1] - c[1], floor_z - donor.points[:, 2].min()])
        moved = transformed(donor, planar_motion(rng.uniform(0, 2 * np.pi), shift, pivot=c),
                            new_id=f"added.{len(added)}.{donor.id}")
        added.append(moved)
        grid = grid.with_object(moved)
    return added


def random_rigid_motion(rng: np.random.Generator, extent: float = 5.0) -> np.ndarray:
    """A global motion about +Z: yaw U(0, 2 pi), translation U(+-extent), mirror with p = 0.5."""
    return planar_motion(rng.uniform(0, 2 * np.pi),
                         np.append(rng.uniform(-extent, extent, 2), 0.0),
                         mirror=bool(rng.random() < 0.5))


def finish_reference(objects: Sequence[SceneObject], corners: np.ndarray | None,
                     G: np.ndarray, rng: np.random.Generator,
                     name: str) -> tuple[Scene, dict[str, str]]:
    """Apply G, shuffle the objects and give them neutral ids; returns old id -> new id."""
    order = rng.permutation(len(objects))
    renamed = {objects[i].id: f"obj_{k:03d}" for k, i in enumerate(order)}
    moved = tuple(transformed(objects[i], G, new_id=renamed[objects[i].id]) for i in order)
    moved_corners = None if corners is None else transform_points(corners, G)
    return Scene(moved, moved_corners, name), renamed


# ----------------------------------------------------------------------------------------
# pseudo ground truth
# ----------------------------------------------------------------------------------------

def box_symmetries(extent: np.ndarray, square_tolerance: float = 0.05) -> list[np.ndarray]:
    """2x2 maps of the canonical footprint onto itself, identity first."""
    out = [np.eye(2), -np.eye(2), np.diag([-1.0, 1.0]), np.diag([1.0, -1.0])]
    if abs(extent[0] - extent[1]) <= square_tolerance * max(extent[0], extent[1]):
        rot = np.array([[0.0, -1.0], [1.0, 0.0]])
        out += [rot, -rot, np.array([[0.0, 1.0], [1.0, 0.0]]), np.array([[0.0, -1.0], [-1.0, 0.0]])]
    return out


MAX_SYMMETRIES = 8


def symmetric_images(u: np.ndarray) -> list[np.ndarray]:
    """Canonical-frame points ``u`` (n, 3) under every symmetry of their box's footprint
    (``box_symmetries`` of their extent), identity first."""
    out = []
    for g in box_symmetries(np.ptp(u, axis=0)):
        ug = u.copy()
        ug[:, :2] = u[:, :2] @ g.T
        out.append(ug)
    return out


def assign(source: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Index into ``targets`` for every source point: Hungarian, nearest for any left over."""
    cost = cdist(source, targets)
    rows, cols = linear_sum_assignment(cost)
    out = np.argmin(cost, axis=1)
    out[rows] = cols
    return out


def pseudo_ground_truth(target_obj: SceneObject, eval_points: np.ndarray,
                        reference_obj: SceneObject) -> np.ndarray:
    """(MAX_SYMMETRIES, n, 3): matched reference points per box symmetry (padded: identity)."""
    scale = box_size(object_pose(target_obj))
    u = canonical_metric(target_obj, eval_points, scale)
    ref_pts = reference_obj.points[farthest_point_sampling(reference_obj.points, len(eval_points))]
    v = canonical_metric(reference_obj, ref_pts, scale)
    out = [ref_pts[assign(ug, v)] for ug in symmetric_images(u)]
    out += [out[0]] * (MAX_SYMMETRIES - len(out))
    return np.stack(out)


def evaluation_points(target: Scene, roi_ids: Sequence[str], count: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """``count`` FPS points per RoI object (all when fewer) and the owner index of each."""
    pts, owner = [], []
    for k, oid in enumerate(roi_ids):
        p = target.get(oid).points
        pts.append(p[farthest_point_sampling(p, count)])
        owner.append(np.full(len(pts[-1]), k))
    return np.concatenate(pts), np.concatenate(owner)


def ground_truth_for(target: Scene, roi_ids: Sequence[str], reference: Scene,
                     matches: dict[str, str | None], eval_points: np.ndarray,
                     eval_owner: np.ndarray) -> np.ndarray:
    """Pseudo ground truth of every evaluation point; NaN for objects without a match."""
    gt = np.full((MAX_SYMMETRIES, len(eval_points), 3), np.nan)
    for k, oid in enumerate(roi_ids):
        if matches.get(oid) is None:
            continue
        sel = eval_owner == k
        gt[:, sel] = pseudo_ground_truth(target.get(oid), eval_points[sel],
                                         reference.get(matches[oid]))
    return gt


IDENTICAL_TOLERANCE = 0.03   # m, or that fraction of the extent: boxes of one asset


def canonical_extent(obj: SceneObject) -> np.ndarray:
    """The object's extent in its canonical box frame (metres): the two horizontal sizes
    in ascending order, then the height."""
    extent = np.ptp(canonical_metric(obj, obj.points, box_size(object_pose(obj))), axis=0)
    return np.append(np.sort(extent[:2]), extent[2])


def identical_instances(scene: Scene, oid: str) -> list[SceneObject]:
    """The object ``oid`` and every other object of ``scene`` with its label and canonical
    box extents (within ``IDENTICAL_TOLERANCE``): instances of one asset, ``oid`` first."""
    source = scene.get(oid)
    label, extent = normalise_label(source.label), canonical_extent(source)
    out = [source]
    for o in scene.objects:
        if o.id == oid or normalise_label(o.label) != label:
            continue
        other = canonical_extent(o)
        if np.all(np.abs(other - extent) <= np.maximum(IDENTICAL_TOLERANCE,
                                                         IDENTICAL_TOLERANCE * np.maximum(other, extent))):
            out.append(o)
    return out


def instance_places(source: SceneObject, points: np.ndarray, instance: SceneObject,
                    symmetries: bool = True) -> np.ndarray:
    """(S, n, 3): per symmetry of ``source``'s box (identity first; only the identity
    without ``symmetries``), the point of ``instance`` nearest to the canonical place of
    each of ``points`` (on ``source``), in metres of ``source``'s box."""
    scale = box_size(object_pose(source))
    u = canonical_metric(source, points, scale)
    tree = cKDTree(canonical_metric(instance, instance.points, scale))
    return np.stack([instance.points[tree.query(ug)[1]]
                     for ug in (symmetric_images(u) if symmetries else [u])])


def round_trip_alternatives(target: Scene, roi_ids: Sequence[str], eval_points: np.ndarray,
                            eval_owner: np.ndarray) -> np.ndarray:
    """(G, N, 3): where the round trip of each evaluation point counts as consistent for
    the lenient bijectivity PCP: the point itself first, then its place on every identical
    instance of its object (itself included) under every box symmetry; rows padded with
    the point itself."""
    per_object = []
    for k, oid in enumerate(roi_ids):
        sel = eval_owner == k
        places = [instance_places(target.get(oid), eval_points[sel], o)
                  for o in identical_instances(target, oid)]
        per_object.append((sel, np.concatenate([eval_points[sel][None], *places])))
    out = np.repeat(eval_points[None], max((len(a) for _, a in per_object), default=1), axis=0)
    for sel, alternatives in per_object:
        out[:len(alternatives), sel] = alternatives
    return out


def canonical_placement(target: Scene, roi_ids: Sequence[str], reference: Scene,
                        matches: dict[str, str | None], eval_points: np.ndarray,
                        eval_owner: np.ndarray) -> np.ndarray:
    """Each evaluation point sent to the same place of its counterpart's canonical box frame.

    The image is the counterpart's point nearest to it in that frame (metres of
    the target box, as for the pseudo ground truth); NaN for objects without a
    counterpart. It knows the ground-truth matches and box frames, so it is not
    a method but a yardstick: what a perfect object-level placement scores
    against a ground truth that pairs two different shapes one-to-one (a
    smooth map may land nearer some Hungarian partners, so it is no bound).
    """
    out = np.full((len(eval_points), 3), np.nan)
    for k, oid in enumerate(roi_ids):
        if matches.get(oid) is None:
            continue
        sel = eval_owner == k
        out[sel] = instance_places(target.get(oid), eval_points[sel], reference.get(matches[oid]),
                                   symmetries=False)[0]
    return out


# ----------------------------------------------------------------------------------------
# human naming
# ----------------------------------------------------------------------------------------

HUMAN_NAMES: dict[str, tuple[str, ...]] = {
    "bed": ("Double Bed", "Bed.001", "KingBed"),
    "nightstand": ("NightStand", "bedside table", "Night_Table.002"),
    "wardrobe": ("Closet", "Wardrobe.003", "armoire"),
    "cabinet": ("Cupboard", "KitchenCabinet", "cabinet_02"),
    "dresser": ("Chest of Drawers", "Dresser.001"),
    "shelf": ("Bookshelf", "BookCase.002", "shelving unit"),
    "desk": ("Office Desk", "WritingDesk", "desk.004"),
    "table": ("Dining Table", "CoffeeTable", "side_table.001"),
    "counter": ("Kitchen Island", "Countertop"),
    "chair": ("Dining Chair.003", "OfficeChair", "chairs"),
    "armchair": ("ArmChair", "Lounge Chair", "recliner.001"),
    "sofa": ("couch", "Sofa.002", "Loveseat"),
    "stool": ("Bar Stool", "stool.002"),
    "ottoman": ("Footstool", "pouf"),
    "bench": ("Bench.001", "StorageBench"),
    "lamp": ("Floor Lamp", "DeskLamp", "light.003"),
    "tv": ("TV", "Television", "SmartTV"),
    "monitor": ("Computer Monitor", "screen.001"),
    "tv stand": ("TVStand", "media console", "TV_Cabinet"),
    "toilet": ("WC", "Toilet.001"),
    "bathtub": ("Bath Tub", "tub"),
    "sink": ("Washbasin", "SinkBasin"),
    "refrigerator": ("Fridge", "Refrigerator.001"),
    "stove": ("Oven", "StoveBurner", "cooker"),
    "washer": ("Washing Machine",),
    "dishwasher": ("Dish Washer",),
    "plant": ("Potted Plant", "HousePlant.002"),
    "trash can": ("TrashCan", "garbage bin", "wastebasket"),
}


def human_name(label: str, rng: np.random.Generator) -> str:
    """A way a person might write ``label``: a listed variant, else CamelCase with a suffix."""
    vocab = normalise_label(label) or label
    variants = HUMAN_NAMES.get(vocab)
    if variants:
        return str(variants[rng.integers(len(variants))])
    return "".join(w.capitalize() for w in vocab.split()) + f".{rng.integers(1, 20):03d}"


# ----------------------------------------------------------------------------------------
# building pairs
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class PairContext:
    """What every pair builder needs: the held-out rooms, shapes, numbers, a name."""

    rooms: Sequence[Scene]
    reshape: Reshape
    recipe: PairRecipe


def _dependents(objects: Sequence[SceneObject], base: SceneObject) -> list[SceneObject]:
    return [o for o in objects if supported_by(o, base)]


def _deform(objects: list[SceneObject], group: list[str], ring: np.ndarray,
            rng: np.random.Generator, recipe: PairRecipe) -> list[SceneObject] | None:
    """Move and turn every group member (with what stands on it); None if nothing fits."""
    by_id = {o.id: o for o in objects}
    for gid in group:
        member = by_id[gid]
        riders = [d.id for d in _dependents(list(by_id.values()), member) if d.id not in group]
        others = [o for o in by_id.values() if o.id != gid and o.id not in riders]
        grid = FloorGrid.of(ring, others, recipe.grid_cell)
        for _ in range(recipe.attempts):
            angle = rng.uniform(0, 2 * np.pi)
            shift = rng.uniform(*recipe.deform_shift) * np.array([np.cos(angle), np.sin(angle), 0])
            yaw = rng.choice([-1.0, 1.0]) * rng.uniform(*recipe.deform_yaw)
            T = planar_motion(yaw, shift, pivot=box_center(member))
            moved = transformed(member, T)
            if not grid.collides(moved):
                by_id[gid] = moved
                for r in riders:
                    by_id[r] = transformed(by_id[r], T)
                break
        else:
            return None
    return [by_id[o.id] for o in objects]


def _decoy(objects: list[SceneObject], group: list[str], protect: set[str], ring: np.ndarray,
           rng: np.random.Generator, recipe: PairRecipe) -> tuple[list[SceneObject], FloorGrid] | None:
    """Add a copy of the group on open floor, clearing other context around it."""
    members = [o for o in objects if o.id in group]
    centre = np.mean([box_center(o) for o in members], axis=0)
    radius = max(float(np.max(np.linalg.norm(o.points[:, :2] - centre[:2], axis=1)))
                 for o in members)
    fixed = [o for o in objects if o.id in group or o.id in protect]
    grid = FloorGrid.of(ring, fixed, recipe.grid_cell)
    xy = grid.free_position(radius + recipe.decoy_clearance, rng)
    if xy is None:
        return None
    shift = np.array([xy[0] - centre[0], xy[1] - centre[1], 0.0])
    T = planar_motion(rng.uniform(0, 2 * np.pi), shift, pivot=centre)
    copies = [transformed(o, T, new_id=f"decoy.{o.id}") for o in members]
    keep_out = radius + recipe.decoy_clearance
    kept = [o for o in objects if o.id in group or o.id in protect
            or np.min(np.linalg.norm(o.points[:, :2] - xy, axis=1)) > keep_out]
    out = kept + copies
    grid = FloorGrid.of(ring, out, recipe.grid_cell).with_disc(xy, keep_out)
    return out, grid


def _extra_beside(objects: list[SceneObject], group: list[str], ring: np.ndarray, floor_z: float,
                  ctx: PairContext, rng: np.random.Generator) -> list[SceneObject] | None:
    """A new object of a member's label standing within 1 m of the group."""
    recipe = ctx.recipe
    members = [o for o in objects if o.id in group]
    standing = [o for o in members if rests_on_floor(o, floor_z)] or members
    model = standing[rng.integers(len(standing))]
    grid = FloorGrid.of(ring, objects, recipe.grid_cell)
    clearance = grid.clearance()
    need = footprint_radius(model) + recipe.clearance
    near = np.zeros(clearance.shape, bool)
    for m in members:
        near |= np.min(cdist(grid.centres.reshape(-1, 2), m.points[:, :2]), axis=1
                       ).reshape(clearance.shape) <= 1.0 + need
    ok = np.argwhere((clearance >= need) & near)
    if len(ok) == 0:
        return None
    i, j = ok[rng.integers(len(ok))]
    c = box_center(model)
    shift = np.array([grid.centres[i, j, 0] - c[0], grid.centres[i, j, 1] - c[1],
                      floor_z - model.points[:, 2].min()])
    extra = transformed(model, planar_motion(rng.uniform(0, 2 * np.pi), shift, pivot=c),
                        new_id=f"extra.{model.id}")
    return objects + [ctx.reshape(extra, rng)]


def build_variant_pair(room: Scene, tag: str, ctx: PairContext, rng: np.random.Generator,
                       name: str) -> ScenePair | None:
    """The supplement C.3 recipe (``tag == "paper"``) or one of the hard variations."""
    recipe = ctx.recipe
    floor_z = room.floor_height()
    ring = floor_ring(room.room_corners())
    on_floor = (lambda o: rests_on_floor(o, floor_z)) if tag == "deform" else (lambda o: True)
    group = select_group(room, rng, recipe, on_floor)
    if group is None:
        return None
    objects = list(room.objects)
    group_labels = {normalise_label(room.get(g).label) for g in group}
    if tag == "near-miss":
        survivor = group[rng.integers(len(group))]
        objects = [o for o in objects
                   if o.id == survivor or normalise_label(o.label) not in group_labels]
    missing = None
    if tag == "partial" and len(group) >= 3 and rng.random() < 0.5:
        missing = group[1 + rng.integers(len(group) - 1)]
        objects = [o for o in objects if o.id != missing]
    protect: set[str] = set()
    if tag == "decoy":
        centres = np.array([room.get(g).centroid for g in group])
        protect = {o.id for o in objects if o.id not in group and
                   np.min(np.linalg.norm(centres - o.centroid, axis=1)) <= recipe.decoy_context}
    objects = perturb_context(objects, set(group), protect, rng, recipe)
    objects = [ctx.reshape(o, rng) for o in objects]
    grid = None
    if tag == "deform":
        objects = _deform(objects, group, ring, rng, recipe)
    elif tag == "decoy":
        placed = _decoy(objects, group, protect, ring, rng, recipe)
        objects, grid = placed if placed is not None else (None, None)
    elif tag == "partial" and missing is None:
        objects = _extra_beside(objects, group, ring, floor_z, ctx, rng)
    if objects is None:
        return None
    donor_room = most_similar_room(room, ctx.rooms)
    donors = [o for o in donor_room.objects if rests_on_floor(o, donor_room.floor_height())
              and (tag != "near-miss" or normalise_label(o.label) not in group_labels)]
    n_add = int(rng.integers(recipe.added[0], recipe.added[1] + 1))
    objects = objects + add_objects(objects, ring, donors, n_add, rng, recipe, floor_z, grid)
    if tag == "naming":
        objects = [replace(o, label=human_name(o.label, rng)) for o in objects]
    reference, renamed = finish_reference(objects, room.corners, random_rigid_motion(rng), rng,
                                          f"{room.name}:{tag}")
    matches = {} if tag == "near-miss" else {g: (renamed[g] if g != missing else None)
                                             for g in group}
    family = PROCEDURAL if tag == "paper" else HARD
    return _with_ground_truth(name, family, tag, room, reference, tuple(group), matches,
                              recipe, point_truth=True)


def build_group_pair(room: Scene, tag: str, ctx: PairContext, rng: np.random.Generator,
                     name: str) -> ScenePair | None:
    """A group-level pair: the group transplanted into another room ("common") or absent."""
    recipe = ctx.recipe
    group = select_group(room, rng, recipe)
    if group is None:
        return None
    host = most_similar_room(room, ctx.rooms)
    members = [room.get(g) for g in group]
    labels = {normalise_label(m.label) for m in members}
    host_floor = host.floor_height()
    ring = floor_ring(host.room_corners())
    if tag == "none":
        spared = sorted(labels, key=str)[rng.integers(len(labels))] if rng.random() < 0.5 else None
        objects = [o for o in host.objects
                   if normalise_label(o.label) not in labels or normalise_label(o.label) == spared]
        placed: list[SceneObject] = []
    else:
        seed = members[0]
        seed_label = normalise_label(seed.label)
        anchors = [o for o in host.objects if normalise_label(o.label) == seed_label]
        pose_src = object_pose(seed)
        if anchors:
            pose_dst = object_pose(anchors[rng.integers(len(anchors))])
            yaw = (np.arctan2(pose_dst[1, 0], pose_dst[0, 0])
                   - np.arctan2(pose_src[1, 0], pose_src[0, 0]))
            target_xy = pose_dst[:2, 3]
        else:
            grid = FloorGrid.of(ring, host.objects, recipe.grid_cell)
            target_xy = grid.free_position(footprint_radius(seed), rng)
            if target_xy is None:
                return None
            yaw = rng.uniform(0, 2 * np.pi)
        c = box_center(seed)
        T = planar_motion(yaw, np.array([target_xy[0] - c[0], target_xy[1] - c[1],
                                         host_floor - room.floor_height()]), pivot=c)
        placed = []
        for m in members:
            jitter = np.append(rng.uniform(-recipe.group_jitter, recipe.group_jitter, 2), 0.0)
            J = planar_motion(rng.uniform(-recipe.group_jitter_yaw, recipe.group_jitter_yaw),
                              jitter, pivot=box_center(m))
            placed.append(ctx.reshape(transformed(m, T @ J, new_id=f"group.{m.id}"), rng))
        grid = FloorGrid.of(ring, placed, recipe.grid_cell)
        placed_xy = np.concatenate([p.points[:, :2] for p in placed])

        def clashes(o: SceneObject) -> bool:
            """Overlaps the transplanted group, or a same-label object right beside it."""
            if np.any(grid.footprint(o) & grid.occupied):
                return True
            return (normalise_label(o.label) in labels
                    and float(np.min(cdist(o.points[:, :2], placed_xy))) < recipe.decoy_context)

        removed = [o for o in host.objects if clashes(o)]
        objects = [o for o in host.objects if o not in removed
                   and not any(supported_by(o, r) for r in removed)]
    reference, renamed = finish_reference(objects + placed, host.corners,
                                          random_rigid_motion(rng), rng, f"{host.name}:{tag}")
    matches = {} if tag == "none" else {g: renamed[f"group.{g}"] for g in group}
    return _with_ground_truth(name, GROUP, tag, room, reference, tuple(group), matches, recipe,
                              point_truth=False)


def _with_ground_truth(name: str, family: str, tag: str, target: Scene, reference: Scene,
                       roi: tuple[str, ...], matches: dict[str, str | None], recipe: PairRecipe,
                       point_truth: bool) -> ScenePair:
    pts, owner = evaluation_points(target, roi, recipe.eval_points)
    gt = trips = None
    if any(v is not None for v in matches.values()):
        trips = round_trip_alternatives(target, roi, pts, owner)
        if point_truth:
            gt = ground_truth_for(target, roi, reference, matches, pts, owner)
    return ScenePair(name, family, tag, target, reference, roi, matches, pts, owner, gt, trips)


BUILDERS: dict[str, Callable[..., ScenePair | None]] = {
    "paper": build_variant_pair, **{t: build_variant_pair for t in HARD_TAGS},
    **{t: build_group_pair for t in GROUP_TAGS},
}


def build_pairs(rooms: Sequence[Scene], reshape: Reshape, counts: dict[str, int], seed: int,
                recipe: PairRecipe = PairRecipe()) -> list[ScenePair]:
    """``counts[tag]`` pairs of each tag, each from its own seeded random stream.

    Tags: "paper" (supplement C.3), the GROUP_TAGS and the HARD_TAGS. A draw
    that cannot be built (no room for a decoy, no collision-free deformation)
    is redrawn, up to ``recipe.attempts`` times per pair.
    """
    if len(rooms) < 2:
        raise ValueError("pair generation needs at least two rooms")
    ctx = PairContext(rooms, reshape, recipe)
    pairs: list[ScenePair] = []
    for tag_index, (tag, count) in enumerate(counts.items()):
        builder = BUILDERS[tag]
        for k in range(count):
            rng = np.random.default_rng([seed, tag_index, k])
            for attempt in range(recipe.attempts):
                room = rooms[int(rng.integers(len(rooms)))]
                pair = builder(room, tag, ctx, rng, f"{tag}-{k:03d}")
                if pair is not None:
                    pairs.append(pair)
                    break
    return pairs
