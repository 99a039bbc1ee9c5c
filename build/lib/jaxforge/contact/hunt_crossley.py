"""Hunt-Crossley normal contact: damping that grows with the penetration, so the force is continuous at the
first touch.

``f_n = max(m omega^2 delta (1 + c d delta/dt), 0)`` where ``delta > 0`` [N], ``d delta / dt = -v_n`` the
approach speed [m/s], with the penalty law's spring ``m omega^2`` (``omega = sqrt(kappa) c_L / dx`` [rad/s],
so the stable time step is the same) and a damping constant ``c`` [s/m]: Hunt & Crossley, J. Appl. Mech. 42
(1975) 440, with a linear spring (``n = 1``). Settings: ``restitution`` ``e`` (``0 < e <= 1``) at the impact
speed ``impact_speed`` ``v_ref`` [m/s]; ``c = a / v_ref`` with ``a`` the root of the law's exact restitution
relation (the phase plane ``v dv / (1 + a v) = -x dx`` of ``x'' = -x (1 + a x')`` integrated over a contact)

    ``a - ln(1 + a) = -a e - ln(1 - a e)``,

whose ``e -> 1`` limit is Hunt & Crossley's ``a = 3 (1 - e) / 2``. A particle arriving at ``v_ref`` leaves at
``e v_ref``; at another speed ``v_i`` the same relation with ``a = c v_i`` gives its restitution
(:meth:`HuntCrossley.restitution_at`): faster impacts bounce less, as measured for metals.

Why this form: ``k delta^n (1 + 3/2 (1-e) d delta/dt / v_impact)`` (Lankarani & Nikravesh's use of it) needs
each particle's own impact speed, a history the state would have to carry; a reference speed keeps the law a
function of the present state. And ``n = 1`` keeps the contact frequency the penalty law's, which the time step
already resolves (a Hertzian ``n = 3/2`` stiffens with depth). Unlike :class:`~jaxforge.contact.penalty.Penalty`,
whose dashpot makes the force jump to ``-2 zeta m omega v_n`` at ``delta -> 0+``, the force here tends to 0 as
``delta -> 0+`` for any approach speed. ``Params.contact_damping`` is not read. Limit: ``e = 1`` is the
undamped linear spring, the penalty law at ``zeta = 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import jax.numpy as jnp

from jaxforge.contact.base import ContactLaw, register_contact_law


def _excess(a, e):
    """``a - ln(1 + a) + a e + ln(1 - a e)``: zero where ``a = c v_i`` gives restitution ``e``."""
    return a - math.log1p(a) + a * e + math.log1p(-a * e)


def _bisect(f, lo, hi, n=200):
    """The root of ``f``, increasing on ``[lo, hi]``."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if f(mid) > 0.0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@lru_cache(maxsize=None)
def damping_number(e: float) -> float:
    """``a = c v_i`` of the linear Hunt-Crossley law that gives restitution ``e`` (``0 < e <= 1``)."""
    if e >= 1.0:
        return 0.0
    # _excess(a) ~ a^2 (1 - e^2) / 2 > 0 for 0 < a < a*, < 0 beyond, down to -inf at a = 1 / e.
    return _bisect(lambda a: -_excess(a, e), 0.0, (1.0 - 1e-15) / e)


def restitution(a: float) -> float:
    """The restitution of the linear Hunt-Crossley law at ``a = c v_i >= 0`` (inverse of :func:`damping_number`)."""
    if a <= 0.0:
        return 1.0
    # -a e - ln(1 - a e) grows with e; it equals a - ln(1 + a) at the restitution.
    target = a - math.log1p(a)
    return _bisect(lambda e: -a * e - math.log1p(-a * e) - target, 0.0, min(1.0, (1.0 - 1e-15) / a))


@register_contact_law
@dataclass(frozen=True)
class HuntCrossley(ContactLaw):
    """``m omega^2 delta (1 - c v_n)``, ``c`` from the restitution ``e`` at ``v_ref``, never pulling."""

    name: ClassVar[str] = "hunt_crossley"
    restitution: float = 0.8
    impact_speed: float = 1.0

    def __post_init__(self):
        if not 0.0 < float(self.restitution) <= 1.0:
            raise ValueError(f"Hunt-Crossley contact: restitution e={self.restitution} must satisfy 0 < e <= 1")
        if not float(self.impact_speed) > 0.0:
            raise ValueError(f"Hunt-Crossley contact: impact_speed={self.impact_speed} m/s must be > 0")

    @property
    def damping(self) -> float:
        """``c = a(e) / v_ref`` [s/m] (:func:`damping_number`)."""
        return damping_number(float(self.restitution)) / float(self.impact_speed)

    def restitution_at(self, impact_speed: float) -> float:
        """The restitution of a particle arriving at ``impact_speed`` [m/s] (gravity aside)."""
        return restitution(self.damping * float(impact_speed))

    def normal_force(self, delta, vn, mass, omega, params):
        spring = mass * omega**2 * delta
        return jnp.where(delta > 0.0, jnp.maximum(spring * (1.0 - self.damping * vn), 0.0), 0.0)

    def spring_force(self, delta, mass, omega, params):
        return mass * omega**2 * delta

    def spring_energy(self, delta, mass, omega, params):
        return jnp.where(delta > 0.0, 0.5 * mass * omega**2 * delta**2, 0.0)
