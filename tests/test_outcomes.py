"""Forging outcomes on static particle configurations whose answers are known (no simulation), and the
smooth outcomes against the plain ones."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxforge import lattice, outcomes
from jaxforge.geometry import Polygon
from jaxforge.scenes.impression_die import CAVITY_HALF_WIDTH, cavity_area, cavity_polygon, impression_die_setup
from jaxforge.solver import RunResult, Trajectory

DX = 0.02
RHO = 2700.0


@pytest.fixture(scope="module")
def setup():
    return impression_die_setup(dx=DX)


@pytest.fixture(scope="module")
def cavity_lattice():
    """A lattice of spacing dx that exactly fills the closed cavity (its sizes are multiples of dx)."""
    pts = lattice.block((-CAVITY_HALF_WIDTH, -0.26), (CAVITY_HALF_WIDTH, 0.14), DX)
    phi = np.asarray(jax.vmap(Polygon(cavity_polygon()).sdf)(jnp.asarray(pts)))
    return pts[phi < 0.0]


def test_cavity_lattice_has_the_cavity_area(cavity_lattice):
    assert len(cavity_lattice) * DX**2 == pytest.approx(cavity_area(), rel=1e-12)
    assert cavity_area() == pytest.approx(0.56 * 0.40, rel=1e-12)


def test_exact_fill_is_full_without_flash(setup, cavity_lattice):
    m = np.full(len(cavity_lattice), RHO * DX**2)
    assert float(outcomes.fill_fraction(setup, cavity_lattice)) == 1.0
    assert float(outcomes.fill_fraction(setup, cavity_lattice, smooth=True)) == pytest.approx(1.0, abs=5e-3)
    assert float(outcomes.flash_mass_fraction(setup, cavity_lattice, m)) == 0.0
    assert float(outcomes.flash_mass_fraction(setup, cavity_lattice, m, smooth=True)) == 0.0  # no tail
    assert outcomes.underfill_regions(setup, cavity_lattice) == []


def test_missing_corner_underfills_by_its_area(setup, cavity_lattice):
    """Remove an L x L block from the pocket's bottom-left corner. A sample is unfilled when no particle centre
    is within dx; the nearest remaining centres are dx/2 beyond the block, so the unfilled part is the
    (L - dx/2)^2 corner square."""
    n = 5
    L = n * DX
    corner = np.array([-0.16, -0.26])
    inside = np.all(cavity_lattice - corner < L, -1)
    pts = cavity_lattice[~inside]
    expected = 1.0 - (L - 0.5 * DX) ** 2 / cavity_area()
    sample_area = (0.5 * DX) ** 2
    tol = 2 * L / (0.5 * DX) * sample_area / cavity_area()
    fill = float(outcomes.fill_fraction(setup, pts))
    assert fill == pytest.approx(expected, abs=tol)
    assert fill < 1.0 - 0.5 * (L - 0.5 * DX) ** 2 / cavity_area()
    assert float(outcomes.fill_fraction(setup, pts, smooth=True)) == pytest.approx(fill, abs=5e-3)
    regions = outcomes.underfill_regions(setup, pts)
    assert len(regions) == 1
    c = corner + 0.5 * (L - 0.5 * DX)
    assert regions[0]["x"] == pytest.approx(c[0], abs=DX) and regions[0]["y"] == pytest.approx(c[1], abs=DX)
    assert regions[0]["area_m2"] == pytest.approx((L - 0.5 * DX) ** 2, rel=0.2)
    # The missing corner is on the left: the left half is the less filled.
    assert float(outcomes.asymmetry(setup, pts, np.ones(len(pts)), x0=pts)["fill"]) < 0.0


def test_excess_on_the_lands_is_flash(setup, cavity_lattice):
    """A blank too large by a known volume: two extra strips of particles on the flash lands, one row thick
    at the parting line, beyond the cavity on both sides."""
    strip = lattice.block((CAVITY_HALF_WIDTH, -0.5 * DX), (CAVITY_HALF_WIDTH + 6 * DX, 0.5 * DX), DX)
    extra = np.concatenate([strip, strip * np.array([-1.0, 1.0])])
    pts = np.concatenate([cavity_lattice, extra])
    m = np.full(len(pts), RHO * DX**2)
    expected = len(extra) / len(pts)
    assert float(outcomes.flash_mass_fraction(setup, pts, m)) == pytest.approx(expected, rel=1e-6)
    assert float(outcomes.flash_mass_fraction(setup, pts, m, smooth=True)) == pytest.approx(expected, rel=2e-2)
    assert float(outcomes.fill_fraction(setup, pts)) == 1.0
    # Metal still above the cavity (die not closed) is outside the cavity but not flash.
    above = pts + np.array([0.0, 0.3])
    assert float(outcomes.flash_mass_fraction(setup, above[: len(cavity_lattice)], m[: len(cavity_lattice)])) == 0.0


def test_smooth_outcomes_have_finite_nonzero_gradients(setup, cavity_lattice):
    pts = jnp.asarray(cavity_lattice[: len(cavity_lattice) // 2])
    g_fill = jax.grad(lambda x: outcomes.fill_fraction(setup, x, smooth=True))(pts)
    assert np.all(np.isfinite(np.asarray(g_fill))) and float(jnp.max(jnp.abs(g_fill))) > 0.0
    # Flash: a strip on the land whose first column straddles the cavity's edge within the step's half-width
    # moves the flash where it is pushed across the edge, and particles deep in the cavity not at all.
    w = outcomes.FLASH_WIDTH * DX
    strip = np.array([[CAVITY_HALF_WIDTH + 0.5 * w + k * DX, 0.0] for k in range(3)])
    both = jnp.asarray(np.concatenate([np.asarray(pts), strip]))
    mb = jnp.full(both.shape[0], RHO * DX**2)
    g_flash = np.asarray(jax.grad(lambda x: outcomes.flash_mass_fraction(setup, x, mb, smooth=True))(both))
    assert np.all(np.isfinite(g_flash))
    assert np.all(g_flash[: len(pts)] == 0.0)
    assert g_flash[len(pts), 0] > 0.0 and np.all(g_flash[len(pts) + 1 :, 0] == 0.0)


def _trajectory(t, travel, force, n_dies=2, k=1):
    """A trajectory with the driven die ``k`` moving down (axis (0, -1)) by ``travel`` under ``force``."""
    off = np.zeros((len(t), n_dies, 2))
    off[:, k, 1] = -travel
    f = np.zeros((len(t), n_dies, 2))
    f[:, k, 1] = force
    return Trajectory({}, t, off, np.zeros_like(off), f)


def test_closure_time_of_a_known_die_motion(setup):
    t = np.linspace(0.0, 0.1, 1001)
    land = setup.facts.closure_travel
    travel = np.minimum(land, land * t / 0.06)
    c = outcomes.closure(setup, _trajectory(t, travel, np.zeros_like(t)))
    tol_t = outcomes.CLOSURE_TOL * DX / land * 0.06
    assert c["closed"] and c["closure_time_s"] == pytest.approx(0.06 - tol_t, abs=2e-4)
    c = outcomes.closure(setup, _trajectory(t, 0.5 * travel, np.zeros_like(t)))
    assert not c["closed"] and c["closure_time_s"] is None
    assert c["final_gap_m"] == pytest.approx(0.5 * land)
    _, y = outcomes.die_position(setup, _trajectory(t, travel, np.zeros_like(t)))
    assert y[0] == pytest.approx(0.025 + land) and y[-1] == pytest.approx(0.025)


def test_press_work_and_peak_force(setup):
    """Force rising linearly with stroke to F over a stroke s does work F s / 2 (per slab thickness)."""
    t = np.linspace(0.0, 0.05, 501)
    travel = 0.1 * t / t[-1]
    force = 2.0e7 * travel / travel[-1]
    stroke, f = outcomes.force_stroke(setup, _trajectory(t, travel, force))
    th = setup.facts.thickness
    assert f.max() == pytest.approx(2.0e7 * th)
    assert float(outcomes.stroke_work(stroke, f)) == pytest.approx(0.5 * 2.0e7 * th * 0.1, rel=1e-9)


def test_laps_count_surface_particles_moved_inside(setup):
    """Swap one initial surface particle with a deep interior one: exactly one lap, located there."""
    s0 = setup.state
    surface = outcomes.surface_particles(setup)
    x0 = np.asarray(s0.x0)
    n_perimeter = 2 * (28 + 20) - 4
    assert surface.sum() == n_perimeter
    interior = int(np.argmin(np.linalg.norm(x0 - x0.mean(0), axis=-1)))
    skin = int(np.nonzero(surface)[0][0])
    x = x0.copy()
    x[[skin, interior]] = x[[interior, skin]]
    moved = s0._replace(x=jnp.asarray(x))
    laps = np.asarray(outcomes.lap_indicator(setup, moved, surface=surface))
    assert laps.sum() == 1 and laps[skin] == 1
    assert float(jnp.sum(outcomes.lap_indicator(setup, moved, smooth=True, surface=surface))) == pytest.approx(
        1.0, abs=0.05
    )
    assert float(jnp.sum(outcomes.lap_indicator(setup, s0, surface=surface))) == 0


def test_strata_follow_a_rigid_translation(setup):
    shift = np.array([0.013, -0.021])
    before = outcomes.strata_profile(setup, setup.state.x0)
    after = outcomes.strata_profile(setup, np.asarray(setup.state.x0) + shift)
    assert len(before) == setup.facts.n_strata
    for b, a in zip(before, after):
        assert a["mean_y"] == pytest.approx(b["mean_y"] + shift[1], abs=1e-6)
        assert a["std_y"] == pytest.approx(b["std_y"], abs=1e-6)
    drift = outcomes.asymmetry(setup, np.asarray(setup.state.x0) + shift, setup.state.mass)["drift_m"]
    assert float(drift) == pytest.approx(shift[0], abs=1e-6)


def test_plastic_work_of_uniform_strain(setup):
    e = 0.3
    st = setup.state._replace(eps_p=jnp.full_like(setup.state.eps_p, e))
    mat = setup.params.material
    vol = setup.facts.blank_width * setup.facts.blank_height * setup.facts.thickness
    expected = vol * (float(mat.sigma_y[0]) * e + 0.5 * float(mat.H[0]) * e**2)
    assert float(outcomes.plastic_work(setup, st)) == pytest.approx(expected, rel=1e-5)


def test_summarize_has_the_contract_keys_for_a_scene_without_cavity():
    """Upsetting has no cavity, no strata and a velocity-driven die: fill, flash, strata and the impact are
    absent (not null); closure follows the die's stroke."""
    import jaxforge as jf

    s = jf.build_scene("upsetting-2d", dx=0.02, reduction=0.1)
    stroke = float(s.params.dies[1].stroke)
    t = np.linspace(0.0, 1e-3, 11)
    traj = _trajectory(t, stroke * t / t[-1], np.full_like(t, 1e5))
    out = outcomes.summarize(s, RunResult(s.state, traj, 0, 1.5))
    for key in (
        "closed",
        "closure_time_s",
        "peak_working_force_N",
        "max_plastic_strain",
        "lap_particle_count",
        "n_particles",
        "n_steps",
        "wall_time_s",
    ):
        assert key in out
    for key in ("fill_fraction", "underfill_regions", "flash_mass_fraction", "impact_force_N", "strata"):
        assert key not in out
    assert None not in [v for k, v in out.items() if k != "closure_time_s"]
    assert out["closed"] is True and out["closure_time_s"] == pytest.approx(t[-1], abs=2 * (t[1] - t[0]))
    assert out["peak_working_force_N"] == pytest.approx(1e5) and out["n_steps"] == 11 and out["wall_time_s"] == 1.5
    assert out["lap_particle_count"] == 0 and out["n_particles"] == s.state.x.shape[0]


def test_working_force_and_impact_of_a_ram_striking_its_stops(setup):
    """A force-driven ram: the force rises to 3e7 N/m until the die closes at step 600, then spikes to 9e7 N/m
    and decays. The working force is the peak before closure, the impact the spike, at its own time; the
    summary names both (times the slab thickness) and reports the energy ratio as a maximum."""
    t = np.linspace(0.0, 0.1, 1001)
    land = setup.facts.closure_travel
    travel = np.minimum(land, land * t / t[600])
    force = np.where(t < t[600], 3.0e7 * t / t[600], 0.0)
    force[600:610] = np.linspace(9.0e7, 1.0e7, 10)
    force[610:] = 2.0e7
    traj = _trajectory(t, travel, force)
    peaks = outcomes.force_peaks(setup, traj)
    th = setup.facts.thickness
    shut = int(np.nonzero(land - travel <= outcomes.CLOSURE_TOL * DX)[0][0])
    assert peaks["working"] == pytest.approx(float(force[:shut].max()) * th, rel=1e-6) and shut <= 600
    assert peaks["impact"] == pytest.approx(9.0e7 * th, rel=1e-6) and peaks["impact_step"] == 600
    out = outcomes.summarize(setup, RunResult(setup.state, traj, 0, 1.0))
    assert out["peak_working_force_N"] == pytest.approx(peaks["working"], rel=1e-6)
    assert out["impact_force_N"] == pytest.approx(9.0e7 * th, rel=1e-6) and out["impact_time_s"] == t[600]
    assert "kinetic_to_plastic_work" not in out and "peak_force_N" not in out
    # Not closed: everything is working load, and there is no impact.
    peaks = outcomes.force_peaks(setup, _trajectory(t, 0.5 * travel, force))
    assert peaks == {"working": pytest.approx(9.0e7 * th, rel=1e-6)}
