"""Find a press-force schedule that closes the impression die by a given time with the least peak force.

The schedule is piecewise linear between ``--knots`` knots spread evenly over the run, each bounded by the
press capacity. The loss is ``peak / capacity + penalty * (gap / dx)^2``: the smooth peak of the applied force
plus a penalty on how far the smallest gap to closure the die reaches by the target time exceeds the closure
tolerance of :func:`jaxforge.outcomes.closure` (the run ends there; the smallest, not the final gap, since a
die that lands springs back by up to a few millimetres when the full cavity's elastic reaction exceeds the
press force, and it has closed all the same). Adam works on the normalised knots, the gradient coming
through the whole rollout.

The answer is checked against constant-force runs: a constant force is one admissible schedule, so the
optimised peak should not exceed the smallest constant force that closes the die by the target time; and
since a schedule that holds its peak throughout pushes at least as far as any other of that peak, the least
peak is that smallest closing constant force itself (interpolated from the constant runs' least gaps at the
closure tolerance). The plot shows the schedules and the die-position curves beside those of the constant
forces.

The coarse size (``--quick``: dx = 0.04 m, 140 particles, real moduli, the scene's mass scaling) runs 5650
steps to the target time 0.04 s; Adam's step decays (cosine) from ``--lr`` to zero over ``--iters``.

Command line::

    python -m optim.force_schedule --quick --target-time 0.04 --iters 8
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import numpy as np
import optax

from jaxforge import outcomes
from optim import objectives
from optim.common import IMPRESSION_SIZES, RESULTS, impression_setup, write_json
from optim.params import ParameterSpace
from optim.problem import Problem, minimize, to_host


def schedule_problem(
    setup, *, n_knots: int, capacity: float, penalty: float, knot_times=None, checkpoint: bool = False
) -> Problem:
    """Loss of a ``n_knots`` schedule bounded by ``capacity`` [N] on ``setup`` (which ends at the target time).

    ``checkpoint`` as in :class:`Problem` (off: the rollout's per-step checkpoint alone keeps the stored
    states small at this size, and reverse mode is spared one forward pass)."""
    t_run = setup.n_steps * float(setup.params.dt)
    knot_times = np.linspace(0.0, t_run, n_knots) if knot_times is None else knot_times
    space = ParameterSpace(setup, {"force_knots": (0.0, capacity)}, knot_times=knot_times)
    die, dx = setup.info["upper_die"], float(setup.info["dx"])
    closed = float(setup.info["closure_travel"])
    tol = outcomes.CLOSURE_TOL * dx  # closed as jaxforge.outcomes.closure counts it
    per = space.force_per

    def loss(out):
        peak = per * objectives.peak_force(out, die, width=0.01 * capacity / per)
        gap = objectives.closure_shortfall(out, setup.config, die, closed - tol, over_run=True)
        return peak / capacity + penalty * (gap / dx) ** 2

    return Problem(space, loss, checkpoint=checkpoint)


def smallest_closing_force(constant: list, tol: float):
    """The least constant force that closes, by linear interpolation of the least gap reached between the
    strongest constant run that stays open and the weakest that closes (gap ``tol``); ``None`` without such
    a pair."""
    runs = sorted(constant, key=lambda c: c["force_N"])
    for lo, hi in zip(runs, runs[1:]):
        if not lo["closed"] and hi["closed"]:
            g0, g1 = lo["least_gap_m"], max(hi["least_gap_m"], 0.0)
            return lo["force_N"] + (g0 - tol) / (g0 - g1) * (hi["force_N"] - lo["force_N"])
    return None


def run_summary(setup, problem: Problem, values: dict) -> dict:
    """Closure, peak force and die position of a run with the schedule ``values``."""
    out = problem.outcome(problem.z(values))
    traj = jax.tree_util.tree_map(np.asarray, out.trajectory)
    t, pos = outcomes.die_position(setup, traj)
    applied = np.asarray(objectives.applied(out, setup.info["upper_die"])) * problem.space.force_per
    c = outcomes.closure(setup, traj)
    return {
        "knots_N": np.asarray(values["force_knots"], float).tolist(),
        "closed": c["closed"],
        "closure_time_s": c["closure_time_s"],
        "final_gap_m": c["final_gap_m"],
        "least_gap_m": float(pos.min() - float(setup.info["closed_position"])),
        "peak_force_N": float(applied.max()),
        "t_s": t.tolist(),
        "position_m": pos.tolist(),
        "applied_N": applied.tolist(),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse scene (dx = 40 mm), few iterations")
    ap.add_argument("--size", default=None, help="scene size from optim.common.IMPRESSION_SIZES (default full)")
    ap.add_argument("--target-time", type=float, default=None, help="time by which the die must close [s]")
    ap.add_argument("--knots", type=int, default=4, help="number of schedule knots")
    ap.add_argument("--knot-end", type=float, default=None, help="time of the last knot [s] (default: run end)")
    ap.add_argument("--capacity", type=float, default=8.0e5, help="press capacity [N]")
    ap.add_argument("--start", type=float, default=8.0e5, help="starting constant force [N]")
    ap.add_argument(
        "--constant",
        type=float,
        nargs="+",
        default=(3.0e5, 4.0e5, 5.0e5, 5.25e5, 5.5e5, 5.75e5, 6.0e5, 8.0e5),
        help="constant forces to compare [N]",
    )
    ap.add_argument("--penalty", type=float, default=1.0e4, help="weight of the closure-gap penalty")
    ap.add_argument("--iters", type=int, default=None)
    ap.add_argument("--lr", type=float, default=0.1, help="initial Adam step in normalised units")
    ap.add_argument("--out", default=RESULTS)
    a = ap.parse_args(argv)
    size = a.size or ("coarse" if a.quick else "full")
    target = a.target_time or 0.05
    n_iter = a.iters or (10 if a.quick else 30)
    setup = impression_setup(size, end_time=target)
    t_run = setup.n_steps * float(setup.params.dt)
    knot_times = None if a.knot_end is None else np.linspace(0.0, a.knot_end, a.knots)
    problem = schedule_problem(setup, n_knots=a.knots, capacity=a.capacity, penalty=a.penalty, knot_times=knot_times)
    start = {"force_knots": [a.start] * a.knots}
    problem.space.check(start)
    print(
        f"impression-die-2d ({size}): dx={setup.info['dx']} m, {setup.state.x.shape[0]} particles, "
        f"{setup.n_steps} steps to t={t_run:.4g} s; capacity {a.capacity:.3g} N"
    )

    optimizer = optax.adam(optax.cosine_decay_schedule(a.lr, n_iter))
    res = minimize(problem, start, optimizer=optimizer, n_iter=n_iter)
    best = run_summary(setup, problem, res.values)
    print(
        f"{res.n_iter} iterations, {res.wall_time_s:.1f} s: peak {best['peak_force_N']:.4g} N, "
        f"closed {best['closed']} at {best['closure_time_s']}"
    )
    constant = []
    for f in a.constant:
        r = run_summary(setup, problem, {"force_knots": [f] * a.knots})
        constant.append({"force_N": f, **r})
        print(
            f"constant {f:.3g} N: closed {r['closed']} at {r['closure_time_s']}, least gap {r['least_gap_m']:.3g} m, "
            f"final gap {r['final_gap_m']:.3g} m"
        )
    closing = [c["force_N"] for c in constant if c["closed"]]
    check = None
    if closing:
        tol = outcomes.CLOSURE_TOL * float(setup.info["dx"])
        f_star = smallest_closing_force(constant, tol)
        check = {
            "smallest_closing_constant_N": min(closing),
            "interpolated_least_closing_constant_N": f_star,
            "optimised_peak_N": best["peak_force_N"],
            "optimised_closed": best["closed"],
            "optimised_not_above_constant": best["peak_force_N"] <= min(closing) * 1.0001 and best["closed"],
            "relative_to_interpolated": None if f_star is None else best["peak_force_N"] / f_star - 1.0,
        }
        print(
            f"check: optimised peak {best['peak_force_N']:.4g} N (closed {best['closed']}) vs smallest closing "
            f"constant run {min(closing):.4g} N, interpolated least closing constant {f_star}"
        )
    result = {
        "command": " ".join(["python -m optim.force_schedule", *(sys.argv[1:] if argv is None else argv)]),
        "size": size,
        "scene": IMPRESSION_SIZES[size],
        "dx": setup.info["dx"],
        "n_particles": int(setup.state.x.shape[0]),
        "n_steps": setup.n_steps,
        "target_time_s": t_run,
        "capacity_N": a.capacity,
        "knot_times_s": problem.space.knot_times.tolist(),
        "iterations": res.n_iter,
        "converged": res.converged,
        "wall_time_s": res.wall_time_s,
        "optimised": {**to_host(res.values), **best},
        "start": start,
        "constant": constant,
        "check": check,
        "history": res.history,
    }
    write_json(os.path.join(a.out, f"optim_force_schedule_{size}.json"), result)
    _plot(os.path.join(a.out, f"optim_force_schedule_{size}.png"), best, constant, setup)
    return result


def _plot(path, best, constant, setup):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    for c in constant:
        ax.plot(c["t_s"], np.asarray(c["applied_N"]) / 1e3, "--", label=f"constant {c['force_N'] / 1e3:.0f} kN")
        bx.plot(c["t_s"], c["position_m"], "--", label=f"constant {c['force_N'] / 1e3:.0f} kN")
    ax.plot(best["t_s"], np.asarray(best["applied_N"]) / 1e3, "k-", lw=2, label="optimised")
    bx.plot(best["t_s"], best["position_m"], "k-", lw=2, label="optimised")
    bx.axhline(float(setup.info["closed_position"]), color="grey", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("press force [kN]")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("die position y [m]")
    ax.legend(fontsize=8)
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
