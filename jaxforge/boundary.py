"""Die ghost particles and density diffusion: the two terms that keep the stress field smooth where a
workpiece flows plastically against a die.

**Ghosts** (``Config.die_ghosts``). A particle near a die has only half a kernel: its velocity gradient,
density rate and stress divergence are sums over a truncated neighbourhood. In plastic flow against a die
this leaves alternating tensile and compressive rows next to the die; the tensile ones pair up (the SPH
tensile instability) and the force drops. Every particle ``b`` within the kernel support of a die gets a
mirror image across that die's surface (its nearest die): position ``x_b - 2 phi_b n_b``, velocity reflected
in the die's frame (free slip: the normal component reversed, the tangential kept), deviatoric stress
``M S_b M`` with the reflection ``M = I - 2 n n^T``, and the same mass, density and pressure. A flat die's
image lattice continues the workpiece's lattice, so a particle near it sees a full neighbourhood.

For a plane, ``|x_a - x_b'| >= |x_a - x_b|`` when ``a`` and ``b`` are on the same side, so every image
within reach of ``a`` belongs to one of ``a``'s neighbours or to ``a`` itself: the images are found in the
neighbour list's slots plus one self slot, with no search of their own. The forces of the images on the
particles are part of each die's reaction, and their normal part is the normal force of Coulomb friction
(:func:`jaxforge.contact.die_contact`). The penalty contact stays in place behind them.

**Density diffusion** (``Config.density_diffusion``). The continuity equation has a zero-energy mode, a
density checkerboard, that plastic flow (whose volume change is elastic, 1e-3 of the strain) excites and
nothing restores; its pressure noise reaches the yield stress. Molteni & Colagrossi's (2009) term
``delta h c_0 sum_b 2 (rho_b - rho_a) (x_b - x_a) . grad_a W_ab / r_ab^2 V_b`` diffuses it. It is zero for
a uniform density, so it changes neither a homogeneous state nor the total mass rate beyond round-off (it
is antisymmetric in the pair).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxforge.safe import safe_div, safe_norm, safe_sqrt


class Ghosts(NamedTuple):
    """The die images seen by each particle: ``(N, K + 1)`` slots, the neighbour list's slots and a self slot.

    ``j``: the particle whose image sits in the slot; ``valid``: slot holds an image within the kernel
    support; ``rij = x_a - x_b'``, ``r`` and ``grad_w`` (with respect to ``x_a``) as in
    :class:`jaxforge.physics.Pairs`; ``normal`` ``(N, dim)`` and ``die`` ``(N, n_dies)`` (one-hot) of each
    particle's nearest die; ``reflect`` ``(N, dim, dim)``, its reflection ``I - 2 n n^T``.
    """

    j: jnp.ndarray
    valid: jnp.ndarray
    rij: jnp.ndarray
    r: jnp.ndarray
    grad_w: jnp.ndarray
    normal: jnp.ndarray
    die: jnp.ndarray
    reflect: jnp.ndarray


def _nearest_die(config, x, dies):
    """Signed distance, outward unit normal and one-hot index of each particle's nearest die."""
    phis, normals = [], []
    for k, spec in enumerate(config.dies):
        phi, grad = jax.vmap(jax.value_and_grad(spec.shape.sdf))(x - dies.offset[k])
        phis.append(phi)
        normals.append(safe_div(1.0, safe_norm(grad))[:, None] * grad)
    phi = jnp.stack(phis)
    die = jax.nn.one_hot(jnp.argmin(phi, 0), len(config.dies), dtype=x.dtype)
    return jnp.min(phi, 0), jnp.einsum("nk,knd->nd", die, jnp.stack(normals)), die


def ghosts(config, kernel, x, idx, h, dies) -> Ghosts:
    """The images of the particles ``x`` across their nearest die (``dies``: :class:`~jaxforge.model.DieState`)
    in the slots of the dense neighbour list ``idx``."""
    n, dim = x.shape
    phi, normal, die = _nearest_die(config, x, dies)
    image = x - 2.0 * phi[:, None] * normal
    slots = jnp.concatenate([idx, jnp.arange(n, dtype=idx.dtype)[:, None]], 1)
    real = slots < n
    j = jnp.where(real, slots, 0)
    near = (phi > 0.0) & (phi < 2.0 * h)
    rij = [jnp.where(real, x[:, i, None] - image[j, i], 0.0) for i in range(dim)]
    r = safe_sqrt(sum(c * c for c in rij))
    valid = real & near[j] & (r < 2.0 * h)
    dw_r = safe_div(jnp.where(valid, kernel.dw(r, h, dim), 0.0), r)
    reflect = jnp.eye(dim, dtype=x.dtype) - 2.0 * normal[:, :, None] * normal[:, None, :]
    return Ghosts(j, valid, jnp.stack(rij, -1), r, jnp.stack([dw_r * c for c in rij], -1), normal, die, reflect)


def image_velocity(g: Ghosts, v, dies):
    """Each particle's image velocity ``(N, dim)``: reflected in its die's frame (free slip)."""
    vd = g.die @ dies.velocity
    rel = v - vd
    return vd + rel - 2.0 * jnp.sum(rel * g.normal, -1, keepdims=True) * g.normal


def momentum(g: Ghosts, mass, rho, sigma, S, P, v, c, h, alpha, beta, dies, viscosity: bool):
    """Acceleration of each particle by the images ``(N, dim)``, and the force of each die's images on each
    particle ``(n_dies, N, dim)`` [N] (the die's reaction is minus its sum over particles).

    ``sigma`` is the particles' stress, ``S`` and ``P`` its deviator and pressure (the image's stress is
    ``M S M - P I``); with ``viscosity`` Monaghan's viscosity acts between a particle and approaching images.
    """
    dim = sigma.shape[-1]
    j = g.j
    A = sigma / (rho**2)[:, None, None]
    S_img = g.reflect @ S @ g.reflect
    A_img = (S_img - P[:, None, None] * jnp.eye(dim, dtype=S.dtype)) / (rho**2)[:, None, None]
    mb = mass[j] * g.valid
    grad = [g.grad_w[..., k] for k in range(dim)]
    pi = 0.0
    if viscosity:
        vi = image_velocity(g, v, dies)
        dv = [vi[:, i][j] - v[:, i, None] for i in range(dim)]
        vr = -sum(dv[i] * g.rij[..., i] for i in range(dim))
        mu = h * vr / (g.r**2 + 0.01 * h**2)
        c_ab = 0.5 * (c[:, None] + c[j])
        rho_ab = 0.5 * (rho[:, None] + rho[j])
        pi = jnp.where(g.valid & (vr < 0.0), (-alpha * c_ab * mu + beta * mu**2) / rho_ab, 0.0)
    slot = jnp.stack(
        [
            mb * (sum((A[:, i, k, None] + A_img[:, i, k][j]) * grad[k] for k in range(dim)) - pi * grad[i])
            for i in range(dim)
        ],
        -1,
    )
    acc = jnp.sum(slot, 1)
    per_die = jnp.einsum("n,nsd,nsk->knd", mass, slot, g.die[j])
    return acc, per_die


def rates(g: Ghosts, v, mass, rho, dies):
    """The images' part of the velocity gradient ``(N, dim, dim)`` and of the density rate ``(N,)``."""
    dim = v.shape[-1]
    vi = image_velocity(g, v, dies)
    dv = [vi[:, i][g.j] - v[:, i, None] for i in range(dim)]
    grad = [g.grad_w[..., k] for k in range(dim)]
    vb = (mass / rho)[g.j] * g.valid
    L = jnp.stack([jnp.stack([jnp.sum(vb * dv[i] * grad[k], 1) for k in range(dim)], -1) for i in range(dim)], -2)
    drho = -jnp.sum(mass[g.j] * g.valid * sum(dv[i] * grad[i] for i in range(dim)), 1)
    return L, drho


def density_diffusion(p, mass, rho, c, h, delta):
    """Molteni & Colagrossi's density diffusion rate ``(N,)`` over the pairs ``p`` (:class:`~jaxforge.physics.Pairs`)."""
    dim = p.rij.shape[-1]
    drho = rho[p.j] - rho[:, None]
    # (x_b - x_a) . grad_a W_ab, positive: the kernel decreases outwards.
    flux = -sum(p.rij[..., i] * p.grad_w[..., i] for i in range(dim))
    vb = (mass / rho)[p.j] * p.valid
    return delta * h * c * jnp.sum(vb * 2.0 * drho * flux / (p.r**2 + 0.01 * h**2), 1)
