"""Diagnostics carried in the state (non-finite values, particles or dies that left the domain or jumped more
than :data:`~jaxforge.model.MAX_STEP_MOVE` spacings in one step, die penetration), updated every step inside
jit and raised once per chunk on the host."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxforge.errors import SimulationError
from jaxforge.model import CHECKED_FIELDS, MAX_STEP_MOVE, Config, Diagnostics, State
from jaxforge.safe import safe_norm


def _first_bad(bad_rows):
    """Index of the first ``True`` entry (or -1) of a boolean vector."""
    return jnp.where(jnp.any(bad_rows), jnp.argmax(bad_rows), -1).astype(jnp.int32)


def _die_bounds(config: Config, dtype):
    """``(lo, hi)`` ``(n_dies, dim)`` of the dies' bounding boxes at zero offset."""
    boxes = [spec.shape.bounds() for spec in config.dies]
    return tuple(jnp.asarray(np.array([b[i] for b in boxes], float), dtype) for i in (0, 1))


def update_diagnostics(config: Config, diag: Diagnostics, previous: State, state: State, penetration, dx):
    """The diagnostics after the step from ``previous`` to ``state`` (``penetration``: the step's deepest die
    penetration [m]; ``dx``: the particle spacing [m]); each flag keeps the first step that raised it."""
    n = state.x.shape[0]
    fields = [getattr(state, f).reshape(n, -1) for f in CHECKED_FIELDS]
    bad = jnp.stack([~jnp.all(jnp.isfinite(f), -1) for f in fields])  # (n_fields, N)
    field_bad = jnp.any(bad, -1)
    first_field = _first_bad(field_bad)
    first_particle = _first_bad(bad[jnp.maximum(first_field, 0)])
    new = (diag.nonfinite_step < 0) & (first_field >= 0)
    lo = jnp.asarray(config.domain[0], state.x.dtype)
    hi = jnp.asarray(config.domain[1], state.x.dtype)
    outside = jnp.any((state.x < lo) | (state.x > hi), -1)
    die_out = jnp.zeros(0, bool)
    if config.dies:
        die_lo, die_hi = _die_bounds(config, state.x.dtype)
        off = state.dies.offset
        # A die is gone once its moved bounding box no longer overlaps the domain.
        die_out = jnp.any((die_lo + off > hi) | (die_hi + off < lo), -1)
    none = jnp.array(-1, jnp.int32)
    first_out, first_die_out = _first_bad(outside), _first_bad(die_out) if config.dies else none
    escape = (diag.escaped_step < 0) & ((first_out >= 0) | (first_die_out >= 0))
    move = safe_norm(state.x - previous.x)
    die_move = safe_norm(state.dies.offset - previous.dies.offset) if config.dies else jnp.zeros(0, move.dtype)
    limit = MAX_STEP_MOVE * dx
    # A non-finite move is not a jump (it compares False): the non-finite state is reported instead.
    particle_jump, die_jump = move > limit, die_move > limit
    first_jump, first_die_jump = _first_bad(particle_jump), _first_bad(die_jump) if config.dies else none
    jump = (diag.jump_step < 0) & ((first_jump >= 0) | (first_die_jump >= 0))
    distance = jnp.where(
        first_die_jump >= 0,
        die_move[jnp.maximum(first_die_jump, 0)] if config.dies else 0.0,
        move[jnp.maximum(first_jump, 0)],
    )
    return Diagnostics(
        nonfinite_step=jnp.where(new, state.step, diag.nonfinite_step),
        nonfinite_field=jnp.where(new, first_field, diag.nonfinite_field),
        nonfinite_particle=jnp.where(new, first_particle, diag.nonfinite_particle),
        max_penetration=jnp.maximum(diag.max_penetration, penetration),
        escaped_particle=jnp.where(escape, first_out, diag.escaped_particle),
        escaped_die=jnp.where(escape, first_die_out, diag.escaped_die),
        escaped_step=jnp.where(escape, state.step, diag.escaped_step),
        jump_step=jnp.where(jump, state.step, diag.jump_step),
        jump_die=jnp.where(jump, first_die_jump, diag.jump_die),
        jump_particle=jnp.where(jump & (first_die_jump < 0), first_jump, diag.jump_particle),
        jump_distance=jnp.where(jump, distance.astype(diag.jump_distance.dtype), diag.jump_distance),
    )


def raise_diagnostics(config: Config, diag: Diagnostics) -> None:
    """Raise :class:`SimulationError` for the earliest problem the diagnostics record: a non-finite value, a die or
    particle that moved more than :data:`~jaxforge.model.MAX_STEP_MOVE` spacings in one step, or one that left
    the domain (in this order within one step); the message names the step and the die or particle."""
    problems = []
    step = int(diag.nonfinite_step)
    if step >= 0:
        field, particle = CHECKED_FIELDS[int(diag.nonfinite_field)], int(diag.nonfinite_particle)
        problems.append((step, f"non-finite {field} at step {step}, particle {particle}"))
    step = int(diag.jump_step)
    if step >= 0:
        die, distance = int(diag.jump_die), float(diag.jump_distance)
        what = f"die {config.dies[die].name!r}" if die >= 0 else f"particle {int(diag.jump_particle)}"
        problems.append(
            (
                step,
                f"{what} moved {distance:.3g} m in step {step}, more than {MAX_STEP_MOVE:g} particle spacings: it "
                "passes through what it should push (the force is too large for the mass, or the time step too long)",
            )
        )
    step = int(diag.escaped_step)
    if step >= 0:
        die = int(diag.escaped_die)
        what = f"die {config.dies[die].name!r}" if die >= 0 else f"particle {int(diag.escaped_particle)}"
        problems.append((step, f"{what} left the domain {config.domain} in step {step}"))
    if problems:
        raise SimulationError(min(problems, key=lambda p: p[0])[1])
