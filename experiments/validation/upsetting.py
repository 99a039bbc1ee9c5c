"""Upsetting between flat dies: SPH force-stroke curves against analytic references.

Plane-strain block (``upsetting-2d``) and cylinder (``upsetting-3d``), frictionless and with Coulomb friction,
at several particle spacings. Prints, for each run, the largest force error relative to the reference
(rigid-plastic plane strain; exact elastic-plastic axisymmetric; slab method with friction) over the
height-reduction windows 5-20 % and 5-40 %, and the upper/lower die force imbalance (the workpiece's
inertia); saves the curves as PNG and the table as JSON in ``experiments/results/upsetting/`` (``default``, ``quick``,
``cylinder_study_h<h>``). The die is ramped to
10 m/s by default, with die ghosts and density diffusion (:mod:`jaxforge.boundary`).

    python experiments/validation/upsetting.py            # full: 2D at dx = 0.04, 0.02, 0.01 m; 3D (0.18 m x 0.12 m) at
                                               # 0.03, 0.02 m; twice the speed or alpha (2D, dx = 0.02 m);
                                               # and without die ghosts and density diffusion
    python experiments/validation/upsetting.py --quick    # smoke test: one coarse 2D run to 10 %
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import matplotlib
import numpy as np

import jaxforge as jf
from jaxforge.scenes.upsetting import axisymmetric_force, plane_strain_force, slab_force

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

RESULTS = record.results_dir(__file__)


def reference(dim, facts, stroke, friction):
    mat = jf.al6061()
    if friction > 0:
        return slab_force(mat, dim, facts.blank_width_lattice, facts.blank_height, stroke, friction)
    if dim == 2:
        return plane_strain_force(mat, facts.blank_width_lattice, facts.blank_height, stroke, elastic=False)
    return axisymmetric_force(mat, facts.blank_width_lattice, facts.blank_height, stroke)


def run_case(dim, dx, friction, reduction, speed, alpha, h_factor, ghosts=True, width=0.18, correction=False):
    size = {} if dim == 2 else {"width": width, "height": 0.12, "momentum_correction": correction}
    s = jf.build_scene(
        f"upsetting-{dim}d",
        dx=dx,
        friction=friction,
        reduction=reduction,
        speed=speed,
        alpha=alpha,
        h_factor=h_factor,
        die_ghosts=ghosts,
        density_diffusion=ghosts,
        **size,
    )
    r = jf.simulate(s.config, s.params, s.state, n_steps=s.n_steps, save_every=s.save_every)
    tr = r.trajectory
    axis = dim - 1
    stroke = -tr.die_offset[:, 1, axis]
    f_up, f_low = tr.die_force[:, 1, axis], -tr.die_force[:, 0, axis]
    ref = reference(dim, s.facts, stroke, friction)
    red = stroke / s.facts.blank_height
    row = {
        "dim": dim,
        "dx": dx,
        "particles": int(s.state.x.shape[0]),
        "steps": int(s.n_steps),
        "friction": friction,
        "speed": speed,
        "alpha": alpha,
        "h_factor": h_factor,
        "ghosts_and_diffusion": ghosts,
        "across": int(round(width / dx)) if dim == 3 else int(round(s.facts.blank_width / dx)),
        "momentum_correction": correction if dim == 3 else False,
        "wall_s": round(r.wall_time_s, 1),
        "max_penetration_dx": float(r.state.diag.max_penetration) / dx,
    }
    # From 5 %: the speed ramp ends at 1.6 % and the ringing it excites decays by then. The runs go to 41 %:
    # at the end of the stroke the die stops at once and the force collapses, a transient left out here.
    for lo, hi in ((0.05, 0.20), (0.05, 0.40)):
        sel = (red >= lo) & (red <= hi)
        if sel.any():
            err = f_up[sel] / ref[sel] - 1.0
            row[f"max_err_{int(lo * 100)}_{int(hi * 100)}"] = float(np.max(np.abs(err)))
            row[f"mean_err_{int(lo * 100)}_{int(hi * 100)}"] = float(np.mean(err))
            row[f"imbalance_{int(lo * 100)}_{int(hi * 100)}"] = float(
                np.mean(np.abs(f_up[sel] - f_low[sel]) / ref[sel])
            )
    # The force averaged over two wave transits (50 steps): single steps jump when a particle's contact or
    # neighbourhood changes (up to 14 % for one step in the runs without viscosity).
    smooth = np.convolve(f_up, np.ones(50) / 50, mode="same") / ref - 1.0
    sel = (red >= 0.05) & (red <= 0.40)
    row["max_err_smoothed_5_40"] = float(np.max(np.abs(smooth[sel])))
    row["signed_err"] = {f"{x:.2f}": float(smooth[np.argmin(np.abs(red - x))]) for x in STUDY_POINTS}
    curve = {"reduction": red[::10].tolist(), "force": f_up[::10].tolist(), "reference": ref[::10].tolist()}
    return row, curve


STUDY_POINTS = (0.05, 0.1, 0.2, 0.3, 0.4)


def viscous_excess_estimate(reduction, *, dx=0.02, h_factor=1.3, height=0.12, speed=10.0, alpha=0.5):
    """Monaghan's viscous stress ``sigma_zz - sigma_rr`` over ``sigma_y`` on a cubic lattice compressed affinely
    (volume kept) to ``reduction`` at the strain rate ``speed / H``: the virial ``(1/2V) sum_b f_ab (x) r_ba``
    of the viscous pair forces ``f_ab = -m_a m_b Pi_ab grad_a W_ab``. The free surface makes the solid carry
    ``-sigma_rr``, so this is the viscosity's share of the die force in frictionless upsetting."""
    from jaxforge.kernels import get_kernel

    mat = jf.al6061()
    rho, K, sy = float(mat.rho0), float(mat.K), float(mat.sigma_y)
    c, h = np.sqrt(K / rho), h_factor * dx
    s = dx * np.array([1 / np.sqrt(1 - reduction)] * 2 + [1 - reduction])
    grid = np.stack(np.meshgrid(*[np.arange(-6, 7)] * 3, indexing="ij"), -1).reshape(-1, 3) * s
    r_ab = grid[np.any(grid != 0, 1)]  # x_a - x_b for the particle a at the origin
    r = np.linalg.norm(r_ab, axis=1)
    rate = speed / (height * (1 - reduction))
    vr = np.einsum("ni,ij,nj->n", r_ab, np.diag([0.5 * rate, 0.5 * rate, -rate]), r_ab)  # (v_a - v_b) . r_ab
    pi = np.where(vr < 0, -alpha * c * h * vr / (r**2 + 0.01 * h**2) / rho, 0.0)
    dw = np.asarray(get_kernel("wendland_c2").dw(r, h, 3))
    volume = np.prod(s)
    # f_ab (x) r_ba / (2 V) with f_ab = -m^2 Pi dW/dr r_ab / r and r_ba = -r_ab.
    sigma = rho**2 * volume / 2 * np.einsum("n,ni,nj->ij", pi * dw / r, r_ab, r_ab)
    return float((sigma[0, 0] - sigma[2, 2]) / sy)


def uniform_stress_transmission(width, correction, h_factor, dx=0.02):
    """Upper die force over ``sigma A`` for the cylinder under a uniform uniaxial stress ``sigma = sigma_y``
    (see ``tests/test_upsetting.py``): exactly 1 in the continuum."""
    import jax
    import jax.numpy as jnp

    from jaxforge import boundary, physics, solver
    from jaxforge.kernels import get_kernel

    s = jf.build_scene("upsetting-3d", dx=dx, width=width, height=0.12, h_factor=h_factor)
    mat = jf.al6061()
    sy = float(mat.sigma_y)
    S = jnp.broadcast_to(sy * jnp.diag(jnp.array([1 / 3, 1 / 3, -2 / 3])), s.state.S.shape)
    nbrs = solver.allocate_neighbors(s.config, s.state)
    kernel, st, h = get_kernel(s.config.kernel), s.state, s.params.h
    im = boundary.images(s.config, st.x, h, st.dies)
    volume = st.mass / st.rho
    C = None
    if correction:
        M = physics.moment_sum(kernel, st.x, nbrs.idx, h, volume) + boundary.moment(
            kernel, im, st.x, nbrs.idx, h, volume
        )
        C = physics.stress_correction(M)
    P = jnp.full_like(st.rho, sy / 3)
    _, per_die = jax.jit(boundary.momentum, static_argnums=0)(
        kernel, im, st.x, nbrs.idx, h, st.mass, st.rho, S, P, st.dies, None, C
    )
    area = np.pi * s.facts.blank_width_lattice**2 / 4
    return float(-np.asarray(per_die)[1, :, 2].sum()) / (sy * area)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one coarse 2D run (smoke test)")
    ap.add_argument("--speed", type=float, default=10.0, help="upper die speed [m/s]")
    ap.add_argument("--alpha", type=float, default=0.5, help="artificial viscosity coefficient")
    ap.add_argument("--friction", type=float, default=0.2, help="Coulomb coefficient of the friction runs")
    ap.add_argument(
        "--cylinder-study",
        action="store_true",
        help="frictionless cylinder only: viscosity (alpha, speed), width (9 and 12 across), momentum correction",
    )
    ap.add_argument(
        "--study-h", type=float, nargs="+", default=[1.3, 1.5], choices=[1.3, 1.5], help="h / dx of the study's runs"
    )
    a = ap.parse_args(argv)

    study = []
    if a.quick:
        cases = [(2, 0.04, 0.0, 0.1, a.speed, a.alpha, True)]
    elif a.cylinder_study:
        cases = []
        # (h / dx, width, speed, alpha, momentum_correction): the viscous excess is linear in alpha * speed;
        # the free-surface deficit scales with 1 / width; the momentum correction removes the latter.
        study = [
            (h, *case)
            for h in a.study_h
            for case in (
                [
                    (0.18, 10.0, 0.5, False),
                    (0.18, 5.0, 0.5, False),
                    (0.18, 10.0, 0.25, False),
                    (0.18, 10.0, 0.0, False),
                    (0.24, 10.0, 0.5, False),
                    (0.24, 10.0, 0.0, False),
                    (0.18, 10.0, 0.0, True),
                    (0.24, 10.0, 0.0, True),
                ]
                if h == 1.3
                else [
                    (0.18, 10.0, 0.5, False),
                    (0.18, 10.0, 0.0, False),
                    (0.18, 10.0, 0.0, True),
                    (0.24, 10.0, 0.0, True),
                    (0.18, 10.0, 0.5, True),
                ]
            )
        ]
        print(
            "viscous excess estimate (alpha 0.5, 10 m/s, h 1.3 dx, 9 across): "
            + " ".join(f"{r:.2f}: {viscous_excess_estimate(r):+.4f}" for r in STUDY_POINTS),
            flush=True,
        )
        for h in a.study_h:
            for width in (0.18, 0.24):
                for corr in (False, True):
                    print(
                        f"uniform uniaxial stress, h = {h} dx, {round(width / 0.02)} across, correction={corr}: "
                        f"die force / (sigma A) = {uniform_stress_transmission(width, corr, h):.4f}",
                        flush=True,
                    )
    else:
        cases = [(2, dx, mu, 0.41, a.speed, a.alpha, True) for dx in (0.04, 0.02, 0.01) for mu in (0.0, a.friction)]
        cases += [(3, dx, mu, 0.41, a.speed, a.alpha, True) for dx in (0.03, 0.02) for mu in (0.0, a.friction)]
        # The artificial viscosity's share of the force: twice the speed, and twice alpha.
        cases += [(2, 0.02, 0.0, 0.41, 2 * a.speed, a.alpha, True), (2, 0.02, 0.0, 0.41, a.speed, 2 * a.alpha, True)]
        # Without die ghosts and density diffusion: the rows at the dies pair up beyond ~22 % reduction.
        cases += [(2, 0.02, 0.0, 0.41, a.speed, a.alpha, False), (3, 0.02, 0.0, 0.41, a.speed, a.alpha, False)]
    rows, curves = [], []
    t0 = time.perf_counter()
    runs = [(c, {}) for c in cases]
    runs += [((3, 0.02, 0.0, 0.41, v, al, True), {"width": w, "correction": c, "h": h}) for h, w, v, al, c in study]
    for (dim, dx, mu, reduction, speed, alpha, ghosts), extra in runs:
        h_factor = extra.pop("h", 1.5 if dim == 2 else 1.3)
        row, curve = run_case(dim, dx, mu, reduction, speed, alpha, h_factor, ghosts, **extra)
        rows.append(row)
        curves.append(curve)
        print(
            f"{dim}D dx={dx:<5} mu={mu:<4} v={speed:<5} alpha={alpha:<4} ghosts={ghosts!s:<5} N={row['particles']:<5} "
            f"steps={row['steps']:<5} max|err| 5-20%: {row.get('max_err_5_20', float('nan')):6.3f} "
            f"(mean {row.get('mean_err_5_20', float('nan')):+6.3f})  "
            f"5-40%: {row.get('max_err_5_40', float('nan')):6.3f}  "
            f"imbalance 5-20%: {row.get('imbalance_5_20', float('nan')):6.3f}  "
            f"penetration/dx: {row['max_penetration_dx']:+.3f}  wall {row['wall_s']} s",
            flush=True,
        )
        if a.cylinder_study:
            print(
                f"   {row['across']} across, correction={row['momentum_correction']}: smoothed error at "
                + " ".join(f"{k}: {e:+.4f}" for k, e in row["signed_err"].items())
                + f"; max smoothed 5-40%: {row['max_err_smoothed_5_40']:.4f}",
                flush=True,
            )
    print(f"total wall time {time.perf_counter() - t0:.0f} s (this machine, float32)")

    RESULTS.mkdir(parents=True, exist_ok=True)
    tag = "quick" if a.quick else "default"
    if a.cylinder_study:
        tag = "cylinder_study_h" + "_".join(f"{h:g}" for h in a.study_h)
    record.write_json(RESULTS / f"{tag}.json", {"rows": rows, "curves": curves})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for row, curve in zip(rows, curves):
        ax = axes[row["dim"] - 2]
        label = f"dx={row['dx']} mu={row['friction']} v={row['speed']} alpha={row['alpha']}"
        if row["dim"] == 3:
            label += f" {row['across']} across" + (" corrected" if row["momentum_correction"] else "")
        if not row["ghosts_and_diffusion"]:
            label += " no ghosts"
        (line,) = ax.plot(curve["reduction"], np.asarray(curve["force"]) / 1e6, label=label)
        ax.plot(curve["reduction"], np.asarray(curve["reference"]) / 1e6, "--", color=line.get_color(), lw=0.8)
    for ax, title, unit in zip(axes, ("plane strain", "cylinder"), ("MN/m", "MN")):
        ax.set(xlabel="height reduction", ylabel=f"upper die force [{unit}]", title=f"{title} (dashed: reference)")
        if ax.lines:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(RESULTS / f"{tag}.png", dpi=120)
    print(f"saved {RESULTS / (tag + '.json')} and {RESULTS / (tag + '.png')}")


if __name__ == "__main__":
    main()
