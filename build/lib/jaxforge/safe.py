"""Gradient-safe elementary operations (the double-``where`` pattern).

``sqrt`` and division are finite in value *and* derivative at zero arguments, so coincident
particles, padded neighbour slots and stress-free particles give zero rather than NaN gradients.
"""

from __future__ import annotations

import jax.numpy as jnp


def safe_sqrt(x):
    """``sqrt(x)`` for ``x > 0``, else 0, with a zero (not infinite) derivative at 0."""
    ok = x > 0.0
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def safe_norm(v, axis: int = -1, keepdims: bool = False):
    """Euclidean norm with a zero derivative at the zero vector."""
    return safe_sqrt(jnp.sum(v * v, axis=axis, keepdims=keepdims))


def safe_div(a, b):
    """``a / b`` where ``b != 0``, else 0, without NaN derivatives."""
    ok = b != 0.0
    return jnp.where(ok, a / jnp.where(ok, b, 1.0), 0.0)


def soft_ramp(x, w):
    """``max(x, 0)`` with its corner rounded over ``w > 0``: 0 for ``x <= 0``, ``x^2 / (2 w)`` up to ``w``,
    ``x - w / 2`` beyond; continuous with its slope, which rises linearly from 0 to 1 over ``w``."""
    d = jnp.maximum(x, 0.0)
    return jnp.where(d < w, 0.5 * d * d / w, d - 0.5 * w)


def soft_ramp_integral(x, w):
    """``integral_0^x soft_ramp(s, w) ds``: ``x^3 / (6 w)`` up to ``w``, ``(x^2 - w x) / 2 + w^2 / 6`` beyond."""
    d = jnp.maximum(x, 0.0)
    return jnp.where(d < w, d**3 / (6.0 * w), 0.5 * (d * d - w * d) + w * w / 6.0)


def smooth_step(u):
    """0 for ``u <= -1``, 1 for ``u >= 1``, and between them the quintic ``6 t^5 - 15 t^4 + 10 t^3``,
    ``t = (u + 1) / 2``: a step with two continuous derivatives and no tails, exactly 0 and 1 outside ``[-1, 1]``."""
    t = jnp.clip(0.5 * (u + 1.0), 0.0, 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)
