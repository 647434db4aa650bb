"""core.geometry: rotations and rigid motions, floor polygons, the floor grid."""
from __future__ import annotations

import numpy as np
import pytest

from core.geometry.grid import Grid
from core.geometry.polygon import (
    convex_ring,
    floor_height,
    floor_ring,
    hull_candidates,
    in_convex_hull,
    is_simple,
    points_in_polygon,
    rectangle_corners,
    stands_on,
)
from core.geometry.rigid import (
    MIRROR_X,
    fit_similarity,
    homogeneous,
    nearest_rotation,
    planar_motion,
    planar_rotation,
    reflection,
    rotation_z,
    transform_points,
    umeyama,
    yaw_of,
)

L_ROOM = np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], float)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


# ----------------------------------------------------------------------------------------
# rigid
# ----------------------------------------------------------------------------------------

def test_rotation_z_turns_counter_clockwise_and_batches():
    yaws = np.array([[0.0, np.pi / 2], [np.pi, -0.3]])
    r = rotation_z(yaws)
    assert r.shape == (2, 2, 3, 3)
    np.testing.assert_allclose(r[0, 1] @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(r), 1.0)
    np.testing.assert_allclose(r[..., 2, :], np.broadcast_to([0.0, 0.0, 1.0], (2, 2, 3)))
    assert np.array_equal(planar_rotation(yaws), r[..., :2, :2])
    assert np.array_equal(rotation_z(0.7), rotation_z(np.array([0.7]))[0])


def test_yaw_of_inverts_rotation_z_and_fits_a_planar_procrustes():
    yaws = np.array([-3.0, -1.0, 0.0, 0.5, 3.1])
    np.testing.assert_allclose(yaw_of(rotation_z(yaws)), yaws, atol=1e-12)
    rng = np.random.default_rng(0)
    src = rng.normal(size=(20, 2))
    dst = src @ planar_rotation(1.2).T + rng.normal(scale=1e-3, size=(20, 2))
    assert yaw_of(dst.T @ src) == pytest.approx(1.2, abs=1e-3)


def test_homogeneous_and_transform_points():
    m = homogeneous(rotation_z(0.4) * 2.0, np.array([1.0, -2.0, 3.0]))
    pts = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(transform_points(pts, m),
                               pts @ (2.0 * rotation_z(0.4)).T + [1.0, -2.0, 3.0])
    np.testing.assert_allclose(m[3], [0.0, 0.0, 0.0, 1.0])


def test_planar_motion_keeps_its_pivot_and_mirrors():
    pivot = np.array([2.0, 1.0, 0.5])
    T = planar_motion(0.8, np.zeros(3), pivot=pivot)
    np.testing.assert_allclose(transform_points(pivot[None], T)[0], pivot)
    shift = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(transform_points(pivot[None], planar_motion(0.8, shift, pivot=pivot))[0],
                               pivot + shift)
    M = planar_motion(0.8, shift, mirror=True)
    assert np.linalg.det(M[:3, :3]) == pytest.approx(-1.0)
    np.testing.assert_allclose(M[:2, :2], planar_rotation(0.8) @ MIRROR_X)
    assert M[2, 2] == 1.0 and np.array_equal(M[:3, 3], shift)


def test_reflection_is_an_involution_fixing_its_plane():
    normals = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    f = reflection(normals)
    np.testing.assert_allclose(f @ f, np.broadcast_to(np.eye(3), (2, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(f), -1.0)
    np.testing.assert_allclose(f[1] @ [1.0, -1.0, 0.5], [1.0, -1.0, 0.5])
    np.testing.assert_allclose(f[1] @ [1.0, 1.0, 0.0], [-1.0, -1.0, 0.0])


def test_nearest_rotation_is_proper_even_for_a_mirror():
    rng = np.random.default_rng(1)
    r = random_rotation(rng)
    np.testing.assert_allclose(nearest_rotation(3.0 * r + 1e-9), r, atol=1e-8)
    mirrored = nearest_rotation(r @ np.diag([-1.0, 1.0, 1.0]))
    assert np.linalg.det(mirrored) == pytest.approx(1.0)
    np.testing.assert_allclose(mirrored @ mirrored.T, np.eye(3), atol=1e-12)


def test_umeyama_recovers_batched_rigid_motions():
    rng = np.random.default_rng(2)
    rots = np.stack([random_rotation(rng) for _ in range(4)])
    shifts = rng.normal(size=(4, 3))
    src = rng.normal(size=(4, 10, 3))
    dst = np.einsum("bij,bnj->bni", rots, src) + shifts[:, None]
    r, t = umeyama(src, dst)
    np.testing.assert_allclose(r, rots, atol=1e-10)
    np.testing.assert_allclose(t, shifts, atol=1e-10)


def test_fit_similarity_keeps_the_handedness_and_clips_the_scale():
    rng = np.random.default_rng(3)
    src = np.c_[rng.normal(size=(12, 2)), np.zeros(12)]
    Q = planar_rotation(0.4) @ MIRROR_X
    dst = src.copy()
    dst[:, :2] = 1.5 * src[:, :2] @ Q.T + [2.0, -1.0]
    sim = fit_similarity(src, dst, mirror=True)
    np.testing.assert_allclose(sim(src), dst, atol=1e-9)
    assert sim.s == pytest.approx(1.5) and np.linalg.det(sim.Q) == pytest.approx(-1.0)
    assert fit_similarity(src, dst, mirror=True, scale_range=(0.5, 1.2)).s == pytest.approx(1.2)
    assert fit_similarity(src[:1], dst[:1], mirror=False).s == 1.0          # one pair: translation only


# ----------------------------------------------------------------------------------------
# polygon
# ----------------------------------------------------------------------------------------

def test_floor_height_is_the_lowest_point():
    assert floor_height(np.array([[0.0, 0.0, 0.3], [1.0, 1.0, -0.2]])) == -0.2
    assert floor_height(np.zeros((0, 3))) == 0.0


def test_points_in_polygon_handles_a_concave_room():
    pts = np.array([[1, 1], [3, 1], [1, 3], [3, 3], [5, 1]], float)
    assert points_in_polygon(pts, L_ROOM).tolist() == [True, True, True, False, False]
    assert points_in_polygon(pts, L_ROOM[::-1]).tolist() == [True, True, True, False, False]


def test_in_convex_hull_with_a_tolerance_and_without_area():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    queries = np.array([[0.5, 0.5], [1.05, 0.5], [2.0, 2.0]])
    assert in_convex_hull(square, queries).tolist() == [True, False, False]
    assert in_convex_hull(square, queries, tolerance=0.1).tolist() == [True, True, False]
    line = np.array([[0, 0], [1, 1], [2, 2]], float)
    assert not in_convex_hull(line, np.array([[1.0, 1.0]])).any()


def test_is_simple_tells_a_bow_tie():
    assert is_simple(L_ROOM)
    assert not is_simple(np.array([[0, 0], [1, 1], [1, 0], [0, 1]], float))


def test_floor_ring_is_the_floor_corners_or_their_hull():
    ceiling = np.c_[L_ROOM, np.full(6, 2.5)]
    corners = np.vstack([np.c_[L_ROOM, np.zeros(6)], ceiling])
    assert np.array_equal(floor_ring(corners), L_ROOM)                      # the L in file order
    bow_tie = np.array([[0, 0, 0], [2, 2, 0], [2, 0, 0], [0, 2, 0]], float)
    ring = floor_ring(bow_tie)                                              # not simple: the hull
    assert len(ring) == 4 and is_simple(ring)
    assert floor_ring(np.array([[0, 0, 0], [1, 1, 0], [2, 2, 1]], float)) is None     # all on one line


def test_rectangle_corners_and_convex_ring():
    corners = rectangle_corners(np.array([1.0, 2.0, 9.0]), np.array([2.0, 1.0, 5.0]), np.pi / 2)
    np.testing.assert_allclose(corners, [[1.5, 1.0], [1.5, 3.0], [0.5, 3.0], [0.5, 1.0]], atol=1e-12)
    ring = convex_ring(np.vstack([corners, corners.mean(axis=0)]))
    assert len(ring) == 4 and is_simple(ring)
    assert convex_ring(np.array([[0.0, 0.0], [1.0, 1.0]])) is None


@pytest.mark.parametrize("seed", range(12))
def test_hull_candidates_keep_every_hull_vertex_and_drop_the_interior(seed):
    rng = np.random.default_rng(seed)
    xy = rng.normal(size=(int(rng.integers(16, 3000)), 2)) * rng.uniform(0.01, 100) + rng.uniform(-1e3, 1e3, 2)
    if seed % 3 == 0:
        xy = np.round(xy, 1)                                   # duplicates and collinear runs
    kept = hull_candidates(xy)
    assert {tuple(p) for p in convex_ring(kept).tolist()} == {tuple(p) for p in convex_ring(xy).tolist()}
    assert {tuple(p) for p in kept.tolist()} <= {tuple(p) for p in xy.tolist()}
    assert len(kept) < len(xy) / 2


def test_hull_candidates_keep_degenerate_sets_whole():
    line = np.stack([np.linspace(0, 5, 40), np.linspace(1, 2, 40)], axis=1)
    assert np.array_equal(hull_candidates(line), line)
    few = np.random.default_rng(0).normal(size=(10, 2))
    assert np.array_equal(hull_candidates(few), few)


def test_stands_on_needs_contact_and_the_centre_above_the_footprint():
    table = np.array([[0, 0, 0.0], [1, 0, 0.0], [1, 1, 0.0], [0, 1, 0.0],
                      [0, 0, 0.7], [1, 0, 0.7], [1, 1, 0.7], [0, 1, 0.7]])
    cup = np.array([[0.4, 0.4, 0.71], [0.6, 0.6, 0.8]])
    assert stands_on(cup, table, 0.05)
    assert not stands_on(cup + [0.0, 0.0, 0.2], table, 0.05)              # floating
    assert not stands_on(cup + [2.0, 0.0, 0.0], table, 0.05)              # beside it


# ----------------------------------------------------------------------------------------
# grid
# ----------------------------------------------------------------------------------------

def test_grid_centres_cells_and_bounds():
    grid = Grid(np.array([0.05, 1.05]), 0.1, (3, 4))
    centres = grid.centres()
    assert centres.shape == (3, 4, 2)
    np.testing.assert_allclose(centres[2, 3], [0.35, 1.25])
    np.testing.assert_allclose(grid.centre(np.array([[2, 3]])), [[0.35, 1.25]])
    assert grid.index(np.array([[0.34, 1.27], [-0.3, 1.02]])).tolist() == [[2, 3], [0, -3]]
    assert grid.on_grid(np.array([[2, 3], [0, -3], [3, 0]])).tolist() == [True, False, False]
    assert grid.cell_of(np.array([[9.0, -9.0]])).tolist() == [[0, 3]]
    np.testing.assert_allclose(grid.bounds(), (0.0, 0.4, 1.0, 1.3))


def test_grid_window_holds_every_cell_centred_in_the_box():
    grid = Grid(np.array([0.025, 0.025]), 0.05, (40, 60))
    centres = grid.centres()
    rng = np.random.default_rng(4)
    for _ in range(200):
        lo = rng.uniform(-0.5, 3.0, 2)
        hi = lo + rng.uniform(0.0, 1.0, 2)
        inside = np.all((centres >= lo) & (centres <= hi), axis=-1)
        window = grid.window(lo, hi)
        if window is None:
            assert not inside.any()
            continue
        covered = np.zeros(grid.shape, bool)
        covered[window] = True
        assert not (inside & ~covered).any()
    assert grid.window(np.array([10.0, 10.0]), np.array([11.0, 11.0])) is None


def test_grid_polygon_mask_of_an_l_room():
    grid = Grid(np.array([0.25, 0.25]), 0.5, (8, 8))
    mask = grid.polygon_mask(L_ROOM)
    assert mask.sum() == 48                                  # 12 m2 of 0.25 m2 cells
    assert mask[0, 7] and not mask[7, 7] and mask[7, 0]      # rows along y, columns along x
