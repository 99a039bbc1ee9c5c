"""Von Mises plasticity with linear isotropic hardening, ``sigma_y + H eps_p`` (the paper's model), integrated
by Wilkins' radial return (:func:`jaxforge.physics.radial_return`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from jaxforge import physics
from jaxforge.materials.base import MaterialModel, register_material_model


@register_material_model
@dataclass(frozen=True)
class LinearHardening(MaterialModel):
    """Yield stress ``sigma_y + H eps_p``; ``H = 0`` is perfect plasticity."""

    name: ClassVar[str] = "linear_hardening"

    def return_map(self, S_trial, eps_p, mat, dt, history):
        S, eps_p = physics.radial_return(S_trial, eps_p, mat.G, mat.sigma_y, mat.H)
        return S, eps_p, history

    def flow_stress(self, eps_p, mat):
        return mat.sigma_y + mat.H * eps_p

    def mean_flow_stress(self, eps0, eps1, mat):
        return mat.sigma_y + mat.H * 0.5 * (eps0 + eps1)

    def plastic_work(self, eps_p, mat):
        return mat.sigma_y * eps_p + 0.5 * mat.H * eps_p**2
