"""Each kind of model is one class plus its registration, and this file is the only one that adds them: a
material model, an SPH pair term, a contact law, a friction law, a die motion, an outcome and a scene, each
checked against the physics it claims.

* Perfect plasticity (yield stress ``sigma_y`` whatever ``H``): no stress beyond the yield surface and the
  most loaded particles on it, and a run equals linear hardening with ``H = 0``.
* A background-pressure pair term ``-(p0/rho_a^2 + p0/rho_b^2) grad_a W``: pair forces are antisymmetric (total
  force zero) and its whole-array form, which the energy budget uses, equals what it adds in the fused pass.
* An undamped linear spring contact: its stored energy is the integral of its force.
* Viscous friction ``f_t = eta m |v_t|`` where pressed on: a block sliding on a die slows as ``v0 exp(-eta t)``.
* A motion at one velocity until the die touches the workpiece and another after: the die's velocity follows.
* An outcome (the blank's final height) and a scene (a block on a fixed die) are found by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxforge as jf
from jaxforge import geometry, lattice, outcomes, physics
from jaxforge.contact import ContactLaw, FrictionLaw, register_contact_law, register_friction_law
from jaxforge.materials import MaterialModel, register_material_model
from jaxforge.model import SceneFacts
from jaxforge.motions import Motion, register_motion
from jaxforge.scenes import Parameter, register
from jaxforge.solver import accelerations, allocate_neighbors, context, scene_dt
from jaxforge.terms import PairForce, register_term


@register_material_model
@dataclass(frozen=True)
class PerfectlyPlastic(MaterialModel):
    name: ClassVar[str] = "test_perfectly_plastic"

    def return_map(self, S_trial, eps_p, mat, dt, history):
        S, eps_p = physics.radial_return(S_trial, eps_p, mat.G, mat.sigma_y, jnp.zeros_like(mat.H))
        return S, eps_p, history

    def flow_stress(self, eps_p, mat):
        return mat.sigma_y + 0.0 * eps_p

    def plastic_work(self, eps_p, mat):
        return mat.sigma_y * eps_p


@register_term
@dataclass(frozen=True)
class BackgroundPressure(PairForce):
    name: ClassVar[str] = "test_background_pressure"
    energy_field: ClassVar[str] = "energy_test_background"
    p0: float = 1e6

    def particle_data(self, ctx):
        return {"q": self.p0 / ctx.state.rho**2}, {}

    def pair(self, a, b, rij, r, w, valid, s, h):
        return a["q"] + b["q"]

    def add(self, t, i, q, g, a, b):
        return t - q * g[i]

    def acceleration(self, p, ctx):
        q = self.p0 / ctx.state.rho**2
        eye = jnp.broadcast_to(jnp.eye(ctx.config.dim, dtype=q.dtype), ctx.state.S.shape)
        # momentum() with sigma = -p0 I gives -(p0/rho_a^2 + p0/rho_b^2) grad W.
        return physics.momentum(p, ctx.state.mass, ctx.state.rho, -self.p0 * eye)


@register_contact_law
@dataclass(frozen=True)
class LinearSpring(ContactLaw):
    name: ClassVar[str] = "test_linear_spring"

    def normal_force(self, delta, vn, mass, omega, params):
        return jnp.where(delta > 0.0, mass * omega**2 * delta, 0.0)

    def spring_force(self, delta, mass, omega, params):
        return mass * omega**2 * delta

    def spring_energy(self, delta, mass, omega, params):
        return jnp.where(delta > 0.0, 0.5 * mass * omega**2 * delta**2, 0.0)


@register_friction_law
@dataclass(frozen=True)
class Viscous(FrictionLaw):
    name: ClassVar[str] = "test_viscous"
    eta: float = 50.0

    def magnitude(self, mu, fn, vt_mag, mass, dt):
        ft_stick, ft_slip = mass * vt_mag / dt, jnp.where(fn > 0.0, self.eta * mass * vt_mag, 0.0)
        return jnp.minimum(ft_slip, ft_stick), ft_stick < ft_slip


class TwoSpeedParams(NamedTuple):
    friction: jnp.ndarray
    approach: jnp.ndarray
    forging: jnp.ndarray


@register_motion
@dataclass(frozen=True)
class TwoSpeed(Motion):
    """``approach`` velocity until the workpiece pushes back, ``forging`` velocity from then on."""

    name: ClassVar[str] = "test_two_speed"
    Params: ClassVar[type] = TwoSpeedParams
    units: ClassVar[dict] = {"friction": "1", "approach": "m/s", "forging": "m/s"}

    def params(self, dim, *, approach, forging, friction=0.0):
        return TwoSpeedParams(jnp.asarray(friction, float), jnp.asarray(approach, float), jnp.asarray(forging, float))

    def update(self, p, offset, velocity, reaction, t, dt, gravity):
        touched = jnp.any(reaction != 0.0) | jnp.all(velocity == p.forging)
        v = jnp.where(touched, p.forging, p.approach)
        return offset + dt * v, v


@outcomes.register_outcome("test_blank_height")
def _height(setup, result):
    y = np.asarray(result.state.x)[:, -1]
    return {"blank_height_m": float(y.max() - y.min())}


DX = 0.01


@register(
    "test-block-on-die",
    "A block resting on a fixed die under gravity (for the extension test).",
    dx=Parameter(DX, "m", "particle spacing", 1e-3, 0.1),
    speed=Parameter(0.0, "m/s", "initial sliding speed along x", 0.0, 10.0),
    friction_law=Parameter("coulomb", "", "friction law"),
    contact_law=Parameter("penalty", "", "contact law"),
    material_model=Parameter("linear_hardening", "", "material model"),
    terms=Parameter("artificial_viscosity", "", "comma-separated SPH terms"),
    rows=Parameter(5, "1", "rows of particles", 1, 100),
    n_steps=Parameter(200, "1", "steps", 1, 100000),
)
def _block_on_die(*, dx, speed, friction_law, contact_law, material_model, terms, rows, n_steps):
    x = lattice.block((-0.05, 0.0), (0.05, rows * dx), dx)
    floor = geometry.Box((-1.0, -3 * dx), (1.0, 0.0))
    config = jf.Config(
        dim=2,
        domain=((-1.0, -4 * dx), (1.0, 0.2)),
        cutoff=2.6 * dx,
        skin=0.3 * dx,
        dies=(jf.DieSpec("floor", floor),),
        material_model=material_model,
        terms=tuple(t for t in terms.split(",") if t),
        contact=contact_law,
        friction=friction_law,
        save_fields=("x", "v"),
    )
    material = jf.al6061(0.001)
    params = jf.make_params(
        material=material,
        dx=dx,
        dt=scene_dt(material, 1.3 * dx, dx, speed=speed),
        dim=2,
        gravity=(0.0, -9.81),
        dies=(config.dies[0].make_params(friction=0.3),),
    )
    state = jf.init_state(config, params, x, v=(speed, 0.0))
    return jf.Setup(config, params, state, n_steps, n_steps // 4, SceneFacts())


def test_perfect_plasticity_lands_on_the_yield_surface_and_is_linear_hardening_at_zero_H():
    base = jf.build_scene("press-2d", hardening=5e6)
    runs = {}
    for name, config, params in (
        ("perfect", base.config.replace(material_model="test_perfectly_plastic"), base.params),
        ("h0", base.config, base.params._replace(material=base.params.material._replace(H=jnp.zeros(1)))),
    ):
        runs[name] = jf.simulate(config, params, base.state, n_steps=300, save_every=100).state
    perfect = runs["perfect"]
    sigma_y = float(base.params.material.sigma_y[0])
    assert (np.asarray(perfect.eps_p) > 0).sum() > 10
    vm = np.asarray(physics.von_mises(perfect.S))
    assert vm.max() == pytest.approx(sigma_y, rel=1e-5)
    assert np.all(vm <= sigma_y * (1 + 1e-5))
    np.testing.assert_allclose(np.asarray(perfect.eps_p), np.asarray(runs["h0"].eps_p), rtol=1e-6, atol=1e-12)


def test_pair_term_is_antisymmetric_and_its_energy_form_matches_the_fused_pass():
    s = jf.build_scene("test-block-on-die")
    with_term = s.config.replace(terms=("artificial_viscosity", "test_background_pressure"))
    nbrs = allocate_neighbors(with_term, s.state)
    state = s.state._replace(rho=s.state.rho * (1.0 + 0.01 * jnp.sin(40.0 * s.state.x[:, 0])))
    added = accelerations(with_term, s.params, state, nbrs) - accelerations(s.config, s.params, state, nbrs)
    mass = np.asarray(state.mass)[:, None]
    total = np.sum(mass * np.asarray(added), 0)
    assert np.max(np.abs(added)) > 1.0
    assert np.all(np.abs(total) < 1e-4 * np.sum(mass * np.abs(np.asarray(added)), 0))
    ctx = context(with_term, s.params, state)
    p = physics.pairs(ctx.kernel, state.x, nbrs.idx, s.params.h)
    whole = with_term.term("test_background_pressure").acceleration(p, ctx)
    np.testing.assert_allclose(np.asarray(whole), np.asarray(added), rtol=1e-4, atol=1e-4 * np.max(np.abs(added)))
    assert "energy_test_background" in with_term.replace(track_energy=True).energy_fields()


def test_contact_law_energy_is_the_integral_of_its_force():
    law = jf.Config(dim=2, domain=((0, 0), (1, 1)), cutoff=0.1, contact="test_linear_spring").contact
    delta = jnp.linspace(-1e-3, 2e-3, 7)
    mass, omega = 0.3, 1e4
    force = jax.vmap(jax.grad(lambda d: law.spring_energy(d, mass, omega, None)))(delta)
    np.testing.assert_allclose(force, law.normal_force(delta, 0.0 * delta, mass, omega, None), rtol=1e-6, atol=1e-9)


def test_viscous_friction_slows_a_sliding_block_exponentially():
    # One row of particles, all of it pressed on the die by gravity.
    s = jf.build_scene("test-block-on-die", speed=1.0, friction_law="test_viscous", terms="", rows=1, n_steps=2000)
    run = jf.simulate(s.config, s.params, s.state, n_steps=s.n_steps, save_every=s.save_every)
    t = np.asarray(run.trajectory.frames["t"])
    vx = np.asarray(run.trajectory.frames["v"])[..., 0]
    mass = np.asarray(s.state.mass)
    mean_vx = (vx * mass).sum(-1) / mass.sum()
    np.testing.assert_allclose(mean_vx, np.exp(-50.0 * t), rtol=0.02)


def test_two_speed_motion_switches_at_contact():
    s = jf.build_scene("test-block-on-die")
    top = geometry.Box((-1.0, 0.07), (1.0, 0.1))
    spec = jf.DieSpec("ram", top, motion="test_two_speed")
    config = s.config.replace(dies=s.config.dies + (spec,))
    dies = s.params.dies + (spec.make_params(approach=(0.0, -2.0), forging=(0.0, -0.5)),)
    params = s.params._replace(dies=dies)
    state = jf.init_state(config, params, s.state.x)
    run = jf.simulate(config, params, state, n_steps=1200, save_every=100)
    vel = np.asarray(run.trajectory.die_velocity)[:, 1, 1]
    force = np.linalg.norm(np.asarray(run.trajectory.die_force)[:, 1], axis=-1)
    first = int(np.argmax(force > 0))
    assert 0 < first < vel.size - 1
    np.testing.assert_array_equal(vel[:first], -2.0)
    np.testing.assert_array_equal(vel[first + 1 :], -0.5)


def test_new_outcome_and_scene_are_found_by_name():
    assert "test-block-on-die" in [sc.name for sc in jf.list_scenes()]
    s = jf.build_scene("test-block-on-die", n_steps=4)
    run = jf.simulate(s.config, s.params, s.state, n_steps=4, save_every=1)
    summary = outcomes.summarize(s, run)
    assert summary["blank_height_m"] == pytest.approx(0.05 - DX, rel=1e-3)
    with pytest.raises(ValueError, match="unknown material model 'nope'"):
        jf.build_scene("test-block-on-die", material_model="nope")
