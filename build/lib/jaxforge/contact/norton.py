"""Norton (viscoplastic) friction: ``tau = -alpha K |dv|^(p-1) dv``, a shear stress that grows with the slip
speed as a power.

Per particle ``f_t = alpha K |dv|^p A chi`` [N] opposing the slip ``dv`` (the tangential velocity relative
to the die [m/s]), capped smoothly by the force that stops the slip within the step
(:func:`~jaxforge.contact.base.smooth_sticking_limit`):

* ``alpha`` the die's ``friction`` coefficient (dimensionless);
* ``K`` the consistency [Pa (s/m)^p] and ``p`` the sensitivity (dimensionless, ``0 < p <= 1``), settings
  (``Norton(consistency=..., sensitivity=...)``), usually the workpiece's Norton-Hoff constants (flow stress
  ``K (sqrt(3) eps_dot)^p``) with ``p`` its strain-rate sensitivity, 0.1 to 0.2 for hot steel;
* ``A = dx^(dim-1)`` [m^2] the particle's contact area (2D: per metre of depth), and ``chi = tanh(p_c / p_on)``
  the switch on with the normal contact (:func:`~jaxforge.contact.base.pressure_switch`, ``p_c = f_n / A``;
  ``onset_pressure`` [Pa], ``None``: ``k = sigma_f / sqrt(3)`` of the material model, as in
  :mod:`~jaxforge.contact.tresca`).

``|dv|^p`` is written ``|dv| (|dv|^2 + v_0^2)^((p-1)/2)`` with ``v_0`` (``slip_floor`` [m/s], default
1e-6) so that its derivative stays finite at zero slip for ``p < 1``; it is the power law once
``|dv| >> v_0``. Source: the viscoplastic friction law of the Forge codes, Chenot & Bay, J. Mater. Process.
Technol. 80-81 (1998) 93 (and Fourment, Chenot & Mocellin, Int. J. Numer. Methods Eng. 46 (1999) 1435); valid
for hot forging with a lubricant or oxide layer that shears viscously. Limits: ``p = 1`` is linear viscous
friction ``alpha K A |dv|``; ``p -> 0`` is a constant shear ``alpha K``, the Tresca law with ``m k = alpha K``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from jaxforge.contact.base import (
    FrictionLaw,
    contact_area,
    pressure_switch,
    register_friction_law,
    smooth_sticking_limit,
)
from jaxforge.contact.tresca import shear_yield


@register_friction_law
@dataclass(frozen=True)
class Norton(FrictionLaw):
    """``alpha K |dv|^p A tanh(p_c / p_on)`` under the smooth sticking cap (see the module docstring)."""

    name: ClassVar[str] = "norton"
    uses_context: ClassVar[bool] = True
    consistency: float = 1e5
    sensitivity: float = 0.15
    onset_pressure: float | None = None
    slip_floor: float = 1e-6

    def __post_init__(self):
        if not float(self.consistency) >= 0.0:
            raise ValueError(f"Norton friction: consistency K={self.consistency} Pa (s/m)^p must be >= 0")
        if not 0.0 < float(self.sensitivity) <= 1.0:
            raise ValueError(f"Norton friction: sensitivity p={self.sensitivity} must satisfy 0 < p <= 1")
        if not float(self.slip_floor) > 0.0:
            raise ValueError(f"Norton friction: slip_floor={self.slip_floor} m/s must be > 0")
        if self.onset_pressure is not None and not float(self.onset_pressure) > 0.0:
            raise ValueError(f"Norton friction: onset_pressure={self.onset_pressure} Pa must be > 0")

    def magnitude(self, mu, fn, vt_mag, mass, dt, ctx):
        area = contact_area(ctx)
        onset = shear_yield(ctx) if self.onset_pressure is None else self.onset_pressure
        power = vt_mag * (vt_mag**2 + self.slip_floor**2) ** (0.5 * (self.sensitivity - 1.0))
        slide = mu * self.consistency * power * area * pressure_switch(fn, area, onset)
        return smooth_sticking_limit(slide, mass, vt_mag, dt)
