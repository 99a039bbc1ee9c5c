"""Smooth penalty contact: the penalty law's spring and dashpot, both switched on over a stated penetration
width, so that the normal force and its slope are continuous at the first touch.

``f_n = max(m omega^2 b(delta) - 2 zeta m omega v_n tanh(delta / w), 0)`` [N] for ``delta > 0``, zero
otherwise, with the penalty law's ``omega = sqrt(kappa) c_L / dx`` [rad/s] and ``zeta = Params.contact_damping``,
``v_n`` the normal speed (negative approaching) and the width ``w = width * dx`` [m]. The spring acts on the
penetration through the once-differentiable onset (:func:`jaxforge.safe.soft_ramp`)

    ``b(delta) = delta^2 / (2 w)`` for ``0 < delta < w``,  ``delta - w / 2`` beyond,

whose stiffness grows linearly from zero to the penalty law's over ``w``, and the dashpot grows in as
``tanh(delta / w)``, as Hunt & Crossley's damping grows with the penetration (J. Appl. Mech. 42 (1975) 440),
but reaches the penalty law's damping ratio within a few widths. That is the difference that matters in a
forging: Hunt-Crossley's dashpot ``c m omega^2 delta |v_n|`` has the damping ratio ``c omega delta / 2``, which
at the working penetrations of a forging (``delta`` about 0.001 dx) is a few per cent, so the contact layer
of :class:`~jaxforge.contact.hunt_crossley.HuntCrossley` rings nearly undamped while it is pressed.

Setting: ``width`` (fraction of ``dx``, 0 < width < 1, default 0.001). A particle under contact pressure ``p``
sits at ``delta = p dx / (rho kappa c_L^2) + w / 2`` once that exceeds ``w``: the width adds ``w / 2`` to the
penalty law's penetration and should stay of that penetration's order, 0.001 dx at 100 MPa on a metal at
``kappa = 1`` (``rho c_L^2`` about 1e11 Pa); below it the contact is the onset's softer spring.
Limit: ``width -> 0`` is :class:`~jaxforge.contact.penalty.Penalty`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import jax.numpy as jnp

from jaxforge.contact.base import ContactLaw, register_contact_law
from jaxforge.safe import soft_ramp, soft_ramp_integral


@register_contact_law
@dataclass(frozen=True)
class SmoothPenalty(ContactLaw):
    """``max(m omega^2 b(delta) - 2 zeta m omega v_n tanh(delta / w), 0)``, ``w = width * dx``."""

    name: ClassVar[str] = "smooth_penalty"
    width: float = 1e-3

    def __post_init__(self):
        if not 0.0 < float(self.width) < 1.0:
            raise ValueError(f"smooth penalty contact: width={self.width} (fraction of dx) must satisfy 0 < width < 1")

    def normal_force(self, delta, vn, mass, omega, params):
        damping = (
            2.0
            * params.contact_damping
            * mass
            * omega
            * vn
            * jnp.tanh(jnp.maximum(delta, 0.0) / (self.width * params.dx))
        )
        f = self.spring_force(delta, mass, omega, params) - damping
        return jnp.where(delta > 0.0, jnp.maximum(f, 0.0), 0.0)

    def spring_force(self, delta, mass, omega, params):
        return mass * omega**2 * soft_ramp(delta, self.width * params.dx)

    def spring_energy(self, delta, mass, omega, params):
        return mass * omega**2 * soft_ramp_integral(delta, self.width * params.dx)
