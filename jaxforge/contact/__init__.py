"""Contact between workpiece particles and rigid signed-distance dies: a normal law and a friction law.

The protocols, registries and :func:`die_contact` are in :mod:`jaxforge.contact.base` (its docstring describes
them); each law is one file, registered by name:

* normal laws: :class:`Penalty` (``"penalty"``, the default: spring and dashpot), :class:`HuntCrossley`
  (``"hunt_crossley"``: damping that grows with the penetration, no jump at the first touch),
  :class:`SmoothPenalty` (``"smooth_penalty"``: spring and dashpot switched on over a stated width);
* friction laws: :class:`Coulomb` (``"coulomb"``, the default: ``min(mu f_n, m |v_t| / dt)``),
  :class:`RegularisedCoulomb` (``"regularised_coulomb"``: ``mu f_n tanh(|v_t| / v_eps)``), :class:`Tresca`
  (``"tresca"``: shear factor ``m k``), :class:`Norton` (``"norton"``: viscoplastic ``alpha K |dv|^p``); the
  last three cap their force smoothly (:func:`smooth_sticking_limit`).
"""

from jaxforge.contact.base import (
    CONTACT_LAWS,
    FRICTION_LAWS,
    ContactLaw,
    ContactResult,
    FrictionContext,
    FrictionLaw,
    contact_area,
    die_contact,
    die_surface,
    friction_context,
    get_contact_law,
    get_friction_law,
    pressure_switch,
    register_contact_law,
    register_friction_law,
    smooth_sticking_limit,
    sticking_limit,
)
from jaxforge.contact.coulomb import Coulomb
from jaxforge.contact.hunt_crossley import HuntCrossley
from jaxforge.contact.norton import Norton
from jaxforge.contact.penalty import Penalty
from jaxforge.contact.regularised_coulomb import RegularisedCoulomb
from jaxforge.contact.smooth_penalty import SmoothPenalty
from jaxforge.contact.tresca import Tresca

__all__ = [
    "CONTACT_LAWS",
    "FRICTION_LAWS",
    "ContactLaw",
    "ContactResult",
    "FrictionContext",
    "FrictionLaw",
    "Coulomb",
    "HuntCrossley",
    "Norton",
    "Penalty",
    "RegularisedCoulomb",
    "SmoothPenalty",
    "Tresca",
    "contact_area",
    "die_contact",
    "die_surface",
    "friction_context",
    "get_contact_law",
    "get_friction_law",
    "pressure_switch",
    "register_contact_law",
    "register_friction_law",
    "smooth_sticking_limit",
    "sticking_limit",
]
