"""Paper Figure 1: impression-die forging at 4.0e5 N, frames coloured by plastic strain (blue 0, green 0.5,
red 1.0), with the outcomes of the run.

Run ``python experiments/paper/paper_fig1_strain.py [--quick] [--set KEY=VALUE ...] [--tag TAG]``; writes
``experiments/results/paper_fig1_strain/<tag>.{png,json}`` (tag ``default``, ``quick``, ``[quick_]TAG``). ``--quick`` simulates only the first 4 ms (a smoke
test of the pipeline, not the figure). The helpers here (:func:`run_case`, :func:`draw_frame`) are shared by
the other impression-die figure scripts.

The paper (Figure 1) reports the force felt by the work piece from about 10 ms, high strain near the two
contacts with the lower die by 40 ms, and the forging completed soon after 60 ms with high strain in the
side regions, moderate strain along the bottom and low strain across the top and middle.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LinearSegmentedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch

import jaxforge as jf
from jaxforge import outcomes
from jaxforge.overrides import parse_scene_sets

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

RESULTS = record.results_dir(__file__)
STRAIN_CMAP = LinearSegmentedColormap.from_list("paper_strain", ["blue", "green", "red"])
QUICK = {"end_time": 0.004, "n_frames": 4}
SCALARS = (
    "closed",
    "closure_time_s",
    "final_gap_m",
    "fill_fraction",
    "fill_fraction_smooth",
    "flash_mass_fraction",
    "flash_mass_fraction_smooth",
    "flash_mass_kg",
    "peak_working_force_N",
    "impact_force_N",
    "press_work_J",
    "max_plastic_strain",
    "lap_particle_count",
    "lap_particle_count_smooth",
    "plastic_work_J",
    "max_kinetic_energy_J",
    "max_kinetic_to_plastic_work",
    "n_particles",
    "n_steps",
    "wall_time_s",
)


def parse_sets(items: list[str], scene: str = "impression-die-2d") -> dict:
    """``KEY=VALUE`` strings to overrides of ``scene``, read by its parameters' types (:mod:`jaxforge.overrides`)."""
    return parse_scene_sets(scene, items)


def run_case(scene: str = "impression-die-2d", **overrides):
    """Build and run a scene; return ``(setup, result, summary)``."""
    setup = jf.build_scene(scene, **overrides)
    t0 = time.perf_counter()
    result = jf.simulate(setup.config, setup.params, setup.state, n_steps=setup.n_steps, save_every=setup.save_every)
    summary = outcomes.summarize(setup, result)
    print(
        f"{scene} {overrides}: {summary['n_particles']} particles, {summary['n_steps']} steps in "
        f"{time.perf_counter() - t0:.1f} s; closed={summary['closed']} at {summary['closure_time_s']}, "
        f"fill={summary['fill_fraction']}, flash={summary['flash_mass_fraction']}, "
        f"peak working force={summary['peak_working_force_N']:.3g} N, impact={summary.get('impact_force_N')}, "
        f"max strain={summary['max_plastic_strain']:.3g}, max KE/plastic work={summary.get('max_kinetic_to_plastic_work')}",
        flush=True,
    )
    return setup, result, summary


def scalars(summary: dict) -> dict:
    return {k: summary[k] for k in SCALARS if k in summary}


def frame_index(result, t: float) -> int:
    """Index of the saved frame closest to time ``t``."""
    return int(np.argmin(np.abs(np.asarray(result.trajectory.frames["t"]) - t)))


def draw_frame(ax, setup, result, frame: int, colour, *, cmap=STRAIN_CMAP, vmin=0.0, vmax=1.0, title=None):
    """Particles of saved ``frame`` coloured by ``colour`` (per particle), with the dies where they were."""
    traj = result.trajectory
    x = np.asarray(traj.frames["x"][frame])
    t = float(traj.frames["t"][frame])
    step = int(np.argmin(np.abs(np.asarray(traj.die_t) - t)))
    for k, spec in enumerate(setup.config.dies):
        verts = np.asarray(spec.shape.vertices) + np.asarray(traj.die_offset[step, k])
        ax.add_patch(PolygonPatch(verts, closed=True, facecolor="0.75", edgecolor="0.4", lw=0.5))
    size = (72.0 * float(setup.params.dx) * 3.2) ** 2
    ax.scatter(x[:, 0], x[:, 1], c=colour, cmap=cmap, vmin=vmin, vmax=vmax, s=size, marker="s", linewidths=0)
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(-0.4, 0.45)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title or f"{1e3 * t:.0f} ms", fontsize=8)


def save_figure(fig: Figure, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def save_json(data: dict, path: Path) -> None:
    record.write_json(path, data)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="simulate 4 ms only (smoke test)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="scene parameter override")
    ap.add_argument("--tag", default="", help="tag of the output file names (e.g. dx10mm)")
    args = ap.parse_args()
    overrides = {**(QUICK if args.quick else {}), **parse_sets(args.set)}
    setup, result, summary = run_case(**overrides)
    times = [0.0, 0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07] if not args.quick else [0.0, 0.004]
    fig = Figure(figsize=(12, 6.5))
    frames = sorted({frame_index(result, t) for t in times})
    cols = 4
    rows = int(np.ceil(len(frames) / cols))
    for n, f in enumerate(frames):
        ax = fig.add_subplot(rows, cols, n + 1)
        draw_frame(ax, setup, result, f, np.asarray(result.trajectory.frames["eps_p"][f]))
    fig.suptitle(
        f"impression-die-2d, {setup.facts.details['force_N']:.1e} N, dx = {1e3 * float(setup.params.dx):.0f} mm: "
        "plastic strain (blue 0, green 0.5, red 1.0)"
    )
    tag = record.tag("quick" if args.quick else "", args.tag)
    save_figure(fig, RESULTS / f"{tag}.png")
    t_contact = None
    fs = outcomes.force_stroke(setup, result.trajectory)
    if fs is not None and np.any(fs[1] > 0):
        t_contact = float(np.asarray(result.trajectory.die_t)[np.argmax(fs[1] > 0)])
    data = {
        "overrides": overrides,
        "contact_time_s": t_contact,
        "paper": {"contact_time_s": 0.010, "closure_time_s": 0.06, "closed_position_m": 0.025},
        "ours": scalars(summary),
        "plastic_strain": summary["plastic_strain"],
        "underfill_regions": summary["underfill_regions"],
        "asymmetry": summary["asymmetry"],
    }
    print(json.dumps({k: data[k] for k in ("contact_time_s", "paper")}))
    save_json(data, RESULTS / f"{tag}.json")


if __name__ == "__main__":
    main()
