"""The Hunt-Crossley normal law: no force jump at the first touch, and the restitution its coefficient implies.

* As ``delta -> 0+`` its force tends to zero for any approach speed, where the penalty law's dashpot leaves
  ``2 zeta m omega |v_n|``.
* Its restitution relation (``a - ln(1 + a) = -a e - ln(1 - a e)``, ``a = c v_i``) agrees with the contact ODE
  ``x'' = -x (1 + a x')`` integrated finely (to 1e-4), and inverts.
* A row of 10 particles dropped flat on a fixed die (no SPH term, so the row falls and bounces as one body,
  gravity on) leaves the die at ``e`` times its impact speed: ``e = 0.8`` at the law's reference speed 0.5 m/s,
  and the smaller restitution the relation gives at 1 m/s. The run's step is an eighth of the scene's
  (``omega dt ~ 0.06``, about 50 steps per contact) and the tolerance 1 % of the restitution: the symplectic
  Euler step's error on the dissipated energy is of the order of ``omega dt`` times the damping's share.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest
from floor_row import bounce

import jaxforge as jf
from jaxforge.contact import CONTACT_LAWS, HuntCrossley, Penalty
from jaxforge.contact.hunt_crossley import damping_number, restitution

DX = 0.01


def test_force_tends_to_zero_at_the_touch_for_any_approach_speed():
    params = jf.make_params(material=jf.al6061(0.001), dx=DX, dt=1e-6, dim=2)
    mass, omega = 0.27, 2e4
    law = HuntCrossley(restitution=0.5, impact_speed=1.0)
    for vn in (-10.0, -1.0, -0.01, 0.0, 1.0):
        deltas = jnp.array([1e-6, 1e-8, 1e-10, 0.0])
        f = np.asarray(law.normal_force(deltas, jnp.full(4, vn), mass, omega, params))
        bound = mass * omega**2 * np.asarray(deltas) * (1 + law.damping * abs(vn))
        assert np.all(f <= bound * (1 + 1e-6)) and f[-1] == 0.0
        jump = np.asarray(Penalty().normal_force(deltas, jnp.full(4, vn), mass, omega, params))
        if vn < 0:
            # The penalty dashpot jumps to 2 zeta m omega |vn| (zeta = 0.5) at the touch.
            assert jump[2] == pytest.approx(mass * omega * abs(vn), rel=1e-3)
    assert "hunt_crossley" in CONTACT_LAWS
    with pytest.raises(ValueError, match="restitution"):
        HuntCrossley(restitution=0.0)


def _ode_restitution(a, h=2e-5):
    x, v = 0.0, 1.0
    while True:
        v -= h * max(x * (1.0 + a * v), 0.0)
        x += h * v
        if x < 0.0:
            return -v


@pytest.mark.parametrize("e", [0.95, 0.8, 0.5])
def test_restitution_relation_matches_the_contact_ode(e):
    a = damping_number(e)
    assert restitution(a) == pytest.approx(e, abs=1e-12)
    assert _ode_restitution(a) == pytest.approx(e, abs=1e-4)
    # Hunt and Crossley's linearisation a = 3 (1 - e) / 2 is its limit for e near 1 (error of order 1 - e).
    assert damping_number(0.999) == pytest.approx(1.5e-3, rel=2e-3)


@pytest.mark.parametrize("speed", [0.5, 1.0])
def test_dropped_row_bounces_with_the_implied_restitution(speed):
    law = HuntCrossley(restitution=0.8, impact_speed=0.5)
    v_in, v_out = bounce(law, speed)
    expected = law.restitution_at(v_in)
    assert expected == pytest.approx(0.8 if speed == 0.5 else 0.664, abs=0.01)
    assert v_out / v_in == pytest.approx(expected, rel=0.01)
