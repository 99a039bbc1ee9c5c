"""The three kinds of input, kept apart:

* :class:`Config` — static, hashable: dimension, kernel, the physics models and terms, dies' shapes and
  motions, neighbour-list cutoff and domain. It fixes shapes and compiled code.
* :class:`Params` — traced pytree: every physical constant, the time step, the dies' parameters (velocities,
  masses, force schedules, friction). Differentiable and vmappable without recompiling.
* :class:`State` — traced pytree: particles, the dies' kinematics and diagnostics.

:class:`Setup` bundles the three with a run length, as a scene builds them.
"""

from jaxforge.model.config import SAVEABLE_FIELDS, Config, DieSpec
from jaxforge.model.params import Params, make_params, material_columns
from jaxforge.model.setup import SceneFacts, Setup
from jaxforge.model.state import CHECKED_FIELDS, MAX_STEP_MOVE, Diagnostics, DieState, State, init_state

__all__ = [
    "Config",
    "DieSpec",
    "Params",
    "make_params",
    "material_columns",
    "State",
    "DieState",
    "Diagnostics",
    "init_state",
    "Setup",
    "SceneFacts",
    "CHECKED_FIELDS",
    "MAX_STEP_MOVE",
    "SAVEABLE_FIELDS",
]
