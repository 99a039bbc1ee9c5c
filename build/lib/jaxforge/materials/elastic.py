"""Hooke's law alone: a material that never yields (the rubber rings, the oscillating plate)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import jax.numpy as jnp

from jaxforge.materials.base import MaterialModel, register_material_model


@register_material_model
@dataclass(frozen=True)
class Elastic(MaterialModel):
    """No yield: the trial stress is the stress, the plastic strain stays as it is."""

    name: ClassVar[str] = "elastic"
    plastic: ClassVar[bool] = False

    def return_map(self, S_trial, eps_p, mat, dt, history):
        return S_trial, eps_p, history

    def flow_stress(self, eps_p, mat):
        return jnp.full_like(eps_p, jnp.inf)

    def mean_flow_stress(self, eps0, eps1, mat):
        return jnp.zeros_like(eps0)

    def plastic_work(self, eps_p, mat):
        return jnp.zeros_like(eps_p)
