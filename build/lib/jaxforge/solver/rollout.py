"""The rollout: the step scanned with ``lax.scan`` over saved intervals, pure and differentiable, with
checkpointing for reverse mode."""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from jaxforge import physics
from jaxforge.materials import pressure
from jaxforge.model import Config, Params, State, material_columns
from jaxforge.solver.neighbors import update_neighbors_together
from jaxforge.solver.step import make_step


class Trajectory(NamedTuple):
    """Output of a rollout: ``frames`` maps each saved field (and ``"t"``) to an array with a leading
    frame axis; ``die_t``, ``die_offset``, ``die_velocity`` and ``die_force`` hold every step's die state."""

    frames: dict
    die_t: jnp.ndarray
    die_offset: jnp.ndarray
    die_velocity: jnp.ndarray
    die_force: jnp.ndarray


def frame_fields(config: Config, params: Params, state: State) -> dict:
    """The fields of ``config.save_fields`` at ``state`` (derived ones computed here)."""
    out = {"t": state.t}
    for name in config.save_fields:
        if name == "pressure":
            mat = material_columns(params, state.material_id)
            out[name] = pressure(state.rho, mat.K, mat.rho0)
        elif name == "von_mises":
            out[name] = physics.von_mises(state.S)
        else:
            out[name] = getattr(state, name)
    return out


def rollout(
    config: Config,
    params: Params,
    state: State,
    nbrs,
    *,
    n_saves: int,
    save_every: int,
    checkpoint: bool | str = False,
    member_axis: str | None = None,
):
    """Advance ``n_saves * save_every`` steps; return ``(state, nbrs, Trajectory)``.

    Pure and differentiable. ``checkpoint=True`` rematerialises each saved interval in reverse mode, so
    memory grows with ``n_saves + save_every`` rather than with the number of steps.
    ``checkpoint="nested"`` also runs each interval as checkpointed blocks of ``isqrt(save_every)`` steps, so
    memory grows with ``n_saves + 2 sqrt(save_every)``, for one more forward pass of recomputation.

    ``member_axis``: for a rollout run under ``jax.vmap(..., axis_name=member_axis)``, the members' neighbour
    lists are rebuilt together, in every member once any member needs it. Under ``vmap`` the member's own
    rebuild test (jax-md's ``lax.cond``) is batched and becomes a select that rebuilds every list at every step;
    the shared test keeps the ``cond``.
    """
    if checkpoint not in (False, True, "nested"):
        raise ValueError(f"checkpoint must be False, True or 'nested', got {checkpoint!r}")
    # Reverse mode recomputes each step from its input state, except the per-particle results of its passes
    # over pairs (a few numbers per particle), which are stored so that the recomputation skips those passes;
    # the passes' own reverse mode recomputes each neighbour slot (physics.slot_sum). The forward run is
    # unchanged.
    remat = functools.partial(jax.checkpoint, policy=jax.checkpoint_policies.save_only_these_names(physics.PAIR_SUMS))
    if member_axis is None:
        step = remat(make_step(config))
    else:
        own_step = make_step(config, update_neighbors=False)

        def step(state, nbrs, params):
            return own_step(state, update_neighbors_together(config, state, nbrs, member_axis), params)

        step = remat(step)

    def one(carry, _):
        s, nb = step(*carry, params)
        return (s, nb), (s.t, s.dies.offset, s.dies.velocity, s.dies.force)

    def steps(carry, n):
        block = math.isqrt(n)
        if checkpoint != "nested" or block < 2:
            return lax.scan(one, carry, None, length=n)
        n_blocks, rest = divmod(n, block)
        run_block = jax.checkpoint(lambda c, _: lax.scan(one, c, None, length=block))
        carry, dies = lax.scan(run_block, carry, None, length=n_blocks)
        dies = [d.reshape((n_blocks * block,) + d.shape[2:]) for d in dies]
        if rest:
            carry, tail = lax.scan(one, carry, None, length=rest)
            dies = [jnp.concatenate([a, b]) for a, b in zip(dies, tail)]
        return carry, tuple(dies)

    def interval(carry, _):
        carry, dies = steps(carry, save_every)
        return carry, (frame_fields(config, params, carry[0]), dies)

    if checkpoint:
        interval = jax.checkpoint(interval)
    (state, nbrs), (frames, dies) = lax.scan(interval, (state, nbrs), None, length=n_saves)
    flat = [d.reshape((d.shape[0] * d.shape[1],) + d.shape[2:]) for d in dies]  # explicit: no dies gives size 0
    return state, nbrs, Trajectory(frames, *flat)
