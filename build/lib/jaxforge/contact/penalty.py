"""The penalty normal law: a linear spring with a linear dashpot, the default (``Config.contact = "penalty"``).

``f_n = max(m omega^2 delta - 2 zeta m omega v_n, 0)`` where ``delta > 0`` [N]: a spring of stiffness
``m omega^2`` (``omega = sqrt(kappa) c_L / dx`` [rad/s], ``kappa = Params.contact_stiffness``) and a dashpot of
damping ratio ``zeta = Params.contact_damping`` on the approach speed (``v_n < 0`` approaching). The dashpot
acts from the first touch, so the force jumps to ``-2 zeta m omega v_n`` as ``delta -> 0+`` when a particle
arrives with speed: :class:`~jaxforge.contact.hunt_crossley.HuntCrossley` is the jump-free alternative.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import jax.numpy as jnp

from jaxforge.contact.base import ContactLaw, register_contact_law


@register_contact_law
@dataclass(frozen=True)
class Penalty(ContactLaw):
    """Spring ``m omega^2 delta`` and dashpot ``2 zeta m omega vn`` (``zeta = Params.contact_damping``), clipped at
    zero so that it never pulls."""

    name: ClassVar[str] = "penalty"

    def normal_force(self, delta, vn, mass, omega, params):
        f_spring = mass * omega**2 * delta - 2.0 * params.contact_damping * mass * omega * vn
        return jnp.where(delta > 0.0, jnp.maximum(f_spring, 0.0), 0.0)

    def spring_force(self, delta, mass, omega, params):
        return mass * omega**2 * delta

    def spring_energy(self, delta, mass, omega, params):
        return jnp.where(delta > 0.0, 0.5 * mass * omega**2 * delta**2, 0.0)
