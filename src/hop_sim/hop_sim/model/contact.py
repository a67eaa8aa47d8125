"""Elastic-foundation contact forces (paper §1.2, eqs. 8-14; SPEC §2).

The terrain carries a thin elastic layer (Winkler foundation): each contact element ``k``
from ``geometry.py`` (area ``A_k``, penetration ``u_k``, centre ``c_k``, normal ``n_k`` out of
the terrain into the rover) is pressed by

- spring, eq. 8: ``F_ck = c_l A_k u_k``, with the bonded thin-layer stiffness
  ``c_l = (1 - nu) E / ((1 + nu)(1 - 2 nu) h)``;
- damping, eq. 9: ``F_dk = d_l A_k v_nk``, scaled by ``u_k / u_d`` while ``u_k < u_d`` so that
  the damping force starts from zero at first touch; ``v_nk`` is the approach speed;
- no tension, eq. 10: ``F_nk = max(F_ck + F_dk, 0)``;
- friction, eq. 11: magnitude ``mu F_nk``, times ``s (2 - s)`` with ``s = |v_tk| / v_eps`` while
  ``|v_tk| < v_eps``; direction, eq. 12: against the element's sliding velocity. (Eq. 12
  prints ``+ F_tk v_tk / |v_tk|``; friction opposes sliding, which is what is meant and what
  is implemented);
- the element force ``F_k = F_nk n_k + F_tk`` acts at ``c_k``; forces and their moments
  about the rover's centre of mass are summed (eqs. 13-14).

Everything is in the terrain frame, summed element by element in a compiled loop; terrain bodies are
static, so an element's relative velocity is the rover's velocity at ``c_k``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray

from hop_sim.config import DEFAULTS
from hop_sim.errors import ConfigError
from hop_sim.model.attitude import _rotation
from hop_sim.model.geometry import ContactElements
from hop_sim.model.overlap import ground_elements, place, rocks_elements
from hop_sim.model.separation import candidates

__all__ = ["ContactParams", "ContactWrench", "contact_wrench"]


@dataclass(frozen=True)
class ContactParams:
    """Contact parameters (paper Table 1 defaults); config keys ``contact.<field>``.

    ``v_eps_m_s`` is not given by the paper. The default 1e-3 m/s is a tenth of the typical
    take-off speeds (about 1e-2 m/s, paper Table 2), so a contact that slides during the
    brake sees the full Coulomb force ``mu F_n`` for all but the first and last instants of
    its slip. The price of the regularisation is creep: below ``v_eps`` friction acts like a
    viscous damper of coefficient ``2 mu F_n / v_eps``, so a tangential load ``F_t < mu F_n``
    is held at a slip speed of about ``v_eps F_t / (2 mu F_n)`` instead of zero; a smaller
    ``v_eps`` creeps less but makes the equations stiffer. Its effect on take-off is studied
    separately.
    """

    youngs_modulus_pa: float = DEFAULTS["contact.youngs_modulus_pa"]
    poisson_ratio: float = DEFAULTS["contact.poisson_ratio"]
    layer_thickness_m: float = DEFAULTS["contact.layer_thickness_m"]
    damping_n_s_m3: float = DEFAULTS["contact.damping_n_s_m3"]
    damping_depth_m: float = DEFAULTS["contact.damping_depth_m"]
    friction_mu: float = DEFAULTS["contact.friction_mu"]
    v_eps_m_s: float = DEFAULTS["contact.v_eps_m_s"]

    def __post_init__(self) -> None:
        allowed = {
            "youngs_modulus_pa": ("> 0", lambda x: x > 0.0),
            "poisson_ratio": ("in (0, 0.5)", lambda x: 0.0 < x < 0.5),
            "layer_thickness_m": ("> 0", lambda x: x > 0.0),
            "damping_n_s_m3": (">= 0", lambda x: x >= 0.0),
            "damping_depth_m": ("> 0", lambda x: x > 0.0),
            "friction_mu": (">= 0", lambda x: x >= 0.0),
            "v_eps_m_s": ("> 0", lambda x: x > 0.0),
        }
        for f in fields(self):
            value = getattr(self, f.name)
            rule, ok = allowed[f.name]
            number = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
                value, bool
            )
            if not (number and math.isfinite(value)):
                raise ConfigError(f"contact.{f.name}", value, "must be a finite number")
            if not ok(float(value)):
                raise ConfigError(f"contact.{f.name}", value, f"must be {rule}")
            object.__setattr__(self, f.name, float(value))

    @property
    def c_l(self) -> float:
        """Layer stiffness per unit area (N/m^3): ``(1 - nu) E / ((1 + nu)(1 - 2 nu) h)``."""
        nu = self.poisson_ratio
        return (
            (1.0 - nu)
            * self.youngs_modulus_pa
            / ((1.0 + nu) * (1.0 - 2.0 * nu) * self.layer_thickness_m)
        )


class ContactWrench(NamedTuple):
    """Summed contact force and moment, plus the per-element forces (terrain frame, SI)."""

    force: NDArray[np.float64]  # (3,) N
    moment: NDArray[np.float64]  # (3,) N m, about the centre of mass
    normal_force: NDArray[np.float64]  # (k,) N, F_nk >= 0
    friction_force: NDArray[np.float64]  # (k, 3) N, tangential


def contact_wrench(
    elements: ContactElements,
    v_com: ArrayLike,
    omega_world: ArrayLike,
    r_com: ArrayLike,
    params: ContactParams,
) -> ContactWrench:
    """Eqs. 8-14 over all ``elements``.

    ``v_com`` (m/s) and ``r_com`` (m): the rover's centre-of-mass velocity and position;
    ``omega_world`` (rad/s): its angular velocity relative to the terrain, in terrain components
    (``R(q) @ omega - Omega`` for a frame spinning at ``Omega``, ``omega`` being inertial).
    """
    v_com = np.asarray(v_com, dtype=float)
    omega = np.asarray(omega_world, dtype=float)
    r_com = np.asarray(r_com, dtype=float)
    if len(elements.area) == 0:
        return ContactWrench(np.zeros(3), np.zeros(3), np.zeros(0), np.zeros((0, 3)))
    return ContactWrench(*_wrench(elements.centers, elements.normals, elements.area, elements.depth, v_com, omega,
                                  r_com, params.c_l, params.damping_n_s_m3, params.damping_depth_m,
                                  params.friction_mu, params.v_eps_m_s))


@nb.njit(cache=True, nogil=True)
def _wrench(centers, normals, area, depth, v_com, omega, r_com, c_l, d_l, u_d, mu, v_eps):
    """Eqs. 8-14, element by element (compiled: the integrator calls it at every step)."""
    force = np.zeros(3)
    moment = np.zeros(3)
    f_n, f_t = _accumulate(force, moment, centers, normals, area, depth, v_com, omega, r_com, c_l, d_l, u_d,
                           mu, v_eps)
    return force, moment, f_n, f_t


@nb.njit(cache=True, nogil=True)
def _accumulate(force, moment, centers, normals, area, depth, v_com, omega, r_com, c_l, d_l, u_d, mu, v_eps):
    """Adds the elements' force and moment about ``r_com`` to ``force`` and ``moment`` (3,),
    one element after the other; returns their normal forces (k,) and friction forces (k, 3)."""
    k = area.shape[0]
    f_n = np.empty(k)
    f_t = np.empty((k, 3))
    for e in range(k):
        lx = centers[e, 0] - r_com[0]
        ly = centers[e, 1] - r_com[1]
        lz = centers[e, 2] - r_com[2]
        # Velocity of the rover at the element centre: v + omega x lever.
        vx = v_com[0] + omega[1] * lz - omega[2] * ly
        vy = v_com[1] + omega[2] * lx - omega[0] * lz
        vz = v_com[2] + omega[0] * ly - omega[1] * lx
        nx, ny, nz = normals[e, 0], normals[e, 1], normals[e, 2]
        v_along = vx * nx + vy * ny + vz * nz
        u = depth[e]
        spring = c_l * area[e] * u
        damping = d_l * area[e] * -v_along * min(u / u_d, 1.0)
        fn = max(spring + damping, 0.0)
        tx, ty, tz = vx - v_along * nx, vy - v_along * ny, vz - v_along * nz
        slip = np.sqrt(tx * tx + ty * ty + tz * tz)
        # mu F_n g(slip) / slip, with no special case at slip = 0: below v_eps it is
        # mu F_n (2 - s) / v_eps with s = slip / v_eps.
        s = slip / v_eps
        per_speed = 1.0 / slip if s >= 1.0 else (2.0 - s) / v_eps
        scale = -mu * fn * per_speed
        fx, fy, fz = fn * nx + scale * tx, fn * ny + scale * ty, fn * nz + scale * tz
        f_n[e] = fn
        f_t[e, 0], f_t[e, 1], f_t[e, 2] = scale * tx, scale * ty, scale * tz
        force[0] += fx
        force[1] += fy
        force[2] += fz
        moment[0] += ly * fz - lz * fy
        moment[1] += lz * fx - lx * fz
        moment[2] += lx * fy - ly * fx
    return f_n, f_t


@nb.njit(cache=True, nogil=True)
def terrain_wrench(y, spin, bV, bF, bC, bN, bO, sliver_tol, rocks, half, cell, nx, reach, order, cell_start,
                   rock_lo, rock_hi, centers, diameters, pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0, rock_nv,
                   rock_f0, rock_nf, c_l, d_l, u_d, mu, v_eps):
    """The contact force and moment about the centre of mass (3,) (3,) on the rover in state
    ``y`` (13,) in a frame spinning at ``spin`` (3,), hull ``b*`` in body components, from the
    ground and, with ``rocks``, from the
    rock field (its grid and per-rock arrays, and the built rocks packed as
    ``overlap.rocks_elements`` reads them): the hull placed, the rocks it may overlap
    (``separation.candidates``), their elements and the ground's, and eqs. 8-14, in one compiled
    call; summed as ``contact_wrench`` sums the ground's elements followed by the rocks'.

    Returns ``(force, moment, missing)``: ``missing`` lists the candidate rocks not built yet
    (``rock_nv`` 0); if there are any, the wrench is not computed (zeros)."""
    rot = _rotation(y[6:10])
    r_com = y[0:3]
    V, N, O = place(bV, bN, bO, rot, r_com)
    force = np.zeros(3)
    moment = np.zeros(3)
    ids = np.zeros(0, np.int64)
    if rocks:
        ids = candidates(V, N, O, half, cell, nx, reach, order, cell_start, rock_lo, rock_hi, centers, diameters)
        n_missing = 0
        for k in ids:
            if rock_nv[k] == 0:
                n_missing += 1
        if n_missing > 0:
            missing = np.empty(n_missing, np.int64)
            n_missing = 0
            for k in ids:
                if rock_nv[k] == 0:
                    missing[n_missing] = k
                    n_missing += 1
            return force, moment, missing
    omega = np.empty(3)
    for a in range(3):
        omega[a] = rot[a, 0] * y[10] + rot[a, 1] * y[11] + rot[a, 2] * y[12] - spin[a]
    v_com = y[3:6]
    centers_g, area, depth = ground_elements(V, bF, bC, N, O, sliver_tol)
    normals = np.zeros((area.shape[0], 3))
    normals[:, 2] = 1.0
    _accumulate(force, moment, centers_g, normals, area, depth, v_com, omega, r_com, c_l, d_l, u_d, mu, v_eps)
    if ids.shape[0] > 0:
        c, n, area, depth, _ = rocks_elements(V, bF, bC, N, O, ids, pV, p_idx, p_fstart, p_fcount, pN, pO, rock_v0,
                                              rock_nv, rock_f0, rock_nf)
        _accumulate(force, moment, c, n, area, depth, v_com, omega, r_com, c_l, d_l, u_d, mu, v_eps)
    return force, moment, ids[:0]
