"""Neighbour lists: allocated on the host (outside jit), updated inside the step, grown on overflow."""

from __future__ import annotations

import dataclasses
import functools

import jax.numpy as jnp
import numpy as np
from jax import lax

from jaxforge.jaxmd import partition, space
from jaxforge.model import Config, State


def neighbor_fn(config: Config, capacity_multiplier: float = 1.5):
    """The jax-md dense neighbour-list builder for ``config`` (positions relative to the domain corner)."""
    return _neighbor_fn(config.dim, config.domain, config.cutoff, config.skin, capacity_multiplier)


@functools.lru_cache(maxsize=None)
def _neighbor_fn(dim, domain, cutoff, skin, capacity_multiplier):
    displacement, _ = space.free()
    lo, hi = np.asarray(domain[0]), np.asarray(domain[1])
    box = jnp.asarray(hi - lo + cutoff + skin)
    return partition.neighbor_list(
        displacement,
        box,
        r_cutoff=cutoff,
        dr_threshold=skin,
        capacity_multiplier=capacity_multiplier,
        format=partition.NeighborListFormat.Dense,
    )


def allocate_neighbors(config: Config, state: State, capacity_multiplier: float = 1.5, extra_capacity: int = 0):
    """Allocate (outside jit) a neighbour list for ``state``; size it for the most compressed state you expect."""
    lo = jnp.asarray(config.domain[0], state.x.dtype)
    nbrs = neighbor_fn(config, capacity_multiplier).allocate(state.x - lo, extra_capacity=extra_capacity)
    # jax-md makes a new cell-list closure at every allocation, a static field of the list; reusing one per
    # builder keeps equal lists equal, so a jitted rollout is not traced and compiled again for each new list.
    key = (config.dim, config.domain, config.cutoff, config.skin, capacity_multiplier)
    return dataclasses.replace(nbrs, cell_list_fn=_CELL_LIST_FNS.setdefault(key, nbrs.cell_list_fn))


_CELL_LIST_FNS: dict = {}


def regrow_neighbors(config: Config, state: State, nbrs, capacity_multiplier: float, attempt: int):
    """A list for ``state`` with more room than the overflowed ``nbrs``: a quarter of its row capacity (at least
    4 slots) more for each ``attempt`` (1 for the first overflow of a run, 2 for the second, ...)."""
    grow = max(int(nbrs.idx.shape[1] * 0.25), 4) * attempt
    return allocate_neighbors(config, state, capacity_multiplier, extra_capacity=grow)


def update_neighbors_together(config: Config, state: State, nbrs, member_axis: str):
    """The neighbour list for ``state``, rebuilt in every member of the vmapped ``member_axis`` once a particle
    of any member has moved more than half the skin since its list was built (jax-md's own criterion)."""
    x = state.x - jnp.asarray(config.domain[0], state.x.dtype)
    moved = jnp.any(jnp.sum((x - nbrs.reference_position) ** 2, -1) > (0.5 * config.skin) ** 2)
    rebuild = lax.psum(moved.astype(jnp.int32), member_axis) > 0

    def rebuilt(nb):
        # A reference position a skin away from ``x`` makes jax-md's update rebuild.
        return dataclasses.replace(nb, reference_position=x + config.skin).update(x)

    return lax.cond(rebuild, rebuilt, lambda nb: nb, nbrs)
