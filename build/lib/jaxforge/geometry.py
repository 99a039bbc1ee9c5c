"""Rigid die shapes as signed-distance functions (SDF): negative inside the solid die.

Shapes are frozen (hashable) dataclasses, so they are static configuration. Each has
``sdf(p)`` for one point ``p`` of shape ``(dim,)``; callers ``vmap`` it. Dies translate, so a die
at offset ``d`` has distance ``shape.sdf(p - d)``. 2D: :class:`Box`, :class:`Polygon`; 3D: :class:`Box`,
:class:`Cylinder`; both: :class:`Union`, :class:`Difference`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np

from jaxforge.safe import safe_norm


class Shape:
    dim: int

    def sdf(self, p):
        raise NotImplementedError

    def normal(self, p):
        """Outward unit normal of the die surface nearest ``p`` (the SDF gradient)."""
        g = jax.grad(self.sdf)(p)
        return g / jnp.maximum(safe_norm(g), 1e-30)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box ``(lo, hi)`` of the solid."""
        raise NotImplementedError


def _box_sdf(q):
    outside = safe_norm(jnp.maximum(q, 0.0))
    inside = jnp.minimum(jnp.max(q), 0.0)
    return outside + inside


@dataclass(frozen=True)
class Box(Shape):
    """Axis-aligned box from corner ``lo`` to corner ``hi`` (2D or 3D)."""

    lo: tuple[float, ...]
    hi: tuple[float, ...]

    def __post_init__(self):
        if len(self.lo) != len(self.hi) or len(self.lo) not in (2, 3):
            raise ValueError(f"Box needs two corners of equal dimension 2 or 3, got lo={self.lo}, hi={self.hi}")
        if not all(h > l for l, h in zip(self.lo, self.hi)):
            raise ValueError(f"Box corner hi={self.hi} must exceed lo={self.lo} in every coordinate")

    @property
    def dim(self) -> int:
        return len(self.lo)

    def sdf(self, p):
        lo, hi = jnp.asarray(self.lo, p.dtype), jnp.asarray(self.hi, p.dtype)
        return _box_sdf(jnp.abs(p - 0.5 * (lo + hi)) - 0.5 * (hi - lo))

    def bounds(self):
        return np.asarray(self.lo, float), np.asarray(self.hi, float)


@dataclass(frozen=True)
class Polygon(Shape):
    """Simple closed 2D polygon given by its vertices (either orientation); the inside is solid."""

    vertices: tuple[tuple[float, float], ...]

    def __post_init__(self):
        v = np.asarray(self.vertices, float)
        if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
            raise ValueError(f"Polygon needs at least 3 vertices (x, y), got shape {v.shape}")

    dim = 2

    def sdf(self, p):
        v = jnp.asarray(self.vertices, p.dtype)
        w = jnp.roll(v, -1, axis=0)
        e = w - v
        pv = p - v
        t = jnp.clip(jnp.sum(pv * e, -1) / jnp.sum(e * e, -1), 0.0, 1.0)
        dist = jnp.min(safe_norm(pv - t[:, None] * e))
        # Crossing number decides inside/outside.
        crosses = ((v[:, 1] > p[1]) != (w[:, 1] > p[1])) & (
            p[0] < (w[:, 0] - v[:, 0]) * (p[1] - v[:, 1]) / (w[:, 1] - v[:, 1] + (w[:, 1] == v[:, 1])) + v[:, 0]
        )
        inside = jnp.sum(crosses) % 2 == 1
        return jnp.where(inside, -dist, dist)

    def bounds(self):
        v = np.asarray(self.vertices, float)
        return v.min(0), v.max(0)


@dataclass(frozen=True)
class Cylinder(Shape):
    """3D solid cylinder: ``center``, ``radius``, ``length`` along coordinate axis ``axis`` (0, 1 or 2)."""

    center: tuple[float, float, float]
    radius: float
    length: float
    axis: int = 2

    def __post_init__(self):
        if len(self.center) != 3 or self.axis not in (0, 1, 2):
            raise ValueError(f"Cylinder needs a 3D center and axis in (0, 1, 2), got {self.center}, {self.axis}")
        if self.radius <= 0 or self.length <= 0:
            raise ValueError(f"Cylinder radius={self.radius} and length={self.length} must be > 0")

    dim = 3

    def sdf(self, p):
        q = p - jnp.asarray(self.center, p.dtype)
        along = q[self.axis]
        perp = jnp.stack([q[i] for i in range(3) if i != self.axis])
        d = jnp.stack([safe_norm(perp) - self.radius, jnp.abs(along) - 0.5 * self.length])
        return _box_sdf(d)

    def bounds(self):
        c = np.asarray(self.center, float)
        ext = np.full(3, self.radius)
        ext[self.axis] = 0.5 * self.length
        return c - ext, c + ext


@dataclass(frozen=True)
class Union(Shape):
    """Union of shapes of one dimension."""

    parts: tuple[Shape, ...]

    def __post_init__(self):
        if not self.parts or len({s.dim for s in self.parts}) != 1:
            raise ValueError("Union needs at least one shape, all of the same dimension")

    @property
    def dim(self) -> int:
        return self.parts[0].dim

    def sdf(self, p):
        return jnp.min(jnp.stack([s.sdf(p) for s in self.parts]))

    def bounds(self):
        b = [s.bounds() for s in self.parts]
        return np.min([lo for lo, _ in b], 0), np.max([hi for _, hi in b], 0)


@dataclass(frozen=True)
class Difference(Shape):
    """``base`` with ``cut`` removed: a die block with a cavity."""

    base: Shape
    cut: Shape

    def __post_init__(self):
        if self.base.dim != self.cut.dim:
            raise ValueError("Difference needs shapes of the same dimension")

    @property
    def dim(self) -> int:
        return self.base.dim

    def sdf(self, p):
        return jnp.maximum(self.base.sdf(p), -self.cut.sdf(p))

    def bounds(self):
        return self.base.bounds()


@functools.lru_cache(maxsize=None)
def batched_sdf(shape: Shape):
    """``shape``'s signed distance over a batch of points ``(n, dim)``, jitted once per shape (and batch size)."""
    return jax.jit(jax.vmap(shape.sdf))
