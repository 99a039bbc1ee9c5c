"""Gradients of every optimisation objective against central finite differences, on the scene the
optimisation scripts run (``impression-die-2d`` at ``optim.common.IMPRESSION_SIZES["coarse"]``: dx 0.04 m,
real moduli, 140 particles), in float64, and the diagnosis of where and why they disagree.

Parameters: three force-schedule knots (bounded by an 8e5 N press), the blank height (the scene's own
``scaled_blank``, fixed particle count), friction, yield stress and hardening. Objectives: smooth peak
force, press work, signed closure gap (final and least), smooth fill, smooth flash and the spread of
plastic strain. The Jacobian is reverse mode (``Problem.jacobian``); each column of the central differences
takes two runs at +-``--fd-step`` of the normalised parameter. An entry counts as matching when it is within
2 % of the difference or, for derivatives below 1e-3 of the objective's largest, within 2 % of that floor (a
relative error of a derivative that is zero up to round-off means nothing).

The rollout is piecewise smooth: its step has branches (stick or slip in the friction law's
``min(mu f_n, m |v_t| / dt)``, elastic or plastic in the return map, in or out of contact). A difference
step that puts the two runs on different branches of one of them somewhere in the run measures a secant
across the kink, not the derivative. At 0.04 s the die has stalled and particles sit at stick/slip and
yield ties: steps from 1e-2 down to 1e-6 cross hundreds of switches, and their differences scatter 5-300 %
around the derivative; below the distance to the nearest switch (3e-7 here, no switch between the runs,
``--history``) they agree with it to 1e-5. The default step is therefore 1e-7 (round-off stays below 3e-5
down to 1e-8).

Diagnostics (each optional):

* ``--jvp``: the forward-mode Jacobian (``jax.jacfwd``) against the reverse-mode one. Forward mode cannot
  pass the engine's ``custom_vjp`` functions, so it runs with their primal functions (the same values):
  agreement shows that reverse mode, hand-written transposes included, is the transpose of the tangent map.
* ``--steps-ladder [H ...]``: central differences at a ladder of normalised steps (default 1e-2 ... 1e-8):
  whether, and how fast, they converge to the derivative as the step shrinks.
* ``--history EVERY``: the state every ``EVERY`` steps and its forward-mode tangent along every parameter,
  against the central difference of the states at each of ``--history-steps``: when the mismatch appears, and how the
  tangent norms of ``x``, ``v``, ``S``, ``eps_p`` grow. It also runs each +-step pair side by side and counts,
  at every step, the switches between them: particles on one side and not the other of the contact (pushing),
  of stick/slip, of elastic/plastic, and particle pairs on either side of the artificial viscosity's
  approaching/receding switch.

``--knot-end`` fixes the force schedule's knots on ``[0, knot_end]`` so that runs of different ``--end``
are the same process cut at different times (``--end`` is rounded to the scene's saved intervals).

    python experiments/optim/gradient_check.py --end 0.03                  # 0.03 s of forging (4240 steps)
    python experiments/optim/gradient_check.py                             # 0.04 s (5650 steps), as force_schedule
    python experiments/optim/gradient_check.py --fd-step 1e-5 --jvp --steps-ladder --history 50 --tag diag
    python experiments/optim/gradient_check.py --fd-step 1e-5 --history 50 --history-steps 1e-5 3e-7 \
        --switch-steps 1e-6 3e-7 --tag threshold                   # the switches at the threshold step
    python experiments/optim/gradient_check.py --quick                     # 0.005 s, a smoke run

Writes ``experiments/results/gradient_check/<end>s[_<tag>].json`` (``quick.json``), a PNG
of the diagnostics when any ran, and prints the tables.
"""

from __future__ import annotations

import argparse
import contextlib
import pathlib
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from jax import lax  # noqa: E402

from jaxforge import boundary, contact, physics, solver  # noqa: E402
from jaxforge.contact import die_contact  # noqa: E402
from jaxforge.kernels import get_kernel  # noqa: E402
from jaxforge.materials import p_wave_speed  # noqa: E402
from jaxforge.scenes.impression_die import scaled_blank  # noqa: E402
from jaxforge.solver import make_step, material_columns  # noqa: E402
from optim import ParameterSpace, Problem, objectives  # noqa: E402
from optim.common import impression_setup  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # experiments/, for record.py
import record  # noqa: E402

RESULTS = record.results_dir(__file__)
FD_STEP = 1e-7
RTOL = 0.02
LADDER = [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 3e-8, 1e-8]
SWITCH_STEPS = [1e-3, 1e-5, 1e-7]
NAMES = ["peak force", "press work", "closure gap", "least gap", "fill", "flash", "strain spread"]
FIELDS = ["x", "v", "S", "eps_p"]
SWITCHES = ["contact", "stick", "plastic", "viscosity"]
ENGINE_MODULES = (physics, boundary, contact, solver)


def relative_errors(ad, fd):
    """Per entry ``|ad - fd| / max(|fd|, 1e-3 max_row |fd|)`` (rows: objectives)."""
    floor = 1e-3 * np.max(np.abs(fd), axis=-1, keepdims=True)
    scale = np.maximum(np.abs(fd), floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.abs(ad - fd) / scale
    return np.where(scale > 0, err, np.where(ad == 0, 0.0, np.inf))


def central_difference(fn, z, h):
    """Columns ``(fn(z + h e_i) - fn(z - h e_i)) / 2h``, stacked on the last axis."""
    cols = []
    for i in range(z.size):
        e = jnp.zeros_like(z).at[i].set(h)
        cols.append((np.asarray(fn(z + e)) - np.asarray(fn(z - e))) / (2 * h))
    return np.stack(cols, -1)


@contextlib.contextmanager
def primal_only():
    """The engine's ``custom_vjp`` functions (its gathers and pair sums with hand-written transposes) replaced
    by their primal functions, which forward mode can pass (it cannot pass a ``custom_vjp``); same values."""
    saved = {}
    for module in ENGINE_MODULES:
        for name, obj in vars(module).items():
            if isinstance(obj, jax.custom_vjp):
                saved[module, name] = obj
    for (module, name), obj in saved.items():
        setattr(module, name, obj.fun)
    try:
        yield
    finally:
        for (module, name), obj in saved.items():
            setattr(module, name, obj)


def switch_state(config, params, state, idx):
    """Which branch of each kink of the step ``state`` is on: per (die, particle) pushing contact and
    sticking friction (:func:`jaxforge.contact.die_contact`'s ``pushing`` and ``sticking``), and per neighbour
    slot of ``idx`` approaching within the kernel's support (the viscosity acts)."""
    mat = material_columns(params, state.material_id)
    c_l = p_wave_speed(mat.K, mat.G, mat.rho0)
    contact = die_contact(config, params, state.x, state.v, state.mass, c_l, state.dies, split=True)
    p = physics.pairs(get_kernel(config.kernel), state.x, idx, params.h)
    dv = state.v[p.j] - state.v[:, None]
    approaching = p.valid & (p.r < 2.0 * params.h) & (jnp.sum(dv * p.rij, -1) > 0.0)
    return contact.pushing, contact.sticking, approaching


def make_history(problem, every):
    """``fn(z) -> (frames, overflow)``: the state fields every ``every`` steps, a plain scan of the step."""
    config = problem.space.setup.config
    step = make_step(config)
    n_out = problem.n_steps // every

    def fn(z):
        params, state = problem.space.apply(problem.space.from_unit(z))

        def inner(carry, _):
            return step(*carry, params), None

        def outer(carry, _):
            carry, _ = lax.scan(inner, carry, None, length=every)
            s = carry[0]
            return carry, {"x": s.x, "v": s.v, "S": s.S, "eps_p": s.eps_p}

        (_, nbrs), frames = lax.scan(outer, (state, problem.nbrs), None, length=n_out)
        return frames, nbrs.did_buffer_overflow

    return fn


def make_switch_count(problem):
    """``fn(z_plus, z_minus) -> counts (n_steps, 4)``: at every step, how many particles are on different
    branches of the contact, stick/slip and elastic/plastic switches in the two runs, and how many neighbour
    pairs (of the first run's list) of the viscosity's approaching/receding switch."""
    config = problem.space.setup.config
    step = make_step(config)

    def fn(z_plus, z_minus):
        pp, sp = problem.space.apply(problem.space.from_unit(z_plus))
        pm, sm = problem.space.apply(problem.space.from_unit(z_minus))

        def body(carry, _):
            (sp, nbp), (sm, nbm) = carry
            idx = nbp.update(sp.x - jnp.asarray(config.domain[0], sp.x.dtype)).idx
            a = switch_state(config, pp, sp, idx)
            b = switch_state(config, pm, sm, idx)
            sp2, nbp = step(sp, nbp, pp)
            sm2, nbm = step(sm, nbm, pm)
            plastic = (sp2.eps_p > sp.eps_p) != (sm2.eps_p > sm.eps_p)
            counts = jnp.stack([jnp.sum(a[0] != b[0]), jnp.sum(a[1] != b[1]), jnp.sum(plastic), jnp.sum(a[2] != b[2])])
            return ((sp2, nbp), (sm2, nbm)), counts

        _, counts = lax.scan(body, ((sp, problem.nbrs), (sm, problem.nbrs)), None, length=problem.n_steps)
        return counts

    return fn


def run_history(problem, z, every, dt, labels, fd_steps, switch_steps):
    """Tangent norms and the finite-difference mismatch (at each of ``fd_steps``) of the state over time,
    and the switch counts between the runs at +- each of ``switch_steps``."""
    fn = make_history(problem, every)
    with primal_only():
        value = jax.jit(lambda z: fn(z)[0])
        tangent = jax.jit(lambda z, e: jax.jvp(lambda z: fn(z)[0], (z,), (e,))[1])
        frames, overflow = jax.jit(fn)(z)
        if bool(overflow):
            raise RuntimeError("neighbour list overflow in the history run")
        times = (np.arange(1, problem.n_steps // every + 1) * every * dt).tolist()
        out = {"every": every, "times": times, "fd_steps": fd_steps, "params": {}}
        for i, label in enumerate(labels):
            e = jnp.zeros_like(z).at[i].set(1.0)
            t = {f: np.asarray(a).reshape(len(times), -1) for f, a in tangent(z, e).items()}
            entry = {f: {"tangent_norm": np.linalg.norm(t[f], axis=1).tolist(), "fd_error": {}} for f in FIELDS}
            for h in fd_steps:
                plus, minus = value(z + h * e), value(z - h * e)
                for f in FIELDS:
                    fd = (np.asarray(plus[f]) - np.asarray(minus[f])).reshape(len(times), -1) / (2 * h)
                    norm = np.maximum(np.linalg.norm(t[f], axis=1), 1e-300)
                    entry[f]["fd_error"][f"{h:g}"] = (np.linalg.norm(fd - t[f], axis=1) / norm).tolist()
            out["params"][label] = entry
            for h in fd_steps:
                shown = ", ".join(f"{f} {entry[f]['fd_error'][f'{h:g}'][-1]:.2e}" for f in FIELDS)
                print(f"  history {label}, step {h:g}: state error at the end {shown}", flush=True)
    count = jax.jit(make_switch_count(problem))
    out["switches"] = {}
    for i, label in enumerate(labels):
        out["switches"][label] = {}
        for h in switch_steps:
            e = jnp.zeros_like(z).at[i].set(h)
            c = np.asarray(count(z + e, z - e))
            first = [int(np.argmax(c[:, k] > 0)) if np.any(c[:, k] > 0) else -1 for k in range(len(SWITCHES))]
            out["switches"][label][f"{h:g}"] = {
                "total": {s: int(c[:, k].sum()) for k, s in enumerate(SWITCHES)},
                "first_step": dict(zip(SWITCHES, first)),
                "per_interval": c.reshape(-1, every, len(SWITCHES)).sum(1).tolist()
                if c.shape[0] % every == 0
                else None,
            }
            print(f"  switches {label} +-{h:g}: {out['switches'][label][f'{h:g}']['total']}, first step {first}")
    return out


def plot(path, summary, labels):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = ("ladder" in summary) + 2 * ("history" in summary)
    if not n:
        return
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 4.2), squeeze=False)
    axes = list(axes[0])
    if "ladder" in summary:
        ax = axes.pop(0)
        lad = summary["ladder"]
        steps = np.asarray(lad["steps"])
        err = np.asarray(lad["err"])  # (steps, objectives, params)
        for r, name in enumerate(NAMES):
            ax.loglog(steps, np.maximum(err[:, r].max(-1), 1e-16), "o-", label=name)
        ax.axhline(RTOL, color="k", ls=":", lw=1)
        ax.set_xlabel("normalised difference step")
        ax.set_ylabel("largest |AD - FD| / |FD| over parameters")
        ax.set_title(f"central differences vs step, {summary['end_time']:g} s")
        ax.legend(fontsize=7)
    if "history" in summary:
        hist = summary["history"]
        t = np.asarray(hist["times"]) * 1e3
        ax1, ax2 = axes[:2]
        styles = ["-", ":", "--"]
        for c, label in enumerate(labels):
            color = f"C{c}"
            ax1.semilogy(t, hist["params"][label]["v"]["tangent_norm"], color=color, label=f"|dv/d{label}|")
            for h, ls in zip(hist["fd_steps"], styles):
                err = np.maximum(hist["params"][label]["v"]["fd_error"][f"{h:g}"], 1e-16)
                ax2.semilogy(t, err, ls, color=color, label=f"{label}, step {h:g}")
        ax1.set_xlabel("t [ms]")
        ax1.set_ylabel("tangent norm of v (all particles)")
        ax1.legend(fontsize=7)
        ax2.set_xlabel("t [ms]")
        ax2.set_ylabel("|FD - JVP| / |JVP| of v")
        ax2.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a 0.005 s run (smoke test)")
    ap.add_argument("--end", type=float, default=0.04, help="forging time [s]")
    ap.add_argument("--knot-end", type=float, default=None, help="last force knot's time [s] (default: --end)")
    ap.add_argument("--fd-step", type=float, default=FD_STEP, help="normalised step of the check's differences")
    ap.add_argument("--jvp", action="store_true", help="compare forward-mode with reverse-mode Jacobian")
    ap.add_argument("--steps-ladder", type=float, nargs="*", default=None, help="difference steps (default ladder)")
    ap.add_argument("--history", type=int, default=0, metavar="EVERY", help="state tangents every EVERY steps")
    ap.add_argument("--history-steps", type=float, nargs="+", default=[1e-5], help="steps of --history's differences")
    ap.add_argument(
        "--switch-steps", type=float, nargs="+", default=SWITCH_STEPS, help="steps of --history's switch counts"
    )
    ap.add_argument("--tag", default="", help="tag of the result files, after <end>s")
    a = ap.parse_args(argv)
    end = 0.005 if a.quick else a.end
    knot_end = end if a.knot_end is None else a.knot_end
    if knot_end < end:
        raise ValueError(f"--knot-end {knot_end} must be >= --end {end}")
    # The blank grows with its height and its smoothing length with it: the cutoff must cover the largest.
    setup = impression_setup("coarse", force=8e5, end_time=knot_end, cutoff_scale=0.42 / 0.40 * 1.001)
    space = ParameterSpace(
        setup,
        {
            "force_knots": (0.0, 8e5),
            "blank_height": (0.38, 0.42),
            "friction": (0.0, 0.5),
            "sigma_y": (50e6, 500e6),
            "H": (10e6, 3000e6),
        },
        knot_times=np.linspace(0.0, knot_end, 3),
        blank_fn=scaled_blank,
    )
    dt = float(setup.params.dt)
    forming = objectives.impression_outcomes(space)

    def objective(out):
        return jnp.concatenate([forming(out), objectives.plastic_strain_spread(out)[None]])

    n_steps = setup.n_steps
    if knot_end != end:
        n_steps = max(1, round(end / dt / setup.save_every)) * setup.save_every
    problem = Problem(space, objective, n_steps=n_steps)
    start = {"force_knots": [3e5, 6e5, 5e5], "blank_height": 0.41, "friction": 0.2, "sigma_y": 110e6, "H": 300e6}
    z = problem.z(start)
    if z.dtype != jnp.float64 or setup.state.x.dtype != jnp.float64:
        raise RuntimeError(f"float64 is not on: z {z.dtype}, x {setup.state.x.dtype}")
    end = problem.n_steps * dt
    print(
        f"impression-die-2d coarse: {setup.state.x.shape[0]} particles, {problem.n_steps} steps ({end:.4g} s), "
        f"knots to {knot_end:g} s, {setup.state.x.dtype}",
        flush=True,
    )
    t0 = time.perf_counter()
    jac = np.asarray(problem.jacobian(z))
    t_jac = time.perf_counter() - t0
    print(f"reverse-mode Jacobian {jac.shape} in {t_jac:.0f} s (compile included)", flush=True)
    t0 = time.perf_counter()
    fd = central_difference(problem.value, z, a.fd_step)
    t_fd = time.perf_counter() - t0
    labels = space.labels()
    err = relative_errors(jac, fd)
    rows = []
    print(f"{'objective':<18} {'parameter':<16} {'AD':>13} {'FD':>13}  rel. error")
    for r, name in enumerate(NAMES):
        for i, label in enumerate(labels):
            rows.append(
                {"objective": name, "parameter": label, "ad": float(jac[r, i]), "fd": float(fd[r, i]), "err": err[r, i]}
            )
            print(f"{name:<18} {label:<16} {jac[r, i]:13.6g} {fd[r, i]:13.6g}  {err[r, i]:.2e}")
    worst = float(np.max(err))
    finite = bool(np.all(np.isfinite(jac)))
    print(f"all finite: {finite}; largest relative error {worst:.2e} (criterion {RTOL}); FD runs {t_fd:.0f} s")
    summary = {
        "scene": "impression-die-2d",
        "size": "coarse",
        "n_particles": int(setup.state.x.shape[0]),
        "end_time": end,
        "knot_end": knot_end,
        "n_steps": problem.n_steps,
        "dtype": str(setup.state.x.dtype),
        "start": start,
        "fd_step": a.fd_step,
        "rows": rows,
        "all_finite": finite,
        "largest_relative_error": worst,
        "jacobian_s": t_jac,
        "fd_s": t_fd,
    }
    if a.jvp:
        t0 = time.perf_counter()
        with primal_only():
            fwd = np.asarray(jax.jit(jax.jacfwd(lambda z: problem._fn(z, problem.nbrs)[0]))(z))
        scale = np.maximum(np.abs(jac), 1e-3 * np.max(np.abs(jac), axis=-1, keepdims=True))
        jvp_err = np.abs(fwd - jac) / scale
        summary["jvp"] = {"jacobian": fwd.tolist(), "err_vs_reverse": jvp_err.tolist(), "max": float(jvp_err.max())}
        summary["jvp"]["err_vs_fd"] = relative_errors(fwd, fd).tolist()
        print(
            f"forward-mode Jacobian: largest difference from reverse mode {jvp_err.max():.2e} relative "
            f"({time.perf_counter() - t0:.0f} s)"
        )
    if a.steps_ladder is not None:
        steps = a.steps_ladder or LADDER
        lad = {"steps": steps, "fd": [], "err": []}
        print("central differences against reverse mode, largest error per objective (over parameters):")
        print(f"{'step':>8} " + " ".join(f"{n[:11]:>11}" for n in NAMES))
        for h in steps:
            fdh = central_difference(problem.value, z, h)
            e = relative_errors(jac, fdh)
            lad["fd"].append(fdh.tolist())
            lad["err"].append(e.tolist())
            print(f"{h:8.0e} " + " ".join(f"{v:11.2e}" for v in e.max(-1)), flush=True)
        summary["ladder"] = lad
    if a.history:
        summary["history"] = run_history(problem, z, a.history, dt, labels, a.history_steps, a.switch_steps)
    stem = "quick" if a.quick else record.tag(f"{end:.3g}s", a.tag)
    path = record.write_json(RESULTS / f"{stem}.json", summary)
    print(f"wrote {path}")
    plot(RESULTS / f"{stem}.png", summary, labels)


if __name__ == "__main__":
    main()
