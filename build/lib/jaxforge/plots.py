"""Pictures of a run (matplotlib's Agg canvas, without pyplot's global state): frames coloured by plastic strain and by strata, and the die curves.

2D runs are drawn whole; 3D runs as the section one particle spacing thick through the middle of the
blank's y-extent, in the x-z plane. Each die is filled where its signed distance is negative, in its own colour
(:data:`DIE_COLOURS`, the first die darkest) with a dark outline, so that dies in contact stay apart. Times are in ms.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import EllipseCollection
from matplotlib.colors import BoundaryNorm, LinearSegmentedColormap, ListedColormap, Normalize
from matplotlib.figure import Figure

from jaxforge import outcomes
from jaxforge.geometry import batched_sdf
from jaxforge.model import Setup

# The paper's Figure 1 colours plastic strain blue at 0, green at 0.5 and red at 1.0.
STRAIN_CMAP = LinearSegmentedColormap.from_list("paper_strain", ["blue", "green", "red"])
STRAIN_RANGE = (0.0, 1.0)
N_PANELS = 4
PICTURES = ("plastic_strain.png", "strata.png", "die_position.png")
DIE_GRID = 200
DIE_COLOURS = ("0.45", "0.75", "#b3c6e0", "#e0cdb3", "#c6e0b3")


def frame_choice(n_frames: int, n: int = N_PANELS) -> list[int]:
    """Up to ``n`` frame indices spread evenly from the first frame to the last."""
    return sorted(set(np.linspace(0, n_frames - 1, min(n, n_frames)).round().astype(int).tolist()))


def _plane(dim: int) -> tuple[int, int]:
    return (0, 1) if dim == 2 else (0, 2)


def _section(x: np.ndarray, x0: np.ndarray, dx: float) -> np.ndarray:
    """Mask of the particles shown: all in 2D, the mid-y slab of thickness ``dx`` in 3D."""
    if x.shape[1] == 2:
        return np.ones(x.shape[0], bool)
    levels = x0[:, 1]
    mid = levels[np.argmin(np.abs(levels - np.median(levels)))]
    return np.abs(x[:, 1] - mid) <= 0.5 * dx


def _draw_dies(ax, setup: Setup, offsets: np.ndarray, lo: np.ndarray, hi: np.ndarray, y_mid: float) -> None:
    a, b = _plane(setup.config.dim)
    u, w = np.meshgrid(np.linspace(lo[0], hi[0], DIE_GRID), np.linspace(lo[1], hi[1], DIE_GRID))
    pts = np.zeros(u.shape + (setup.config.dim,))
    pts[..., a], pts[..., b] = u, w
    if setup.config.dim == 3:
        pts[..., 1] = y_mid
    flat = jnp.asarray(pts.reshape(-1, setup.config.dim))
    for k, spec in enumerate(setup.config.dies):
        phi = np.asarray(batched_sdf(spec.shape)(flat - jnp.asarray(offsets[k], flat.dtype))).reshape(u.shape)
        if (phi < 0).any():
            colour = DIE_COLOURS[k % len(DIE_COLOURS)]
            ax.contourf(u, w, phi, levels=[phi.min() - 1.0, 0.0], colors=[colour], zorder=0)
            ax.contour(u, w, phi, levels=[0.0], colors=["0.15"], linewidths=0.6, zorder=0.5)


def _panels(
    path: Path,
    setup: Setup,
    xs: list[np.ndarray],
    values: list[np.ndarray],
    times: list[float],
    offsets: list[np.ndarray],
    *,
    cmap,
    norm,
    label: str,
    title: str,
    ticks=None,
    extend: str = "neither",
) -> Path:
    dim = setup.config.dim
    a, b = _plane(dim)
    dx = float(setup.params.dx)
    x0 = np.asarray(setup.state.x0)
    shown = [_section(x, x0, dx) for x in xs]
    pts = np.concatenate([x[m][:, (a, b)] for x, m in zip(xs, shown)])
    span = pts.max(0) - pts.min(0)
    lo, hi = pts.min(0) - 0.15 * span - 2 * dx, pts.max(0) + 0.15 * span + 2 * dx
    y_mid = float(np.median(x0[:, 1])) if dim == 3 else 0.0
    n = len(xs)
    fig = Figure(figsize=(3.2 * n + 1.2, 3.2 * (hi[1] - lo[1]) / (hi[0] - lo[0]) + 1.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax in axes:
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
    fig.colorbar(
        ScalarMappable(norm=norm, cmap=cmap), ax=list(axes), label=label, ticks=ticks, shrink=0.8, extend=extend
    )
    for ax, x, v, t, off, m in zip(axes, xs, values, times, offsets, shown):
        _draw_dies(ax, setup, off, lo, hi, y_mid)
        # Discs 0.9 dx wide in data units, so that the blank looks solid at any resolution and figure size.
        d = np.full(int(m.sum()), 0.9 * dx)
        discs = EllipseCollection(
            d, d, np.zeros_like(d), units="xy", offsets=x[m][:, (a, b)], offset_transform=ax.transData
        )
        discs.set(array=np.asarray(v[m], float), cmap=cmap, norm=norm, linewidth=0)
        ax.add_collection(discs)
        ax.set_title(f"t = {1e3 * t:.4g} ms", fontsize=9)
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]" if dim == 2 else "z [m]")
    fig.suptitle(title + (", mid-y section" if dim == 3 else ""), fontsize=10)
    fig.savefig(path, dpi=120)
    return path


def strain_frames(path, setup: Setup, xs, eps_p, times, offsets, scene: str = "") -> Path:
    """Frames coloured by equivalent plastic strain (blue 0, green 0.5, red >= 1.0, as the paper's Figure 1);
    strains above 1.0 are red too, and the colour bar then ends in an arrow and its label gives the maximum."""
    top = max(float(np.max(e)) for e in eps_p)
    over = top > STRAIN_RANGE[1]
    return _panels(
        Path(path),
        setup,
        xs,
        eps_p,
        times,
        offsets,
        cmap=STRAIN_CMAP,
        norm=Normalize(*STRAIN_RANGE),
        label=f"plastic strain (max {top:.3g})" if over else "plastic strain",
        title=f"{scene} plastic strain".strip(),
        extend="max" if over else "neither",
    )


def strata_frames(path, setup: Setup, xs, times, offsets, scene: str = "") -> Path:
    """Frames coloured by each particle's initial stratum (:func:`jaxforge.outcomes.strata_labels`)."""
    labels = np.asarray(outcomes.strata_labels(setup))
    uniq = np.unique(labels)
    index = np.searchsorted(uniq, labels)
    tab10 = matplotlib.colormaps["tab10"]
    colours = ListedColormap([tab10(i % 10) for i in range(uniq.size)])
    norm = BoundaryNorm(np.arange(uniq.size + 1) - 0.5, uniq.size)
    return _panels(
        Path(path),
        setup,
        xs,
        [index] * len(xs),
        times,
        offsets,
        cmap=colours,
        norm=norm,
        label="initial stratum",
        title=f"{scene} strata".strip(),
        ticks=np.arange(uniq.size) if uniq.size <= 20 else None,
    )


def die_curves(path, setup: Setup, trajectory, scene: str = "") -> Path | None:
    """The driven die's position against time [ms] and the force-stroke curve (``None`` without a moving die),
    with the closure (dotted line), the impact of a force-driven ram (marker) and its applied force (dashed)."""
    k = outcomes.driven_die(setup)
    if k is None or not np.asarray(trajectory.die_t).size:
        return None
    t_ms = 1e3 * np.asarray(trajectory.die_t)
    pos = outcomes.die_position(setup, trajectory)
    closure = outcomes.closure(setup, trajectory) if outcomes.closure_travel(setup) is not None else {}
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    if pos is not None:
        ax1.plot(t_ms, pos[1])
        ax1.set_ylabel("die position [m]")
    else:
        ax1.plot(t_ms, outcomes.die_travel(setup, trajectory.die_offset))
        ax1.set_ylabel("die travel [m]")
    if closure.get("closed"):
        ax1.axvline(1e3 * closure["closure_time_s"], color="0.4", ls=":", lw=1, label="closed")
        ax1.legend(fontsize=8)
    ax1.set_xlabel("t [ms]")
    name = setup.config.dies[k].name
    ax1.set_title(f"{name} die", fontsize=9)
    fs = outcomes.force_stroke(setup, trajectory)
    if fs is not None:
        stroke, force = fs
        ax2.plot(stroke, force, lw=1)
        applied = outcomes.applied_force(setup)
        if applied is not None:
            ax2.axhline(applied, color="C1", ls="--", lw=1, label=f"applied {applied:.3g} N")
        peaks = outcomes.force_peaks(setup, trajectory)
        if closure.get("closed"):
            shut = int(np.nonzero(np.asarray(trajectory.die_t) >= closure["closure_time_s"])[0][0])
            ax2.axvline(stroke[shut], color="0.4", ls=":", lw=1, label="closed")
        if "impact" in peaks:
            i = peaks["impact_step"]
            ax2.plot(stroke[i], force[i], "v", color="C3", label=f"impact {force[i]:.3g} N")
        ax2.axhline(peaks["working"], color="C2", ls="-.", lw=1, label=f"peak working {peaks['working']:.3g} N")
        ax2.legend(fontsize=7, loc="upper left")
        thick = setup.facts.thickness
        per = (
            f", slab {thick:g} m thick"
            if setup.config.dim == 2 and thick
            else (", per m depth" if setup.config.dim == 2 else "")
        )
        ax2.set_xlabel("stroke [m]")
        ax2.set_ylabel(f"force [N{per}]")
        ax2.set_title("force-stroke", fontsize=9)
    for ax in (ax1, ax2):
        ax.ticklabel_format(style="sci", scilimits=(-2, 3))
    fig.suptitle(scene, fontsize=10)
    fig.savefig(path, dpi=120)
    return Path(path)


def write_pictures(out_dir, h5_path, setup: Setup, trajectory, scene: str = "") -> list[Path]:
    """Write ``plastic_strain.png``, ``strata.png`` (for a scene with strata) and ``die_position.png`` (with a
    moving die) for the run in ``h5_path`` (frames read from the file) with its ``trajectory`` of die states;
    returns the files written."""
    out_dir = Path(out_dir)
    with h5py.File(h5_path, "r") as h5:
        fr = h5["frames"]
        pick = frame_choice(int(h5.attrs["n_frames"]))
        xs = [fr["x"][i] for i in pick]
        times = [float(fr["t"][i]) for i in pick]
        offsets = [fr["die_offset"][i] for i in pick]
        eps = [fr["eps_p"][i] for i in pick] if "eps_p" in fr else None
    written = []
    if eps is not None:
        written.append(strain_frames(out_dir / PICTURES[0], setup, xs, eps, times, offsets, scene))
    if outcomes.has_strata(setup):
        written.append(strata_frames(out_dir / PICTURES[1], setup, xs, times, offsets, scene))
    die = die_curves(out_dir / PICTURES[2], setup, trajectory, scene)
    if die is not None:
        written.append(die)
    return written


__all__ = ["PICTURES", "frame_choice", "strain_frames", "strata_frames", "die_curves", "write_pictures", "STRAIN_CMAP"]
