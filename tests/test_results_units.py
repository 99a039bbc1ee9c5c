"""Every scene's result file says what it holds: each scene is run at a small size for two frames of five steps,
written as the command line writes it, and every ``unit`` attribute and value is read back and checked against
the scene's inputs (press force, ram mass, speeds, densities, thickness, mass scaling) and the run itself."""

import json

import h5py
import numpy as np
import pytest

import jaxforge as jf
from jaxforge import io, outcomes
from jaxforge.scenes import get_scene, list_scenes, resolve

EVERY = 5
SMALL = {
    "upsetting-2d": {"dx": 0.04, "reduction": 0.05},
    "upsetting-3d": {"dx": 0.03, "reduction": 0.05},
    "press-2d": {"dx": 0.02},
    "thin-flash-2d": {"dx": 0.01},
    "impression-die-2d": {"dx": 0.04},
    "impression-die-2d-strata": {"dx": 0.04, "mass_scale": 4.0, "thickness": 0.02},
    "component-1-3d": {"dx": 0.012},
    "component-2-3d": {"dx": 0.012},
    "oscillating-plate": {"dx": 0.01},
    "rubber-rings": {"dx": 0.005},
    "taylor-bar": {"dx": 0.0016},
}
# Every unit a result file may use; a new one must be added here on purpose.
UNITS = {
    "1",
    "m",
    "s",
    "m/s",
    "m/s^2",
    "kg",
    "kg/m^3",
    "N",
    "Pa",
    "J",
    "K",
    "1/s",
    "1/degC",
    "J/(kg K)",
    "Pa s^m",
    "rad/s",
}
AL6061_DENSITY = 2700.0


def test_every_scene_is_covered():
    # The package's own scenes (another test file in the same worker may register one of its own).
    assert set(SMALL) == {sc.name for sc in list_scenes() if sc.build.__module__.startswith("jaxforge.")}


def scenes(dim: int) -> list[str]:
    """The scenes of dimension ``dim`` (the 3D ones are checked in test_results_units_3d.py, another worker)."""
    return sorted(n for n in SMALL if (n.endswith("-3d") or n == "taylor-bar") == (dim == 3))


def run_scene(name: str, path):
    """The scene ``name`` at its small size, run for ``2 * EVERY`` steps into ``path`` as ``jaxforge run``
    writes it; returns ``(setup, values, result)``."""
    values = resolve(name, SMALL[name])
    setup = jf.build_scene(name, **SMALL[name])
    setup = setup._replace(save_every=EVERY, n_steps=2 * EVERY)
    units = {k: p.unit for k, p in get_scene(name).parameters.items()}
    with io.ResultFile.create(
        path, scene=name, values=values, units=units, setup=setup, n_steps=setup.n_steps, chunk_saves=1
    ) as rf:
        result = jf.simulate(
            setup.config,
            setup.params,
            setup.state,
            n_steps=setup.n_steps,
            save_every=EVERY,
            chunk_saves=1,
            on_chunk=lambda st, tr, nb: rf.append(st, tr, nb, 0.0),
            chunk_neighbors=True,
        )
        rf.finish(io.json_ready(outcomes.summarize(setup, io.read_result(rf.h5, setup))))
    return setup, values, result


def labelled(f: h5py.File) -> dict:
    """``path -> dataset`` of every dataset outside ``/restart`` but the two strings."""
    out = {}
    for ds in io._datasets(f):
        path = ds.name.lstrip("/")
        if not path.startswith("restart/") and path not in ("config", "outcomes/json"):
            out[path] = ds
    return out


def scene_inputs(name: str, values: dict, f: h5py.File, thickness: float) -> list[tuple[str, float, float]]:
    """``(what, stored, expected)`` for the scene's own inputs, in the file's units."""
    p = f["params"]
    rows = [("dx", float(p["dx"][()]), values["dx"])]
    if name.startswith("impression-die"):
        up = p["dies/upper"]
        rows += [
            ("press force [N]", float(up["force_values"][-1]), values["force"]),
            ("ram mass [kg]", float(up["mass"][()]), values["ram_mass"]),
            ("mass_scale", float(f.attrs["mass_scale"]), values["mass_scale"]),
            ("real density", float(p["material/rho0"][0]) / p["material/rho0"].attrs["scaled_by"], AL6061_DENSITY),
            (
                "real blank mass [kg]",
                float(f["particles/mass"][()].sum()) / f["particles/mass"].attrs["scaled_by"],
                AL6061_DENSITY * values["blank_width"] * values["blank_height"] * values["thickness"],
            ),
        ]
    elif name == "press-2d":
        up = p["dies/upper"]
        rows += [
            ("press force [N]", float(up["force_values"][-1]), values["force"] * thickness),
            ("die mass [kg]", float(up["mass"][()]), values["mass"] * thickness),
            (
                "blank mass [kg]",
                float(f["particles/mass"][()].sum()),
                AL6061_DENSITY * values["width"] * values["height"] * thickness,
            ),
        ]
    elif name in ("upsetting-2d", "upsetting-3d", "thin-flash-2d"):
        rows.append(("die speed [m/s]", float(np.linalg.norm(p["dies/upper/velocity"][()])), values["speed"]))
    elif name.startswith("component"):
        for k in (1, 2) if name == "component-1-3d" else (1,):
            v = float(np.linalg.norm(p[f"dies/piston_{k - 1}/velocity"][()]))
            rows.append((f"piston {k - 1} speed [m/s]", v, values["speed"]))
        rows.append(("density", float(p["material/rho0"][0]), AL6061_DENSITY))
    elif name in ("oscillating-plate", "rubber-rings"):
        rows.append(("density", float(p["material/rho0"][0]), values["rho0"]))
    elif name == "taylor-bar":
        rows.append(("impact speed [m/s]", float(np.abs(f["frames/v"][0, :, 2]).max()), values["speed"]))
    return rows


@pytest.mark.parametrize("name", scenes(2))
def test_result_file_units_match_the_scene(name, tmp_path):
    check_scene(name, tmp_path)


def check_scene(name: str, tmp_path) -> None:
    """Run ``name`` small and check its result file's units and values against the scene's inputs."""
    setup, values, result = run_scene(name, tmp_path / "result.h5")
    dim = setup.config.dim
    thickness = float(setup.facts.thickness or 1.0) if dim == 2 else 1.0
    with h5py.File(tmp_path / "result.h5", "r") as f:
        assert f.attrs["units"] == "SI" and "thickness" in f.attrs["unit_convention"]
        assert f.attrs["mass_scale"] == setup.facts.mass_scale
        assert (f.attrs["thickness"] == thickness) if dim == 2 else ("thickness" not in f.attrs)
        datasets = labelled(f)
        for path, ds in datasets.items():
            assert ds.attrs.get("unit") in UNITS, f"{path}: unit {ds.attrs.get('unit')!r}"
        # Every parameter as the engine has it, extensive ones for the slab; mass scaling marked where it is.
        for path, leaf in io.tree_paths(setup.params):
            if path.startswith("dies/"):
                _, k, field = path.split("/")
                path = f"dies/{setup.config.dies[int(k)].name}/{field}"
            ds = f["params"][path]
            factor = thickness if ds.attrs["unit"] in ("N", "kg", "J") else 1.0
            np.testing.assert_allclose(ds[()], np.asarray(leaf) * factor, rtol=1e-6, err_msg=path)
        assert f["params/delta"].attrs["unit"] == "1" and f["params/dt"].attrs["unit"] == "s"
        np.testing.assert_allclose(f["particles/mass"][()], np.asarray(setup.state.mass) * thickness, rtol=1e-6)
        scaled = {p for p, ds in datasets.items() if "scaled_by" in ds.attrs}
        if setup.facts.mass_scale != 1.0:
            assert set(f.attrs["mass_scaled"]) == scaled and {"particles/mass", "params/material/rho0"} <= scaled
            assert f["particles/mass"].attrs["scaled_by"] == setup.facts.mass_scale
        else:
            assert not scaled and "mass_scaled" not in f.attrs
        if "strata" in setup.state.fields:
            assert f["particles/fields/strata"].attrs["unit"] == "1"
        # The die forces as the run computed them, for the slab.
        force = f["dies/force"][()]
        assert f["dies/force"].attrs["unit"] == "N"
        np.testing.assert_allclose(force, np.asarray(result.trajectory.die_force) * thickness, rtol=1e-5, atol=1e-3)
        for what, stored, expected in scene_inputs(name, values, f, thickness):
            assert stored == pytest.approx(expected, rel=1e-5), what
        for k, v in values.items():
            if not isinstance(v, str):
                assert f["scene"].attrs[f"{k}.unit"] == (get_scene(name).parameters[k].unit or "1")
        # The summary's force curve is the file's force on the driven die, against its axis.
        summary = json.loads(f["outcomes/json"][()])
        k = outcomes.driven_die(setup)
        if k is not None:
            axis = outcomes.die_axis(setup, k)
            curve = summary["force_stroke"]["force_N"]
            np.testing.assert_allclose(curve, -(force[:, k] @ axis)[:: outcomes._every(result)], rtol=1e-5, atol=1e-3)
        assert None not in [v for key, v in summary.items() if key != "closure_time_s"]
