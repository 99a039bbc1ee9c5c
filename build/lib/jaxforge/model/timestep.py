"""The explicit time step's bounds as formulas of the inputs: what a scene needs to choose its step before a
state exists (the state's own bound, with its accelerations, is :func:`jaxforge.solver.stable_dt`)."""

from __future__ import annotations

import jax.numpy as jnp

from jaxforge.materials import Material, p_wave_speed

COURANT = 0.3
CONTACT_OMEGA_DT = 0.5


def scene_dt(material: Material, h: float, dx: float, *, speed: float = 0.0, contact: bool = True) -> float:
    """A time step 10 % inside the stable step's speed bound ``C h / (c_L + speed)`` (and the contact bound
    ``0.5 dx / c_L`` when the scene has dies); ``speed`` is the largest particle or die speed expected."""
    c_l = float(jnp.max(p_wave_speed(material.K, material.G, material.rho0)))
    bound = COURANT * h / (c_l + speed)
    if contact:
        bound = min(bound, CONTACT_OMEGA_DT * dx / c_l)
    return 0.9 * bound


__all__ = ["COURANT", "CONTACT_OMEGA_DT", "scene_dt"]
