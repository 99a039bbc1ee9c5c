"""A small force-driven press: a plane-strain block on a fixed flat die, pressed by a flat upper die of
given mass under a constant applied force, with Coulomb friction on both dies.

It exercises every term the forging scenes use (force-driven die, contact, friction, plasticity) at a size
that compiles and runs in seconds, so gradient checks, gradient-cost measurements and sweeps use it.

Choices made here: Al 6061 moduli scaled down 100x (as the paper does in 3D), so the time step is 10x
longer; the yield stress and hardening modulus are parameters (defaults: Al 6061 scaled by 1/100). The
upper die starts touching the block (its surface ``dx/2`` above the top particle centres), at rest.
Forces and masses are per metre of depth.
"""

from __future__ import annotations

import numpy as np

from jaxforge import geometry, lattice
from jaxforge.materials import al6061
from jaxforge.model import Config, DieSpec, SceneFacts, init_state, make_params
from jaxforge.model.timestep import scene_dt
from jaxforge.motions import Force
from jaxforge.scenes import Parameter, Setup, register


def press_setup(
    *,
    width: float,
    height: float,
    dx: float,
    force: float,
    mass: float,
    friction: float,
    yield_stress: float,
    hardening: float,
    duration: float,
    save_every: int = 50,
    kernel: str = "wendland_c2",
    h_factor: float = 1.3,
) -> Setup:
    """Block ``width x height`` centred on ``x = 0`` resting on the lower die at ``y = 0``; the upper die
    (index 1, axis ``-y``) is pushed down by ``force`` [N/m] for ``duration`` seconds."""
    x = lattice.block((-0.5 * width, 0.0), (0.5 * width, height), dx)
    spread = width + 4 * dx
    slab = 2 * dx
    lower = geometry.Box((-spread, -slab), (spread, 0.0))
    upper = geometry.Box((-spread, height), (spread, height + slab))
    h = h_factor * dx
    config = Config(
        dim=2,
        domain=((-spread - 4 * dx, -slab - 4 * dx), (spread + 4 * dx, height + slab + 4 * dx)),
        cutoff=2.0 * h,
        skin=0.3 * dx,
        dies=(DieSpec("lower", lower), DieSpec("upper", upper, motion=Force(axis=(0.0, -1.0)))),
        kernel=kernel,
    )
    material = al6061(0.01)._replace(sigma_y=yield_stress, H=hardening)
    dt = scene_dt(material, h, dx)
    params = make_params(
        material=material,
        dx=dx,
        dt=dt,
        dim=2,
        h_factor=h_factor,
        dies=(
            config.dies[0].make_params(friction=friction),
            config.dies[1].make_params(mass=mass, force=force, friction=friction),
        ),
    )
    state = init_state(config, params, x)
    n_steps = max(int(np.ceil(duration / dt / save_every)), 1) * save_every
    facts = SceneFacts(blank_width=width, blank_height=height, driven_die=1, fixed_die=0)
    return Setup(config, params, state, n_steps, save_every, facts)


@register(
    "press-2d",
    "Plane-strain block pressed by a force-driven upper die of given mass onto a fixed die (small; for "
    "gradients and sweeps); forces and masses per metre of depth.",
    width=Parameter(0.1, "m", "block width", 1e-3, 10.0),
    height=Parameter(0.1, "m", "block height", 1e-3, 10.0),
    dx=Parameter(0.01, "m", "particle spacing", 1e-4, 1.0),
    force=Parameter(1.2e5, "N/m", "applied force on the upper die (downward)", 0.0, 1e12),
    mass=Parameter(20.0, "kg/m", "upper die mass", 1e-6, 1e9),
    friction=Parameter(0.2, "1", "Coulomb friction coefficient on both dies", 0.0, 1.0),
    yield_stress=Parameter(0.552e6, "Pa", "initial yield stress", 1.0, 1e12),
    hardening=Parameter(1.67e4, "Pa", "hardening modulus d sigma_y / d eps_p", 0.0, 1e12),
    duration=Parameter(1.5e-3, "s", "simulated time", 1e-9, 10.0),
    kernel=Parameter("wendland_c2", "", "smoothing kernel", registry="jaxforge.kernels:KERNELS"),
)
def _press_2d(**kw) -> Setup:
    return press_setup(**kw)
