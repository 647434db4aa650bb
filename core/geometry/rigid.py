"""Rotations about +Z, rigid and similarity motions, and their least-squares fits.

Scenes stand on a horizontal floor (+Z up), so every motion the method uses
turns about the vertical axis: the affine maps A = R_z(yaw) diag(sigma) M of
paper §3.3 (Eq. 3, supplement A.2, M the identity or an x-mirror), the global
motion and the jitter of the evaluation pairs (supplement C.3), the poses of
generated objects. The transfers of §4.2 fit a rigid motion to mapped points
(Umeyama 1991: the agent's box corners per frame) and take the nearest proper
rotation of the map's Jacobian (a prop's orientation); a mirroring map is
undone by a reflection across the object's own symmetry plane.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MIRROR_X = np.diag([-1.0, 1.0])   # the planar mirror x -> -x


# ----------------------------------------------------------------------------------------
# building rotations and motions
# ----------------------------------------------------------------------------------------

def rotation_z(yaw: float | np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations about +Z by ``yaw`` radians (counter-clockwise seen from above)."""
    c, s = np.cos(yaw), np.sin(yaw)
    r = np.zeros(np.shape(yaw) + (3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1], r[..., 2, 2] = c, -s, s, c, 1.0
    return r


def planar_rotation(yaw: float | np.ndarray) -> np.ndarray:
    """(..., 2, 2) the rotation of the plane by ``yaw``: the horizontal block of ``rotation_z``."""
    c, s = np.cos(yaw), np.sin(yaw)
    r = np.empty(np.shape(yaw) + (2, 2))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1] = c, -s, s, c
    return r


def homogeneous(linear: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 matrix of x -> linear x + translation."""
    m = np.eye(4)
    m[:3, :3] = linear
    m[:3, 3] = translation
    return m


def planar_motion(yaw: float, translation: np.ndarray, mirror: bool = False,
                  pivot: np.ndarray | None = None) -> np.ndarray:
    """4x4: mirror x (optionally), turn by ``yaw`` about the vertical axis through ``pivot``, translate."""
    T = np.eye(4)
    T[:2, :2] = planar_rotation(yaw) @ (MIRROR_X if mirror else np.eye(2))
    p = np.zeros(3) if pivot is None else np.asarray(pivot, float)
    T[:3, 3] = p - T[:3, :3] @ p + np.asarray(translation, float)
    return T


def transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """(N, 3) points under the 4x4 ``matrix`` (rows are points)."""
    m = np.asarray(matrix, dtype=np.float64)
    return np.asarray(points) @ m[:3, :3].T + m[:3, 3]


def reflection(normal: np.ndarray) -> np.ndarray:
    """The reflection I - 2 n n^T across the plane with normal ``normal``; batched."""
    n = normal / np.linalg.norm(normal, axis=-1, keepdims=True)
    return np.eye(3) - 2.0 * n[..., :, None] * n[..., None, :]


# ----------------------------------------------------------------------------------------
# reading and fitting rotations
# ----------------------------------------------------------------------------------------

def yaw_of(matrix: np.ndarray) -> np.ndarray:
    """The angle of the planar rotation nearest to a matrix's horizontal 2x2 block; batched.

    For a 2-D cross-covariance H = sum dst src^T this is the least-squares
    rotation angle of src onto dst (planar Procrustes).
    """
    return np.arctan2(matrix[..., 1, 0] - matrix[..., 0, 1], matrix[..., 0, 0] + matrix[..., 1, 1])


def nearest_rotation(matrix: np.ndarray) -> np.ndarray:
    """The proper rotation closest to ``matrix`` in Frobenius norm (SVD, det +1); batched."""
    u, _, vt = np.linalg.svd(matrix)
    d = np.sign(np.linalg.det(u @ vt))
    d = np.where(d == 0, 1.0, d)
    u = u.copy()
    u[..., :, -1] *= d[..., None]
    return u @ vt


def orthogonal_part(linear: np.ndarray) -> np.ndarray:
    """The rotation or reflection closest to a square ``linear`` map, its handedness kept
    (the orthogonal factor of the polar decomposition, by SVD)."""
    u, _, vt = np.linalg.svd(linear)
    return u @ vt


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid fit dst ~ R src + t (Umeyama 1991, no scale, det R = +1); batched.

    ``src`` and ``dst`` are (..., N, 3) in correspondence; returns R (..., 3, 3), t (..., 3).
    """
    mu_s = src.mean(axis=-2)
    mu_d = dst.mean(axis=-2)
    cov = np.swapaxes(dst - mu_d[..., None, :], -1, -2) @ (src - mu_s[..., None, :])
    rot = nearest_rotation(cov)
    return rot, mu_d - (rot @ mu_s[..., None])[..., 0]


@dataclass(frozen=True)
class Similarity:
    """x -> s * blockdiag(Q, 1) x + t with Q a 2x2 rotation or reflection (det -1: mirror)."""

    Q: np.ndarray
    s: float
    t: np.ndarray

    @property
    def A(self) -> np.ndarray:
        out = np.eye(3) * self.s
        out[:2, :2] = self.s * self.Q
        return out

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return points @ self.A.T + self.t


def fit_similarity(src: np.ndarray, dst: np.ndarray, mirror: bool,
                   scale_range: tuple[float, float] = (0.5, 2.0),
                   fallback: np.ndarray | None = None) -> Similarity:
    """Least-squares planar similarity src -> dst of fixed handedness (Umeyama 1991).

    With a single correspondence the rotation is ``fallback`` (default: the
    identity, mirrored when ``mirror``) and only the translation is fitted.
    """
    src, dst = np.asarray(src, float).reshape(-1, 3), np.asarray(dst, float).reshape(-1, 3)
    flip = MIRROR_X if mirror else np.eye(2)
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs = (src[:, :2] - mu_s[:2]) @ flip.T
    yd = dst[:, :2] - mu_d[:2]
    var = float(np.mean(np.sum(xs ** 2, axis=1)))
    if len(src) < 2 or var < 1e-9:
        Q = fallback if fallback is not None else flip
        s = 1.0
    else:
        cov = yd.T @ xs / len(src)
        U, S, Vt = np.linalg.svd(cov)
        D = np.diag([1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
        R = U @ D @ Vt
        s = float(np.clip(np.trace(np.diag(S) @ D) / var, *scale_range))
        Q = R @ flip
    sim = Similarity(Q, s, np.zeros(3))
    return Similarity(Q, s, mu_d - sim(mu_s[None])[0])
