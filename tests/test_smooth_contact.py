"""The smooth penalty normal law (``"smooth_penalty"``): force and slope continuous at the first touch, its
spring's energy, its penalty limit, where it rests, and damping that does not vanish at slow approach.

* At ``delta -> 0+`` the force tends to 0 for any approach speed, and its slope in ``delta`` (no dashpot) rises
  continuously from 0 to the penalty spring's ``m omega^2`` over the width ``w``.
* ``spring_energy`` is the integral of ``spring_force`` (automatic derivative against the force).
* For ``delta >> w`` the force is the penalty law's at ``delta - w / 2``.
* A row resting on the floor under gravity sits where the onset spring carries it, ``m omega^2 delta^2 / (2 w)
  = m g``, to 1 %.
* A few widths deep the dashpot is the penalty law's ``2 zeta m omega |v_n|`` at every approach speed from
  1 mm/s to 10 m/s, where Hunt-Crossley's (``c m omega^2 delta |v_n|``) has the damping ratio ``c omega delta / 2``,
  proportional to the depth: at a forging's working penetrations it is a few per cent, and a slowly pressed
  contact rings.
* Dropped at 1 m/s the row rebounds as with the penalty law (restitution within 0.03 of it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from floor_row import DX, G, bounce, floor_row

import jaxforge as jf
from jaxforge.contact import CONTACT_LAWS, HuntCrossley, Penalty, SmoothPenalty
from jaxforge.materials import p_wave_speed

PARAMS = jf.make_params(material=jf.al6061(0.001), dx=DX, dt=1e-6, dim=2)
MASS, OMEGA = 0.27, 2e4


def test_force_and_slope_are_continuous_at_the_touch():
    law = SmoothPenalty(width=0.05)
    w = law.width * DX
    for vn in (-10.0, -0.01, 0.0, 1.0):
        f = np.asarray(law.normal_force(jnp.array([1e-12, 0.0, -1e-6]), jnp.full(3, vn), MASS, OMEGA, PARAMS))
        assert f[0] < 1e-6 * MASS * OMEGA * max(abs(vn), 1e-3) and f[1] == 0.0 and f[2] == 0.0

    def slope(d):
        return float(jax.grad(lambda x: law.normal_force(x, 0.0, MASS, OMEGA, PARAMS))(jnp.asarray(d)))

    k = MASS * OMEGA**2
    assert slope(1e-9 * w) == pytest.approx(0.0, abs=1e-6 * k)
    assert slope(0.5 * w) == pytest.approx(0.5 * k, rel=1e-5)
    assert slope((1 - 1e-6) * w) == pytest.approx(slope((1 + 1e-6) * w), rel=1e-5)
    assert slope(3 * w) == pytest.approx(k, rel=1e-6)
    assert "smooth_penalty" in CONTACT_LAWS
    for bad in (0.0, -0.1, 1.0):
        with pytest.raises(ValueError, match="width"):
            SmoothPenalty(width=bad)


def test_spring_energy_is_the_integral_of_its_force_and_the_penalty_limit():
    law = SmoothPenalty(width=0.05)
    w = law.width * DX
    delta = jnp.linspace(-w, 4 * w, 23)
    force = jax.vmap(jax.grad(lambda d: law.spring_energy(d, MASS, OMEGA, PARAMS)))(delta)
    np.testing.assert_allclose(force, law.spring_force(delta, MASS, OMEGA, PARAMS), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(law.normal_force(delta, 0.0 * delta, MASS, OMEGA, PARAMS), force, rtol=1e-6)
    deep = jnp.array([20 * w, 50 * w])
    for vn in (-0.5, 0.0):
        smooth = law.normal_force(deep, jnp.full(2, vn), MASS, OMEGA, PARAMS)
        penalty = Penalty().normal_force(deep - 0.5 * w, jnp.full(2, vn), MASS, OMEGA, PARAMS)
        np.testing.assert_allclose(smooth, penalty, rtol=1e-5)


def test_row_rests_where_the_onset_spring_carries_its_weight():
    law = SmoothPenalty()
    config, params, state = floor_row(contact=law)
    run = jf.simulate(config, params, state, n_steps=3000, save_every=3000)
    m = params.material
    omega = float(jnp.sqrt(params.contact_stiffness) * p_wave_speed(m.K, m.G, m.rho0)[0] / DX)
    w = law.width * DX
    # m omega^2 delta^2 / (2 w) = m g within the onset (gravity's penalty deflection g / omega^2 is far below w).
    expected = np.sqrt(2.0 * w * G) / omega
    assert expected < w
    delta = 0.5 * DX - np.asarray(run.state.x)[:, 1]
    np.testing.assert_allclose(delta, expected, rtol=1e-2)


def test_damping_reaches_the_penalty_ratio_where_hunt_crossley_grows_with_depth():
    law, hc = SmoothPenalty(), HuntCrossley(restitution=0.8, impact_speed=1.0)
    w = law.width * DX
    delta = jnp.full(5, 5 * w)
    vn = -jnp.array([1e-3, 1e-2, 0.1, 1.0, 10.0])
    dashpot = 2.0 * float(PARAMS.contact_damping) * MASS * OMEGA * np.abs(np.asarray(vn))
    spring = np.asarray(law.spring_force(delta, MASS, OMEGA, PARAMS))
    np.testing.assert_allclose(
        np.asarray(law.normal_force(delta, vn, MASS, OMEGA, PARAMS)) - spring, dashpot, rtol=1e-3
    )
    # Hunt-Crossley's dashpot is c m omega^2 delta |v_n|: a damping ratio c omega delta / 2 at every speed,
    # proportional to the depth, against the penalty law's zeta.
    for depth in (5 * w, 50 * w):
        d = jnp.full(5, depth)
        hc_damp = np.asarray(hc.normal_force(d, vn, MASS, OMEGA, PARAMS)) - MASS * OMEGA**2 * np.asarray(d)
        ratio = hc.damping * OMEGA * depth / (2.0 * float(PARAMS.contact_damping))
        np.testing.assert_allclose(hc_damp, ratio * dashpot, rtol=1e-3)


def test_drop_rebounds_as_with_the_penalty_dashpot():
    (pv_in, pv_out), (sv_in, sv_out) = bounce(Penalty(), 1.0), bounce(SmoothPenalty(), 1.0)
    assert pv_out / pv_in < 0.5
    assert sv_out / sv_in == pytest.approx(pv_out / pv_in, abs=0.03)
