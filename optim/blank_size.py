"""Find the smallest blank that fills the impression-die cavity without flash.

The blank's height is the parameter (its width stays the scene's): the lattice is stretched affinely by the
scene's :func:`~jaxforge.scenes.impression_die.scaled_blank` with a fixed particle count, so every height runs
the same compiled program and has a gradient. The loss is

    height / height0 + penalty * (max(0, target - fill)^2 + flash^2)

with the smooth fill fraction of the closed cavity and the smooth flash mass fraction of
:mod:`jaxforge.outcomes` at the end of the run; Adam minimises it on the normalised height, its step decaying
(cosine) from ``--lr`` to zero over the iterations.

The answer is checked against a brute-force sweep of heights (step ``dx / 4``): the smallest swept height
whose smooth fill reaches the target without flash must lie within one particle spacing of the optimum. The
hard (0/1) fill and flash of each swept run are reported beside the smooth ones.

``--quick`` runs the coarse size (dx = 0.04 m, real moduli, the scene's mass scaling: 140 particles, 7060
steps to 0.05 s) at the press capacity 8e5 N, which closes the die over a blank of the cavity's area; with
scaled moduli the blank is compressible and the contact soft, and fill hardly depends on the blank's size.

Command line::

    python -m optim.blank_size --quick
"""

from __future__ import annotations

import argparse
import os
import sys

import jax.numpy as jnp
import numpy as np
import optax

from jaxforge import outcomes
from jaxforge.scenes.impression_die import scaled_blank
from optim.common import IMPRESSION_SIZES, RESULTS, impression_setup, write_json
from optim.params import ParameterSpace
from optim.problem import Problem, minimize, to_host


def blank_problem(setup, *, lo: float, hi: float, target: float, penalty: float) -> tuple[Problem, Problem]:
    """``(loss problem, outcome problem)`` for the blank height in ``[lo, hi]`` [m]; the second returns
    ``[smooth fill, smooth flash]`` and shares the parameter space."""
    space = ParameterSpace(setup, {"blank_height": (lo, hi)}, blank_fn=scaled_blank)
    h0 = float(setup.info["blank_height"])
    samples = outcomes.cavity_samples(setup)

    def measures(out):
        fill = jnp.mean(outcomes.fill_occupancy(setup, out.state.x, smooth=True, samples=samples))
        flash = outcomes.flash_mass_fraction(setup, out.state.x, out.state.mass, smooth=True)
        return jnp.stack([fill, flash])

    def loss(out):
        fill, flash = measures(out)
        return out.values["blank_height"] / h0 + penalty * (jnp.maximum(target - fill, 0.0) ** 2 + flash**2)

    # The rollout's per-step checkpoint alone keeps the stored states small at the scripts' sizes.
    return Problem(space, loss, checkpoint=False), Problem(space, measures, checkpoint=False)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse scene (dx = 40 mm, real moduli), few iterations")
    ap.add_argument("--size", default=None, help="scene size from optim.common.IMPRESSION_SIZES (default full)")
    ap.add_argument("--force", type=float, default=8.0e5, help="press force once ramped up [N]")
    ap.add_argument("--end-time", type=float, default=0.05, help="simulated time [s]")
    ap.add_argument("--lo", type=float, default=0.36, help="smallest blank height [m]")
    ap.add_argument("--hi", type=float, default=0.44, help="largest blank height [m]")
    ap.add_argument("--start", type=float, default=0.44, help="starting blank height [m]")
    ap.add_argument("--sweep-step", type=float, default=None, help="sweep step [m] (default dx/4)")
    ap.add_argument("--target", type=float, default=0.98, help="smooth fill fraction that counts as filled")
    ap.add_argument("--flash-tol", type=float, default=0.01, help="smooth flash mass fraction that counts as none")
    ap.add_argument("--penalty", type=float, default=1000.0)
    ap.add_argument("--iters", type=int, default=None)
    ap.add_argument("--lr", type=float, default=0.15, help="initial Adam step in normalised units (cosine decay)")
    ap.add_argument("--out", default=RESULTS)
    a = ap.parse_args(argv)
    size = a.size or ("coarse" if a.quick else "full")
    n_iter = a.iters or (8 if a.quick else 30)
    scale = np.sqrt(max(a.hi, 0.40) / 0.40)
    setup = impression_setup(size, force=a.force, end_time=a.end_time, cutoff_scale=float(scale) * 1.001)
    dx = float(setup.info["dx"])
    loss_problem, measure_problem = blank_problem(setup, lo=a.lo, hi=a.hi, target=a.target, penalty=a.penalty)
    start = {"blank_height": a.start}
    loss_problem.space.check(start)
    print(
        f"impression-die-2d ({size}): dx={dx} m, {setup.state.x.shape[0]} particles, {setup.n_steps} steps, "
        f"force {a.force:.3g} N, blank width {setup.info['blank_width']} m"
    )

    res = minimize(loss_problem, start, optimizer=optax.adam(optax.cosine_decay_schedule(a.lr, n_iter)), n_iter=n_iter)
    h_opt = res.values["blank_height"]
    print(f"optimum: blank height {h_opt:.4f} m after {res.n_iter} iterations ({res.wall_time_s:.1f} s)")

    sweep = []
    step = a.sweep_step or dx / 4
    for h in np.linspace(a.lo, a.hi, int(round((a.hi - a.lo) / step)) + 1):
        z = measure_problem.z({"blank_height": float(h)})
        fill_s, flash_s = (float(v) for v in measure_problem.value(z))
        out = measure_problem.outcome(z)
        x, m = np.asarray(out.state.x), np.asarray(out.state.mass)
        row = {
            "blank_height": float(h),
            "fill_smooth": fill_s,
            "flash_smooth": flash_s,
            "fill": float(outcomes.fill_fraction(setup, x)),
            "flash": float(outcomes.flash_mass_fraction(setup, x, m)),
        }
        sweep.append(row)
        print(
            f"sweep h={h:.4f} m: fill {row['fill_smooth']:.4f} (hard {row['fill']:.4f}), "
            f"flash {row['flash_smooth']:.4f} (hard {row['flash']:.4f})"
        )
    ok = [r["blank_height"] for r in sweep if r["fill_smooth"] >= a.target and r["flash_smooth"] <= a.flash_tol]
    h_sweep = min(ok) if ok else None
    agree = h_sweep is not None and abs(h_opt - h_sweep) <= dx
    print(
        f"sweep: smallest filling blank without flash {h_sweep} m; optimiser {h_opt:.4f} m; "
        f"within one spacing ({dx} m): {agree}"
    )
    result = {
        "command": " ".join(["python -m optim.blank_size", *(sys.argv[1:] if argv is None else argv)]),
        "size": size,
        "scene": IMPRESSION_SIZES[size],
        "dx": dx,
        "n_particles": int(setup.state.x.shape[0]),
        "n_steps": setup.n_steps,
        "force_N": a.force,
        "blank_width": setup.info["blank_width"],
        "cavity_area_m2": setup.info["cavity_area"],
        "target_fill": a.target,
        "optimised": to_host(res.values),
        "iterations": res.n_iter,
        "converged": res.converged,
        "wall_time_s": res.wall_time_s,
        "sweep_smallest_height": h_sweep,
        "agrees_within_dx": agree,
        "sweep": sweep,
        "history": res.history,
    }
    write_json(os.path.join(a.out, f"optim_blank_size_{size}.json"), result)
    _plot(os.path.join(a.out, f"optim_blank_size_{size}.png"), sweep, res, a.target, h_sweep)
    return result


def _plot(path, sweep, res, target, h_sweep):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = [r["blank_height"] for r in sweep]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    ax.plot(h, [r["fill_smooth"] for r in sweep], "C0o-", label="fill (smooth)")
    ax.plot(h, [r["fill"] for r in sweep], "C0x:", label="fill (hard)")
    ax.plot(h, [r["flash_smooth"] for r in sweep], "C3o-", label="flash mass fraction (smooth)")
    ax.plot(h, [r["flash"] for r in sweep], "C3x:", label="flash (hard)")
    ax.axhline(target, color="grey", lw=0.5)
    ax.axvline(res.values["blank_height"], color="k", label="optimiser")
    if h_sweep is not None:
        ax.axvline(h_sweep, color="k", ls="--", label="sweep")
    ax.set_xlabel("blank height [m]")
    ax.legend(fontsize=8)
    bx.plot([r["iteration"] for r in res.history], [r["values"]["blank_height"] for r in res.history], "ko-")
    bx.set_xlabel("iteration")
    bx.set_ylabel("blank height [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
