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

Everything is in the terrain frame and vectorised over the elements; terrain bodies are
static, so an element's relative velocity is the rover's velocity at ``c_k``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .geometry import ContactElements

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

    youngs_modulus_pa: float = 4.72e5
    poisson_ratio: float = 0.4
    layer_thickness_m: float = 0.02
    damping_n_s_m3: float = 1.0e8
    damping_depth_m: float = 0.02
    friction_mu: float = 0.45
    v_eps_m_s: float = 1e-3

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
                raise ValueError(f"contact.{f.name} = {value!r}: must be a finite number")
            if not ok(float(value)):
                raise ValueError(f"contact.{f.name} = {value!r}: must be {rule}")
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


def _skew(w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``[w]x`` with ``[w]x @ r = w x r``."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def contact_wrench(
    elements: ContactElements,
    v_com: ArrayLike,
    omega_world: ArrayLike,
    r_com: ArrayLike,
    params: ContactParams,
) -> ContactWrench:
    """Eqs. 8-14 over all ``elements``.

    ``v_com`` (m/s) and ``r_com`` (m): the rover's centre-of-mass velocity and position;
    ``omega_world`` (rad/s): its angular velocity in terrain components (``R(q) @ omega``).
    """
    v_com = np.asarray(v_com, dtype=float)
    omega = np.asarray(omega_world, dtype=float)
    r_com = np.asarray(r_com, dtype=float)
    k = len(elements.area)
    if k == 0:
        return ContactWrench(np.zeros(3), np.zeros(3), np.zeros(0), np.zeros((0, 3)))
    n = elements.normals
    lever = elements.centers - r_com
    v_p = v_com + lever @ _skew(omega).T
    v_along = np.einsum("ki,ki->k", v_p, n)
    u = elements.depth
    area = elements.area
    spring = params.c_l * area * u
    damping = params.damping_n_s_m3 * area * -v_along * np.minimum(u / params.damping_depth_m, 1.0)
    f_n = np.maximum(spring + damping, 0.0)
    v_t = v_p - v_along[:, None] * n
    slip = np.sqrt(np.einsum("ki,ki->k", v_t, v_t))
    # mu F_n g(slip) / slip, written so that slip = 0 needs no special case:
    # below v_eps it is mu F_n (2 - s) / v_eps with s = slip / v_eps.
    s = slip / params.v_eps_m_s
    sliding = s >= 1.0
    per_speed = np.where(sliding, 1.0 / np.where(sliding, slip, 1.0), (2.0 - s) / params.v_eps_m_s)
    f_t = (-params.friction_mu * f_n * per_speed)[:, None] * v_t
    f_k = f_n[:, None] * n + f_t
    # sum_k lever_k x f_k from the antisymmetric part of sum_k lever_k f_k^T: one matmul.
    g = lever.T @ f_k
    moment = np.array([g[1, 2] - g[2, 1], g[2, 0] - g[0, 2], g[0, 1] - g[1, 0]])
    return ContactWrench(f_k.sum(axis=0), moment, f_n, f_t)
