"""A picture of ``result.xmf`` as ParaView shows it, made with VTK's own XDMF reader (``vtkXdmfReader``, the
one ParaView uses) and renderer, off screen: the particles coloured by plastic strain and each die's outline,
at four frames of a run of the impression-die forging.

Runs ``jaxforge run impression-die-2d`` (its defaults, or ``--set`` values) into ``--out`` (default a
temporary folder), then renders ``experiments/results/paraview_dies/impression_die_2d.png``. Only the reader's
output is drawn, so the picture shows what a ParaView user gets from the file.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (the OpenGL back end)
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
from vtkmodules.vtkFiltersCore import vtkGlyph3D
from vtkmodules.vtkFiltersSources import vtkSphereSource
from vtkmodules.vtkIOImage import vtkPNGWriter
from vtkmodules.vtkIOXdmf2 import vtkXdmfReader
from vtkmodules.vtkRenderingCore import (
    vtkActor,
    vtkColorTransferFunction,
    vtkDataSetMapper,
    vtkPolyDataMapper,
    vtkRenderer,
    vtkRenderWindow,
    vtkWindowToImageFilter,
)

from jaxforge import cli, io

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

RESULTS = record.results_dir(__file__)
DIE_COLOURS = {"die_lower": (0.35, 0.35, 0.35), "die_upper": (0.1, 0.3, 0.8)}


def strain_colours() -> vtkColorTransferFunction:
    """Blue 0, green 0.5, red 1.0 and above, as the paper's Figure 1 and ``plastic_strain.png``."""
    ctf = vtkColorTransferFunction()
    for value, rgb in ((0.0, (0, 0, 1)), (0.5, (0, 0.5, 0)), (1.0, (1, 0, 0))):
        ctf.AddRGBPoint(value, *rgb)
    ctf.ClampingOn()
    return ctf


def render(xmf: Path, png: Path, n_panels: int = 4, size=(400, 320)) -> Path:
    """Render ``n_panels`` frames of ``xmf`` side by side into ``png`` (particles as discs 0.9 dx wide, ``dx``
    read from the ``result.h5`` beside it)."""
    with h5py.File(xmf.with_name(io.RESULT_NAME), "r") as f:
        dx = float(f["params/dx"][()])
    png.parent.mkdir(parents=True, exist_ok=True)
    reader = vtkXdmfReader()
    reader.SetFileName(str(xmf))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    picks = [times[i] for i in np.linspace(0, len(times) - 1, n_panels).round().astype(int)]
    window = vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.SetSize(size[0] * n_panels, size[1])
    ctf = strain_colours()
    for j, t in enumerate(picks):
        reader.UpdateTimeStep(t)
        reader.Update()
        blocks = reader.GetOutputDataObject(0)
        ren = vtkRenderer()
        ren.SetViewport(j / n_panels, 0.0, (j + 1) / n_panels, 1.0)
        ren.SetBackground(1.0, 1.0, 1.0)
        for b in range(blocks.GetNumberOfBlocks()):
            name = blocks.GetMetaData(b).Get(blocks.NAME())
            data = blocks.GetBlock(b).NewInstance()
            data.DeepCopy(blocks.GetBlock(b))
            actor = vtkActor()
            if name == "particles":
                data.GetPointData().SetActiveScalars("eps_p")
                sphere = vtkSphereSource()
                sphere.SetRadius(0.45 * dx)
                glyph = vtkGlyph3D()
                glyph.SetInputData(data)
                glyph.SetSourceConnection(sphere.GetOutputPort())
                glyph.SetScaleModeToDataScalingOff()
                glyph.SetColorModeToColorByScalar()
                mapper = vtkPolyDataMapper()
                mapper.SetInputConnection(glyph.GetOutputPort())
                mapper.SetLookupTable(ctf)
                mapper.SetScalarRange(0.0, 1.0)
                mapper.SetScalarModeToUsePointFieldData()
                mapper.SelectColorArray("eps_p")
            else:
                mapper = vtkDataSetMapper()
                mapper.SetInputData(data)
                mapper.ScalarVisibilityOff()
                actor.GetProperty().SetColor(*DIE_COLOURS.get(name, (0.2, 0.2, 0.2)))
                actor.GetProperty().SetLineWidth(3.0)
            actor.SetMapper(mapper)
            ren.AddActor(actor)
        if j == 0:
            ren.ResetCamera()
            ren.GetActiveCamera().Zoom(1.3)
            camera = ren.GetActiveCamera()
        else:
            ren.SetActiveCamera(camera)  # one view for every frame, so the dies are seen to move
        window.AddRenderer(ren)
    window.Render()
    grab = vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.Update()
    writer = vtkPNGWriter()
    writer.SetFileName(str(png))
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()
    return png


def main(argv=None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--set", nargs="+", default=[], metavar="KEY=VALUE", help="impression-die-2d parameters")
    ap.add_argument("--out", type=Path, help="run folder (default: a temporary one)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / "run"
        argv = ["run", "impression-die-2d", "--out", str(out), "--overwrite", "--no-progress"]
        if args.set:
            argv += ["--set", *args.set]
        if cli.main(argv) != 0:
            raise SystemExit("the run failed")
        png = render(out / io.XDMF_NAME, RESULTS / "impression_die_2d.png")
    print(f"wrote {png}")
    return png


if __name__ == "__main__":
    main()
