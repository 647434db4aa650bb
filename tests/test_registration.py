"""Per-object registration (mapping/registration.py) and re-seating on matched centroids."""
from __future__ import annotations

import numpy as np
import pytest

from core.geometry.rigid import planar_rotation
from core.mapping.coarse_to_fine import Candidates, align_to_matches
from core.mapping.registration import (Counterpart, RegistrationSettings, footprint,
                                       register_object, register_objects)


def box_points(size: tuple[float, float, float], yaw: float, centre: tuple[float, float, float],
               rng: np.random.Generator, n: int = 60) -> np.ndarray:
    """Points on the surface of a box, turned by ``yaw`` about its centre."""
    unit = rng.uniform(-0.5, 0.5, (n, 3))
    face = rng.integers(0, 3, n)
    unit[np.arange(n), face] = np.where(rng.random(n) < 0.5, -0.5, 0.5)
    pts = unit * np.asarray(size)
    pts[:, :2] = pts[:, :2] @ planar_rotation(yaw).T
    return pts + np.asarray(centre)


@pytest.mark.parametrize("yaw", [0.0, 0.3, 1.2, -0.7])
def test_footprint_finds_the_box_orientation_and_elongation(yaw):
    pts = box_points((2.0, 1.0, 0.5), yaw, (1.0, -2.0, 0.25), np.random.default_rng(0), 400)
    fp = footprint(pts)
    assert np.isclose(fp.angle, np.mod(yaw, np.pi / 2), atol=0.05)
    assert fp.elongation > 1.15


def test_a_turned_and_shrunk_copy_is_registered_onto_its_counterpart_box():
    rng = np.random.default_rng(1)
    dst = box_points((1.6, 0.8, 0.75), 0.4, (3.0, 1.0, 0.375), rng, 200)
    # the map left the object 0.25 rad off, 10 % small and 5 cm away
    src = box_points((1.44, 0.72, 0.675), 0.15, (3.05, 1.0, 0.3375), rng, 200)
    out = register_object(src, Counterpart(dst), RegistrationSettings())
    assert np.isclose(footprint(out).angle, footprint(dst).angle, atol=0.02)
    for axis in range(3):
        assert np.isclose(np.ptp(out[:, axis]), np.ptp(dst[:, axis]), rtol=0.05)
    assert np.allclose(out.mean(axis=0)[:2], dst.mean(axis=0)[:2], atol=0.05)


def test_unmatched_objects_stay_and_one_counterpart_serves_every_candidate():
    rng = np.random.default_rng(2)
    a = box_points((1.0, 0.5, 0.5), 0.0, (0.0, 0.0, 0.25), rng)
    b = box_points((0.4, 0.4, 0.9), 0.0, (2.0, 0.0, 0.45), rng)
    mapped = np.vstack([a, b])
    owner = np.repeat([0, 1], [len(a), len(b)])
    counterpart = Counterpart(box_points((1.2, 0.6, 0.5), 0.1, (0.1, 0.0, 0.25), rng))
    out = register_objects(mapped, owner, [counterpart, None], RegistrationSettings())
    assert np.array_equal(out[owner == 1], b)
    assert not np.allclose(out[owner == 0], a)
    again = register_objects(mapped, owner, [counterpart, None], RegistrationSettings())
    assert np.array_equal(out, again)
    assert "footprint" in counterpart.__dict__          # computed once, then kept


def test_re_seating_recovers_the_turn_and_shift_from_two_or_more_matches():
    rng = np.random.default_rng(3)
    src = rng.uniform(-2, 2, (4, 3))
    yaw, shift = 0.7, np.array([1.5, -0.5, 0.0])
    dst = src.copy()
    dst[:, :2] = src[:, :2] @ planar_rotation(yaw).T + shift[:2]
    cands = Candidates(yaw=np.array([0.0, 0.2, 0.0]), sigma=np.ones((3, 3)), mirror=np.zeros(3, bool),
                       b=np.zeros((3, 3)), cost=np.zeros(3), context=np.zeros(3))
    matched = np.array([[True, True, True, True], [True, False, True, False], [True, False, False, False]])
    out = align_to_matches(cands, src, np.repeat(dst[None], 3, axis=0), matched)
    for c in (0, 1):
        assert np.isclose(out.yaw[c], yaw) and np.allclose(out.b[c, :2], shift[:2])
        warped = out.warp(src)[c]
        assert np.allclose(warped[matched[c], :2], dst[matched[c], :2])
    assert out.yaw[2] == 0.0 and np.all(out.b[2] == 0.0)      # one match: left as it was
    assert cands.yaw[1] == 0.2                                 # the input is not modified
