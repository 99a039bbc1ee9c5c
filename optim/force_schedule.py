"""Find a press-force schedule that closes the impression die by a given time with the least peak force.

The schedule is piecewise linear between ``--knots`` knots spread evenly over the run, each bounded by the
press capacity. Closed means closed as :func:`jaxforge.outcomes.closure` counts it: the smallest gap to
closure reached by the target time (the run ends there) is at most the closure tolerance. The smallest, not
the final gap, since a die that lands springs back by up to a few millimetres when the full cavity's elastic
reaction exceeds the press force, and it has closed all the same.

The least peak is that of a flat schedule: for any schedule of peak ``P``, raising every knot to ``P`` can
only push the die further (the gap does not grow with any knot), so no schedule of a lower peak than the
least closing constant force closes. The default method (``--method newton``) therefore solves the closure
constraint ``c = (least gap - tolerance) / dx = 0`` along the flat schedules by
:func:`optim.problem.least_feasible`: Newton steps on the reverse-mode derivative through the whole rollout,
inside a bracket of an open and a closing force, bisecting where a Newton step leaves the bracket. It has
converged when the bracket is at most ``--ftol`` wide (default 2 kN); the answer is its closing end. The
premise is checked at the answer: every knot's derivative of the gap must be <= 0 there, which makes the flat
schedule a first-order (KKT) point of the full ``--knots``-knot problem ``min max(knots) s.t. c <= 0``.

``--method adam`` runs the earlier penalty formulation instead, ``peak / capacity + penalty * (gap / dx)^2``
(smooth peak of the applied force, gap beyond the closure tolerance) minimised by Adam on the normalised
knots with a cosine-decayed step from ``--lr``; it stops when no knot has moved by more than ``--ftol`` for
three iterations, and otherwise reports "not converged" and keeps the best iterate.

The answer is checked against constant-force runs: it must lie between the strongest constant force that
stays open and the weakest that closes, and it is compared with the least closing constant force
interpolated from their least gaps at the closure tolerance. The plot shows the schedules and the
die-position curves beside those of the constant forces, and the search's iterates.

The coarse size (``--quick``: dx = 0.04 m, 140 particles, real moduli, the scene's mass scaling) runs 5650
steps to the target time 0.04 s.

Command line::

    python -m optim.force_schedule --quick --target-time 0.04
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxforge import outcomes
from optim import objectives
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
from optim.problem import Problem, least_feasible, to_host


def schedule_problem(
    setup, *, n_knots: int, capacity: float, penalty: float, knot_times=None, checkpoint: bool = False
) -> tuple[Problem, Problem]:
    """``(closure constraint, penalty loss)`` problems of a ``n_knots`` schedule bounded by ``capacity`` [N] on
    ``setup`` (which ends at the target time), sharing one parameter space.

    The constraint is ``(least gap - closure tolerance) / dx`` (closed where <= 0; the least gap may be
    negative, the die resting on its stop); the loss that of ``--method adam``. ``checkpoint`` as in
    :class:`Problem` (off: the rollout's per-step checkpoint alone keeps the stored states small at this
    size, and reverse mode is spared one forward pass)."""
    t_run = setup.n_steps * float(setup.params.dt)
    knot_times = np.linspace(0.0, t_run, n_knots) if knot_times is None else knot_times
    space = ParameterSpace(setup, {"force_knots": (0.0, capacity)}, knot_times=knot_times)
    die, dx = setup.info["upper_die"], float(setup.info["dx"])
    closed = float(setup.info["closure_travel"])
    tol = outcomes.CLOSURE_TOL * dx  # closed as jaxforge.outcomes.closure counts it
    per = space.force_per

    def constraint(out):
        return (closed - tol - jnp.max(objectives.travel(out, setup.config, die))) / dx

    def loss(out):
        peak = per * objectives.peak_force(out, die, width=0.01 * capacity / per)
        gap = objectives.closure_shortfall(out, setup.config, die, closed - tol, over_run=True)
        return peak / capacity + penalty * (gap / dx) ** 2

    return tuple(Problem(space, fn, checkpoint=checkpoint) for fn in (constraint, loss))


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
    ap.add_argument("--method", choices=("newton", "adam"), default="newton", help="constraint solve or penalty Adam")
    ap.add_argument("--ftol", type=float, default=2.0e3, help="force tolerance of the stopping test [N]")
    ap.add_argument("--max-step", type=float, default=0.5, help="longest Newton step before bracketing (normalised)")
    ap.add_argument("--penalty", type=float, default=1.0e4, help="closure-gap penalty weight (--method adam)")
    ap.add_argument("--iters", type=int, default=None, help="most evaluations (default 12; adam: 10 quick, else 30)")
    ap.add_argument("--lr", type=float, default=0.1, help="initial Adam step, normalised units (--method adam)")
    ap.add_argument("--out", default=RESULTS)
    a = ap.parse_args(argv)
    size = a.size or ("coarse" if a.quick else "full")
    target = a.target_time or 0.05
    n_iter = a.iters or (12 if a.method == "newton" else 10 if a.quick else 30)
    if not a.ftol > 0:
        raise ValueError(f"--ftol={a.ftol} must be > 0")
    setup = impression_setup(size, end_time=target)
    t_run = setup.n_steps * float(setup.params.dt)
    knot_times = None if a.knot_end is None else np.linspace(0.0, a.knot_end, a.knots)
    problem, loss_problem = schedule_problem(
        setup, n_knots=a.knots, capacity=a.capacity, penalty=a.penalty, knot_times=knot_times
    )
    start = {"force_knots": [a.start] * a.knots}
    problem.space.check(start)
    utol = a.ftol / a.capacity
    print(
        f"impression-die-2d ({size}): dx={setup.info['dx']} m, {setup.state.x.shape[0]} particles, "
        f"{setup.n_steps} steps to t={t_run:.4g} s; capacity {a.capacity:.3g} N"
    )

    kkt = None
    if a.method == "newton":
        res = least_feasible(problem, start, tol=utol, max_evals=n_iter, max_step=a.max_step)
        criterion = f"{res.criterion}, i.e. {a.ftol:g} N of force" if res.converged else res.criterion
        bracket = [None if u is None else u * a.capacity for u in res.bracket]
        if res.values is not None:
            # d (least gap) / d knot [m/N] at the answer; all <= 0 makes the flat schedule a KKT point.
            dgap = (res.gradient * float(setup.info["dx"]) / a.capacity).tolist()
            kkt = {"gap_derivative_m_per_N": dgap, "all_non_positive": max(dgap) <= 0.0}
    else:
        res, criterion = adam_search(
            loss_problem, start, lr=a.lr, n_iter=n_iter, tol=utol, moved=f"no knot moved by more than {a.ftol:g} N"
        )
        bracket = None
    report_search(res, criterion)
    best = None if res.values is None else run_summary(setup, problem, res.values)
    if best is not None:
        print(f"answer: peak {best['peak_force_N']:.5g} N, closed {best['closed']} at {best['closure_time_s']}")
    if kkt is not None:
        shown = ", ".join(f"{v:.3g}" for v in kkt["gap_derivative_m_per_N"])
        print(f"d least gap / d knot at the answer [m/N]: {shown}; all <= 0: {kkt['all_non_positive']}")
    constant = []
    for f in a.constant:
        r = run_summary(setup, problem, {"force_knots": [f] * a.knots})
        constant.append({"force_N": f, **r})
        print(
            f"constant {f:.3g} N: closed {r['closed']} at {r['closure_time_s']}, least gap {r['least_gap_m']:.3g} m, "
            f"final gap {r['final_gap_m']:.3g} m"
        )
    check = None
    if best is not None:
        tol = outcomes.CLOSURE_TOL * float(setup.info["dx"])
        f_star = smallest_closing_force(constant, tol)
        open_runs = [c["force_N"] for c in constant if not c["closed"]]
        closing = [c["force_N"] for c in constant if c["closed"]]
        lo = max(open_runs) if open_runs else 0.0
        hi = min(closing) if closing else None
        peak = best["peak_force_N"]
        check = {
            "strongest_open_constant_N": lo if open_runs else None,
            "smallest_closing_constant_N": hi,
            "interpolated_least_closing_constant_N": f_star,
            "optimised_peak_N": peak,
            "optimised_closed": best["closed"],
            "optimised_not_above_constant": hi is not None and peak <= hi * 1.0001 and best["closed"],
            "between_constant_runs": hi is not None and lo < peak <= hi * 1.0001 and best["closed"],
            "relative_to_interpolated": None if f_star is None else peak / f_star - 1.0,
        }
        print(
            f"check: answer peak {peak:.5g} N (closed {best['closed']}) between the strongest open constant run "
            f"{lo:.4g} N and the weakest closing one {hi}: {check['between_constant_runs']}; interpolated least "
            f"closing constant {f_star} N ({check['relative_to_interpolated']})"
        )
    slopes = None
    if a.method == "newton" and len(constant) > 1:
        # The search's derivative of the least gap against the constant runs': d gap / d force from reverse
        # mode at each iterate, and the constant runs' centred difference interpolated there.
        runs = sorted(constant, key=lambda c: c["force_N"])
        fs = [c["force_N"] for c in runs]
        swept = np.gradient([c["least_gap_m"] for c in runs], fs)
        dx = float(setup.info["dx"])
        slopes = [
            {
                "force_N": r["u"] * a.capacity,
                "ad_dgap_dF": r["slope"] * dx / a.capacity,
                "constant_dgap_dF": float(np.interp(r["u"] * a.capacity, fs, swept)),
            }
            for r in res.history
        ]
        for q in slopes:
            print(
                f"d least gap / d force at {q['force_N']:.5g} N: reverse mode {q['ad_dgap_dF']:.4g} m/N, "
                f"constant runs {q['constant_dgap_dF']:.4g} m/N"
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
        "method": a.method,
        "iterations": res.n_iter,
        "converged": res.converged,
        "criterion": criterion,
        "force_tolerance_N": a.ftol,
        "bracket_N": bracket,
        "kkt": kkt,
        "slopes": slopes,
        "wall_time_s": res.wall_time_s,
        "optimised": None if best is None else {**to_host(res.values), **best},
        "start": start,
        "constant": constant,
        "check": check,
        "history": res.history,
    }
    write_json(os.path.join(a.out, f"optim_force_schedule_{size}.json"), result)
    _plot(os.path.join(a.out, f"optim_force_schedule_{size}.png"), best, constant, setup, res, a)
    return result


def _plot(path, best, constant, setup, res, a):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(15, 4))
    for c in constant:
        ax.plot(c["t_s"], np.asarray(c["applied_N"]) / 1e3, "--", label=f"constant {c['force_N'] / 1e3:.0f} kN")
        bx.plot(c["t_s"], c["position_m"], "--", label=f"constant {c['force_N'] / 1e3:.0f} kN")
    if best is not None:
        ax.plot(best["t_s"], np.asarray(best["applied_N"]) / 1e3, "k-", lw=2, label="optimised")
        bx.plot(best["t_s"], best["position_m"], "k-", lw=2, label="optimised")
    bx.axhline(float(setup.info["closed_position"]), color="grey", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("press force [kN]")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("die position y [m]")
    ax.legend(fontsize=7)
    bx.legend(fontsize=7)
    plot_search(
        cx,
        res,
        [max(r["values"]["force_knots"]) / 1e3 for r in res.history],
        "iterate (peak knot)",
        "peak force [kN]",
        (lambda u: u * a.capacity / 1e3) if a.method == "newton" else None,
        ("open end", "closing end"),
        fontsize=7,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
