"""Upsetting between flat dies against the analytic force-stroke curves of GUIDE.md section 3.

Set-up (scenes ``upsetting-2d`` / ``upsetting-3d``): Al 6061 at its real moduli, the upper die ramped up to
10 m/s over ten wave transits (``v / c_L = 0.0016``) and the lower die fixed, to 41 % height reduction.
The force is the upper die's instantaneous reaction (contact and ghost images); the run is quasi-static when
it equals the lower die's (their difference, averaged over two wave transits, is the workpiece's inertia:
asserted below 1 % on average and 3 % everywhere in the window).

Measured choices and the physics behind each:

* Die ghosts and density diffusion (the scenes' default, :mod:`jaxforge.boundary`). Without them the rows
  next to the dies alternate between tension and compression (the kernel is cut off at the die, and the
  continuity equation's checkerboard mode carries pressure noise of the order of the yield stress); beyond
  about 22 % reduction the tensile rows pair into columns and the force drops 5-15 %.
* ``alpha = 0.5`` at 10 m/s: the artificial viscosity adds a viscous stress of order ``rho alpha c0 h v / H``,
  about 1 % of the flow stress here (measured +7 % at 20 m/s with the images, whose pairs add viscosity at
  the dies; see ``experiments/upsetting.py``). ``h = 1.5 dx`` in 2D.
* Reference: plane strain uses GUIDE.md's rigid-plastic curve; the homogeneous elastic-plastic solution of
  the same model (``plane_strain_force(elastic=True)``) differs from it by 0.05 % once yielded at these moduli.
  The 3D reference uses the cross-section the particles actually occupy.
* Window: from 5 % reduction (the ramp ends at 0.8 % and the ringing of the onset of yield decays over the
  next few per cent) to 40 % (the die stops at 41 % and the force collapses). The 3D cylinder (``slow``) is
  9 particles across and 6 high; frictionless it is within 2.4 % of the reference to 20 % reduction but
  4.5 % high near 40 %, so its 3 % is asserted to 20 % only (measured in ``experiments/upsetting.py``).
  At 6 particles across its force is 5-7 % low below 10 % reduction: the particles at its side carry less
  than their share of the load (their kernel is cut off), and at 6 across most particles are at the side.
* At dx 0.01 m (400 particles, ``experiments/upsetting.py``) the plane-strain block stays within 1.1 % to
  20 % reduction, but beyond about 25 % it develops diagonal bands and the force falls by up to 25 %.
* Friction ``mu = 0.2``: within 10 % of the slab-method curve, which itself is an approximation (+-5-10 %).
* No particle centre enters a die by more than 0.1 dx (the penalty spring acts from dx/2; its compliance is
  ``sigma dx / (rho c_L^2)``, below 1e-3 dx here).
"""

import functools

import numpy as np
import pytest

import jaxforge as jf
from jaxforge.scenes.upsetting import axisymmetric_force, plane_strain_force, slab_force

WINDOW = (0.05, 0.40)


@functools.lru_cache(maxsize=None)
def _run(dim, friction):
    kw = dict(dx=0.02, speed=10.0, alpha=0.5, reduction=0.41, friction=friction)
    if dim == 2:
        kw["h_factor"] = 1.5
    else:
        kw.update(width=0.18, height=0.12)
    s = jf.build_scene(f"upsetting-{dim}d", **kw)
    r = jf.simulate(s.config, s.params, s.state, n_steps=s.n_steps, save_every=s.save_every)
    tr = r.trajectory
    axis = dim - 1
    stroke = -tr.die_offset[:, 1, axis]
    return s, r, stroke, tr.die_force[:, 1, axis], -tr.die_force[:, 0, axis]


def _window(s, stroke):
    red = stroke / s.info["height"]
    lo, hi = WINDOW
    return (red >= lo) & (red <= hi)


def _check_common(s, r, stroke, f_up, f_low, ref):
    sel = _window(s, stroke)
    assert sel.sum() > 100
    # Quasi-static: both dies carry the same load, over any two wave transits (50 steps); single steps
    # differ by a few per cent when a particle at a die's edge switches between sticking and sliding.
    smooth = np.convolve(f_up - f_low, np.ones(50) / 50, mode="same")
    imbalance = np.abs(smooth[sel]) / ref[sel]
    assert imbalance.mean() < 0.01 and imbalance.max() < 0.03
    dx = float(s.params.dx)
    assert float(r.state.diag.max_penetration) < 0.1 * dx
    return sel


def test_plane_strain_frictionless_matches_analytic():
    s, r, stroke, f_up, f_low = _run(2, 0.0)
    mat = jf.al6061()
    ref = plane_strain_force(mat, s.info["width_lattice"], s.info["height"], stroke, elastic=False)
    sel = _check_common(s, r, stroke, f_up, f_low, ref)
    err = f_up[sel] / ref[sel] - 1.0
    assert np.max(np.abs(err)) < 0.03, np.max(np.abs(err))
    # The elastic-plastic homogeneous solution agrees with the rigid-plastic one at these moduli.
    ep = plane_strain_force(mat, s.info["width_lattice"], s.info["height"], stroke[sel][::50])
    assert np.allclose(ep, ref[sel][::50], rtol=1e-3)


def test_plane_strain_first_yield_of_elastic_plastic_reference():
    mat = jf.al6061()
    K, G = float(mat.K), float(mat.G)
    nu = (3 * K - 2 * G) / (2 * (3 * K + G))
    E = 9 * K * G / (3 * K + G)
    height = 0.2
    # The elastic plane-strain stress grows as E eps / (1 - nu^2) up to sigma_y / sqrt(1 - nu + nu^2).
    first = float(mat.sigma_y) / np.sqrt(1 - nu + nu**2)
    eps_yield = first * (1 - nu**2) / E
    strokes = height * (1 - np.exp(-np.array([0.5, 0.98, 1.5, 3.0, 30.0]) * eps_yield))
    area = 0.2 * height / (height - strokes)
    p = plane_strain_force(mat, 0.2, height, strokes, n_sub=20000) / area
    assert abs(p[0] / (0.5 * first) - 1) < 2e-3
    assert abs(p[1] / (0.98 * first) - 1) < 2e-3
    assert first < p[2] < p[3] < p[4]
    # Once yielded it follows the rigid-plastic (2/sqrt 3) sigma_y, up to the elastic compressibility.
    assert abs(p[4] / (plane_strain_force(mat, 0.2, height, strokes[4:], elastic=False)[0] / area[4]) - 1) < 2e-3


def test_plane_strain_with_friction_matches_slab_method():
    s, r, stroke, f_up, f_low = _run(2, 0.2)
    mat = jf.al6061()
    ref = slab_force(mat, 2, s.info["width_lattice"], s.info["height"], stroke, 0.2)
    sel = _check_common(s, r, stroke, f_up, f_low, ref)
    assert np.max(np.abs(f_up[sel] / ref[sel] - 1.0)) < 0.10
    # Friction measurably raises the force above the frictionless run's.
    _, _, stroke0, f0, _ = _run(2, 0.0)
    assert np.mean(f_up[sel]) > 1.03 * np.mean(np.interp(stroke[sel], stroke0, f0))


@pytest.mark.slow
def test_cylinder_frictionless_matches_analytic():
    s, r, stroke, f_up, f_low = _run(3, 0.0)
    ref = axisymmetric_force(jf.al6061(), s.info["width_lattice"], s.info["height"], stroke)
    sel = _check_common(s, r, stroke, f_up, f_low, ref) & (stroke / s.info["height"] <= 0.20)
    assert np.max(np.abs(f_up[sel] / ref[sel] - 1.0)) < 0.03


@pytest.mark.slow
def test_cylinder_with_friction_matches_slab_method():
    s, r, stroke, f_up, f_low = _run(3, 0.2)
    ref = slab_force(jf.al6061(), 3, s.info["width_lattice"], s.info["height"], stroke, 0.2)
    sel = _check_common(s, r, stroke, f_up, f_low, ref)
    assert np.max(np.abs(f_up[sel] / ref[sel] - 1.0)) < 0.10
