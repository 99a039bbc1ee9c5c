"""The 3D components' summary reports their fill, under-fill regions and flash, on particle sets whose answers
are known (no simulation): a lattice filling the closed die, the same with one arm's end left empty, and with
particles pushed behind a piston."""

import numpy as np
import pytest

import jaxforge as jf
from jaxforge import outcomes
from jaxforge.scenes import components as C
from jaxforge.solver import RunResult, Trajectory

DX = 0.012


@pytest.fixture(scope="module")
def closed():
    """Component 1 with its pistons at the end of their stroke, and a lattice of spacing dx filling the cavity."""
    s = jf.build_scene("component-1-3d", dx=DX)
    offsets = np.zeros((len(s.config.dies), 3))
    for p in s.facts.details["pistons"]:
        offsets[p["die"]] = s.facts.details["stroke_m"] * np.asarray(p["direction"])
    return s, offsets, C.cavity_points(s, offsets, spacing=DX)


def summary(setup, x, offsets):
    state = setup.state._replace(
        x=np.asarray(x, np.float32),
        v=np.zeros_like(x, np.float32),
        mass=np.full(len(x), float(setup.state.mass[0]), np.float32),
        rho=np.full(len(x), float(setup.state.rho[0]), np.float32),
        eps_p=np.zeros(len(x), np.float32),
        material_id=np.zeros(len(x), np.int32),
        x0=np.asarray(x, np.float32),
        fields={},
        dies=setup.state.dies._replace(offset=np.asarray(offsets, np.float32)),
    )
    t = np.zeros(2)
    off = np.repeat(np.asarray(offsets)[None], 2, 0)
    traj = Trajectory({}, t, off, np.zeros_like(off), np.zeros_like(off))
    # The particle set stands in for the initial state too (laps and strata compare with it).
    return outcomes.summarize(setup._replace(state=state), RunResult(state, traj, 0, 0.0))


def test_a_full_die_reports_full_fill_and_no_flash(closed):
    s, offsets, x = closed
    out = summary(s, x, offsets)
    assert out["fill_fraction"] > 0.99 and min(out["fill_by_region"].values()) > 0.98
    assert out["flash_mass_fraction"] == 0.0 and out["flash_mass_kg"] == 0.0
    # Only a few grid samples in corners may stay unfilled.
    assert all(r["volume_m3"] <= 4 * (0.5 * DX) ** 3 for r in out["underfill_regions"])
    assert "fill_fraction_smooth" not in out and None not in out.values()


def test_an_empty_arm_end_is_the_largest_underfilled_region(closed):
    """Without the particles above z = 0.035 (the upper vertical arm's enlarged end), the largest unfilled
    region is the arm above the last particles' layer plus dx (the fill's reach)."""
    s, offsets, x = closed
    z0, z1 = C.V_ENLARGED
    kept = x[x[:, 2] < z0]
    lo = kept[:, 2].max() + DX
    out = summary(s, kept, offsets)
    top = out["underfill_regions"][0]
    volume = np.pi * C.ARM_RADIUS**2 * max(z0 - lo, 0.0) + np.pi * C.ENLARGED_RADIUS**2 * (z1 - max(lo, z0))
    assert top["region"] == "vertical_arms" and top["z"] == pytest.approx(0.5 * (lo + z1), abs=DX)
    assert abs(top["x"]) < 0.1 * DX and abs(top["y"]) < 0.1 * DX  # on the arm axis, to the sampling grid
    assert top["volume_m3"] == pytest.approx(volume, rel=0.15)
    assert out["fill_by_region"]["vertical_ends"] < 0.6 and out["fill_by_region"]["horizontal_enlarged"] > 0.98


def test_metal_behind_a_piston_is_flash(closed):
    """Five particles moved behind piston 0's face carry 5/N of the mass out of the die: that is the flash."""
    s, offsets, x = closed
    p = s.facts.details["pistons"][0]
    face = np.asarray(p["face"]) + offsets[p["die"]]
    moved = x.copy()
    moved[:5] = face - 0.5 * DX * np.asarray(p["direction"])
    out = summary(s, moved, offsets)
    assert out["flash_mass_fraction"] == pytest.approx(5 / len(x), rel=1e-6)
    expected_kg = 5 * float(s.state.mass[0])
    assert out["flash_mass_kg"] == pytest.approx(expected_kg, rel=1e-5)
