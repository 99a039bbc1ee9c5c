"""Gradient cost: reverse-mode time and peak memory as multiples of the forward run, against the number of
steps, without checkpointing, with ``checkpoint=True`` (one checkpoint per saved frame) and with
``checkpoint="nested"`` (each frame interval also split into checkpointed blocks of ``isqrt`` steps).

Scenes (``--scene``): ``press-2d`` (10 x 10 particles, force-driven upper die, contact, friction, plasticity)
or ``impression-die-2d`` (at ``--dx``, default 0.04 m: 140 particles, real moduli, the scene's mass scaling
and 30 ms force ramp), run for ``n_steps`` with 10 saved frames (``save_every = n_steps / 10``). The outcome
differentiated is the force-driven die's final travel with respect to the applied force (a factor on the
scene's force schedule), a flow-stress scale (a factor on the constants the material model's flow stress is
proportional to: yield stress and hardening modulus for linear hardening) and friction. ``--model hot`` runs
the impression die with the smooth hot-forging laws (:data:`optim.common.MODELS`).

Memory is XLA's buffer assignment of the compiled program (``compiled.memory_analysis()``): temporaries
plus arguments plus outputs, i.e. the peak device memory the program needs; it is known before running,
so a program that would not fit (``--max-gib``) is compiled and reported but not run. Times are the median
of ``--repeats`` runs after compilation (compile time reported apart), float32, on the machine named in
the output.

    python experiments/optim/gradient_cost.py            # 100 ... 10000 steps
    python experiments/optim/gradient_cost.py --quick    # smoke run, 20 and 40 steps
    python experiments/optim/gradient_cost.py --scene impression-die-2d --steps 100 1000 10000 --repeats 1
    python experiments/optim/gradient_cost.py --scene impression-die-2d --model hot --force 2e6 --tag hot
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import jaxforge as jf
from jaxforge import outcomes
from jaxforge.solver import allocate_neighbors, rollout
from optim.common import MODELS

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

RESULTS = record.results_dir(__file__)
MODES = {"none": False, "per frame": True, "nested": "nested"}
N_FRAMES = 10


def stress_fields(config) -> tuple[str, ...]:
    """The material constants the flow stress is proportional to: the model's ``stress_constants``, and for
    linear hardening (which declares none) the yield stress and the hardening modulus."""
    return config.material_model.stress_constants or ("sigma_y", "H")


def with_values(params, theta, die: int, fields: tuple[str, ...]):
    """``params`` with ``theta = (force, flow scale, friction)``: the force-driven die's schedule scaled so that
    its largest value is ``force``, the material constants ``fields`` multiplied by the flow scale, friction on
    every die."""
    force, scale, mu = theta
    material = params.material._replace(**{f: getattr(params.material, f) * scale for f in fields})
    dies = [d._replace(friction=mu) for d in params.dies]
    schedule = dies[die].force_values
    dies[die] = dies[die]._replace(force_values=schedule * (force / jnp.max(schedule)))
    return params._replace(material=material, dies=tuple(dies))


def peak_bytes(compiled) -> int:
    m = compiled.memory_analysis()
    return int(m.temp_size_in_bytes + m.argument_size_in_bytes + m.output_size_in_bytes - m.alias_size_in_bytes)


def timed(compiled, theta, repeats: int):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(theta))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def measure(setup, nbrs, theta, n_steps: int, repeats: int, max_bytes: float) -> list[dict]:
    save_every = n_steps // N_FRAMES
    die = setup.facts.driven_die
    fields = stress_fields(setup.config)
    axis = jnp.asarray(outcomes.die_axis(setup, die))

    def travel(th, checkpoint=False):
        state, new_nbrs, _ = rollout(
            setup.config,
            with_values(setup.params, th, die, fields),
            setup.state,
            nbrs,
            n_saves=N_FRAMES,
            save_every=save_every,
            checkpoint=checkpoint,
        )
        return state.dies.offset[die] @ axis, new_nbrs.did_buffer_overflow

    t0 = time.perf_counter()
    forward = jax.jit(travel).lower(theta).compile()
    fwd_compile = time.perf_counter() - t0
    value, overflow = forward(theta)
    if bool(overflow):
        print(f"warning: the neighbour list overflowed in {n_steps} steps (cost still measured)")
    fwd_time = timed(forward, theta, repeats)
    fwd_bytes = peak_bytes(forward)
    rows = []
    for mode, checkpoint in MODES.items():
        t0 = time.perf_counter()
        grad = jax.jit(jax.grad(lambda th, c=checkpoint: travel(th, c)[0])).lower(theta).compile()
        compile_s = time.perf_counter() - t0
        nbytes = peak_bytes(grad)
        row = {
            "n_steps": n_steps,
            "mode": mode,
            "forward_s": fwd_time,
            "forward_compile_s": fwd_compile,
            "forward_peak_bytes": fwd_bytes,
            "grad_compile_s": compile_s,
            "grad_peak_bytes": nbytes,
            "memory_ratio": nbytes / fwd_bytes,
            "grad_s": None,
            "time_ratio": None,
            "die_travel_m": float(value),
            "neighbour_overflow": bool(overflow),
        }
        if nbytes <= max_bytes:
            g = grad(theta)
            if not bool(jnp.all(jnp.isfinite(g))):
                raise RuntimeError(f"non-finite gradient {g} at {n_steps} steps, mode {mode}")
            row["grad_s"] = timed(grad, theta, repeats)
            row["time_ratio"] = row["grad_s"] / fwd_time
            row["grad"] = [float(v) for v in g]
        rows.append(row)
        ratio = "not run" if row["time_ratio"] is None else f"{row['time_ratio']:6.2f}x"
        print(
            f"{n_steps:6d} steps  {mode:9s}  forward {fwd_time:7.3f} s {fwd_bytes / 2**20:8.1f} MiB  "
            f"grad {ratio:>8s} time  {nbytes / 2**20:9.1f} MiB ({row['memory_ratio']:7.1f}x)  "
            f"compile {compile_s:5.1f} s",
            flush=True,
        )
    return rows


def plot(rows, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_t, ax_m) = plt.subplots(1, 2, figsize=(10, 4))
    steps = sorted({r["n_steps"] for r in rows})
    fwd = {r["n_steps"]: r["forward_peak_bytes"] for r in rows}
    ax_m.loglog(steps, [fwd[n] / 2**20 for n in steps], "k--", label="forward")
    for mode in MODES:
        rs = [r for r in rows if r["mode"] == mode]
        ax_m.loglog([r["n_steps"] for r in rs], [r["grad_peak_bytes"] / 2**20 for r in rs], "o-", label=mode)
        run = [r for r in rs if r["time_ratio"] is not None]
        ax_t.semilogx([r["n_steps"] for r in run], [r["time_ratio"] for r in run], "o-", label=mode)
    ref = np.array(steps, float)
    ax_m.loglog(ref, rows[0]["grad_peak_bytes"] / 2**20 * ref / ref[0], ":", color="gray", label="linear")
    ax_t.set(xlabel="steps", ylabel="gradient time / forward time", title="reverse-mode time")
    ax_m.set(xlabel="steps", ylabel="peak memory [MiB]", title="reverse-mode peak memory (XLA buffers)")
    for ax in (ax_t, ax_m):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="smoke run: 20 and 40 steps, one repeat")
    parser.add_argument("--steps", type=int, nargs="+", default=[100, 300, 1000, 3000, 10000])
    parser.add_argument("--repeats", type=int, default=3, help="timed runs per program (median)")
    parser.add_argument("--max-gib", type=float, default=4.0, help="do not run programs needing more memory")
    parser.add_argument("--scene", default="press-2d", choices=["press-2d", "impression-die-2d"])
    parser.add_argument("--tag", default="", help="tag of the result files' name (after the scene, quick)")
    parser.add_argument("--dx", type=float, default=None, help="particle spacing [m] (impression-die-2d: 0.04)")
    parser.add_argument("--model", default="paper", choices=tuple(MODELS), help="impression-die-2d forging model")
    parser.add_argument(
        "--force", type=float, default=None, help="applied force (press-2d: 8e4 N/m; impression-die-2d: 4e5 N)"
    )
    args = parser.parse_args(argv)
    steps, repeats = ([20, 40], 1) if args.quick else (args.steps, args.repeats)
    bad = [n for n in steps if n <= 0 or n % N_FRAMES]
    if bad:
        parser.error(f"step counts {bad} must be positive multiples of {N_FRAMES}")
    if args.scene == "press-2d":
        force = 8e4 if args.force is None else args.force
        setup = jf.build_scene("press-2d", force=force, hardening=1e6, dx=args.dx or 0.01)
    else:
        force = 4e5 if args.force is None else args.force
        setup = jf.build_scene("impression-die-2d", force=force, dx=args.dx or 0.04, **MODELS[args.model])
    # Room for the compressed block: the neighbour list is allocated once, outside the differentiated run.
    nbrs = allocate_neighbors(setup.config, setup.state, capacity_multiplier=2.0)
    p = setup.params
    die = setup.facts.driven_die
    theta = jnp.array([jnp.max(p.dies[die].force_values), 1.0, p.dies[die].friction])
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPU cores, {jax.devices()[0].platform}"
    print(
        f"{args.scene}, {setup.state.x.shape[0]} particles, dt {float(p.dt):.3g} s, {N_FRAMES} frames; {machine}; "
        f"load {os.getloadavg()}"
    )
    RESULTS.mkdir(parents=True, exist_ok=True)
    stem = record.tag("" if args.scene == "press-2d" else args.scene, "quick" if args.quick else "", args.tag)
    meta = {
        "scene": args.scene,
        "dx": float(p.dx),
        "dt": float(p.dt),
        "force": force,
        "model": args.model if args.scene == "impression-die-2d" else "press-2d",
        "material_model": setup.config.material_model.name,
        "n_particles": int(setup.state.x.shape[0]),
        "n_frames": N_FRAMES,
        "dtype": str(setup.state.x.dtype),
        "machine": machine,
        "load_average": os.getloadavg(),
        "repeats": repeats,
    }
    rows = []
    for n in steps:
        rows.extend(measure(setup, nbrs, theta, n, repeats, args.max_gib * 2**30))
        # Saved after every step count, so that a long run's finished part is kept.
        record.write_json(RESULTS / f"{stem}.json", {"meta": meta, "rows": rows})
        plot(rows, RESULTS / f"{stem}.png")
    print(f"saved {RESULTS / stem}.json and .png")


if __name__ == "__main__":
    main()
