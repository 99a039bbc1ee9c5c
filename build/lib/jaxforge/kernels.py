"""C2 smoothing kernels with compact support of radius ``2h``, chosen by name.

Every kernel is a pair of pure functions of the distance ``r`` and smoothing length ``h``:
``w(r, h, dim)`` and its radial derivative ``dw(r, h, dim)`` (``dW/dr``). Both are zero for
``r >= 2h``. The normalisation makes ``sum_b V_b W(r_ab) = 1`` on a fine lattice.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax.numpy as jnp


class Kernel(NamedTuple):
    """A smoothing kernel: value ``w(r, h, dim)`` and radial derivative ``dw(r, h, dim)``."""

    name: str
    w: Callable
    dw: Callable
    support: float  # support radius in units of h


def _cubic_norm(dim: int) -> float:
    return {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi}[dim]


def _cubic_w(r, h, dim):
    q = r / h
    a = _cubic_norm(dim) / h**dim
    inner = 1.0 - 1.5 * q**2 + 0.75 * q**3
    outer = 0.25 * jnp.clip(2.0 - q, 0.0, None) ** 3
    return a * jnp.where(q < 1.0, inner, outer)


def _cubic_dw(r, h, dim):
    q = r / h
    a = _cubic_norm(dim) / h ** (dim + 1)
    inner = -3.0 * q + 2.25 * q**2
    outer = -0.75 * jnp.clip(2.0 - q, 0.0, None) ** 2
    return a * jnp.where(q < 1.0, inner, outer)


def _wendland_norm(dim: int) -> float:
    # Wendland C2 written with support 2h: W = a (1 - q/2)^4 (2q + 1).
    return {2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)}[dim]


def _wendland_w(r, h, dim):
    q = r / h
    a = _wendland_norm(dim) / h**dim
    t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
    return a * t**4 * (2.0 * q + 1.0)


def _wendland_dw(r, h, dim):
    q = r / h
    a = _wendland_norm(dim) / h ** (dim + 1)
    t = jnp.clip(1.0 - 0.5 * q, 0.0, None)
    return a * (-5.0 * q) * t**3


KERNELS: dict[str, Kernel] = {
    "cubic_spline": Kernel("cubic_spline", _cubic_w, _cubic_dw, 2.0),
    "wendland_c2": Kernel("wendland_c2", _wendland_w, _wendland_dw, 2.0),
}


def get_kernel(name: str) -> Kernel:
    """Return the kernel registered under ``name``; unknown names list the known ones."""
    try:
        return KERNELS[name]
    except KeyError:
        raise ValueError(f"unknown kernel {name!r}; known kernels: {sorted(KERNELS)}") from None
