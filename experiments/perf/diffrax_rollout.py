"""The same forging rollout through jaxforge's ``lax.scan`` rollout and through ``diffrax.diffeqsolve``.

Question: diffrax is a declared dependency that nothing uses. Would running the SPH step as a diffrax
solver cost nothing against :func:`jaxforge.rollout`? Decision rule: adopt it only where it is within 10 % of
the ``lax.scan`` rollout in speed and in memory.

Variants, all on the same scene, neighbour list and compiled step (:func:`jaxforge.make_step`, wrapped in the
same per-step ``jax.checkpoint`` policy that ``rollout`` uses, ``save_only_these_names(physics.PAIR_SUMS)``):

* ``scan``: ``jaxforge.rollout(..., checkpoint=False)``, the library's rollout (reverse mode stores every step).
* ``scan_ckpt``: ``jaxforge.rollout(..., checkpoint=True)`` (one stored state per saved frame in reverse mode).
* ``scan_nested``: ``jaxforge.rollout(..., checkpoint="nested")`` (frames, then blocks of ``isqrt(save_every)``
  steps, checkpointed).
* ``diffrax``: ``diffrax.diffeqsolve`` with the step as a custom solver (:class:`SPHStep`, a subclass of
  ``diffrax.AbstractSolver``): the state pytree is ``y``, the neighbour list is the solver state, the
  parameters are ``args``; ``ConstantStepSize``, ``SaveAt(ts=...)`` at the frame times (the frame fields only,
  ``SubSaveAt(fn=...)``) and at ``t1`` (the final state),
  ``RecursiveCheckpointAdjoint()`` (diffrax's default, binomial checkpointing over ``max_steps = n_steps``).

diffrax's time axis is measured in steps here (``t0 = 0``, ``dt0 = 1``, ``t1 = n_steps``), not in seconds
(``dt0 = params.dt``): the physical time is advanced by the step itself (``state.t``), and float32 times in
seconds are not exact multiples of ``dt``. The diffrax forward pass is also run once with ``dt0 = params.dt``
(worker option ``--time seconds``) to show what that does: the number of steps diffrax takes, and its final
state and frames against ``scan``'s (measured: all 1200 steps, same final state, last frame one step early).

Each measurement runs in its own subprocess (``--worker``), so that ``ru_maxrss`` is that variant's own peak:
compile time (``jit(...).lower(...).compile()``), run time (median of ``--repeats`` after compilation), the
compiled program's buffer sizes from XLA's ``memory_analysis()`` (temporaries + arguments + outputs: the
program's peak on the device) and the process's peak resident memory (which includes the compiler's own).
Then all variants are compiled in one more process and timed in turn, ``--interleaved`` times each, so that
the shared machine's changing load falls on all of them alike (these medians are the ones to compare).
Reverse mode is the gradient of the final mean equivalent plastic strain with respect to a factor on the yield
stress. The parent checks that every variant gives the same final state, frames and gradient, and writes
``experiments/results/diffrax_rollout/<tag>.json``.

    PYTHONPATH=. python experiments/perf/diffrax_rollout.py --tag upsetting-dx0.01-cpu
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable, ClassVar

import jax
import jax.numpy as jnp
import numpy as np

import jaxforge as jf
from jaxforge import physics
from jaxforge.materials import pressure

try:
    import diffrax
    import equinox as eqx
except ImportError as err:  # diffrax is not a dependency of jaxforge, only of this benchmark
    sys.exit(f"diffrax_rollout.py needs diffrax (pip install 'jaxforge[bench]' or pip install 'diffrax>=0.6'): {err}")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "experiments"))  # for record.py
import record  # noqa: E402

VARIANTS = ("scan", "scan_ckpt", "scan_nested", "diffrax")


def build(args):
    s = jf.build_scene(args.scene, dx=args.dx, reduction=args.reduction)
    nbrs = jf.allocate_neighbors(s.config, s.state)
    return s, nbrs


class StepEndInterpolation(diffrax.AbstractLocalInterpolation):
    """The state at the end of the step for any time in it (the frames are saved at step ends, so exactly)."""

    t0: float
    t1: float
    y0: object
    y1: object

    def evaluate(self, t0, t1=None, left=True):
        if t1 is not None:
            raise NotImplementedError("increments of the SPH state are not defined")
        at_end = t0 >= self.t1
        return jax.tree_util.tree_map(lambda a, b: jnp.where(at_end, b, a), self.y0, self.y1)


class SPHStep(diffrax.AbstractSolver):
    """One jaxforge step per diffrax step: ``y`` is the :class:`jaxforge.State`, the solver state the neighbour
    list, ``args = (params, initial neighbour list)``. The term is not used (the step is the whole update)."""

    step_fn: Callable = eqx.field(static=True)
    dtypes: tuple = eqx.field(static=True)  # the state's own leaf dtypes (diffrax makes every leaf floating)
    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar = StepEndInterpolation

    def order(self, terms):
        return 1

    def init(self, terms, t0, t1, y0, args):
        return args[1]

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        # diffeqsolve promotes every leaf of y0 to the time dtype (material ids, step counter and diagnostics
        # become float32), so the step gets them back in their own dtypes and returns diffrax's.
        y1, nbrs = self.step_fn(cast(y0, self.dtypes), solver_state, args[0])
        y1 = cast(y1, tuple(a.dtype for a in jax.tree_util.tree_leaves(y0)))
        return y1, None, dict(y0=y0, y1=y1), nbrs, diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        raise NotImplementedError("the SPH step has no separate vector field")


def frame_fields(config, params, state):
    """What ``rollout`` saves in a frame (``config.save_fields`` and ``t``), for diffrax's ``SubSaveAt(fn=...)``,
    so that diffrax stores the same frames rather than the whole state at every save time."""
    out = {"t": state.t}
    for name in config.save_fields:
        if name == "pressure":
            mat, mid = params.material, state.material_id
            out[name] = pressure(state.rho, mat.K[mid], mat.rho0[mid])
        elif name == "von_mises":
            out[name] = physics.von_mises(state.S)
        else:
            out[name] = getattr(state, name)
    return out


def cast(tree, dtypes):
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return jax.tree_util.tree_unflatten(treedef, [jnp.asarray(a, d) for a, d in zip(leaves, dtypes)])


def remat_step(config):
    """``make_step(config)`` under the checkpoint policy that ``jaxforge.rollout`` puts on every step."""
    policy = jax.checkpoint_policies.save_only_these_names(physics.PAIR_SUMS)
    return jax.checkpoint(jf.make_step(config), policy=policy)


def forward_fn(variant, s, time_unit="steps"):
    """``f(params, state, nbrs) -> (final state, final nbrs, frames dict, number of steps taken)``."""
    config, n_saves, save_every = s.config, s.n_steps // s.save_every, s.save_every
    if variant.startswith("scan"):
        checkpoint = {"scan": False, "scan_ckpt": True, "scan_nested": "nested"}[variant]

        def f(params, state, nbrs):
            st, nb, traj = jf.rollout(
                config, params, state, nbrs, n_saves=n_saves, save_every=save_every, checkpoint=checkpoint
            )
            return st, nb, traj.frames, jnp.asarray(s.n_steps)

        return f
    term = diffrax.ODETerm(lambda t, y, args: y)  # never evaluated

    def f(params, state, nbrs):
        dtypes = tuple(a.dtype for a in jax.tree_util.tree_leaves(state))
        solver = SPHStep(remat_step(config), dtypes)
        unit = params.dt if time_unit == "seconds" else 1.0
        ts = jnp.arange(1, n_saves + 1) * save_every * unit
        frames_at = diffrax.SubSaveAt(ts=ts, fn=lambda t, y, args: frame_fields(config, args[0], cast(y, dtypes)))
        sol = diffrax.diffeqsolve(
            term,
            solver,
            t0=0.0,
            t1=s.n_steps * unit,
            dt0=unit,
            y0=state,
            args=(params, nbrs),
            saveat=diffrax.SaveAt(subs=[frames_at, diffrax.SubSaveAt(t1=True)], solver_state=True),
            stepsize_controller=diffrax.ConstantStepSize(),
            adjoint=diffrax.RecursiveCheckpointAdjoint(),
            max_steps=s.n_steps + (8 if time_unit == "seconds" else 0),
        )
        frames, final = sol.ys
        final = cast(jax.tree_util.tree_map(lambda a: a[0], final), dtypes)
        return final, sol.solver_state, frames, sol.stats["num_steps"]

    return f


def objective_fn(variant, s):
    """Mean final equivalent plastic strain as a function of a factor on the yield stress."""
    f = forward_fn(variant, s)

    def obj(scale, params, state, nbrs):
        mat = params.material
        params = params._replace(material=mat._replace(sigma_y=mat.sigma_y * scale))
        st, _, _, _ = f(params, state, nbrs)
        return jnp.mean(st.eps_p)

    return jax.value_and_grad(obj)


def _block(tree):
    return jax.tree_util.tree_map(lambda a: a.block_until_ready() if hasattr(a, "block_until_ready") else a, tree)


def worker(args):
    s, nbrs = build(args)
    if args.mode == "forward":
        fn, inputs = forward_fn(args.variant, s, args.time), (s.params, s.state, nbrs)
    else:
        fn, inputs = objective_fn(args.variant, s), (jnp.asarray(1.0, s.params.dt.dtype), s.params, s.state, nbrs)
    jitted = jax.jit(fn)
    t0 = time.perf_counter()
    lowered = jitted.lower(*inputs)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    mem = compiled.memory_analysis()
    times = []
    for _ in range(args.repeats):
        a = time.perf_counter()
        out = _block(compiled(*inputs))
        times.append(time.perf_counter() - a)
    rec = {
        "variant": args.variant,
        "mode": args.mode,
        "time_unit": args.time,
        "trace_s": t1 - t0,
        "compile_s": t2 - t1,
        "run_s": times,
        "run_median_s": statistics.median(times),
        "ru_maxrss_MiB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "device_memory_stats": jax.devices()[0].memory_stats(),
    }
    if mem is not None:
        rec["xla_bytes"] = {
            k: int(getattr(mem, k + "_size_in_bytes"))
            for k in ("temp", "argument", "output", "generated_code")
            if hasattr(mem, k + "_size_in_bytes")
        }
        rec["xla_peak_MiB"] = (
            rec["xla_bytes"]["temp"] + rec["xla_bytes"]["argument"] + rec["xla_bytes"]["output"]
        ) / 2**20
    arrays = {}
    if args.mode == "forward":
        st, nb, frames, n_taken = out
        rec["num_steps"] = int(n_taken)
        rec["overflow"] = bool(nb.did_buffer_overflow)
        for name in ("x", "v", "rho", "S", "eps_p", "t", "step"):
            arrays["state_" + name] = np.asarray(getattr(st, name))
        arrays["state_die_offset"] = np.asarray(st.dies.offset)
        for name, a in frames.items():
            arrays["frame_" + name] = np.asarray(a)
    else:
        value, grad = out
        rec["objective"], rec["gradient"] = float(value), float(grad)
    np.savez(args.out, **arrays)
    print(json.dumps(rec))


def interleaved(args):
    """All variants compiled in one process, then timed in turn (``scan, scan_ckpt, diffrax, scan, ...``), so
    that a change in the machine's load (it is shared) falls on every variant alike."""
    s, nbrs = build(args)
    variants = args.variants.split(",")
    rec = {}
    for mode in ("forward", "reverse"):
        compiled = {}
        for v in variants:
            if mode == "forward":
                fn, inputs = forward_fn(v, s), (s.params, s.state, nbrs)
            else:
                fn, inputs = objective_fn(v, s), (jnp.asarray(1.0, s.params.dt.dtype), s.params, s.state, nbrs)
            compiled[v] = (jax.jit(fn).lower(*inputs).compile(), inputs)
            _block(compiled[v][0](*inputs))
        times = {v: [] for v in variants}
        for _ in range(args.repeats):
            for v in variants:
                c, inputs = compiled[v]
                a = time.perf_counter()
                _block(c(*inputs))
                times[v].append(time.perf_counter() - a)
        for v in variants:
            rec[f"{v}/{mode}"] = {"run_s": times[v], "run_median_s": statistics.median(times[v])}
    print(json.dumps(rec))


def run_worker(args, variant, mode, out, time_unit="steps"):
    cmd = [sys.executable, __file__, "--worker", "--variant", variant, "--mode", mode, "--time", time_unit,
           "--out", out, "--scene", args.scene, "--dx", str(args.dx), "--reduction", str(args.reduction),
           "--repeats", str(args.repeats)]  # fmt: skip
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode:
        raise RuntimeError(f"{variant} {mode} failed:\n{p.stderr[-4000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def compare(a, b):
    """Largest absolute and relative differences between the arrays of two npz files."""
    out = {"not_compared": sorted(set(a.files) ^ set(b.files))}  # should be empty
    for k in sorted(set(a.files) & set(b.files)):
        x, y = a[k].astype(float), b[k].astype(float)
        if x.shape != y.shape:
            out[k] = {"shape": [list(x.shape), list(y.shape)]}
            continue
        d = float(np.abs(x - y).max()) if x.size else 0.0
        out[k] = {"max_abs": d, "max_rel": d / max(float(np.abs(x).max()) if x.size else 0.0, 1e-30)}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="upsetting-2d")
    ap.add_argument("--dx", type=float, default=0.01)
    ap.add_argument("--reduction", type=float, default=0.05)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--interleaved", type=int, default=5, help="repeats of the interleaved timing (0: skip it)")
    ap.add_argument("--tag", default="upsetting-dx0.01-cpu")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--machine", default="2-core AMD EPYC VM, CPU only")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--variant", choices=VARIANTS, help=argparse.SUPPRESS)
    ap.add_argument("--mode", choices=("forward", "reverse", "interleaved"), help=argparse.SUPPRESS)
    ap.add_argument("--time", choices=("steps", "seconds"), default="steps", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return interleaved(args) if args.mode == "interleaved" else worker(args)

    s, _ = build(args)
    tmp = tempfile.mkdtemp(prefix="diffrax_rollout_")
    results = {}
    variants = args.variants.split(",")
    for mode in ("forward", "reverse"):
        for v in variants:
            rec = run_worker(args, v, mode, f"{tmp}/{v}_{mode}.npz")
            results[f"{v}/{mode}"] = rec
            print(f"{v:10s} {mode:8s} compile {rec['compile_s']:7.2f} s  run {rec['run_median_s']:8.3f} s  "
                  f"xla {rec.get('xla_peak_MiB', float('nan')):8.2f} MiB  maxrss {rec['ru_maxrss_MiB']:7.0f} MiB",
                  flush=True)  # fmt: skip
    if "diffrax" in variants:
        rec = run_worker(args, "diffrax", "forward", f"{tmp}/diffrax_seconds.npz", time_unit="seconds")
        results["diffrax/forward/seconds"] = rec
        print(f"diffrax with dt0 = params.dt: {rec['num_steps']} steps taken of {s.n_steps}", flush=True)
    if args.interleaved:
        cmd = [sys.executable, __file__, "--worker", "--mode", "interleaved", "--scene", args.scene,
               "--dx", str(args.dx), "--reduction", str(args.reduction), "--repeats", str(args.interleaved),
               "--variants", args.variants]  # fmt: skip
        p = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
        if p.returncode:
            raise RuntimeError(f"interleaved timing failed:\n{p.stderr[-4000:]}")
        results["interleaved"] = json.loads(p.stdout.strip().splitlines()[-1])
        for key, rec in results["interleaved"].items():
            print(f"interleaved {key:18s} run {rec['run_median_s']:8.3f} s  {rec['run_s']}", flush=True)
    ref = np.load(f"{tmp}/scan_forward.npz")
    checks = {}
    for key in [f"{v}_forward" for v in variants if v != "scan"] + (
        ["diffrax_seconds"] if "diffrax" in variants else []
    ):
        checks[key] = compare(ref, np.load(f"{tmp}/{key}.npz"))
    grads = {v: (results[f"{v}/reverse"]["objective"], results[f"{v}/reverse"]["gradient"]) for v in variants}
    commit = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = bool(
        subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain"], capture_output=True, text=True).stdout
    )
    summary = {
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
        "git_commit": commit,
        "git_dirty": dirty,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "machine": args.machine,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "versions": {"jax": jax.__version__, "diffrax": diffrax.__version__, "equinox": eqx.__version__},
        "scene": {
            "name": args.scene,
            "dx": args.dx,
            "reduction": args.reduction,
            "particles": int(s.state.x.shape[0]),
            "n_steps": s.n_steps,
            "save_every": s.save_every,
            "dt": float(s.params.dt),
        },  # fmt: skip
        "repeats": args.repeats,
        "results": results,
        "equality_vs_scan": checks,
        "objective_and_gradient": grads,
    }
    out = ROOT / "experiments" / "results" / "diffrax_rollout" / f"{args.tag}.json"
    record.write_json(out, summary)
    for key, c in checks.items():
        worst = max((v.get("max_rel", float("inf")) for k, v in c.items() if k != "not_compared"), default=0.0)
        print(f"{key} vs scan_forward: largest relative difference {worst:.3g}")
    print("objective, gradient:", grads)
    print("wrote", out.relative_to(ROOT))


if __name__ == "__main__":
    main()
