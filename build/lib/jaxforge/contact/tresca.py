"""Tresca (shear factor) friction: ``tau = m k``, a fraction of the workpiece's shear yield stress.

Per particle ``f_t = m k A chi`` [N] opposing the slip, capped smoothly by the force that stops the slip within the step
(:func:`~jaxforge.contact.base.smooth_sticking_limit`):

* ``m`` the die's ``friction`` coefficient, read as the shear factor (dimensionless, ``0 <= m <= 1``:
  0 frictionless, 1 sticking friction, the workpiece shearing under the die);
* ``k = sigma_f / sqrt(3)`` [Pa], the von Mises shear yield stress of the particle's own material at its
  plastic strain, ``sigma_f = model.flow_stress(eps_p, mat)`` of the configured material model;
* ``A = dx^(dim-1)`` [m^2] the particle's contact area (2D: [m], forces per metre of depth);
* ``chi = tanh(p / p_on)`` (:func:`~jaxforge.contact.base.pressure_switch`), ``p = f_n / A``, the smooth
  switch on with the normal contact: zero out of contact (no jump at the first touch), ``m k p / p_on`` at
  light pressure, i.e. Coulomb with ``mu = m k / p_on``, and the full ``m k`` once ``p >> p_on``. ``p_on``
  (``Tresca(onset_pressure=...)`` [Pa]) defaults to ``k`` itself: then light contacts are Coulomb with
  ``mu = m``, the shape of Wanheim, Bay & Petersen's general friction model (Wear 28 (1974) 251).

Source: the friction factor of metal forming, Schey, *Tribology in Metalworking* (1983), and Avitzur's upper
bound analyses; valid at the high pressures of bulk forging, ``p`` near or above the flow stress, where
Coulomb's ``mu p`` would exceed what the workpiece can carry. Needs a plastic material model (a finite flow
stress). Limits: ``p_on -> inf`` with ``m k / p_on = mu`` fixed is :class:`Coulomb`; ``p_on -> 0`` is the
plain Tresca law ``m k A`` wherever pressed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from jaxforge.contact.base import (
    FrictionLaw,
    contact_area,
    pressure_switch,
    register_friction_law,
    smooth_sticking_limit,
)


def shear_yield(ctx):
    """``k = sigma_f / sqrt(3)`` [Pa] of each particle (von Mises), from the material model's flow stress."""
    return ctx.model.flow_stress(ctx.eps_p, ctx.mat) / math.sqrt(3.0)


@register_friction_law
@dataclass(frozen=True)
class Tresca(FrictionLaw):
    """``m k A tanh(p / p_on)`` under the smooth sticking cap; ``onset_pressure`` ``p_on`` [Pa], ``None``: ``k``."""

    name: ClassVar[str] = "tresca"
    uses_context: ClassVar[bool] = True
    onset_pressure: float | None = None

    def __post_init__(self):
        if self.onset_pressure is not None and not float(self.onset_pressure) > 0.0:
            raise ValueError(f"Tresca friction: onset_pressure={self.onset_pressure} Pa must be > 0")

    def magnitude(self, mu, fn, vt_mag, mass, dt, ctx):
        k, area = shear_yield(ctx), contact_area(ctx)
        onset = k if self.onset_pressure is None else self.onset_pressure
        return smooth_sticking_limit(mu * k * area * pressure_switch(fn, area, onset), mass, vt_mag, dt)
