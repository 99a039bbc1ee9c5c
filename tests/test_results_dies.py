"""The dies in the result files: each die's mesh lies on its surface, and ParaView's XDMF reader (VTK's
``vtkXdmfReader``) shows each die where the run had it at every frame. No rollout is compiled: chunks are
built from the scene's initial state (as in test_io.py)."""

import h5py
import jax.numpy as jnp
import numpy as np
import pytest
from test_io import create, fake_chunk, make_setup

from jaxforge import geometry, io
from jaxforge.die_mesh import die_mesh
from jaxforge.solver import allocate_neighbors


def test_2d_outline_lies_on_the_box_and_is_closed_by_the_region():
    box = geometry.Box((-1.0, -0.2), (1.0, 0.0))
    region = (np.array([-0.5, -1.0]), np.array([0.5, 1.0]))
    points, cells = die_mesh(box, region, 0.01)
    assert cells.shape[1] == 2 and cells.max() < len(points)
    np.testing.assert_allclose(points.min(0), [-0.5, -0.2], atol=1e-6)
    np.testing.assert_allclose(points.max(0), [0.5, 0.0], atol=1e-6)
    inside = np.abs(points[:, 0]) < 0.5 - 1e-6  # off the region's cut, the outline is the box's surface
    phi = np.asarray(geometry.batched_sdf(box)(jnp.asarray(points[inside])))
    assert np.abs(phi).max() < 1e-3 * 0.01
    # Every point ends two segments: the outline is closed.
    assert np.all(np.bincount(cells.ravel(), minlength=len(points)) == 2)


def test_3d_surface_lies_on_the_cylinder():
    cyl = geometry.Cylinder((0.0, 0.0, 0.1), 0.05, 0.2, axis=2)
    points, cells = die_mesh(cyl, (np.full(3, -1.0), np.full(3, 1.0)), 0.01)
    assert cells.shape[1] == 4 and len(cells) > 100
    phi = np.asarray(geometry.batched_sdf(cyl)(jnp.asarray(points)))
    assert np.abs(phi).max() < 1e-4
    np.testing.assert_allclose(points.min(0), [-0.05, -0.05, 0.0], atol=2e-3)
    np.testing.assert_allclose(points.max(0), [0.05, 0.05, 0.2], atol=2e-3)


@pytest.fixture(scope="module")
def moved_run(tmp_path_factory):
    """A result file of two chunks whose dies are moved down by 1 mm and then 3 mm."""
    setup = make_setup()
    path = tmp_path_factory.mktemp("dies") / "result.h5"
    with create(path, setup) as rf:
        for shift in (0.001, 0.003):
            state, traj = fake_chunk(setup, 2, shift)
            traj.frames["t"] = np.array([shift, shift + 1e-4], np.float32)  # distinct frame times for the reader
            rf.append(state, traj, allocate_neighbors(setup.config, state), wall_time_s=1.0)
    return setup, path


def test_moving_die_mesh_follows_its_offset_in_the_hdf5_file(moved_run):
    setup, path = moved_run
    with h5py.File(path, "r") as f:
        upper, lower = f["die_geometry/upper"], f["die_geometry/lower"]
        assert "frames" not in lower and set(upper["frames"]) == {str(i) for i in range(5)}
        for i in range(5):
            offset = f["frames/die_offset"][i, 1]
            np.testing.assert_allclose(upper["frames"][str(i)][()], upper["points"][()] + offset, atol=1e-7)


def test_paraview_reader_shows_each_die_moved_by_its_offset(moved_run):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
    from vtkmodules.vtkIOXdmf2 import vtkXdmfReader

    setup, path = moved_run
    reader = vtkXdmfReader()
    reader.SetFileName(str(path.with_name(io.XDMF_NAME)))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    with h5py.File(path, "r") as f:
        assert len(times) == f.attrs["n_frames"] == 5
        rest = {name: f[f"die_geometry/{name}/points"][()] for name in ("lower", "upper")}
        for i, t in enumerate(times):
            reader.UpdateTimeStep(t)
            reader.Update()
            blocks = reader.GetOutputDataObject(0)
            names = [blocks.GetMetaData(b).Get(blocks.NAME()) for b in range(blocks.GetNumberOfBlocks())]
            assert names == ["particles", "die_lower", "die_upper"]
            for b, (k, name) in zip((1, 2), enumerate(("lower", "upper"))):
                grid = blocks.GetBlock(b)
                points = vtk_to_numpy(grid.GetPoints().GetData())[:, :2]
                # The lower die is fixed (the fake chunks move it too, which a run never does): it stays put.
                offset = f["frames/die_offset"][i, k] if name == "upper" else 0.0
                np.testing.assert_allclose(points, rest[name] + offset, atol=1e-7)
                assert grid.GetNumberOfCells() == f[f"die_geometry/{name}/cells"].shape[0]
                lo, hi = rest[name].min(0) + offset, rest[name].max(0) + offset
                np.testing.assert_allclose(np.array(grid.GetBounds())[[0, 2, 1, 3]], [*lo, *hi], atol=1e-7)
        assert f["frames/die_offset"][-1, 1, 1] == pytest.approx(-0.003)
