"""The solver, in layers (each module imports only those above it):

* :mod:`~jaxforge.solver.neighbors`: neighbour lists, allocated on the host and grown on overflow;
* :mod:`~jaxforge.solver.diagnostics`: flags carried in the state and raised on the host;
* :mod:`~jaxforge.solver.step`: the pure step ``step(state, nbrs, params) -> (state, nbrs)``;
* :mod:`~jaxforge.solver.timestep`: the stable time step;
* :mod:`~jaxforge.solver.rollout`: ``lax.scan`` rollouts with checkpointing, pure and differentiable;
* :mod:`~jaxforge.solver.validate`: host-side checks before compiling;
* :mod:`~jaxforge.solver.driver`: :func:`simulate`, chunked runs with overflow replay and diagnostics.
"""

from jaxforge.model import material_columns
from jaxforge.model.timestep import CONTACT_OMEGA_DT, COURANT, scene_dt
from jaxforge.solver.diagnostics import raise_diagnostics, update_diagnostics
from jaxforge.solver.driver import RunResult, simulate
from jaxforge.solver.neighbors import allocate_neighbors, neighbor_fn, regrow_neighbors
from jaxforge.solver.rollout import Trajectory, frame_fields, rollout
from jaxforge.solver.step import accelerations, context, die_update, internal_acceleration, make_step
from jaxforge.solver.timestep import stable_dt
from jaxforge.solver.validate import validate

__all__ = [
    "allocate_neighbors",
    "neighbor_fn",
    "regrow_neighbors",
    "raise_diagnostics",
    "update_diagnostics",
    "make_step",
    "accelerations",
    "internal_acceleration",
    "context",
    "die_update",
    "material_columns",
    "COURANT",
    "CONTACT_OMEGA_DT",
    "stable_dt",
    "scene_dt",
    "Trajectory",
    "frame_fields",
    "rollout",
    "validate",
    "RunResult",
    "simulate",
]
