"""Where the time of one SPH step goes: each part of ``make_step`` jitted and timed on its own.

The case is the throughput benchmark's (``experiments/perf/throughput.py``): the upsetting block in uniform
compression, float32, about ``--n`` particles. Parts, in the order the step runs them:

* neighbour update: jax-md's check of the displacement since the last build (no rebuild);
* neighbour rebuild: the cell-list rebuild the check triggers once a particle has moved half the skin;
* internal acceleration: stress + pair geometry, artificial viscosity and momentum, summed slot by slot
  (first pass over pairs, ``physics.momentum_sum``);
* die contact: the SDF and its gradient for every particle and die, penalty and friction;
* rates: pair geometry again, velocity gradient and continuity from the new velocities, summed slot by slot
  (second pass over pairs, ``physics.rate_sums``);
* constitutive: Jaumann stress rate and radial return;
* diagnostics: the non-finite and escaped-particle checks;
* single step: one step jitted on its own (its output copies included);
* full step: a jitted rollout of ``--steps`` steps, per step.

With ``--gradient`` each pass over pairs, the contact and the constitutive update are also timed in
reverse mode (``jax.vjp`` with unit cotangents: forward and backward together).

Each part is timed by the median of ``--repeats`` calls, wall and process CPU time; the parts are compiled
apart, so their sum differs from the full step (XLA fuses across them there). Writes
``experiments/results/profile_step/{2,3}d[_quick].json``. The scene is built with its defaults; ``--set``
overrides a scene parameter as in ``throughput.py``.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from throughput import SCENE_SETS, machine, setup, switches, timed  # noqa: E402

from jaxforge import physics, solver  # noqa: E402
from jaxforge.contact import die_contact  # noqa: E402
from jaxforge.kernels import get_kernel  # noqa: E402
from jaxforge.materials import p_wave_speed  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

RESULTS = record.results_dir(__file__)


def _vjp(f):
    """``f``'s forward and backward pass together, with unit cotangents."""

    def run(*args):
        out, pullback = jax.vjp(f, *args)
        return pullback(jax.tree_util.tree_map(jnp.ones_like, out))

    return run


def parts(dim: int, n: int, steps: int, repeats: int, gradient: bool = False) -> dict:
    s, state = setup(dim, n)
    config, params = s.config, s.params
    key = jax.random.PRNGKey(0)
    state = state._replace(S=1e6 * jax.random.normal(key, state.S.shape, state.S.dtype))
    nbrs = solver.allocate_neighbors(config, state)
    lo = jnp.asarray(config.domain[0], state.x.dtype)
    kernel = get_kernel(config.kernel)
    idx = nbrs.idx
    mat = solver.material_columns(params, state.material_id)
    c_l = p_wave_speed(mat.K, mat.G, mat.rho0)
    L = jax.jit(lambda x, v: physics.rate_sums(kernel, x, idx, params.h, v, state.mass, state.mass / state.rho)[0])(
        state.x, state.v
    )
    shift = jnp.asarray(config.skin, state.x.dtype)

    def internal(x, v, S, rho):
        return solver.internal_acceleration(config, params, state._replace(x=x, v=v, S=S, rho=rho), idx)[0]

    def rates(x, v, rho):
        return physics.rate_sums(kernel, x, idx, params.h, v, state.mass, state.mass / rho)

    def contact(x, v):
        return die_contact(config, params, x, v, state.mass, c_l, state.dies)[:2]

    def constitutive(S, L, eps_p):
        S = S + params.dt * physics.jaumann_rate(S, L, mat.G)
        return physics.radial_return(S, eps_p, mat.G, mat.sigma_y, mat.H)

    step = solver.make_step(config)
    jobs = {
        "neighbour update": (lambda nb, x: nb.update(x - lo).idx, nbrs, state.x),
        "neighbour rebuild": (lambda nb, x: nb.update(x - lo + shift).idx, nbrs, state.x),
        "internal acceleration": (internal, state.x, state.v, state.S, state.rho),
        "die contact": (contact, state.x, state.v),
        "rates (L, drho/dt)": (rates, state.x, state.v, state.rho),
        "constitutive": (constitutive, state.S, L, state.eps_p),
        "diagnostics": (
            lambda st: solver.update_diagnostics(config, st.diag, st, st, jnp.zeros((), st.x.dtype), params.dx),
            state,
        ),
        "single step": (lambda st, nb: step(st, nb, params), state, nbrs),
    }
    if gradient:
        jobs["internal acceleration, reverse mode"] = (_vjp(internal), state.x, state.v, state.S, state.rho)
        jobs["die contact, reverse mode"] = (_vjp(contact), state.x, state.v)
        jobs["rates, reverse mode"] = (_vjp(rates), state.x, state.v, state.rho)
        jobs["constitutive, reverse mode"] = (_vjp(lambda S, L: constitutive(S, L, state.eps_p)), state.S, L)
    out = {}
    for name, (fn, *args) in jobs.items():
        _, wall, cpu = timed(jax.jit(fn), *args, repeats=repeats)
        out[name] = {"wall_ms": 1e3 * float(np.median(wall)), "cpu_ms": 1e3 * float(np.median(cpu))}
    run = jax.jit(functools.partial(solver.rollout, config, n_saves=1, save_every=steps))
    _, wall, cpu = timed(run, params, state, nbrs, repeats=repeats)
    out[f"full step (rollout of {steps}, per step)"] = {
        "wall_ms": 1e3 * float(np.median(wall)) / steps,
        "cpu_ms": 1e3 * float(np.median(cpu)) / steps,
    }
    return {
        "dim": dim,
        "n_particles": int(state.x.shape[0]),
        "slots": int(idx.shape[1]),
        "switches": switches(config),
        "parts": out,
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smoke mode: 500 particles, 2 repeats")
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    ap.add_argument("--n", type=int, default=10000, help="particle count")
    ap.add_argument("--steps", type=int, default=50, help="steps of the timed rollout")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--gradient", action="store_true", help="also time the parts in reverse mode")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="scene parameter override")
    args = ap.parse_args(argv)
    SCENE_SETS[:] = args.set
    if args.quick:
        args.n, args.steps, args.repeats = 500, 10, 2
    if args.n < 10 or args.steps < 1 or args.repeats < 1:
        raise ValueError("--n must be >= 10, --steps and --repeats >= 1")
    info = machine()
    res = parts(args.dim, args.n, args.steps, args.repeats, args.gradient)
    res["machine"] = info
    print(f"{info['cpu']}, {info['nproc']} cores; {res['dim']}D, N={res['n_particles']}, {res['slots']} slots/particle")
    print(f"{'part':42s} {'wall [ms]':>10s} {'CPU [ms]':>10s}")
    for name, t in res["parts"].items():
        print(f"{name:42s} {t['wall_ms']:10.3f} {t['cpu_ms']:10.3f}")
    path = record.write_json(RESULTS / f"{res['dim']}d{'_quick' if args.quick else ''}.json", res, indent=2)
    print(f"wrote {path}")
    return res


if __name__ == "__main__":
    main()
