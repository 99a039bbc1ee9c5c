"""The picture of a set-up that ``jaxforge check`` draws: the blank's particles and the dies' solid sections.

2D: the plane itself; 3D: the section through the blank's centre normal to y (x-z plane), particles within
half a spacing of it. Dies are their signed distance's negative region on a grid of a quarter spacing.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from jaxforge.geometry import batched_sdf  # noqa: E402
from jaxforge.model import Setup  # noqa: E402

DIE_COLOURS = ("0.55", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown")
MAX_SAMPLES = 400


def draw_setup(setup: Setup, path, title: str = "") -> Path:
    """Draw ``setup``'s blank and dies at time 0 into the PNG ``path``; returns it."""
    x = np.asarray(setup.state.x, float)
    dim, dx = x.shape[1], float(setup.params.dx)
    lo, hi = (np.asarray(c, float) for c in setup.config.domain)
    axes = (0, 1) if dim == 2 else (0, 2)
    if dim == 3:
        y0 = 0.5 * (x[:, 1].min() + x[:, 1].max())
        x = x[np.abs(x[:, 1] - y0) <= 0.5 * dx]
    spacing = max(0.25 * dx, float(np.max(hi - lo)) / MAX_SAMPLES)
    u = np.arange(lo[axes[0]], hi[axes[0]] + spacing, spacing)
    w = np.arange(lo[axes[1]], hi[axes[1]] + spacing, spacing)
    uu, ww = np.meshgrid(u, w)
    pts = np.zeros((uu.size, dim))
    pts[:, axes[0]], pts[:, axes[1]] = uu.ravel(), ww.ravel()
    if dim == 3:
        pts[:, 1] = y0
    fig, ax = plt.subplots(figsize=(7, 6))
    for k, die in enumerate(setup.config.dies):
        phi = np.asarray(batched_sdf(die.shape)(pts.astype(setup.state.x.dtype))).reshape(uu.shape)
        colour = DIE_COLOURS[k % len(DIE_COLOURS)]
        ax.contourf(uu, ww, phi, levels=[-np.inf, 0.0], colors=[colour], alpha=0.6)
        ax.contour(uu, ww, phi, levels=[0.0], colors=[colour], linewidths=1.0)
        inside = np.argwhere(phi < 0)
        if inside.size:
            i, j = inside[len(inside) // 2]
            ax.annotate(die.name, (uu[i, j], ww[i, j]), ha="center", va="center", fontsize=9)
    size = max(1.0, (72 * 6 * dx / float(np.max(hi - lo))) ** 2)
    ax.scatter(x[:, axes[0]], x[:, axes[1]], s=size, c="tab:red", marker="s", linewidths=0, label="blank")
    names = "xyz"
    ax.set_xlabel(f"{names[axes[0]]} [m]")
    ax.set_ylabel(f"{names[axes[1]]} [m]")
    ax.set_xlim(lo[axes[0]], hi[axes[0]])
    ax.set_ylim(lo[axes[1]], hi[axes[1]])
    ax.set_aspect("equal")
    n = setup.state.x.shape[0]
    section = "" if dim == 2 else ", section y = %.3g m" % y0
    ax.set_title(f"{title}: {n:,} particles, dx = {dx:.3g} m{section}")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
