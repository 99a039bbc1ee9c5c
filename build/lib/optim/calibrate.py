"""Recover the yield stress and hardening modulus from a measured force-stroke curve.

The "measurement" is a plane-strain upsetting run (``upsetting-2d``) of a material with known ``sigma_y`` and
``H``, simulated at a *different* particle spacing from the one fitted, sampled at a few strokes in the plastic
range and perturbed with Gaussian noise. The fit minimises the mean squared force misfit on the
log-normalised parameters with L-BFGS-B (:func:`optim.lbfgsb`), each evaluation a reverse-mode gradient
through the whole rollout.

Because the two resolutions differ, the fitted values carry the model's discretisation error, so the
recovered values are compared with the truth and the difference is reported, not hidden. The default case is
chosen so that this error is small: 10 and 12 particles across the block (dx 0.02 m and 0.0167 m), 10 m/s,
strokes from 3 % to 18 % height reduction. There the two resolutions' curves differed by 0.5 % on average
(measured before the upsetting scene gained die ghosts), while hardening adds 25 % to the flow stress over the
fitted range, so H is identifiable. The quick case (6 and 8 particles across, 20 m/s, 10 % reduction) is a
smoke run: its curves differed by ~10 % between resolutions and the recovered values were off by as much.

From Python, :func:`run_calibration` (a :class:`CalibrationResult`); the command line prints the same and
writes ``optim_calibrate_{full,quick}.{json,png}`` only into ``--out DIR``::

    python -m optim.calibrate            # dx 0.02 m fitted to dx 0.0167 m, 2 % noise
    python -m optim.calibrate --quick --out experiments/results

    from optim.calibrate import CalibrationSettings, run_calibration
    result = run_calibration(CalibrationSettings(), noise=0.0)
    result.fit.values, result.relative_error
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import jax.numpy as jnp
import numpy as np

from jaxforge.scenes import Setup, build
from jaxforge.solver import simulate
from optim import common, objectives
from optim.params import ParameterSpace
from optim.problem import OptimResult, Problem, lbfgsb, to_host


@dataclass(frozen=True)
class CalibrationSettings:
    """The settings of :func:`run_calibration` (one command-line option each)."""

    dx: float = common.setting(0.02, "particle spacing of the fit [m]")
    dx_truth: float = common.setting(0.0166667, "particle spacing of the measured curve [m]")
    speed: float = common.setting(10.0, "die speed [m/s]")
    reduction: float = common.setting(0.2, "height reduction")
    sigma_y: float = common.setting(60e6, "true yield stress [Pa]")
    H: float = common.setting(400e6, "true hardening modulus [Pa]")
    start: tuple = common.setting((35e6, 120e6), "start sigma_y H [Pa]")
    noise: float = common.setting(0.02, "noise std as a fraction of the peak force")
    points: int = common.setting(16, "measured points")
    evals: int = common.setting(30, "most rollouts of the fit")


QUICK = {"dx": 0.0333333, "dx_truth": 0.025, "speed": 20.0, "reduction": 0.1, "evals": 15}
BOUNDS = {"sigma_y": (10e6, 300e6), "H": (10e6, 3000e6)}


def upsetting(dx: float, speed: float, reduction: float, **kw) -> Setup:
    """The ``upsetting-2d`` scene used for calibration."""
    return build("upsetting-2d", dx=dx, speed=speed, reduction=reduction, **kw)


def _axis(setup: Setup) -> tuple[float, ...]:
    return (0.0,) * (setup.config.dim - 1) + (-1.0,)


def measure_curve(setup: Setup, values: dict, strokes, *, noise: float = 0.0, seed: int = 0):
    """Force [N/m] at ``strokes`` [m] of a run of ``setup`` with material ``values`` (``sigma_y``, ``H``), plus
    Gaussian noise of standard deviation ``noise`` times the largest force. Returns ``(strokes, force)``."""
    space = ParameterSpace(setup, {k: (0.5 * v, 2.0 * v) for k, v in values.items()})
    params, state = space.apply({k: jnp.asarray(v) for k, v in values.items()})
    run = simulate(setup.config, params, state, n_steps=setup.n_steps, save_every=setup.save_every)
    die = setup.facts.driven_die
    axis = np.asarray(_axis(setup))
    travel = run.trajectory.die_offset[:, die] @ axis
    force = -(run.trajectory.die_force[:, die] @ axis)
    f = np.interp(strokes, travel, force)
    rng = np.random.default_rng(seed)
    return np.asarray(strokes), f + noise * np.max(np.abs(f)) * rng.standard_normal(f.shape)


def calibration_problem(setup: Setup, strokes, force, bounds: dict) -> Problem:
    """Force-stroke misfit of ``setup`` (relative to the largest measured force) as a :class:`Problem`."""
    space = ParameterSpace(setup, bounds)
    die, axis, scale = setup.facts.driven_die, _axis(setup), float(np.max(np.abs(force)))
    strokes, force = np.asarray(strokes), np.asarray(force)

    def misfit(out):
        return objectives.force_stroke_misfit(out, setup.config, die, strokes, force, scale, axis)

    return Problem(space, misfit)


def calibrate(setup: Setup, strokes, force, start: dict, bounds: dict, *, max_evals: int = 30, **kw):
    """Fit ``start``'s parameters (``sigma_y``, ``H``) of ``setup`` to the measured ``(strokes, force)`` with
    L-BFGS-B on the misfit of :func:`calibration_problem` (at most ``max_evals`` gradient evaluations; ``kw``
    to :func:`optim.lbfgsb`). Returns ``(problem, OptimResult)``."""
    problem = calibration_problem(setup, strokes, force, bounds)
    return problem, lbfgsb(problem, start, max_evals=max_evals, **kw)


@dataclass
class CalibrationResult:
    """What :func:`run_calibration` found: the ``fit`` (:class:`~optim.problem.OptimResult`), the truth and the
    fit's relative error, the measured curve ``(strokes, force)`` and the start's and fit's simulated curves
    (``{label: (travel, force)}``)."""

    settings: CalibrationSettings
    problem: Problem
    fit: OptimResult
    truth: dict
    relative_error: dict
    strokes: np.ndarray
    force: np.ndarray
    curves: dict

    def record(self, command: str | None = None) -> dict:
        """Everything as JSON-ready values (what ``--out`` writes)."""
        s, res = self.settings, self.fit
        return {
            "command": command,
            "dx_fit": s.dx,
            "dx_truth": s.dx_truth,
            "speed": s.speed,
            "reduction": s.reduction,
            "noise": s.noise,
            "truth": self.truth,
            "start": dict(zip(("sigma_y", "H"), s.start)),
            "recovered": to_host(res.values),
            "relative_error": self.relative_error,
            "evaluations": res.n_iter,
            "method": "scipy L-BFGS-B, reverse-mode gradients",
            "converged": res.converged,
            "loss": res.loss,
            "wall_time_s": res.wall_time_s,
            "history": res.history,
            "measured": {"stroke": self.strokes.tolist(), "force": self.force.tolist()},
        }

    def plot(self, path: str) -> None:
        _plot(path, self.strokes, self.force, self.curves, self.fit, self.truth)


def run_calibration(settings: CalibrationSettings | None = None, **changes) -> CalibrationResult:
    """Simulate the measured curve at ``dx_truth`` with the true material, perturb it, and fit ``sigma_y`` and
    ``H`` at ``dx`` (:func:`calibrate`), by ``settings`` (the defaults, with ``changes``)."""
    s = replace(settings or CalibrationSettings(), **changes)
    truth = {"sigma_y": s.sigma_y, "H": s.H}
    start = dict(zip(("sigma_y", "H"), s.start))
    ParameterSpace(upsetting(s.dx, s.speed, s.reduction), BOUNDS).check(start)

    t0 = time.perf_counter()
    measured_setup = upsetting(s.dx_truth, s.speed, s.reduction)
    stroke_max = s.reduction * float(measured_setup.facts.blank_height)
    strokes = np.linspace(0.15, 0.9, s.points) * stroke_max
    strokes, force = measure_curve(measured_setup, truth, strokes, noise=s.noise)
    print(
        f"measured curve: dx={s.dx_truth} m, {measured_setup.state.x.shape[0]} particles, "
        f"{measured_setup.n_steps} steps, {time.perf_counter() - t0:.1f} s"
    )

    setup = upsetting(s.dx, s.speed, s.reduction)
    print(f"fit: dx={s.dx} m, {setup.state.x.shape[0]} particles, {setup.n_steps} steps")
    problem, res = calibrate(setup, strokes, force, start, BOUNDS, max_evals=s.evals)
    err = {k: res.values[k] / truth[k] - 1.0 for k in truth}
    print(
        f"{res.n_iter} evaluations ({'converged' if res.converged else 'evaluation limit'}), {res.wall_time_s:.1f} s; "
        f"loss {res.loss:.4g}"
    )
    for k in truth:
        print(f"  {k}: recovered {res.values[k]:.4g}, truth {truth[k]:.4g}, error {100 * err[k]:+.1f} %")

    curves = {}
    die, axis = setup.facts.driven_die, _axis(setup)
    for label, z in (("start", problem.z(start)), ("fit", res.z)):
        out = problem.outcome(z)
        curves[label] = (
            np.asarray(objectives.travel(out, setup.config, die, axis)).tolist(),
            np.asarray(objectives.press_force(out, setup.config, die, axis)).tolist(),
        )
    return CalibrationResult(s, problem, res, truth, err, strokes, force, curves)


def main(argv=None):
    """``python -m optim.calibrate``: the fit and its error; writes only into ``--out DIR``."""
    settings, args = common.command_line(CalibrationSettings, __doc__, argv, quick=QUICK)
    result = run_calibration(settings)
    stem = f"optim_calibrate_{'quick' if args.quick else 'full'}"
    common.write_outputs(args.out, stem, result.record(common.command("optim.calibrate", argv)), result.plot)
    return result


def _plot(path, strokes, force, curves, res, truth):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4))
    ax.plot(1e3 * strokes, force / 1e6, "ko", label="measured (other dx, noisy)")
    for label, (s, f) in curves.items():
        ax.plot(1e3 * np.asarray(s), np.asarray(f) / 1e6, label=label)
    ax.set_xlabel("stroke [mm]")
    ax.set_ylabel("force [MN/m]")
    ax.legend()
    it = [h["iteration"] for h in res.history]
    bx.semilogy(it, [h["loss"] for h in res.history], "k-", label="loss")
    bx2 = bx.twinx()
    for k, c in (("sigma_y", "C0"), ("H", "C1")):
        bx2.plot(it, [h["values"][k] / truth[k] for h in res.history], c, label=f"{k} / truth")
    bx2.axhline(1.0, color="grey", lw=0.5)
    bx.set_xlabel("evaluation")
    bx.set_ylabel("loss")
    bx2.set_ylabel("value / truth")
    bx2.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
