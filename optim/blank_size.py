"""Find the smallest blank that fills the impression-die cavity without flash.

The blank's height is the parameter (its width stays the scene's): the lattice is stretched affinely by the
scene's :func:`~jaxforge.scenes.impression_die.scaled_blank` with a fixed particle count, so every height runs
the same compiled program and has a gradient. The scene's time step is shortened for the smallest blank of the
box (``dt_scale``: the stable step goes as the square root of the blank's area), and its neighbour cutoff
widened for the largest.

The default method (``--method adam``) minimises the exact penalty loss ``height / height0 + penalty * (max(0,
target - fill) + flash)`` of the smooth fill fraction of the closed cavity and the smooth flash mass fraction
(:mod:`jaxforge.outcomes`, at the end of the run) with Adam restarted at the fill boundary
(:func:`optim.problem.restarted_adam`). Once ``penalty`` times d fill / d height exceeds ``1 / height0`` the
loss is least at the smallest filling height itself, where it has a kink (a squared penalty's minimum lies
inside the under-filling side). So the search is a search for the boundary ``fill = target``, and it uses
what each iterate's forward value says exactly, which side of the boundary it is on: each time the iterate
crosses the boundary (fill falls short after filling, or the reverse), Adam is restarted from there with half
its step (``--lr`` at first), its moments reset. Between crossings Adam's momentum averages the gradient, and
the step only shrinks once the iterates bracket the boundary, geometrically there as in bisection. The search
has converged when the last iterate and the last one on the other side of the boundary lie within
``--htol`` (default 1 mm, dx/40 at the coarse size); the answer is the iterate of least loss.

The gradient (``--gradient smoothed``, default) is that of the loss smoothed by a Gaussian of ``--sigma``
(1 mm) in height, by Gauss-Hermite quadrature over ``--nodes`` forward runs
(:class:`optim.problem.Smoothed`): the fill of this discrete map has kinks and jumps on the micrometre scale
of height, and its reverse-mode derivative (``--gradient reverse``) need not have the sign of its trend over
a millimetre (``--fd-check``; README). The smoothed loss has no kink, and Adam is restarted at the sign
changes of its gradient instead, with the same stopping test on the last iterates of either sign. With
reverse mode the restarts at the boundary do not depend on the gradient: on the filling side the gradient is
the height term's alone and exact, and on the under-filling side the momentum averages the fill's
derivative, which scatters about its trend (with the smooth model, ``--model hot``, by up to about three
times the trend, and it can have the wrong sign; the history keeps each iterate's gradient).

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

From Python, :func:`find_blank_size` (a :class:`BlankSizeResult`) and :func:`fd_check`; the command line
prints the same and writes ``optim_blank_size_<size>[_fdcheck].{json,png}`` only into ``--out DIR``::

    python -m optim.blank_size --quick
    python -m optim.blank_size --quick --out experiments/results
    python -m optim.blank_size --quick --model hot --force 2e6 --gradient reverse --out experiments/results/blank_size
    python -m optim.blank_size --quick --fd-check 0.355 0.36 0.365 0.37

    from optim.blank_size import BlankSizeSettings, find_blank_size
    result = find_blank_size(BlankSizeSettings(size="coarse"), force=2e6)
    result.height, result.record()
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxforge import outcomes
from jaxforge.scenes import Setup
from jaxforge.scenes.impression_die import scaled_blank
from jaxforge.solver import validate
from optim import common
from optim.params import ParameterSpace
from optim.problem import Problem, Smoothed, hermite_nodes, to_host


@dataclass(frozen=True)
class BlankSizeSettings:
    """The settings of :func:`find_blank_size` and :func:`fd_check` (one command-line option each)."""

    size: str = common.size_setting()
    model: str = common.model_setting()
    force: float = common.setting(8.0e5, "press force once ramped up [N]")
    end_time: float = common.setting(0.05, "simulated time [s]")
    lo: float = common.setting(0.30, "smallest blank height [m]")
    hi: float = common.setting(0.44, "largest blank height [m]")
    start: float = common.setting(0.44, "starting blank height [m]")
    sweep_step: float | None = common.setting(None, "sweep step [m] (default dx/4)", type=float)
    target: float = common.setting(0.98, "smooth fill fraction that counts as filled")
    flash_tol: float = common.setting(0.01, "smooth flash mass fraction that counts as none")
    method: str = common.setting(
        "adam", "penalty loss by optax's Adam, or the constraint's bracketed Newton solve", choices=("adam", "newton")
    )
    htol: float = common.setting(1e-3, "height tolerance of the stopping test [m]")
    max_step: float = common.setting(0.5, "longest Newton step before bracketing (normalised)")
    penalty: float = common.setting(5.0, "fill and flash penalty weight (method adam)")
    iters: int | None = common.setting(None, "most evaluations (default adam 30, newton 12)", type=int)
    lr: float = common.setting(0.15, "initial Adam step, normalised units (halved at each boundary crossing)")
    gradient: str = common.setting(
        "smoothed",
        "Adam's gradient: of the loss smoothed over sigma of height (forward runs), or reverse mode",
        choices=("smoothed", "reverse"),
    )
    sigma: float = common.setting(1e-3, "standard deviation of the height smoothing [m]")
    nodes: int = common.setting(4, "Gauss-Hermite nodes of the smoothing (forward runs)")


QUICK = {"size": "coarse"}


def blank_problem(setup, *, lo: float, hi: float, target: float, penalty: float) -> tuple[Problem, Problem, Problem]:
    """``(constraint, penalty loss, outcomes)`` problems of the blank height in ``[lo, hi]`` [m], sharing one
    parameter space: the constraint is ``target - smooth fill`` (met where <= 0), the loss that of
    ``method="adam"`` beside the constraint (``[loss, constraint]``, :func:`optim.problem.minimize`), and the
    outcomes ``[smooth fill, smooth flash]``."""
    space = ParameterSpace(setup, {"blank_height": (lo, hi)}, blank_fn=scaled_blank)
    h0 = float(setup.facts.blank_height)
    samples = outcomes.cavity_samples(setup)

    def measures(out):
        fill = jnp.mean(outcomes.fill_occupancy(setup, out.state.x, smooth=True, samples=samples))
        flash = outcomes.flash_mass_fraction(setup, out.state.x, out.state.mass, smooth=True)
        return jnp.stack([fill, flash])

    def deficit(out):
        return target - measures(out)[0]

    def loss(out):
        fill, flash = measures(out)
        loss = out.values["blank_height"] / h0 + penalty * (jnp.maximum(target - fill, 0.0) + flash)
        return jnp.stack([loss, target - fill])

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


class BlankScene(NamedTuple):
    """The scene of a blank-size search, checked, with its three problems (:func:`blank_problem`)."""

    setup: Setup
    deficit: Problem
    loss: Problem
    measure: Problem


def blank_scene(s: BlankSizeSettings) -> BlankScene:
    """The scene of settings ``s``, checked at the smallest and largest blank it runs before anything compiles."""
    if not s.lo > 0:
        raise ValueError(f"--lo={s.lo} m must be > 0")
    if not s.sigma > 0:
        raise ValueError(f"--sigma={s.sigma} must be > 0")
    # The smoothing's runs reach beyond the box by its outermost node; the scene makes room for them whichever
    # the method, so that every method runs the same discrete map.
    reach = s.sigma * float(np.max(hermite_nodes(s.nodes)[0]))
    lo, hi = s.lo - reach, s.hi + reach
    # The scene's 0.40 m blank is scaled by sqrt(s_y) in spacing, h and stable time step: room for the largest
    # in the neighbour cutoff and for the smallest in the time step.
    cutoff_scale = float(np.sqrt(max(hi, 0.40) / 0.40)) * 1.001
    dt_scale = float(np.sqrt(min(lo, 0.40) / 0.40))
    setup = common.impression_setup(
        s.size, s.model, force=s.force, end_time=s.end_time, cutoff_scale=cutoff_scale, dt_scale=dt_scale
    )
    scene = BlankScene(setup, *blank_problem(setup, lo=s.lo, hi=s.hi, target=s.target, penalty=s.penalty))
    scene.loss.space.check({"blank_height": s.start})
    for h in (lo, hi):
        try:
            validate(setup.config, *scene.measure.space.apply({"blank_height": h}))
        except ValueError as e:
            raise ValueError(f"blank height {h:.4g} m: {e}") from None
    if not s.htol > 0:
        raise ValueError(f"--htol={s.htol} must be > 0")
    print(
        f"impression-die-2d ({s.size}, model {s.model}): dx={setup.facts.dx} m, {setup.state.x.shape[0]} particles, "
        f"{setup.n_steps} steps, force {s.force:.3g} N, blank width {setup.facts.blank_width} m"
    )
    return scene


@dataclass
class BlankSizeResult(common.SearchResult):
    """What :func:`find_blank_size` found: the search, the answer (``None`` without an iterate) with its
    smooth fill and flash, the brute-force sweep (one dict per height) and its checks, and for the bracketed
    search the reverse-mode slopes against the sweep's."""

    settings: BlankSizeSettings
    answer: dict | None
    sweep: list
    sweep_smallest_height: float | None
    sweep_crossing_height: float | None
    agrees_within_dx: bool
    slopes: list | None

    @property
    def height(self) -> float | None:
        """The answer's blank height [m]."""
        return None if self.answer is None else self.answer["blank_height"]

    def fields_record(self) -> dict:
        s, res = self.settings, self.search.res
        return {
            "force_N": s.force,
            "blank_width": self.setup.facts.blank_width,
            "cavity_area_m2": self.setup.facts.cavity_area,
            "target_fill": s.target,
            "optimised": None if res.values is None else to_host(res.values),
            "answer": self.answer,
            "height_tolerance_m": s.htol,
            "bracket_m": self.search.bracket,
            "sweep_smallest_height": self.sweep_smallest_height,
            "sweep_crossing_height": self.sweep_crossing_height,
            "slopes": self.slopes,
            "agrees_within_dx": self.agrees_within_dx,
            "sweep": self.sweep,
        }

    def plot(self, path: str) -> None:
        _plot(path, self)


def find_blank_size(settings: BlankSizeSettings | None = None, **changes) -> BlankSizeResult:
    """The smallest blank height that fills the cavity without flash, by the search of ``settings`` (the
    defaults, with ``changes``), checked against a sweep of heights."""
    s = replace(settings or BlankSizeSettings(), **changes)
    scene = blank_scene(s)
    setup, measure = scene.setup, scene.measure
    dx, span = float(setup.facts.dx), s.hi - s.lo
    smoothing = s.method != "newton" and s.gradient == "smoothed"
    found = common.search(
        s.method,
        scene.deficit,
        Smoothed(scene.loss, s.sigma / span, s.nodes) if smoothing else scene.loss,
        {"blank_height": s.start},
        tol=s.htol / span,
        n_iter=s.iters or (12 if s.method == "newton" else 30),
        max_step=s.max_step,
        lr=s.lr,
        tolerance=f"{s.htol:g} m of height",
        unit_value=lambda u: s.lo + u * span,
    )
    res = found.res
    h_opt = None if res.values is None else res.values["blank_height"]
    answer = None
    if h_opt is not None:
        fill_a, flash_a = (float(v) for v in measure.value(measure.z({"blank_height": h_opt})))
        answer = {
            "blank_height": h_opt,
            "fill_smooth": fill_a,
            "flash_smooth": flash_a,
            "no_flash": flash_a <= s.flash_tol,
        }
        print(f"answer: blank height {h_opt:.4f} m, smooth fill {fill_a:.4f}, smooth flash {flash_a:.3g}")

    sweep = []
    step = s.sweep_step or dx / 4
    for h in np.linspace(s.lo, s.hi, int(round(span / step)) + 1):
        z = measure.z({"blank_height": float(h)})
        fill_s, flash_s = (float(v) for v in measure.value(z))
        out = measure.outcome(z)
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
    ok = [r["blank_height"] for r in sweep if r["fill_smooth"] >= s.target and r["flash_smooth"] <= s.flash_tol]
    h_sweep = min(ok) if ok else None
    h_cross = crossing(sweep, s.target)
    agree = h_sweep is not None and h_opt is not None and abs(h_opt - h_sweep) <= dx
    print(
        f"sweep: smallest filling blank without flash {h_sweep} m, fill crosses {s.target} at {h_cross} m; "
        f"answer {h_opt} m; within one spacing ({dx} m) of the sweep: {agree}"
    )
    slopes = None
    if s.method == "newton":
        # The search's derivative of the fill against the sweep's: d fill / d height from reverse mode at each
        # iterate, and the swept fill's centred difference interpolated there.
        heights = [r["blank_height"] for r in sweep]
        swept = np.gradient([r["fill_smooth"] for r in sweep], heights)
        slopes = [
            {
                "blank_height": r["values"]["blank_height"],
                "ad_dfill_dh": -r["slope"] / span,
                "sweep_dfill_dh": float(np.interp(r["values"]["blank_height"], heights, swept)),
            }
            for r in res.history
        ]
        for q in slopes:
            print(
                f"d fill / d height at {q['blank_height']:.4f} m: reverse mode {q['ad_dfill_dh']:.4g} /m, "
                f"sweep {q['sweep_dfill_dh']:.4g} /m"
            )
    return BlankSizeResult(s, setup, found, answer, sweep, h_sweep, h_cross, agree, slopes)


# Central-difference steps of fd_check [m]: from half a millimetre, the scale of the search's bracket, down
# to where the difference quotient reaches the derivative of the discrete map.
FD_STEPS = (5e-4, 5e-5, 5e-6, 5e-7, 5e-8)


class FdCheckResult(NamedTuple):
    """What :func:`fd_check` found: one row per height (fill, reverse-mode, smoothed and central-difference
    derivatives of the fill [/m])."""

    settings: BlankSizeSettings
    rows: list

    def record(self, command: str | None = None) -> dict:
        s = self.settings
        return {
            "command": command,
            "size": s.size,
            "dtype": "float64",
            "sigma_m": s.sigma,
            "nodes": s.nodes,
            "rows": self.rows,
        }


def fd_check(heights, settings: BlankSizeSettings | None = None, **changes) -> FdCheckResult:
    """In float64: reverse-mode d fill / d height at ``heights`` [m] against central differences with the steps
    :data:`FD_STEPS`, and beside them the derivative of the fill smoothed over ``sigma`` that
    ``gradient="smoothed"`` uses."""
    s = replace(settings or BlankSizeSettings(), **changes)
    with jax.enable_x64(True):
        deficit = blank_scene(s).deficit
        span = s.hi - s.lo
        smoothed = Smoothed(deficit, s.sigma / span, s.nodes)
        rows = []
        for h in heights:
            z = deficit.z({"blank_height": h})
            c, g = deficit.value_and_grad(z)
            row = {"blank_height": h, "fill_smooth": s.target - float(c), "ad_dfill_dh": -float(g[0]) / span}
            row["smoothed_dfill_dh"] = -float(smoothed.value_and_grad(z)[1][0]) / span
            for dh in FD_STEPS:
                up, down = (float(deficit.value(z + sign * dh / span)) for sign in (1.0, -1.0))
                row[f"fd_dfill_dh_step_{dh:g}"] = -(up - down) / (2 * dh)
            rows.append(row)
            shown = ", ".join(f"{k} {v:.4g}" for k, v in row.items() if k.startswith("fd"))
            print(
                f"h={h:.4f} m: fill {row['fill_smooth']:.5f}, reverse mode {row['ad_dfill_dh']:.4g} /m, {shown} /m; "
                f"smoothed over {s.sigma:g} m {row['smoothed_dfill_dh']:.4g} /m"
            )
    return FdCheckResult(s, rows)


def main(argv=None):
    """``python -m optim.blank_size``: the search, or ``--fd-check H ...``; writes only into ``--out DIR``."""

    def fd_option(parser):
        parser.add_argument(
            "--fd-check",
            type=float,
            nargs="+",
            default=None,
            metavar="H",
            help="instead of the search: d fill / d height at these heights [m], reverse mode against central "
            "differences (steps 0.5 mm to 0.05 um), in float64",
        )

    settings, args = common.command_line(BlankSizeSettings, __doc__, argv, quick=QUICK, extra=fd_option)
    stem = f"optim_blank_size_{settings.size}"
    if args.fd_check:
        result = fd_check(args.fd_check, settings)
        common.write_outputs(args.out, stem + "_fdcheck", result.record(common.command("optim.blank_size", argv)))
    else:
        result = find_blank_size(settings)
        common.write_outputs(args.out, stem, result.record(common.command("optim.blank_size", argv)), result.plot)
    return result


def _plot(path, result: BlankSizeResult):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, sweep, res, h_opt = result.settings, result.sweep, result.search.res, result.height
    h_sweep, h_cross = result.sweep_smallest_height, result.sweep_crossing_height
    h = [r["blank_height"] for r in sweep]
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    ax.plot(h, [r["fill_smooth"] for r in sweep], "C0o-", label="sweep: fill (smooth)")
    ax.plot(h, [r["fill"] for r in sweep], "C0x:", label="sweep: fill (hard)")
    fx = ax.twinx()
    fx.plot(h, [r["flash_smooth"] for r in sweep], "C3o-", label="sweep: flash mass fraction (smooth)")
    fx.plot(h, [r["flash"] for r in sweep], "C3x:", label="sweep: flash (hard)")
    fx.set_ylabel("flash mass fraction", color="C3")
    iterate_h = [r["values"]["blank_height"] for r in res.history]
    key = "value" if a.method == "newton" else "violation"
    if all(key in r for r in res.history):
        ax.plot(iterate_h, [a.target - r[key] for r in res.history], "k+", ms=9, label="search: fill at iterates")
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
    common.plot_search(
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
