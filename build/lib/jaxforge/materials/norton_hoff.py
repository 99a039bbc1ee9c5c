"""Norton-Hoff viscoplasticity (N. J. Hoff, "Approximate analysis of structures in the presence of moderately
large creep deformations", Q. Appl. Math. 12 (1954) 49; the form of the forging codes, e.g. Forge):

``s = 2 K (sqrt(3) rate)^(m-1) epsdot``, ``K = K0 (eps0 + eps)^n exp(beta_T / T)``

``s`` the deviatoric stress, ``epsdot`` the deviatoric (plastic) strain-rate tensor, ``rate`` its equivalent
``sqrt(2/3 epsdot:epsdot)``, ``m`` the rate sensitivity (0 < m <= 1), ``K`` the consistency [Pa s^m] with strain
hardening ``n`` and an Arrhenius-like temperature term (``T`` in K). Taking the von Mises norm, the
equivalent stress is ``sigma = sqrt(3)^(m+1) K rate^m``: the flow law this model integrates (with the elastic
predictor of :mod:`jaxforge.materials.flow`, so elastic-viscoplastic). ``rate`` is floored at ``rate_min`` as
that module says (``rate^m`` with ``m < 1`` is singular at zero rate): a particle whose stress is below
``sigma(rate_min)`` stays elastic. ``eps`` is floored at ``eps_min`` (for ``n > 0`` with ``eps0 = 0``).

No coefficient set for this law is shipped in :mod:`jaxforge.materials.library` (none could be checked for
this work).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxforge.materials.base import register_material_model
from jaxforge.materials.flow import FlowLaw, check, check_finite, check_thermal, floor, safe_pow


class NortonHoffConstants(NamedTuple):
    """Norton-Hoff constants; ``K``, ``G`` [Pa], ``rho0`` [kg/m^3] for the EOS and Jaumann rate (``K`` is the
    bulk modulus: the consistency is ``K0``)."""

    K: jnp.ndarray
    G: jnp.ndarray
    rho0: jnp.ndarray
    K0: jnp.ndarray  # consistency [Pa s^m]
    m: jnp.ndarray  # rate sensitivity [1]
    n: jnp.ndarray  # strain-hardening exponent [1]
    eps0: jnp.ndarray  # strain offset [1]
    beta_T: jnp.ndarray  # temperature coefficient [K]
    T0: jnp.ndarray  # [K]
    T_fit_lo: jnp.ndarray  # [K]
    T_fit_hi: jnp.ndarray  # [K]
    beta: jnp.ndarray  # Taylor-Quinney [1]
    c: jnp.ndarray  # [J/(kg K)]
    rate_min: jnp.ndarray  # [1/s]
    eps_min: jnp.ndarray  # [1]

    MODEL = "norton_hoff"
    UNITS = {
        "K": "Pa", "G": "Pa", "rho0": "kg/m^3", "K0": "Pa s^m", "m": "1", "n": "1", "eps0": "1", "beta_T": "K",
        "T0": "K", "T_fit_lo": "K", "T_fit_hi": "K", "beta": "1", "c": "J/(kg K)", "rate_min": "1/s",
        "eps_min": "1",
    }  # fmt: skip

    @classmethod
    def make(cls, *, E, nu, rho0, K0, m, n=0.0, eps0=0.0, beta_T=0.0, T0, T_fit_lo, T_fit_hi, beta=0.9, c,
             rate_min=1e-6, eps_min=1e-6):  # fmt: skip
        return cls(
            K=E / (3.0 * (1.0 - 2.0 * nu)), G=E / (2.0 * (1.0 + nu)), rho0=rho0, K0=K0, m=m, n=n, eps0=eps0,
            beta_T=beta_T, T0=T0, T_fit_lo=T_fit_lo, T_fit_hi=T_fit_hi, beta=beta, c=c, rate_min=rate_min,
            eps_min=eps_min,
        )  # fmt: skip

    def scaled(self, factor: float) -> "NortonHoffConstants":
        """``K, G, K0`` and the heat capacity ``c`` times ``factor`` (heating per unit strain unchanged)."""
        return self._replace(K=self.K * factor, G=self.G * factor, K0=self.K0 * factor, c=self.c * factor)

    def units(self) -> dict:
        return dict(self.UNITS)

    def validate(self) -> None:
        """One-line ``ValueError`` for a non-finite or out-of-range constant."""
        check_finite(self)
        t, f = "NortonHoffConstants", lambda v: np.asarray(v, float).reshape(-1)
        check(f"{t}.K0", self.K0, bool(np.all(f(self.K0) > 0)), "> 0 Pa s^m")
        check(f"{t}.m", self.m, bool(np.all((f(self.m) > 0) & (f(self.m) <= 1))), "0 < m <= 1 (rate sensitivity)")
        check(f"{t}.n", self.n, bool(np.all(f(self.n) >= 0)), ">= 0")
        check(f"{t}.eps0", self.eps0, bool(np.all(f(self.eps0) >= 0)), ">= 0")
        check_thermal(self)
        needs = (f(self.n) > 0) & (f(self.eps0) == 0)
        check(f"{t}.eps_min", self.eps_min, bool(np.all(~needs | (f(self.eps_min) > 0))), "> 0 when n > 0 and eps0 = 0")


@register_material_model
@dataclass(frozen=True)
class NortonHoff(FlowLaw):
    """Norton-Hoff viscoplasticity with the rate-dependent return and adiabatic heating of
    :mod:`jaxforge.materials.flow`; constants :class:`NortonHoffConstants`."""

    name: ClassVar[str] = "norton_hoff"
    stress_constants: ClassVar[tuple[str, ...]] = ("K0",)
    Constants: ClassVar[type] = NortonHoffConstants

    def consistency(self, eps, T, mat):
        return mat.K0 * safe_pow(mat.eps0 + floor(eps, mat.eps_min), mat.n) * jnp.exp(mat.beta_T / T)

    def sigma(self, eps, rate, T, mat):
        return jnp.sqrt(3.0) ** (mat.m + 1.0) * self.consistency(eps, T, mat) * floor(rate, mat.rate_min) ** mat.m
