"""A force-driven die on elastic stops (``motions.StopForce``, ``"force_stop"``): where it rests, the stops'
reaction, and a derivative of the final position with respect to the force, which the hard stop of
``motions.Force`` does not have.

Scene: a 6 x 2 block of particles (``dx = 1 cm``, Al-6061/1000) on a fixed floor, an upper die 5 mm above it
driven down (axis ``(0, -1)``) by a constant force, with gravity. Stops of ``omega_s = 3000 rad/s`` (``k_s =
M omega_s^2``), critically damped, ``omega_s dt = 0.05``.

* Stops short of the block (stroke 3 mm): the die rests at ``stroke + (F + M g) / k_s + w / 2`` and the stops carry
  ``F + M g``, both to 1e-3; d(final position)/dF is ``1 / k_s`` by reverse mode and by central differences at
  relative steps 1e-2 and 1e-3 (to 1 %, the bound asked is 20 %), where the hard stop gives exactly 0.
* Stops past the block's top (an elastic block 0.2 mm below the die, stroke 0.7 mm, ``omega_s = 1e4 rad/s``,
  a 20 kg/m die pushed with 3e5 N/m, about five times what the block carries at rest): over the last fifth of
  the run the stops' reaction is the applied force plus gravity less the workpiece's reaction along the axis,
  to 1 % (at rest it agrees to 1e-6); d(final position)/dF by reverse mode against central differences at
  1e-2 and 1e-3 to 20 %, between half and all of the stops' compliance ``1 / k_s`` (block and stops in
  parallel).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxforge as jf
from jaxforge import geometry, lattice
from jaxforge.model.timestep import scene_dt
from jaxforge.motions import Force, StopForce, stop_reaction
from jaxforge.solver import allocate_neighbors, rollout

DX, G, OMEGA = 0.01, 9.81, 3000.0
AXIS = (0.0, -1.0)


def press(stroke, force, mass, motion=None, *, gap=0.005, omega=OMEGA, material_model="linear_hardening"):
    x = lattice.block((-0.03, 0.0), (0.03, 2 * DX), DX)
    motion = StopForce(axis=AXIS) if motion is None else motion
    dies = (
        jf.DieSpec("floor", geometry.Box((-1.0, -3 * DX), (1.0, 0.0))),
        jf.DieSpec("ram", geometry.Box((-1.0, 2 * DX + gap), (1.0, 0.06)), motion=motion),
    )
    config = jf.Config(
        dim=2,
        domain=((-1.0, -4 * DX), (1.0, 0.2)),
        cutoff=2.6 * DX,
        skin=0.3 * DX,
        dies=dies,
        save_fields=("x",),
        material_model=material_model,
    )
    material = jf.al6061(0.001)
    extra = {} if isinstance(motion, Force) and not isinstance(motion, StopForce) else {"stop_frequency": omega}
    params = jf.make_params(
        material=material,
        dx=DX,
        dt=scene_dt(material, 1.3 * DX, DX, speed=5.0),
        dim=2,
        gravity=(0.0, -G),
        dies=(dies[0].make_params(), dies[1].make_params(mass=mass, force=force, stroke=stroke, **extra)),
    )
    return config, params, jf.init_state(config, params, x)


def travel(offset):
    return -offset[..., 1]


def test_die_rests_on_its_stops_at_the_spring_deflection():
    mass, force, stroke = 1.0, 2000.0, 0.003
    config, params, state = press(stroke, force, mass)
    run = jf.simulate(config, params, state, n_steps=600, save_every=600)
    k, w = mass * OMEGA**2, float(params.dies[1].stop_width)
    s_end = float(travel(run.state.dies.offset[1]))
    assert s_end == pytest.approx(stroke + (force + mass * G) / k + 0.5 * w, rel=1e-3)
    assert float(np.max(np.abs(np.asarray(run.trajectory.die_force)[:, 1]))) == 0.0  # never touched the block
    spec, p = config.dies[1], params.dies[1]
    reaction = np.asarray(
        stop_reaction(spec.motion, p, run.trajectory.die_offset[:, 1], run.trajectory.die_velocity[:, 1])
    )
    assert reaction[-1] == pytest.approx(force + mass * G, rel=1e-3)
    assert reaction[0] == 0.0 and np.all(reaction >= 0.0)
    assert config.dies[1].motion.frequency(p) == OMEGA


def _final_travel(config, params, state, n_steps):
    nbrs = allocate_neighbors(config, state, capacity_multiplier=2.0)

    def outcome(force):
        ram = params.dies[1]._replace(force_values=jnp.reshape(force, (1,)))
        end, _, _ = rollout(
            config, params._replace(dies=(params.dies[0], ram)), state, nbrs, n_saves=1, save_every=n_steps
        )
        return travel(end.dies.offset[1])

    return jax.jit(outcome), jax.jit(jax.grad(outcome))


def _check_gradient(forward, grad, force, rel_tol):
    g = float(grad(jnp.asarray(force)))
    for rel in (1e-2, 1e-3):
        h = rel * force
        central = (float(forward(jnp.asarray(force + h))) - float(forward(jnp.asarray(force - h)))) / (2 * h)
        assert g == pytest.approx(central, rel=rel_tol), rel
    return g


def test_final_position_has_a_force_derivative_where_the_hard_stop_has_none():
    mass, force, stroke, n_steps = 1.0, 2000.0, 0.003, 600
    with jax.enable_x64(True):
        forward, grad = _final_travel(*press(stroke, force, mass), n_steps)
        g = _check_gradient(forward, grad, force, 1e-2)
        assert g == pytest.approx(1.0 / (mass * OMEGA**2), rel=1e-2)
        forward, grad = _final_travel(*press(stroke, force, mass, motion=Force(axis=AXIS)), n_steps)
        assert float(forward(jnp.asarray(force))) == pytest.approx(stroke)
        assert float(grad(jnp.asarray(force))) == 0.0


PRESSED = dict(gap=2e-4, omega=1e4, material_model="elastic")


def test_stops_carry_the_force_less_the_workpiece_reaction():
    mass, force, stroke, n_steps = 20.0, 3e5, 7e-4, 1200
    config, params, state = press(stroke, force, mass, **PRESSED)
    run = jf.simulate(config, params, state, n_steps=n_steps, save_every=n_steps)
    spec, p = config.dies[1], params.dies[1]
    tail = slice(-n_steps // 5, None)
    offset, velocity = run.trajectory.die_offset[tail, 1], run.trajectory.die_velocity[tail, 1]
    on_stops = np.asarray(stop_reaction(spec.motion, p, offset, velocity)).mean()
    workpiece = float(np.mean(np.asarray(run.trajectory.die_force)[tail, 1] @ np.asarray(AXIS)))
    assert workpiece < -0.1 * force  # the block pushes the die back
    assert on_stops > 0.5 * force  # and the stops carry most of the force
    assert on_stops == pytest.approx(force + mass * G + workpiece, rel=1e-2)
    assert float(travel(run.state.dies.offset[1])) > stroke


def test_gradient_through_pressing_onto_the_stops():
    mass, force, stroke, n_steps = 20.0, 3e5, 7e-4, 1200
    with jax.enable_x64(True):
        forward, grad = _final_travel(*press(stroke, force, mass, **PRESSED), n_steps)
        g = _check_gradient(forward, grad, force, 0.2)
    # The block and the stops in parallel: less than the stops' compliance alone.
    assert 0.5 / (mass * 1e8) < g < 1.0 / (mass * 1e8)
