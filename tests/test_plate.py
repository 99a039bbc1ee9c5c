"""Oscillating cantilever plate (Gray et al. 2001) at a test resolution of 4 particle layers through the
thickness, elastic, artificial stress on.

What holds at any resolution and is asserted here:

* The clamp holds: clamped particles never move.
* The plate is a conservative elastic system (only a weak artificial viscosity, alpha = 0.1, beta = 0):
  when the tip comes back through its rest position the strain energy has returned to kinetic energy.
* Thin-plate (Euler-Bernoulli) theory bounds the frequency from above: shear deformation and rotary
  inertia, which it neglects, only lower it (Rayleigh's principle), and a clamp of finite stiffness lowers
  it further; so the period is at least the theory's T = 0.2541 s.

The period within 10 % of theory is NOT reached at this resolution: 4 layers give T = 0.355 s (+40 %),
with the corrected velocity gradient the scene uses. A plate a few particles thick is too soft in SPH: the
error falls at first order with the spacing (6, 8, 10, 12, 16, 20 layers: +24 %, +18 %, +15 %, +13 %, +10.9 %,
+9.5 %), and a linear extrapolation from 12 and 16 layers gives 0.265 s (+4 %) (``experiments/oscillating_plate.py``,
``experiments/results/plate.json`` and ``plate_20.json``). The softness comes from the truncated kernel of the particles
within ~2h of the free surfaces, which carry the bending stress. The rest of the gap to theory is the
physics thin-plate theory leaves out (shear deformation and rotary inertia, about +1 % at L/H = 10 by
Timoshenko beam theory) and the compliance of a clamp made of particles.
"""

import numpy as np
import pytest

import jaxforge as jf
from jaxforge.scenes.validation import zero_crossings

LAYERS = 4


@pytest.fixture(scope="module")
def run():
    s = jf.build_scene("oscillating-plate", dx=0.02 / LAYERS, periods=0.75, saves_per_period=40)
    r = jf.simulate(s.config, s.params, s.state, n_steps=s.n_steps, save_every=s.save_every, chunk_saves=100)
    return s, r


def _tip(s, r):
    tip = np.asarray(s.info["tip_particles"])
    y0 = np.asarray(s.state.x)[tip, 1].mean()
    return r.trajectory.frames["t"], r.trajectory.frames["x"][:, tip, 1].mean(1) - y0


def test_clamp_holds(run):
    s, r = run
    held = np.asarray(s.state.fields["clamped"])
    assert held.sum() == LAYERS * s.info["clamp_layers"]
    np.testing.assert_array_equal(
        r.trajectory.frames["x"][:, held],
        np.broadcast_to(s.state.x[held], (len(r.trajectory.frames["t"]), held.sum(), 2)),
    )
    assert np.all(np.asarray(r.state.v)[held] == 0.0)
    # The free plate did move.
    assert np.abs(np.asarray(r.state.x)[~held] - np.asarray(s.state.x)[~held]).max() > 0.1 * float(s.params.dx)


def test_energy_returns_at_the_rest_position(run):
    s, r = run
    t, y = _tip(s, r)
    crossings = zero_crossings(t, y)
    assert crossings.size >= 1
    m = np.asarray(s.state.mass, float)
    ke0 = 0.5 * (m * (np.asarray(s.state.v, float) ** 2).sum(1)).sum()
    k = int(np.argmin(np.abs(t - crossings[0])))
    ke = 0.5 * (m * (r.trajectory.frames["v"][k].astype(float) ** 2).sum(1)).sum()
    # The nearest frame is within T/80 of the crossing, where cos^2 of the phase error is > 0.99.
    assert 0.9 < ke / ke0 < 1.01


def test_period_not_below_thin_plate_theory(run):
    s, r = run
    t, y = _tip(s, r)
    # Released from rest position with the mode's velocity: the tip is back there after half a period.
    period = 2.0 * zero_crossings(t, y)[0]
    assert period > s.info["period_theory"]
    # The tip first swings up (the initial velocity is +y).
    assert y[: len(y) // 4].min() > -1e-6
