"""A die or particle that jumps through the workpiece, or leaves the domain, stops the run with a one-line
error naming the step and the die or particle, instead of a run that reports nothing happened."""

import jax.numpy as jnp
import pytest

import jaxforge as jf
from jaxforge import cli
from jaxforge.model import MAX_STEP_MOVE
from jaxforge.solver import raise_diagnostics, update_diagnostics


@pytest.fixture(scope="module")
def press():
    return jf.build_scene("press-2d", dx=0.02)


def test_a_light_die_under_a_huge_force_is_a_tunnelling_error(press):
    """1e12 N/m on 1e-6 kg/m accelerates the die by 1e18 m/s^2: it moves kilometres in the first step."""
    s = jf.build_scene("press-2d", dx=0.02, mass=1e-6, force=1e12)
    with pytest.raises(jf.SimulationError, match=r"^die 'upper' moved [0-9.e+]+ m in step 1, more than 0.5"):
        jf.simulate(s.config, s.params, s.state, n_steps=20, save_every=10)


def test_the_command_line_fails_in_one_line(tmp_path, capsys):
    argv = ["run", "press-2d", "--set", "mass=1e-6", "force=1e12", "dx=0.02", "--out", str(tmp_path), "--no-progress"]
    assert cli.main(argv) == cli.EXIT_FAILED
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "die 'upper' moved" in err[0] and "in step 1," in err[0]


def test_a_particle_jumping_more_than_half_a_spacing_is_named(press):
    """The diagnostics of a step in which particle 7 moved 0.8 dx (and every other one 0.4 dx) name particle 7;
    a later step does not overwrite the first report."""
    dx = float(press.params.dx)
    s0 = press.state
    s1 = s0._replace(x=(s0.x + jnp.array([0.4 * dx, 0.0])).at[7].add(jnp.array([0.4 * dx, 0.0])), step=s0.step + 1)
    zero = jnp.zeros((), s0.x.dtype)
    diag = update_diagnostics(press.config, s0.diag, s0, s1, zero, press.params.dx)
    s2 = s1._replace(x=s1.x.at[3].add(jnp.array([dx, 0.0])), step=s1.step + 1)
    diag = update_diagnostics(press.config, diag, s1, s2, zero, press.params.dx)
    assert 0.4 < MAX_STEP_MOVE < 0.8
    with pytest.raises(jf.SimulationError, match=r"^particle 7 moved 0.016 m in step 1, more than 0.5"):
        raise_diagnostics(press.config, diag)


def test_a_die_outside_the_domain_is_named_with_its_step(press):
    """The fixed lower die moved below the domain: reported after the first step, by name."""
    offset = press.state.dies.offset.at[0].set(jnp.array([0.0, -10.0]))
    state = press.state._replace(dies=press.state.dies._replace(offset=offset))
    with pytest.raises(jf.SimulationError, match=r"^die 'lower' left the domain .* in step 1$"):
        jf.simulate(press.config, press.params, state, n_steps=10, save_every=10, restart=True)


def test_an_ordinary_press_run_raises_nothing(press):
    r = jf.simulate(press.config, press.params, press.state, n_steps=40, save_every=20)
    d = r.state.diag
    assert int(d.jump_step) == int(d.escaped_step) == int(d.nonfinite_step) == -1
