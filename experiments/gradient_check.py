"""Gradients of every optimisation objective against central finite differences, on the scene the
optimisation scripts run (``impression-die-2d`` at ``optim.common.IMPRESSION_SIZES["coarse"]``: dx 0.04 m,
real moduli, 140 particles), in float64.

Parameters: three force-schedule knots (bounded by an 8e5 N press), the blank height (the scene's own
``scaled_blank``, fixed particle count), friction, yield stress and hardening. Objectives: smooth peak
force, press work, closure shortfall (final and least gap), smooth fill, smooth flash and the spread of
plastic strain. The Jacobian is reverse mode (``Problem.jacobian``); each column of the central differences
takes two runs at +-1e-5 of the normalised parameter. An entry counts as matching when it is within 2 % of
the difference or, for derivatives below 1e-3 of the objective's largest, within 2 % of that floor (a
relative error of a derivative that is zero up to round-off means nothing).

    python experiments/gradient_check.py --end 0.03   # 0.03 s of forging (4240 steps)
    python experiments/gradient_check.py              # 0.04 s (5650 steps), as optim.force_schedule runs
    python experiments/gradient_check.py --quick      # 0.005 s, a smoke run

Writes ``experiments/results/gradient_check_<end>s.json`` (``gradient_check_quick.json``) and prints the table.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxforge import outcomes  # noqa: E402
from jaxforge.scenes.impression_die import scaled_blank  # noqa: E402
from optim import ParameterSpace, Problem, objectives  # noqa: E402
from optim.common import impression_setup  # noqa: E402

RESULTS = pathlib.Path(__file__).parent / "results"
FD_STEP = 1e-5
RTOL = 0.02
NAMES = ["peak force", "press work", "closure shortfall", "least gap", "fill", "flash", "strain spread"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 0.005 s run (smoke test)")
    ap.add_argument("--end", type=float, default=0.04, help="forging time [s]")
    a = ap.parse_args(argv)
    end = 0.005 if a.quick else a.end
    # The blank grows with its height and its smoothing length with it: the cutoff must cover the largest.
    setup = impression_setup("coarse", force=8e5, end_time=end, cutoff_scale=0.42 / 0.40 * 1.001)
    space = ParameterSpace(
        setup,
        {
            "force_knots": (0.0, 8e5),
            "blank_height": (0.38, 0.42),
            "friction": (0.0, 0.5),
            "sigma_y": (50e6, 500e6),
            "H": (10e6, 3000e6),
        },
        knot_times=np.linspace(0.0, end, 3),
        blank_fn=scaled_blank,
    )
    die = setup.info["upper_die"]
    closed = setup.info["closure_travel"]
    samples = outcomes.cavity_samples(setup)

    def objective(out):
        x = out.state.x
        return jnp.stack(
            [
                space.force_per * objectives.peak_force(out, die, width=1e5 / space.force_per) / 1e5,
                objectives.press_work(out, setup.config, die),
                objectives.closure_shortfall(out, setup.config, die, closed),
                objectives.closure_shortfall(out, setup.config, die, closed, over_run=True),
                jnp.mean(outcomes.fill_occupancy(setup, x, smooth=True, samples=samples)),
                outcomes.flash_mass_fraction(setup, x, out.state.mass, smooth=True),
                objectives.plastic_strain_spread(out),
            ]
        )

    problem = Problem(space, objective)
    start = {"force_knots": [3e5, 6e5, 5e5], "blank_height": 0.41, "friction": 0.2, "sigma_y": 110e6, "H": 300e6}
    z = problem.z(start)
    print(f"impression-die-2d coarse: {setup.state.x.shape[0]} particles, {problem.n_steps} steps, float64", flush=True)
    t0 = time.perf_counter()
    jac = np.asarray(problem.jacobian(z))
    t_jac = time.perf_counter() - t0
    print(f"reverse-mode Jacobian {jac.shape} in {t_jac:.0f} s (compile included)", flush=True)
    cols = []
    t0 = time.perf_counter()
    for i in range(z.size):
        e = jnp.zeros_like(z).at[i].set(FD_STEP)
        cols.append((np.asarray(problem.value(z + e)) - np.asarray(problem.value(z - e))) / (2 * FD_STEP))
        print(f"  finite difference {i + 1}/{z.size}", flush=True)
    fd = np.stack(cols, -1)
    t_fd = time.perf_counter() - t0
    labels = space.labels()
    rows, worst = [], 0.0
    print(f"{'objective':<18} {'parameter':<16} {'AD':>13} {'FD':>13}  rel. error")
    for r, name in enumerate(NAMES):
        floor = 1e-3 * np.max(np.abs(fd[r]))
        for i, label in enumerate(labels):
            scale = max(abs(fd[r, i]), floor)
            err = abs(jac[r, i] - fd[r, i]) / scale if scale > 0 else (0.0 if jac[r, i] == 0 else np.inf)
            worst = max(worst, err)
            rows.append(
                {"objective": name, "parameter": label, "ad": float(jac[r, i]), "fd": float(fd[r, i]), "err": err}
            )
            print(f"{name:<18} {label:<16} {jac[r, i]:13.6g} {fd[r, i]:13.6g}  {err:.2e}")
    finite = bool(np.all(np.isfinite(jac)))
    print(f"all finite: {finite}; largest relative error {worst:.2e} (criterion {RTOL}); FD runs {t_fd:.0f} s")
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / ("gradient_check_quick.json" if a.quick else f"gradient_check_{end:g}s.json")
    summary = {
        "scene": "impression-die-2d",
        "size": "coarse",
        "n_particles": int(setup.state.x.shape[0]),
        "end_time": end,
        "n_steps": problem.n_steps,
        "start": start,
        "rows": rows,
        "all_finite": finite,
        "largest_relative_error": worst,
        "jacobian_s": t_jac,
        "fd_s": t_fd,
    }
    path.write_text(json.dumps(summary, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
