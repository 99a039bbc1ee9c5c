"""A row of particles one spacing high on a flat fixed die (the floor), under gravity: the set-up of the
friction laws' sliding tests and the contact laws' drop tests (:func:`bounce`)."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

import jaxforge as jf
from jaxforge import geometry, lattice
from jaxforge.model.timestep import scene_dt

DX, G = 0.01, 9.81


def floor_row(*, friction="coulomb", contact="penalty", mu=0.0, v=(0.0, 0.0), lift=0.0, speed=0.0, dt_factor=1.0):
    """``(config, params, state)``: ten particles of Al 6061 with moduli / 1000 on a floor of friction
    coefficient ``mu``, started at velocity ``v`` and ``lift`` [m] above resting on it; the time step is the
    scene step for particles of ``speed`` [m/s] times ``dt_factor``."""
    x = lattice.block((-0.05, 0.0), (0.05, DX), DX) + jnp.array([0.0, lift])
    config = jf.Config(
        dim=2,
        domain=((-1.0, -4 * DX), (1.0, 0.2)),
        cutoff=2.6 * DX,
        skin=0.3 * DX,
        dies=(jf.DieSpec("floor", geometry.Box((-1.0, -3 * DX), (1.0, 0.0))),),
        terms=(),
        friction=friction,
        contact=contact,
        save_fields=("x", "v"),
    )
    material = jf.al6061(0.001)
    params = jf.make_params(
        material=material,
        dx=DX,
        dt=scene_dt(material, 1.3 * DX, DX, speed=speed) * dt_factor,
        dim=2,
        gravity=(0.0, -G),
        dies=(config.dies[0].make_params(friction=mu),),
    )
    return config, params, jf.init_state(config, params, x, v=v)


def dropped_row(law, speed, gap=0.02 * DX):
    """``(config, params, state, n_steps)``: the row ``gap`` [m] above the floor falling at ``speed`` [m/s] with
    contact law ``law``, at an eighth of the scene step (``omega dt ~ 0.06``), for the fall and one contact
    period (``c_L = 198 m/s``)."""
    config, params, state = floor_row(contact=law, v=(0.0, -speed), lift=gap, speed=speed, dt_factor=1 / 8)
    n_steps = int(round((gap / speed + 2.0 * np.pi * DX / 198.0) / float(params.dt)))
    return config, params, state, n_steps


def bounce(law, speed):
    """The row's impact and rebound speeds [m/s] when dropped on the floor at ``speed`` (:func:`dropped_row`)."""
    config, params, state, n_steps = dropped_row(law, speed)
    run = jf.simulate(config, params, state, n_steps=n_steps, save_every=1)
    y = np.asarray(run.trajectory.frames["x"])[..., 1].mean(-1)
    vy = np.asarray(run.trajectory.frames["v"])[..., 1].mean(-1)
    touching = y < 0.5 * DX
    first = int(np.argmax(touching))
    last = first + int(np.argmax(~touching[first:]))
    assert 0 < first < last < y.size - 1, "the row touched and left the die within the run"
    return -vy[first - 1], vy[last]
