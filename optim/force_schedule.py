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

``--method adam`` minimises the exact penalty loss ``peak / capacity + penalty * max(0, c)`` over all the
knots instead (smooth peak of the applied force, ``c`` the closure constraint above) with Adam restarted at
the closure boundary (:func:`optim.problem.restarted_adam`): once ``penalty`` times the derivative of ``c``
exceeds that of the peak, the loss is least on the boundary itself, where it has a kink. Each time the
iterate crosses the boundary (an open schedule after a closing one, or the reverse, known exactly from the
run's least gap), Adam is restarted from there with half its step (``--lr`` at first), its moments reset;
between crossings its momentum averages the gradient. It has converged when every knot of the last iterate
lies within ``--ftol`` of the last iterate on the other side of the boundary (or rests on a bound with the
gradient pushing it there); the answer is the iterate of least loss.

The answer is checked against constant-force runs: it must lie between the strongest constant force that
stays open and the weakest that closes, and it is compared with the least closing constant force
interpolated from their least gaps at the closure tolerance. The plot shows the schedules and the
die-position curves beside those of the constant forces, and the search's iterates.

The coarse size (``--quick``: dx = 0.04 m, 140 particles, real moduli, the scene's mass scaling) runs 5650
steps to the target time 0.04 s.

From Python, :func:`find_force_schedule` (a :class:`ForceScheduleResult`); the command line prints the same
and writes ``optim_force_schedule_<size>.{json,png}`` only into ``--out DIR``::

    python -m optim.force_schedule --quick --target-time 0.04
    python -m optim.force_schedule --quick --target-time 0.04 --out experiments/results

    from optim.force_schedule import ForceScheduleSettings, find_force_schedule
    result = find_force_schedule(ForceScheduleSettings(size="coarse"), target_time=0.04)
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import jax
import jax.numpy as jnp
import numpy as np

from jaxforge import outcomes
from optim import common, objectives
from optim.params import ParameterSpace
from optim.problem import Problem, to_host


@dataclass(frozen=True)
class ForceScheduleSettings:
    """The settings of :func:`find_force_schedule` (one command-line option each)."""

    size: str = common.size_setting()
    model: str = common.model_setting()
    target_time: float = common.setting(0.05, "time by which the die must close [s]")
    knots: int = common.setting(4, "number of schedule knots")
    knot_end: float | None = common.setting(None, "time of the last knot [s] (default: run end)", type=float)
    capacity: float = common.setting(8.0e5, "press capacity [N]")
    start: float = common.setting(8.0e5, "starting constant force [N]")
    constant: tuple = common.setting(
        (3.0e5, 4.0e5, 5.0e5, 5.25e5, 5.5e5, 5.75e5, 6.0e5, 8.0e5), "constant forces to compare [N]", nargs="+"
    )
    method: str = common.setting("newton", "constraint solve or penalty Adam", choices=("newton", "adam"))
    ftol: float = common.setting(2.0e3, "force tolerance of the stopping test [N]")
    max_step: float = common.setting(0.5, "longest Newton step before bracketing (normalised)")
    penalty: float = common.setting(10.0, "closure constraint's exact penalty weight (method adam)")
    iters: int | None = common.setting(None, "most evaluations (default newton 12, adam 30)", type=int)
    lr: float = common.setting(0.1, "initial Adam step, normalised units, halved at each crossing (method adam)")


QUICK = {"size": "coarse"}


def schedule_problem(
    setup, *, n_knots: int, capacity: float, penalty: float, knot_times=None, checkpoint: bool = False
) -> tuple[Problem, Problem]:
    """``(closure constraint, penalty loss)`` problems of a ``n_knots`` schedule bounded by ``capacity`` [N] on
    ``setup`` (which ends at the target time), sharing one parameter space.

    The constraint is ``(least gap - closure tolerance) / dx`` (closed where <= 0; the least gap may be
    negative, the die resting on its stop); the loss that of ``--method adam`` beside the constraint
    (``[loss, constraint]``, :func:`optim.problem.minimize`). ``checkpoint`` as in
    :class:`Problem` (off: the rollout's per-step checkpoint alone keeps the stored states small at this
    size, and reverse mode is spared one forward pass)."""
    t_run = setup.n_steps * float(setup.params.dt)
    knot_times = np.linspace(0.0, t_run, n_knots) if knot_times is None else knot_times
    space = ParameterSpace(setup, {"force_knots": (0.0, capacity)}, knot_times=knot_times)
    die, dx = setup.facts.driven_die, float(setup.facts.dx)
    closed = float(setup.facts.closure_travel)
    tol = outcomes.CLOSURE_TOL * dx  # closed as jaxforge.outcomes.closure counts it
    per = space.force_per

    def constraint(out):
        return (closed - tol - jnp.max(objectives.travel(out, setup.config, die))) / dx

    def loss(out):
        peak = per * objectives.peak_force(out, die, width=0.01 * capacity / per)
        c = constraint(out)
        return jnp.stack([peak / capacity + penalty * jnp.maximum(c, 0.0), c])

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
    applied = np.asarray(objectives.applied(out, setup.facts.driven_die)) * problem.space.force_per
    c = outcomes.closure(setup, traj)
    return {
        "knots_N": np.asarray(values["force_knots"], float).tolist(),
        "closed": c["closed"],
        "closure_time_s": c["closure_time_s"],
        "final_gap_m": c["final_gap_m"],
        "least_gap_m": float(pos.min() - float(setup.facts.closed_position)),
        "peak_force_N": float(applied.max()),
        "t_s": t.tolist(),
        "position_m": pos.tolist(),
        "applied_N": applied.tolist(),
    }


@dataclass
class ForceScheduleResult(common.SearchResult):
    """What :func:`find_force_schedule` found: the search, the answer's run (:func:`run_summary`; ``None``
    without an iterate), the KKT check of the flat answer (bracketed search), the constant-force runs and
    the answer's check against them, and the reverse-mode slopes against the constant runs'."""

    settings: ForceScheduleSettings
    problem: Problem
    best: dict | None
    kkt: dict | None
    constant: list
    check: dict | None
    slopes: list | None

    @property
    def peak_force(self) -> float | None:
        """The answer's peak applied force [N]."""
        return None if self.best is None else self.best["peak_force_N"]

    def fields_record(self) -> dict:
        s, res = self.settings, self.search.res
        return {
            "target_time_s": self.setup.n_steps * float(self.setup.params.dt),
            "capacity_N": s.capacity,
            "knot_times_s": self.problem.space.knot_times.tolist(),
            "force_tolerance_N": s.ftol,
            "bracket_N": self.search.bracket,
            "kkt": self.kkt,
            "slopes": self.slopes,
            "optimised": None if self.best is None else {**to_host(res.values), **self.best},
            "start": {"force_knots": [s.start] * s.knots},
            "constant": self.constant,
            "check": self.check,
        }

    def plot(self, path: str) -> None:
        _plot(path, self)


def find_force_schedule(settings: ForceScheduleSettings | None = None, **changes) -> ForceScheduleResult:
    """The schedule of least peak force that closes the die by the target time, by the search of ``settings``
    (the defaults, with ``changes``), checked against constant-force runs."""
    s = replace(settings or ForceScheduleSettings(), **changes)
    if not s.ftol > 0:
        raise ValueError(f"--ftol={s.ftol} must be > 0")
    setup = common.impression_setup(s.size, s.model, end_time=s.target_time)
    t_run = setup.n_steps * float(setup.params.dt)
    dx = float(setup.facts.dx)
    knot_times = None if s.knot_end is None else np.linspace(0.0, s.knot_end, s.knots)
    problem, loss_problem = schedule_problem(
        setup, n_knots=s.knots, capacity=s.capacity, penalty=s.penalty, knot_times=knot_times
    )
    start = {"force_knots": [s.start] * s.knots}
    problem.space.check(start)
    print(
        f"impression-die-2d ({s.size}): dx={dx} m, {setup.state.x.shape[0]} particles, "
        f"{setup.n_steps} steps to t={t_run:.4g} s; capacity {s.capacity:.3g} N"
    )
    found = common.search(
        s.method,
        problem,
        loss_problem,
        start,
        tol=s.ftol / s.capacity,
        n_iter=s.iters or (12 if s.method == "newton" else 30),
        max_step=s.max_step,
        lr=s.lr,
        tolerance=f"{s.ftol:g} N of force",
        unit_value=lambda u: u * s.capacity,
    )
    res = found.res
    kkt = None
    if s.method == "newton" and res.values is not None:
        # d (least gap) / d knot [m/N] at the answer; all <= 0 makes the flat schedule a KKT point.
        dgap = (res.gradient * dx / s.capacity).tolist()
        kkt = {"gap_derivative_m_per_N": dgap, "all_non_positive": max(dgap) <= 0.0}
    best = None if res.values is None else run_summary(setup, problem, res.values)
    if best is not None:
        print(f"answer: peak {best['peak_force_N']:.5g} N, closed {best['closed']} at {best['closure_time_s']}")
    if kkt is not None:
        shown = ", ".join(f"{v:.3g}" for v in kkt["gap_derivative_m_per_N"])
        print(f"d least gap / d knot at the answer [m/N]: {shown}; all <= 0: {kkt['all_non_positive']}")
    constant = []
    for f in s.constant:
        r = run_summary(setup, problem, {"force_knots": [f] * s.knots})
        constant.append({"force_N": f, **r})
        print(
            f"constant {f:.3g} N: closed {r['closed']} at {r['closure_time_s']}, least gap {r['least_gap_m']:.3g} m, "
            f"final gap {r['final_gap_m']:.3g} m"
        )
    check = None
    if best is not None:
        f_star = smallest_closing_force(constant, outcomes.CLOSURE_TOL * dx)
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
    if s.method == "newton" and len(constant) > 1:
        # The search's derivative of the least gap against the constant runs': d gap / d force from reverse
        # mode at each iterate, and the constant runs' centred difference interpolated there.
        runs = sorted(constant, key=lambda c: c["force_N"])
        fs = [c["force_N"] for c in runs]
        swept = np.gradient([c["least_gap_m"] for c in runs], fs)
        slopes = [
            {
                "force_N": r["u"] * s.capacity,
                "ad_dgap_dF": r["slope"] * dx / s.capacity,
                "constant_dgap_dF": float(np.interp(r["u"] * s.capacity, fs, swept)),
            }
            for r in res.history
        ]
        for q in slopes:
            print(
                f"d least gap / d force at {q['force_N']:.5g} N: reverse mode {q['ad_dgap_dF']:.4g} m/N, "
                f"constant runs {q['constant_dgap_dF']:.4g} m/N"
            )
    return ForceScheduleResult(s, setup, found, problem, best, kkt, constant, check, slopes)


def main(argv=None):
    """``python -m optim.force_schedule``: the search and its checks; writes only into ``--out DIR``."""
    settings, args = common.command_line(ForceScheduleSettings, __doc__, argv, quick=QUICK)
    result = find_force_schedule(settings)
    record = result.record(common.command("optim.force_schedule", argv))
    common.write_outputs(args.out, f"optim_force_schedule_{settings.size}", record, result.plot)
    return result


def _plot(path, result: ForceScheduleResult):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, best, constant, setup, res = result.settings, result.best, result.constant, result.setup, result.search.res
    fig, (ax, bx, cx) = plt.subplots(1, 3, figsize=(15, 4))
    for c in constant:
        ax.plot(c["t_s"], np.asarray(c["applied_N"]) / 1e3, "--", label=f"constant {c['force_N'] / 1e3:.0f} kN")
        bx.plot(c["t_s"], c["position_m"], "--", label=f"constant {c['force_N'] / 1e3:.0f} kN")
    if best is not None:
        ax.plot(best["t_s"], np.asarray(best["applied_N"]) / 1e3, "k-", lw=2, label="optimised")
        bx.plot(best["t_s"], best["position_m"], "k-", lw=2, label="optimised")
    bx.axhline(float(setup.facts.closed_position), color="grey", lw=0.5)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("press force [kN]")
    bx.set_xlabel("t [s]")
    bx.set_ylabel("die position y [m]")
    ax.legend(fontsize=7)
    bx.legend(fontsize=7)
    common.plot_search(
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
