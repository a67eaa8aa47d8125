"""Attitude quaternions, scalar last (paper eqs. 5-7).

Convention (the one in ``docs/conventions.md``, used by every module of the stack):

- ``q = [x, y, z, w]``, scalar last, unit norm: the order and meaning of
  ``scipy.spatial.transform.Rotation.from_quat(q)``.
- ``R(q) = rotation_matrix(q)`` maps body-frame (``base_link``) components to terrain-frame
  components: ``p_terrain = R(q) @ p_body + r_com``.
- Kinematics with the body-frame rate ``omega_rel`` of the shell relative to the terrain frame
  (Hamilton product): ``dq/dt = 0.5 * q (x) [omega_rel, 0]``, which gives
  ``dR/dt = R [omega_rel]_x``.

Relation to the paper. The paper's eq. 5 is ``dq/dt = 0.5 * W(omega) q`` with the 4x4 rate
matrix ``W(omega) = [[-[omega]_x, omega], [-omega^T, 0]]`` and its eq. 6 is Shuster's attitude
matrix ``C_b^n(q) = (q4^2 - |e|^2) I + 2 e e^T - 2 q4 [e]_x``. Compared term by term:

- eq. 5 is *the same equation* as ours: ``0.5 * W(omega) q == 0.5 * q (x) [omega, 0]``
  component by component, so the paper's four numbers and ours evolve identically and name
  the same attitude;
- eq. 6 is the *transpose* of ours: ``C_b^n(q) == R(q).T == R(q*)`` with
  ``q* = [-x, -y, -z, w]``. It maps terrain components to body components (Shuster's
  reference-to-body attitude matrix), which is what makes eqs. 5 and 6 consistent;
- eq. 7 therefore holds with the transpose of the printed matrix,
  ``[X, Y, Z]^T = (C_b^n)^T [x, y, z]^T + r_OB = R(q) [x, y, z]^T + r_OB``. Using eq. 6's
  matrix literally as body-to-terrain while integrating eq. 5 turns the rover the wrong way.

The functions accept non-unit quaternions where that is cheap and harmless
(``rotation_matrix`` normalises implicitly), so an integrator's slow norm drift never
distorts the geometry.
"""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["normalize", "quat_derivative", "quat_from_rotvec", "quat_multiply", "rotation_matrix"]


def normalize(q: ArrayLike) -> NDArray[np.float64]:
    """Return ``q / |q|`` (any shape ``(..., 4)``).

    Raises ``ValueError`` for a zero or non-finite quaternion: it names no attitude.
    """
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if not np.all(np.isfinite(norm)) or np.any(norm == 0.0):
        raise ValueError(f"quaternion {q.tolist()!r} has zero or non-finite norm")
    return q / norm


def rotation_matrix(q: ArrayLike) -> NDArray[np.float64]:
    """Body-to-terrain rotation matrix ``R(q)`` of a scalar-last quaternion.

    Equal to ``Rotation.from_quat(q).as_matrix()`` (and to the transpose of the paper's
    eq. 6 ``C_b^n``). ``q`` has shape ``(4,)`` or ``(..., 4)`` and must be non-zero; it need
    not be unit: the formula divides by ``|q|^2``.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        return _rotation(np.ascontiguousarray(q))
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    s = 2.0 / (x * x + y * y + z * z + w * w)
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, 0] = 1.0 - s * (y * y + z * z)
    out[..., 0, 1] = s * (x * y - w * z)
    out[..., 0, 2] = s * (x * z + w * y)
    out[..., 1, 0] = s * (x * y + w * z)
    out[..., 1, 1] = 1.0 - s * (x * x + z * z)
    out[..., 1, 2] = s * (y * z - w * x)
    out[..., 2, 0] = s * (x * z - w * y)
    out[..., 2, 1] = s * (y * z + w * x)
    out[..., 2, 2] = 1.0 - s * (x * x + y * y)
    return out


def quat_derivative(q: ArrayLike, omega_body: ArrayLike) -> NDArray[np.float64]:
    """``dq/dt = 0.5 * q (x) [omega_body, 0]`` for a single quaternion (paper eq. 5).

    ``omega_body`` is the shell's angular velocity relative to the frame ``q`` is measured
    in, in body components (rad/s). Numerically identical to the paper's
    ``0.5 * W(omega) q``.
    """
    return _quat_rate(np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(omega_body, dtype=float))


@nb.njit(cache=True, nogil=True)
def _rotation(q):
    """``rotation_matrix`` of one quaternion (4,) (compiled: the dynamics' hot path)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = 1.0 - yy - zz, xy - wz, xz + wy
    out[1, 0], out[1, 1], out[1, 2] = xy + wz, 1.0 - xx - zz, yz - wx
    out[2, 0], out[2, 1], out[2, 2] = xz - wy, yz + wx, 1.0 - xx - yy
    return out


@nb.njit(cache=True, nogil=True)
def _quat_product(a, b):
    """``quat_multiply`` of two quaternions (4,), term for term (compiled, for kernels)."""
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


@nb.njit(cache=True, nogil=True)
def _quat_rate(q, omega):
    """``quat_derivative`` (compiled)."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    p, r, s = omega[0], omega[1], omega[2]
    out = np.empty(4)
    out[0] = 0.5 * (w * p + y * s - z * r)
    out[1] = 0.5 * (w * r + z * p - x * s)
    out[2] = 0.5 * (w * s + x * r - y * p)
    out[3] = -0.5 * (x * p + y * r + z * s)
    return out


def quat_from_rotvec(rotvec: ArrayLike) -> NDArray[np.float64]:
    """Unit quaternion of the rotation by ``|rotvec|`` rad about ``rotvec`` (shape ``(..., 3)``).

    Equal to ``Rotation.from_rotvec(rotvec).as_quat()``, sign included.
    """
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(a/2)/a, with its Taylor series near 0 where the quotient loses all its digits.
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    scale = np.where(small, 0.5 - angle * angle / 48.0, np.sin(half) / safe)
    return np.concatenate([scale * rotvec, np.cos(half)], axis=-1)


def quat_multiply(a: ArrayLike, b: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product ``a b`` of scalar-last quaternions (shape ``(4,)``): the rotation ``b``
    followed by ``a``, as ``Rotation.from_quat(a) * Rotation.from_quat(b)``."""
    ax, ay, az, aw = np.asarray(a, dtype=float)
    bx, by, bz, bw = np.asarray(b, dtype=float)
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])
