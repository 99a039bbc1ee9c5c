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

Command line::

    python -m optim.calibrate            # dx 0.02 m fitted to dx 0.0167 m, 2 % noise
    python -m optim.calibrate --quick
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax.numpy as jnp
import numpy as np

from jaxforge.scenes import Setup, build
from jaxforge.solver import simulate
from optim import objectives
from optim.params import ParameterSpace
from optim.problem import Problem, lbfgsb, to_host

RESULTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "experiments", "results")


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
    die = setup.info["upper_die"]
    axis = np.asarray(_axis(setup))
    travel = run.trajectory.die_offset[:, die] @ axis
    force = -(run.trajectory.die_force[:, die] @ axis)
    f = np.interp(strokes, travel, force)
    rng = np.random.default_rng(seed)
    return np.asarray(strokes), f + noise * np.max(np.abs(f)) * rng.standard_normal(f.shape)


def calibration_problem(setup: Setup, strokes, force, bounds: dict) -> Problem:
    """Force-stroke misfit of ``setup`` (relative to the largest measured force) as a :class:`Problem`."""
    space = ParameterSpace(setup, bounds)
    die, axis, scale = setup.info["upper_die"], _axis(setup), float(np.max(np.abs(force)))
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse spacings, few evaluations (smoke test)")
    ap.add_argument("--dx", type=float, default=None, help="particle spacing of the fit [m]")
    ap.add_argument("--dx-truth", type=float, default=None, help="particle spacing of the measured curve [m]")
    ap.add_argument("--speed", type=float, default=None, help="die speed [m/s] (10; quick: 20)")
    ap.add_argument("--reduction", type=float, default=None, help="height reduction (0.2; quick: 0.1)")
    ap.add_argument("--sigma-y", type=float, default=60e6, help="true yield stress [Pa]")
    ap.add_argument("--H", type=float, default=400e6, help="true hardening modulus [Pa]")
    ap.add_argument("--start", type=float, nargs=2, default=(35e6, 120e6), help="start sigma_y H [Pa]")
    ap.add_argument("--noise", type=float, default=0.02, help="noise std as a fraction of the peak force")
    ap.add_argument("--points", type=int, default=16, help="measured points")
    ap.add_argument("--evals", type=int, default=None, help="most rollouts of the fit (30; quick: 15)")
    ap.add_argument("--out", default=RESULTS)
    a = ap.parse_args(argv)
    dx = a.dx or (0.0333333 if a.quick else 0.02)
    dx_truth = a.dx_truth or (0.025 if a.quick else 0.0166667)
    a.speed = a.speed or (20.0 if a.quick else 10.0)
    a.reduction = a.reduction or (0.1 if a.quick else 0.2)
    max_evals = a.evals or (15 if a.quick else 30)
    truth = {"sigma_y": a.sigma_y, "H": a.H}
    bounds = {"sigma_y": (10e6, 300e6), "H": (10e6, 3000e6)}
    start = {"sigma_y": a.start[0], "H": a.start[1]}
    ParameterSpace(upsetting(dx, a.speed, a.reduction), bounds).check(start)

    t0 = time.perf_counter()
    measured_setup = upsetting(dx_truth, a.speed, a.reduction)
    stroke_max = a.reduction * float(measured_setup.info["height"])
    strokes = np.linspace(0.15, 0.9, a.points) * stroke_max
    strokes, force = measure_curve(measured_setup, truth, strokes, noise=a.noise)
    print(
        f"measured curve: dx={dx_truth} m, {measured_setup.state.x.shape[0]} particles, "
        f"{measured_setup.n_steps} steps, {time.perf_counter() - t0:.1f} s"
    )

    setup = upsetting(dx, a.speed, a.reduction)
    print(f"fit: dx={dx} m, {setup.state.x.shape[0]} particles, {setup.n_steps} steps")
    problem, res = calibrate(setup, strokes, force, start, bounds, max_evals=max_evals)
    err = {k: res.values[k] / truth[k] - 1.0 for k in truth}
    print(
        f"{res.n_iter} evaluations ({'converged' if res.converged else 'evaluation limit'}), {res.wall_time_s:.1f} s; "
        f"loss {res.loss:.4g}"
    )
    for k in truth:
        print(f"  {k}: recovered {res.values[k]:.4g}, truth {truth[k]:.4g}, error {100 * err[k]:+.1f} %")

    curves = {}
    for label, z in (("start", problem.z(start)), ("fit", res.z)):
        out = problem.outcome(z)
        die, axis = setup.info["upper_die"], _axis(setup)
        curves[label] = (
            np.asarray(objectives.travel(out, setup.config, die, axis)).tolist(),
            np.asarray(objectives.press_force(out, setup.config, die, axis)).tolist(),
        )
    os.makedirs(a.out, exist_ok=True)
    tag = "quick" if a.quick else "full"
    result = {
        "command": " ".join(["python -m optim.calibrate", *(sys.argv[1:] if argv is None else argv)]),
        "dx_fit": dx,
        "dx_truth": dx_truth,
        "speed": a.speed,
        "reduction": a.reduction,
        "noise": a.noise,
        "truth": truth,
        "start": start,
        "recovered": to_host(res.values),
        "relative_error": err,
        "evaluations": res.n_iter,
        "method": "scipy L-BFGS-B, reverse-mode gradients",
        "converged": res.converged,
        "loss": res.loss,
        "wall_time_s": res.wall_time_s,
        "history": res.history,
        "measured": {"stroke": strokes.tolist(), "force": force.tolist()},
    }
    path = os.path.join(a.out, f"optim_calibrate_{tag}.json")
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    _plot(os.path.join(a.out, f"optim_calibrate_{tag}.png"), strokes, force, curves, res, truth)
    print(f"wrote {path}")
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
