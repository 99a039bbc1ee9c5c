"""Regularised Coulomb friction: ``tau = mu p tanh(|v_t| / v_eps)``, smooth through zero slip.

Per particle the sliding force is ``mu f_n tanh(|v_t| / v_eps)`` [N] opposing the slip, ``mu`` the die's
``friction`` (dimensionless), ``f_n`` the normal force [N] and ``v_eps`` [m/s] the velocity scale (a setting,
``RegularisedCoulomb(v_eps=...)``, > 0) below which the force falls linearly to zero instead of switching
sign: the usual regularisation of Coulomb's law for implicit and differentiable codes (Oden & Martins,
Comput. Methods Appl. Mech. Eng. 52 (1985) 527; Wriggers, *Computational Contact Mechanics*, 2006, sec. 5.2).
Valid where the slip speeds that matter are well above ``v_eps``.

The step: below ``v_eps`` the law is a dashpot of rate ``mu (f_n / m) / v_eps`` [1/s], far too stiff for the
explicit step at forging pressures (a contact acceleration ``f_n / m`` of 1e6 m/s^2 at ``v_eps = 1 mm/s`` asks
for ``dt < 3 ns``). So the force is capped smoothly by the force that stops the slip within the step,
:func:`~jaxforge.contact.base.smooth_sticking_limit`: stable at any ``dt``, never reversing the slip, and
without the kink of :class:`~jaxforge.contact.coulomb.Coulomb`'s ``min`` at the switch to sticking. Limits:
as ``v_eps -> 0`` and ``dt -> 0`` it is Coulomb's law.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import jax.numpy as jnp

from jaxforge.contact.base import FrictionLaw, register_friction_law, smooth_sticking_limit


@register_friction_law
@dataclass(frozen=True)
class RegularisedCoulomb(FrictionLaw):
    """``mu f_n tanh(|v_t| / v_eps)`` under the smooth sticking cap, ``v_eps`` [m/s] (default 1 mm/s)."""

    name: ClassVar[str] = "regularised_coulomb"
    v_eps: float = 1e-3

    def __post_init__(self):
        if not (float(self.v_eps) > 0.0 and float(self.v_eps) < float("inf")):
            raise ValueError(f"regularised Coulomb friction: v_eps={self.v_eps} m/s must be finite and > 0")

    def magnitude(self, mu, fn, vt_mag, mass, dt):
        return smooth_sticking_limit(mu * fn * jnp.tanh(vt_mag / self.v_eps), mass, vt_mag, dt)
