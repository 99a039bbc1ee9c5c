"""Traced parameters: every physical constant, the time step and the dies' parameters (:class:`Params`).
Differentiable and vmappable without recompiling."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from jaxforge.materials import Material


class Params(NamedTuple):
    """Traced parameters.

    Attributes:
        material: :class:`Material` (or a material model's own constants type, e.g.
            :class:`jaxforge.materials.JohnsonCookConstants`), each constant of shape ``(n_materials,)`` indexed by ``State.material_id``.
        h: smoothing length [m]. dx: particle spacing [m] (contact radius ``dx/2``, artificial-stress ``W(dx)``).
        dt: time step [s]. gravity: ``(dim,)`` [m/s^2].
        alpha, beta: Monaghan artificial viscosity coefficients.
        art_eps, art_n: Monaghan/Gray artificial stress coefficient and exponent.
        contact_stiffness: die penalty stiffness as a multiple of ``m (c_L / dx)^2``.
        contact_damping: die contact damping ratio.
        dies: one parameter set per die in ``Config.dies``, of its motion's ``Params`` type
            (:meth:`jaxforge.model.DieSpec.make_params`).
        delta: density-diffusion coefficient (:class:`jaxforge.terms.DensityDiffusion`).
    """

    material: Material
    h: jnp.ndarray
    dx: jnp.ndarray
    dt: jnp.ndarray
    gravity: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    art_eps: jnp.ndarray
    art_n: jnp.ndarray
    contact_stiffness: jnp.ndarray
    contact_damping: jnp.ndarray
    dies: tuple
    delta: jnp.ndarray


def make_params(
    *,
    material: Material,
    dx: float,
    dt: float,
    dim: int,
    h_factor: float = 1.3,
    gravity=None,
    alpha: float = 1.0,
    beta: float = 1.0,
    art_eps: float = 0.3,
    art_n: float = 4.0,
    contact_stiffness: float = 1.0,
    contact_damping: float = 0.5,
    dies: tuple = (),
    delta: float = 0.1,
) -> Params:
    """Params with the usual defaults: ``h = h_factor * dx``, no gravity, alpha = beta = 1."""
    mat = type(material)(*(jnp.atleast_1d(jnp.asarray(c, dtype=float)) for c in material))
    return Params(
        material=mat,
        h=jnp.asarray(h_factor * dx, dtype=float),
        dx=jnp.asarray(dx, dtype=float),
        dt=jnp.asarray(dt, dtype=float),
        gravity=jnp.zeros(dim) if gravity is None else jnp.asarray(gravity, dtype=float),
        alpha=jnp.asarray(alpha, dtype=float),
        beta=jnp.asarray(beta, dtype=float),
        art_eps=jnp.asarray(art_eps, dtype=float),
        art_n=jnp.asarray(art_n, dtype=float),
        contact_stiffness=jnp.asarray(contact_stiffness, dtype=float),
        contact_damping=jnp.asarray(contact_damping, dtype=float),
        dies=tuple(dies),
        delta=jnp.asarray(delta, dtype=float),
    )


def material_columns(params: Params, material_id):
    """The material constants of each particle (one row per particle), of the constants' own type."""
    m = params.material
    return type(m)(*(c[material_id] for c in m))


__all__ = ["Params", "make_params", "material_columns"]
