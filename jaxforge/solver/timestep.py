"""The explicit time step: the stable bound of a state (a scene's step before its state exists is
:func:`jaxforge.model.timestep.scene_dt`)."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from jaxforge.materials import p_wave_speed
from jaxforge.model import Config, Params, State
from jaxforge.model.timestep import CONTACT_OMEGA_DT, COURANT
from jaxforge.safe import safe_norm
from jaxforge.solver.step import accelerations


@functools.lru_cache(maxsize=None)
def _jitted_accelerations(config: Config):
    # One compiled program: run op by op, the first call compiles every primitive on its own (several times slower).
    return jax.jit(functools.partial(accelerations, config))


def stable_dt(config: Config, params: Params, state: State, nbrs=None) -> float:
    """Largest stable step ``min(C h / (c_L + |v|_max), C sqrt(h / |a|_max), 0.5 dx / (sqrt(kappa) c_L))``.

    ``C = 0.3``; the last bound keeps the die-contact spring (frequency ``sqrt(kappa) c_L / dx``) resolved.
    A die motion with its own frequency (``Motion.frequency``, e.g. a stop's spring) adds
    ``0.5 / frequency``.

    The speed bound includes the dies' prescribed speeds; the acceleration bound needs ``nbrs``.
    """
    mat = params.material
    c_l = float(jnp.max(p_wave_speed(mat.K, mat.G, mat.rho0)))
    vmax = float(jnp.max(safe_norm(state.v))) if state.v.size else 0.0
    for spec, dp in zip(config.dies, params.dies):
        vmax = max(vmax, spec.motion.max_speed(dp))
    h, dx = float(params.h), float(params.dx)
    bounds = [COURANT * h / (c_l + vmax)]
    if config.dies:
        bounds.append(CONTACT_OMEGA_DT * dx / (np.sqrt(max(float(params.contact_stiffness), 1e-30)) * c_l))
        for spec, dp in zip(config.dies, params.dies):
            freq = spec.motion.frequency(dp)
            if freq > 0:
                bounds.append(CONTACT_OMEGA_DT / freq)
    if nbrs is not None:
        amax = float(jnp.max(safe_norm(_jitted_accelerations(config)(params, state, nbrs))))
        if amax > 0:
            bounds.append(COURANT * np.sqrt(h / amax))
    return min(bounds)
