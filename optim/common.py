"""What the optimisation scripts share: the impression-die scene at the sizes they run, the penalty search
with Adam and the report and plot of a search, and output paths."""

from __future__ import annotations

import json
import os

import optax

from jaxforge.scenes import Setup, build
from optim.problem import minimize

RESULTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "experiments", "results")

# Sizes of the impression-die scene for the scripts. The paper's scene (dx = 10 mm, real moduli) needs about
# 1.4e5 steps of 2240 particles for its 0.08 s; the scripts run it coarser with the elastic moduli scaled down
# (yield and hardening kept, as the paper does in 3D), which the scene reports as quasi-static while the
# kinetic energy stays small against the plastic work. The scale stays at 1/100: at 1/1000 the yield strain
# sigma_y / E of Al 6061 becomes 0.77, the blank deforms mostly elastically and springs back, and a blank of
# the cavity's size no longer fills it (seen at dx = 0.02 m: smooth fill at most 0.96 for heights 0.38-0.42 m).
# dx = 0.02 m is the coarsest spacing of which every cavity dimension is a multiple, so that a filled cavity
# can reach fill 1; dx = 0.04 m is only used where fill does not matter (the force schedule's closure).
# "coarse" keeps the real moduli (only the scene's mass scaling): scaled moduli soften the blank and the
# contact springs, and the press closes at any force. Measured at dx = 0.04 m with the scene's 30 ms ramp,
# 0.08 s: moduli/100 and moduli/10 close at 2e5 N and 3e5 N; real moduli leave 3e5 N 21 mm and 4e5 N 7 mm
# short and close at 8e5 N (0.027 s), as the paper's press (3e5 N: no closure, 8e5 N: closes).
IMPRESSION_SIZES = {
    "coarse": {"dx": 0.04, "modulus_scale": 1.0, "n_frames": 10},
    "quick": {"dx": 0.02, "modulus_scale": 0.01, "n_frames": 10},
    "full": {"dx": 0.01, "modulus_scale": 0.01, "n_frames": 20},
}


def impression_setup(size: str, **overrides) -> Setup:
    """The ``impression-die-2d`` scene at ``size`` (a key of :data:`IMPRESSION_SIZES`) with ``overrides``."""
    if size not in IMPRESSION_SIZES:
        raise ValueError(f"unknown size {size!r}; known sizes: {sorted(IMPRESSION_SIZES)}")
    return build("impression-die-2d", **{**IMPRESSION_SIZES[size], **overrides})


def write_json(path: str, result: dict) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    print(f"wrote {path}")


def adam_search(problem, start: dict, *, lr: float, n_iter: int, tol: float, moved: str):
    """Adam with a step cosine-decayed from ``lr`` over ``n_iter`` iterations, from ``start``, stopping once no
    normalised coordinate has moved by more than ``tol`` for 3 iterations (``moved`` says that tolerance in
    the parameters' units). Returns the :class:`~optim.problem.OptimResult` (its best iterate) and the
    stopping criterion met, or why none was."""
    optimizer = optax.adam(optax.cosine_decay_schedule(lr, n_iter))
    res = minimize(problem, start, optimizer=optimizer, n_iter=n_iter, tol=tol, patience=3)
    if res.converged:
        return res, f"{moved} for 3 iterations"
    return res, f"not converged: {n_iter} iterations (best iterate kept)"


def report_search(res, criterion: str) -> None:
    """Print whether the search converged, in how many iterations and by which criterion."""
    state = f"converged in {res.n_iter}" if res.converged else f"not converged after {res.n_iter}"
    print(f"{state} iterations ({criterion}; {res.wall_time_s:.1f} s)")


def plot_search(
    ax,
    res,
    iterates,
    iterate_label: str,
    ylabel: str,
    bracket_value=None,
    bracket_names=(),
    fontsize=8,
    cost="one gradient evaluation each",
):
    """The search's ``iterates`` against iteration on ``ax``, and for a :func:`~optim.problem.least_feasible`
    search the ends of its bracket, ``bracket_value(u)`` of each normalised end, named ``bracket_names``
    (failing end, passing end); ``cost`` says what one iteration costs."""
    it = [r["iteration"] for r in res.history]
    ax.plot(it, iterates, "ko-", label=iterate_label)
    if bracket_value is not None:
        for side, style, name in zip((0, 1), ("C3v", "C2^"), bracket_names):
            ends = [
                (i, bracket_value(r["bracket"][side]))
                for i, r in zip(it, res.history)
                if r["bracket"][side] is not None
            ]
            if ends:
                ax.plot(*zip(*ends), style, label=f"bracket: {name}")
    ax.set_xlabel(f"iteration ({cost})")
    ax.set_ylabel(ylabel)
    ax.set_title("converged" if res.converged else "not converged", fontsize=9)
    ax.legend(fontsize=fontsize)
