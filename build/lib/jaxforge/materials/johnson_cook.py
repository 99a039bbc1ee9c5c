"""Johnson-Cook flow stress (Johnson & Cook 1983, 7th Int. Symp. on Ballistics, The Hague, pp. 541-547):

``sigma = (A + B eps^n) (1 + C ln(rate / rate0)) (1 - T*^m)``, ``T* = (T - T_room) / (T_melt - T_room)``

clamped to ``0 <= T* <= 1`` (no hardening below ``T_room``; zero strength at the melting point). Units: SI,
temperatures in K. Regularised at zero strain and rate as :mod:`jaxforge.materials.flow` says (``eps_min``,
``rate_min``); the rate factor stays positive down to the floor (:meth:`JohnsonCookConstants.validate`).
Valid for the temperatures of the fit, ``[T_fit_lo, T_fit_hi]``, which the constants carry; JC fits are
usually made from ``T_room`` upward, at rates from about ``rate0``. With ``C = 0``, ``n = 1`` and no thermal
softening (``T = T_room``) it is linear hardening ``A + B eps`` (:class:`~jaxforge.materials.LinearHardening`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxforge.materials.base import register_material_model
from jaxforge.materials.flow import FlowLaw, check, check_finite, check_thermal, floor, safe_pow


class JohnsonCookConstants(NamedTuple):
    """Johnson-Cook constants (SI; temperatures in K). ``K``, ``G``, ``rho0``: the EOS and Jaumann rate's
    bulk and shear moduli [Pa] and reference density [kg/m^3]."""

    K: jnp.ndarray
    G: jnp.ndarray
    rho0: jnp.ndarray
    A: jnp.ndarray  # initial yield stress [Pa]
    B: jnp.ndarray  # hardening modulus [Pa]
    n: jnp.ndarray  # hardening exponent [1]
    C: jnp.ndarray  # strain-rate coefficient [1]
    m: jnp.ndarray  # thermal-softening exponent [1]
    rate0: jnp.ndarray  # reference strain rate [1/s]
    T_room: jnp.ndarray  # [K]
    T_melt: jnp.ndarray  # [K]
    T0: jnp.ndarray  # initial blank temperature [K]
    T_fit_lo: jnp.ndarray  # fitted temperature range [K]
    T_fit_hi: jnp.ndarray
    beta: jnp.ndarray  # Taylor-Quinney coefficient [1]
    c: jnp.ndarray  # specific heat capacity [J/(kg K)]
    rate_min: jnp.ndarray  # strain-rate floor [1/s]
    eps_min: jnp.ndarray  # strain floor [1]

    MODEL = "johnson_cook"
    UNITS = {
        "K": "Pa", "G": "Pa", "rho0": "kg/m^3", "A": "Pa", "B": "Pa", "n": "1", "C": "1", "m": "1",
        "rate0": "1/s", "T_room": "K", "T_melt": "K", "T0": "K", "T_fit_lo": "K", "T_fit_hi": "K", "beta": "1",
        "c": "J/(kg K)", "rate_min": "1/s", "eps_min": "1",
    }  # fmt: skip

    @classmethod
    def make(cls, *, E, nu, rho0, A, B, n, C, m, rate0, T_room, T_melt, T0, T_fit_lo=None, T_fit_hi=None,
             beta=0.9, c, rate_min=1e-6, eps_min=1e-6):  # fmt: skip
        """From Young's modulus and Poisson ratio; the fitted range defaults to ``[T_room, T_melt]``."""
        return cls(
            K=E / (3.0 * (1.0 - 2.0 * nu)), G=E / (2.0 * (1.0 + nu)), rho0=rho0, A=A, B=B, n=n, C=C, m=m,
            rate0=rate0, T_room=T_room, T_melt=T_melt, T0=T0, T_fit_lo=T_room if T_fit_lo is None else T_fit_lo,
            T_fit_hi=T_melt if T_fit_hi is None else T_fit_hi, beta=beta, c=c, rate_min=rate_min, eps_min=eps_min,
        )  # fmt: skip

    def scaled(self, factor: float) -> "JohnsonCookConstants":
        """Moduli and stresses (``K, G, A, B``) times ``factor``, and the heat capacity ``c`` too, so that a
        scaled run heats up as the unscaled one per unit strain."""
        f = factor
        return self._replace(K=self.K * f, G=self.G * f, A=self.A * f, B=self.B * f, c=self.c * f)

    def units(self) -> dict:
        return dict(self.UNITS)

    def validate(self) -> None:
        """One-line ``ValueError`` for a non-finite or out-of-range constant."""
        check_finite(self)
        t, f = "JohnsonCookConstants", lambda v: np.asarray(v, float).reshape(-1)
        check(f"{t}.A", self.A, bool(np.all(f(self.A) > 0)), "> 0 Pa")
        check(f"{t}.B", self.B, bool(np.all(f(self.B) >= 0)), ">= 0 Pa")
        check(f"{t}.n", self.n, bool(np.all(f(self.n) >= 0)), ">= 0")
        check(f"{t}.C", self.C, bool(np.all(f(self.C) >= 0)), ">= 0 (a negative rate coefficient softens with rate)")
        check(f"{t}.m", self.m, bool(np.all(f(self.m) > 0)), "> 0")
        check(f"{t}.rate0", self.rate0, bool(np.all(f(self.rate0) > 0)), "> 0 1/s")
        check(f"{t}.T_room", self.T_room, bool(np.all(f(self.T_room) > 0)), "> 0 K")
        check(f"{t}.T_melt", self.T_melt, bool(np.all(f(self.T_melt) > f(self.T_room))), "> T_room")
        check_thermal(self)
        small_n = f(self.n) < 1.0
        check(f"{t}.eps_min", self.eps_min, bool(np.all(~small_n | (f(self.eps_min) > 0))), "> 0 when n < 1")
        factor = 1.0 + f(self.C) * np.log(f(self.rate_min) / f(self.rate0))
        check(f"{t}.rate_min", self.rate_min, bool(np.all(factor > 0)), "1 + C ln(rate_min / rate0) > 0")


@register_material_model
@dataclass(frozen=True)
class JohnsonCook(FlowLaw):
    """Johnson-Cook flow stress with the rate-dependent return and adiabatic heating of
    :mod:`jaxforge.materials.flow`; constants :class:`JohnsonCookConstants`."""

    name: ClassVar[str] = "johnson_cook"
    stress_constants: ClassVar[tuple[str, ...]] = ("A", "B")
    Constants: ClassVar[type] = JohnsonCookConstants

    def sigma(self, eps, rate, T, mat):
        hardening = mat.A + mat.B * safe_pow(floor(eps, mat.eps_min), mat.n)
        rate_factor = 1.0 + mat.C * jnp.log(floor(rate, mat.rate_min) / mat.rate0)
        t_star = jnp.clip((T - mat.T_room) / (mat.T_melt - mat.T_room), 0.0, 1.0)
        return hardening * rate_factor * (1.0 - safe_pow(t_star, mat.m))

    def reference_rate(self, mat):
        return mat.rate0
