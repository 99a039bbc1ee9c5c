"""The ``jaxforge`` command line: the files a run writes, an existing run kept, and an interrupted run
resumed to the same result as one never interrupted (bad inputs: ``test_cli_inputs.py``).

All runs share one compiled rollout: the tiny ``upsetting-2d`` (100 particles), 300 steps in chunks of two
frames.
"""

import json
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest
from matplotlib.image import imread
from test_io import check_xdmf

from jaxforge import cli, io, solver
from jaxforge.scenes import SCENES, Parameter, Scene

RUN = ["upsetting-2d", "--set", "dx=0.02", "reduction=0.02", "--steps", "300", "--chunk-saves", "2", "--no-progress"]
SUMMARY_KEYS = {
    "closed",
    "closure_time_s",
    "peak_working_force_N",
    "max_plastic_strain",
    "lap_particle_count",
    "n_particles",
    "n_steps",
    "wall_time_s",
}


@pytest.fixture(scope="module")
def full_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    assert cli.main(["run", *RUN, "--out", str(out)]) == 0
    return out


@pytest.fixture
def no_run(monkeypatch):
    """Fail loudly if a run would start: input errors must be caught before compiling or writing."""

    def forbidden(*a, **k):
        raise AssertionError("a run started despite bad input")

    monkeypatch.setattr(solver, "simulate", forbidden)
    monkeypatch.setattr(io.ResultFile, "create", forbidden)


def test_existing_run_is_kept_and_resume_cannot_change_it(full_run, no_run, capsys):
    assert cli.main(["run", *RUN, "--out", str(full_run)]) == 2
    assert "exists; pass --resume" in capsys.readouterr().err
    assert cli.main(["run", "upsetting-2d", "--set", "dx=0.01", "--out", str(full_run), "--resume"]) == 2
    assert "cannot change dx (run has 0.02, given 0.01)" in capsys.readouterr().err
    assert cli.main(["run", "upsetting-3d", "--out", str(full_run), "--resume"]) == 2
    assert "is a run of scene 'upsetting-2d'" in capsys.readouterr().err
    # Resuming a finished run simulates nothing (simulate is forbidden here) and rewrites its outputs.
    before = (full_run / "summary.json").read_text()
    assert cli.main(["run", "upsetting-2d", "--out", str(full_run), "--resume", "--no-progress"]) == 0
    assert (full_run / "summary.json").read_text() == before


def test_scenes_lists_parameters_defaults_units_ranges(capsys):
    assert cli.main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "upsetting-2d:" in out and "impression-die-2d:" in out
    line = next(ln for ln in out.splitlines() if ln.split()[:1] == ["reduction"])
    assert line.split()[:4] == ["reduction", "0.4", "1", "[0.0,"]


def test_value_parsing_follows_the_parameter_type(monkeypatch):
    assert cli.parse_sets("upsetting-2d", ["dx=0.02m", "width=1", "kernel=cubic_spline"]) == {
        "dx": 0.02,
        "width": 1,
        "kernel": "cubic_spline",
    }
    flag = Scene("flag-scene", "", lambda **kw: None, {"mirror": Parameter(False, "", "a switch")})
    monkeypatch.setitem(SCENES, "flag-scene", flag)
    assert cli.parse_sets("flag-scene", ["mirror=TRUE"]) == {"mirror": True}
    assert cli.parse_sets("flag-scene", ["mirror=No"]) == {"mirror": False}
    assert cli.parse_sets("flag-scene", ["mirror=0"]) == {"mirror": False}
    for text in ("maybe", "off"):
        with pytest.raises(cli.UsageError, match=f"mirror must be true/false/yes/no/1/0 \\(any case\\), got '{text}'"):
            cli.parse_value("flag-scene", "mirror", text)


def test_run_writes_result_h5(full_run):
    with h5py.File(full_run / io.RESULT_NAME, "r") as f:
        assert f.attrs["complete"] and f.attrs["n_frames"] == 7 and f.attrs["steps_done"] == 300
        assert f["frames/x"].shape == (7, 100, 2) and f["frames/eps_p"].shape == (7, 100)
        assert f["dies/offset"].shape == (300, 2, 2) and list(f["dies"].attrs["names"]) == ["lower", "upper"]
        assert f["scene"].attrs["dx"] == 0.02 and f["scene"].attrs["dx.unit"] == "m"
        assert f["scene"].attrs["reduction.unit"] == "1" and f["scene"].attrs["kernel"] == "wendland_c2"
        dt = float(f["params/dt"][()])
        assert f["params/dt"].attrs["unit"] == "s" and f["params/material/K"].attrs["unit"] == "Pa"
        # Step times and the prescribed die motion: uniform acceleration to the die speed over the ramp.
        t = f["dies/t"][()]
        np.testing.assert_allclose(t, dt * np.arange(1, 301), rtol=1e-4)
        np.testing.assert_allclose(f["frames/t"][()], dt * np.arange(0, 301, 50), rtol=1e-4)
        ramp = float(f["params/dies/upper/ramp"][()])
        speed = -float(f["params/dies/upper/velocity"][1])
        travel = np.where(t < ramp, 0.5 * speed / ramp * t**2, speed * (t - 0.5 * ramp))
        np.testing.assert_allclose(-f["dies/offset"][:, 1, 1], travel, rtol=1e-3, atol=1e-9)
        assert not f["dies/offset"][:, 0].any()
        np.testing.assert_array_equal(f["frames/die_offset"][1:], f["dies/offset"][49::50])
        # The workpiece pushes the moving die up once in contact.
        assert f["dies/force"][-1, 1, 1] > 0
        assert bool(f["outcomes"].attrs["closed"]) == json.loads(f["outcomes/json"][()])["closed"]
        assert f["restart/slot0"].attrs["steps"] == 300 or f["restart/slot1"].attrs["steps"] == 300


def test_run_writes_xdmf_summary_and_pictures(full_run):
    check_xdmf(full_run / io.XDMF_NAME, full_run / io.RESULT_NAME)
    assert len(ET.parse(full_run / io.XDMF_NAME).getroot().find("Domain/Grid").findall("Grid")) == 7
    summary = json.loads((full_run / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["n_steps"] == 300 and summary["n_particles"] == 100 and isinstance(summary["closed"], bool)
    assert summary["parameters"]["dx"] == 0.02 and "fill_fraction" not in summary
    for name in ("plastic_strain.png", "die_position.png"):
        img = imread(full_run / name)
        assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and np.ptp(img) > 0
    assert not (full_run / "strata.png").exists()  # upsetting has no strata


def test_xdmf_opens_in_vtk_reader_with_every_frame(full_run):
    """VTK's XDMF reader (the one ParaView uses) sees every saved frame, with the particles where the HDF5
    file has them."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
    from vtkmodules.vtkIOXdmf2 import vtkXdmfReader

    reader = vtkXdmfReader()
    reader.SetFileName(str(full_run / io.XDMF_NAME))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    with h5py.File(full_run / io.RESULT_NAME) as f:
        np.testing.assert_allclose(times, f["frames/t"][:], rtol=1e-6)
        reader.UpdateTimeStep(times[-1])
        reader.Update()
        grid = reader.GetOutputDataObject(0).GetBlock(0)  # the particles; the dies follow
        points = vtk_to_numpy(grid.GetPoints().GetData())
        np.testing.assert_array_equal(points[:, :2], f["frames/x"][-1])
        eps = vtk_to_numpy(grid.GetPointData().GetArray("eps_p"))
        np.testing.assert_array_equal(eps, f["frames/eps_p"][-1])


def test_interrupted_run_resumes_to_the_uninterrupted_result(full_run, tmp_path, monkeypatch, capsys):
    """Ctrl-C right after the first chunk is written, then ``--resume``: every frame, every step's die state,
    the final state and the outcomes equal those of the run never interrupted, bit for bit (the restart
    holds the state and the neighbour list, so the resumed arithmetic is the same)."""
    out = tmp_path / "cut"
    out.mkdir()
    for stale in ("summary.json", "strata.png"):
        (out / stale).write_text("from an earlier run")
    append = io.ResultFile.append

    def append_then_interrupt(self, *a, **k):
        append(self, *a, **k)
        raise KeyboardInterrupt

    monkeypatch.setattr(io.ResultFile, "append", append_then_interrupt)
    assert cli.main(["run", *RUN, "--out", str(out)]) == cli.EXIT_INTERRUPTED
    assert "--resume" in capsys.readouterr().err
    info = io.read_info(out / io.RESULT_NAME)
    assert (info.n_frames, info.steps_done, info.complete) == (3, 100, False)
    assert not (out / "summary.json").exists() and not (out / "strata.png").exists()
    monkeypatch.undo()
    assert cli.main(["run", "upsetting-2d", "--out", str(out), "--resume", "--no-progress"]) == 0
    with h5py.File(full_run / io.RESULT_NAME, "r") as a, h5py.File(out / io.RESULT_NAME, "r") as b:
        for group in ("frames", "dies"):
            for name in a[group]:
                assert np.array_equal(a[group][name][()], b[group][name][()]), f"{group}/{name}"
        slot_a = a["restart"][f"slot{a['restart'].attrs['current']}/state"]
        slot_b = b["restart"][f"slot{b['restart'].attrs['current']}/state"]
        names = []
        slot_a.visit(lambda n: names.append(n) if isinstance(slot_a[n], h5py.Dataset) else None)
        assert "x" in names and "diag/max_penetration" in names
        for name in names:
            assert np.array_equal(slot_a[name][()], slot_b[name][()]), name
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (full_run, out))
    sa.pop("wall_time_s"), sb.pop("wall_time_s")
    assert sa == sb


def test_run_interrupted_mid_chunk_keeps_its_finished_frames(full_run, tmp_path, monkeypatch, capsys):
    """Ctrl-C one frame into the second chunk: that frame is written too (a shorter chunk), and ``--resume``
    from it still gives the uninterrupted run bit for bit."""
    out = tmp_path / "mid"

    def interrupt_at_150(self, steps):
        if steps == 150:
            raise KeyboardInterrupt

    monkeypatch.setattr(cli._Progress, "__call__", interrupt_at_150)
    assert cli.main(["run", *RUN, "--out", str(out)]) == cli.EXIT_INTERRUPTED
    assert "4 frames (150 of 300 steps) kept" in capsys.readouterr().err
    monkeypatch.undo()
    assert cli.main(["run", "upsetting-2d", "--out", str(out), "--resume", "--no-progress"]) == 0
    with h5py.File(full_run / io.RESULT_NAME, "r") as a, h5py.File(out / io.RESULT_NAME, "r") as b:
        for group in ("frames", "dies"):
            for name in a[group]:
                assert np.array_equal(a[group][name][()], b[group][name][()]), f"{group}/{name}"
