"""Find the smallest blank that fills the impression-die cavity without flash.

The blank's height is the parameter (its width stays the scene's): the lattice is stretched affinely by the
scene's :func:`~jaxforge.scenes.impression_die.scaled_blank` with a fixed particle count, so every height runs
the same compiled program and has a gradient. The scene's time step is shortened for the smallest blank of the
box (``dt_scale``: the stable step goes as the square root of the blank's area), and its neighbour cutoff
widened for the largest.

The default method (``--method adam``) minimises the exact penalty loss ``height / height0 + penalty * (max(0,
target - fill) + flash)`` of the smooth fill fraction of the closed cavity and the smooth flash mass fraction
(:mod:`jaxforge.outcomes`, at the end of the run) with optax's Adam, its step cosine-decayed from ``--lr`` over
``--iters`` iterations. Once ``penalty`` times d fill / d height exceeds ``1 / height0`` the loss is least at
the smallest filling height itself (a squared penalty's minimum lies inside the under-filling side); the
default penalty 5 keeps the gradient on the under-filling side within a few times that on the filling side,
so that Adam's momentum does not carry it far past the boundary.

The gradient (``--gradient smoothed``, default) is that of the loss smoothed by a Gaussian of ``--sigma``
(1 mm) in height, by Gauss-Hermite quadrature over ``--nodes`` forward runs
(:class:`optim.problem.Smoothed`): the fill of this discrete map has kinks and jumps on the micrometre scale
of height, and its reverse-mode derivative (``--gradient reverse``) need not have the sign of its trend over
a millimetre (``--fd-check``; README). The search has converged when the height has changed by less than
``--htol`` (default 1 mm, dx/40 at the coarse size) for three iterations; the answer is the iterate of least
loss.

``--method newton`` solves the boundary ``target - fill(height) = 0`` instead, by
:func:`optim.problem.least_feasible`: Newton steps on the reverse-mode derivative of the fill, inside a bracket
of an under-filling and a filling height, bisecting where a Newton step leaves the bracket; converged when
that bracket is at most ``--htol`` wide, the answer its filling end. The flash constraint is checked at the
answer: flash grows with the height, so it can only bound the answer from above.

The answer is checked against a brute-force sweep of heights (step ``dx / 4``): the smallest swept height
whose smooth fill reaches the target without flash must lie within one particle spacing of the answer; the
height where the swept fill crosses the target (linear interpolation) is reported beside it. The hard (0/1)
fill and flash of each swept run are reported beside the smooth ones.

``--quick`` runs the coarse size (dx = 0.04 m, real moduli, the scene's mass scaling: 140 particles, 8180
steps to 0.05 s for the default box and smoothing) at the default force 8e5 N, the force schedule's press
capacity.

``--fd-check H ...`` replaces the search by a check of the derivatives: reverse-mode d fill / d height at the
heights ``H`` against central differences with steps from 0.5 mm down to 0.05 um, and the smoothed one, in
float64.

Command line::

    python -m optim.blank_size --quick
    python -m optim.blank_size --quick --gradient reverse --out experiments/results/blank_size_reverse
    python -m optim.blank_size --quick --fd-check 0.355 0.36 0.365 0.37
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxforge import outcomes
from jaxforge.scenes.impression_die import scaled_blank
from jaxforge.solver import validate
from optim.common import (
    IMPRESSION_SIZES,
    RESULTS,
    adam_search,
    impression_setup,
    plot_search,
    report_search,
    write_json,
)
from optim.params import ParameterSpace
from optim.problem import Problem, Smoothed, hermite_nodes, least_feasible, to_host


def blank_problem(setup, *, lo: float, hi: float, target: float, penalty: float) -> tuple[Problem, Problem, Problem]:
    """``(constraint, penalty loss, outcomes)`` problems of the blank height in ``[lo, hi]`` [m], sharing one
    parameter space: the constraint is ``target - smooth fill`` (met where <= 0), the loss that of
    ``--method adam``, and the outcomes ``[smooth fill, smooth flash]``."""
    space = ParameterSpace(setup, {"blank_height": (lo, hi)}, blank_fn=scaled_blank)
    h0 = float(setup.info["blank_height"])
    samples = outcomes.cavity_samples(setup)

    def measures(out):
        fill = jnp.mean(outcomes.fill_occupancy(setup, out.state.x, smooth=True, samples=samples))
        flash = outcomes.flash_mass_fraction(setup, out.state.x, out.state.mass, smooth=True)
        return jnp.stack([fill, flash])

    def deficit(out):
        return target - measures(out)[0]

    def loss(out):
        fill, flash = measures(out)
        return out.values["blank_height"] / h0 + penalty * (jnp.maximum(target - fill, 0.0) + flash)

    # The rollout's per-step checkpoint alone keeps the stored states small at the scripts' sizes.
    return tuple(Problem(space, fn, checkpoint=False) for fn in (deficit, loss, measures))


def crossing(sweep: list, target: float):
    """Height where the swept smooth fill first reaches ``target``, linearly interpolated between the last
    under-filling and the first filling swept height; ``None`` without such a pair."""
    for r0, r1 in zip(sweep, sweep[1:]):
        if r0["fill_smooth"] < target <= r1["fill_smooth"]:
            w = (target - r0["fill_smooth"]) / (r1["fill_smooth"] - r0["fill_smooth"])
            return r0["blank_height"] + w * (r1["blank_height"] - r0["blank_height"])
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse scene (dx = 40 mm, real moduli), few iterations")
    ap.add_argument("--size", default=None, help="scene size from optim.common.IMPRESSION_SIZES (default full)")
    ap.add_argument("--force", type=float, default=8.0e5, help="press force once ramped up [N]")
    ap.add_argument("--end-time", type=float, default=0.05, help="simulated time [s]")
    ap.add_argument("--lo", type=float, default=0.30, help="smallest blank height [m]")
    ap.add_argument("--hi", type=float, default=0.44, help="largest blank height [m]")
    ap.add_argument("--start", type=float, default=0.44, help="starting blank height [m]")
    ap.add_argument("--sweep-step", type=float, default=None, help="sweep step [m] (default dx/4)")
    ap.add_argument("--target", type=float, default=0.98, help="smooth fill fraction that counts as filled")
    ap.add_argument("--flash-tol", type=float, default=0.01, help="smooth flash mass fraction that counts as none")
    ap.add_argument(
        "--method",
        choices=("adam", "newton"),
        default="adam",
        help="penalty loss by optax's Adam, or the constraint's bracketed Newton solve",
    )
    ap.add_argument("--htol", type=float, default=1e-3, help="height tolerance of the stopping test [m]")
    ap.add_argument("--max-step", type=float, default=0.5, help="longest Newton step before bracketing (normalised)")
    ap.add_argument("--penalty", type=float, default=5.0, help="fill and flash penalty weight (--method adam)")
    ap.add_argument("--iters", type=int, default=None, help="most evaluations (default adam 30, newton 12)")
    ap.add_argument("--lr", type=float, default=0.15, help="initial Adam step, normalised units (cosine decay)")
    ap.add_argument(
        "--gradient",
        choices=("smoothed", "reverse"),
        default="smoothed",
        help="Adam's gradient: of the loss smoothed over --sigma of height (forward runs), or reverse mode",
    )
    ap.add_argument("--sigma", type=float, default=1e-3, help="standard deviation of the height smoothing [m]")
    ap.add_argument("--nodes", type=int, default=4, help="Gauss-Hermite nodes of the smoothing (forward runs)")
    ap.add_argument(
        "--fd-check",
        type=float,
        nargs="+",
        default=None,
        metavar="H",
        help="instead of the search: d fill / d height at these heights [m], reverse mode against central "
        "differences (steps 0.5 mm to 0.05 um), in float64",
    )
    ap.add_argument("--out", default=RESULTS)
    a = ap.parse_args(argv)
    size = a.size or ("coarse" if a.quick else "full")
    n_iter = a.iters or (12 if a.method == "newton" else 30)
    if a.fd_check:
        jax.config.update("jax_enable_x64", True)
    if not a.lo > 0:
        raise ValueError(f"--lo={a.lo} m must be > 0")
    smoothing = a.method != "newton" and a.gradient == "smoothed"
    if not a.sigma > 0:
        raise ValueError(f"--sigma={a.sigma} must be > 0")
    # The smoothing's runs reach beyond the box by its outermost node; the scene makes room for them whichever
    # the method, so that every method runs the same discrete map.
    reach = a.sigma * float(np.max(hermite_nodes(a.nodes)[0]))
    lo, hi = a.lo - reach, a.hi + reach
    # The scene's 0.40 m blank is scaled by sqrt(s_y) in spacing, h and stable time step: room for the largest
    # in the neighbour cutoff and for the smallest in the time step.
    cutoff_scale = float(np.sqrt(max(hi, 0.40) / 0.40)) * 1.001
    dt_scale = float(np.sqrt(min(lo, 0.40) / 0.40))
    setup = impression_setup(size, force=a.force, end_time=a.end_time, cutoff_scale=cutoff_scale, dt_scale=dt_scale)
    dx = float(setup.info["dx"])
    deficit_problem, loss_problem, measure_problem = blank_problem(
        setup, lo=a.lo, hi=a.hi, target=a.target, penalty=a.penalty
    )
    start = {"blank_height": a.start}
    loss_problem.space.check(start)
    # The scene is validated at the smallest and largest blank it runs before anything compiles.
    for h in (lo, hi):
        try:
            validate(setup.config, *measure_problem.space.apply({"blank_height": h}))
        except ValueError as e:
            raise ValueError(f"blank height {h:.4g} m: {e}") from None
    if not a.htol > 0:
        raise ValueError(f"--htol={a.htol} must be > 0")
    utol = a.htol / (a.hi - a.lo)
    print(
        f"impression-die-2d ({size}): dx={dx} m, {setup.state.x.shape[0]} particles, {setup.n_steps} steps, "
        f"force {a.force:.3g} N, blank width {setup.info['blank_width']} m"
    )

    if a.fd_check:
        return _fd_check(deficit_problem, a, size, argv)
    if a.method == "newton":
        res = least_feasible(deficit_problem, start, tol=utol, max_evals=n_iter, max_step=a.max_step)
        criterion = f"{res.criterion}, i.e. {a.htol:g} m of height" if res.converged else res.criterion
        bracket = [None if u is None else a.lo + u * (a.hi - a.lo) for u in res.bracket]
    else:
        problem = Smoothed(loss_problem, a.sigma / (a.hi - a.lo), a.nodes) if smoothing else loss_problem
        res, criterion = adam_search(
            problem, start, lr=a.lr, n_iter=n_iter, tol=utol, moved=f"height changed by less than {a.htol:g} m"
        )
        bracket = None
    h_opt = None if res.values is None else res.values["blank_height"]
    report_search(res, criterion)
    answer = None
    if h_opt is not None:
        fill_a, flash_a = (float(v) for v in measure_problem.value(measure_problem.z({"blank_height": h_opt})))
        answer = {
            "blank_height": h_opt,
            "fill_smooth": fill_a,
            "flash_smooth": flash_a,
            "no_flash": flash_a <= a.flash_tol,
        }
        print(f"answer: blank height {h_opt:.4f} m, smooth fill {fill_a:.4f}, smooth flash {flash_a:.3g}")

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
    h_cross = crossing(sweep, a.target)
    agree = h_sweep is not None and h_opt is not None and abs(h_opt - h_sweep) <= dx
    print(
        f"sweep: smallest filling blank without flash {h_sweep} m, fill crosses {a.target} at {h_cross} m; "
        f"answer {h_opt} m; within one spacing ({dx} m) of the sweep: {agree}"
    )
    slopes = None
    if a.method == "newton":
        # The search's derivative of the fill against the sweep's: d fill / d height from reverse mode at each
        # iterate, and the swept fill's centred difference interpolated there.
        swept = np.gradient([r["fill_smooth"] for r in sweep], [r["blank_height"] for r in sweep])
        span = a.hi - a.lo
        slopes = [
            {
                "blank_height": r["values"]["blank_height"],
                "ad_dfill_dh": -r["slope"] / span,
                "sweep_dfill_dh": float(
                    np.interp(r["values"]["blank_height"], [q["blank_height"] for q in sweep], swept)
                ),
            }
            for r in res.history
        ]
        for q in slopes:
            print(
                f"d fill / d height at {q['blank_height']:.4f} m: reverse mode {q['ad_dfill_dh']:.4g} /m, "
                f"sweep {q['sweep_dfill_dh']:.4g} /m"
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
        "method": a.method,
        "optimised": None if res.values is None else to_host(res.values),
        "answer": answer,
        "iterations": res.n_iter,
        "converged": res.converged,
        "criterion": criterion,
        "height_tolerance_m": a.htol,
        "bracket_m": bracket,
        "wall_time_s": res.wall_time_s,
        "sweep_smallest_height": h_sweep,
        "sweep_crossing_height": h_cross,
        "slopes": slopes,
        "agrees_within_dx": agree,
        "sweep": sweep,
        "history": res.history,
    }
    write_json(os.path.join(a.out, f"optim_blank_size_{size}.json"), result)
    _plot(os.path.join(a.out, f"optim_blank_size_{size}.png"), sweep, res, a, h_opt, h_sweep, h_cross)
    return result


# Central-difference steps of --fd-check [m]: from half a millimetre, the scale of the search's bracket, down
# to where the difference quotient reaches the derivative of the discrete map.
FD_STEPS = (5e-4, 5e-5, 5e-6, 5e-7, 5e-8)


def _fd_check(deficit_problem, a, size, argv):
    """Reverse-mode d fill / d height against central differences at the heights ``a.fd_check``, and beside
    them the derivative of the fill smoothed over ``a.sigma`` that ``--gradient smoothed`` uses."""
    span = a.hi - a.lo
    smoothed = Smoothed(deficit_problem, a.sigma / span, a.nodes)
    rows = []
    for h in a.fd_check:
        z = deficit_problem.z({"blank_height": h})
        c, g = deficit_problem.value_and_grad(z)
        row = {"blank_height": h, "fill_smooth": a.target - float(c), "ad_dfill_dh": -float(g[0]) / span}
        row["smoothed_dfill_dh"] = -float(smoothed.value_and_grad(z)[1][0]) / span
        for dh in FD_STEPS:
            up, down = (float(deficit_problem.value(z + s * dh / span)) for s in (1.0, -1.0))
            row[f"fd_dfill_dh_step_{dh:g}"] = -(up - down) / (2 * dh)
        rows.append(row)
        shown = ", ".join(f"{k} {v:.4g}" for k, v in row.items() if k.startswith("fd"))
        print(
            f"h={h:.4f} m: fill {row['fill_smooth']:.5f}, reverse mode {row['ad_dfill_dh']:.4g} /m, {shown} /m; "
            f"smoothed over {a.sigma:g} m {row['smoothed_dfill_dh']:.4g} /m"
        )
    result = {
        "command": " ".join(["python -m optim.blank_size", *(sys.argv[1:] if argv is None else argv)]),
        "size": size,
        "dtype": "float64",
        "sigma_m": a.sigma,
        "nodes": a.nodes,
        "rows": rows,
    }
    write_json(os.path.join(a.out, f"optim_blank_size_{size}_fdcheck.json"), result)
    return result


def _plot(path, sweep, res, a, h_opt, h_sweep, h_cross):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = [r["blank_height"] for r in sweep]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    ax.plot(h, [r["fill_smooth"] for r in sweep], "C0o-", label="sweep: fill (smooth)")
    ax.plot(h, [r["fill"] for r in sweep], "C0x:", label="sweep: fill (hard)")
    fx = ax.twinx()
    fx.plot(h, [r["flash_smooth"] for r in sweep], "C3o-", label="sweep: flash mass fraction (smooth)")
    fx.plot(h, [r["flash"] for r in sweep], "C3x:", label="sweep: flash (hard)")
    fx.set_ylabel("flash mass fraction", color="C3")
    iterate_h = [r["values"]["blank_height"] for r in res.history]
    if a.method == "newton":
        ax.plot(iterate_h, [a.target - r["value"] for r in res.history], "k+", ms=9, label="search: fill at iterates")
    else:
        ax.plot(iterate_h, [a.target] * len(iterate_h), "k|", ms=12, label="search: iterates")
    ax.axhline(a.target, color="grey", lw=0.5)
    if h_opt is not None:
        ax.axvline(h_opt, color="k", label=f"answer {h_opt:.4f} m")
    if h_sweep is not None:
        ax.axvline(h_sweep, color="k", ls="--", label=f"sweep {h_sweep:.3f} m")
    ax.set_xlabel("blank height [m]")
    ax.set_ylabel("fill fraction", color="C0")
    ax.set_ylim(min(min(r["fill_smooth"] for r in sweep), a.target) - 0.01, 1.005)
    lines = ax.get_legend_handles_labels()
    more = fx.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="lower right")
    plot_search(
        bx,
        res,
        iterate_h,
        "iterate",
        "blank height [m]",
        (lambda u: a.lo + u * (a.hi - a.lo)) if a.method == "newton" else None,
        ("under-filling end", "filling end"),
        cost=f"{a.nodes} forward runs each"
        if a.method != "newton" and a.gradient == "smoothed"
        else "one gradient evaluation each",
    )
    if h_cross is not None:
        bx.axhline(h_cross, color="C0", ls=":", label=f"sweep: fill crosses {a.target} at {h_cross:.4f} m")
        bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
