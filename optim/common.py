"""What the optimisation scripts share: the impression-die scene at the sizes they run, settings dataclasses
as command lines, the bracketed or penalty search with its report and plot, and the writing of results.

Each script (:mod:`optim.blank_size`, :mod:`optim.force_schedule`, :mod:`optim.calibrate`) is a library
function of a frozen settings dataclass that returns a result object, and a ``main`` that is only
:func:`command_line` (one option per settings field), that call, and :func:`write_outputs`. Nothing is
written unless ``--out DIR`` is given.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass, field, fields
from typing import Any, Callable, NamedTuple

from jaxforge.scenes import Setup, build
from optim.problem import OptimResult, least_feasible, minimize, restarted_adam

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


# The forging models the scripts run (scene parameters of impression-die-2d): "paper" is the paper's
# rate-independent Al 6061 with Coulomb friction, penalty contact and the ram clamped on its stop; "hot" is the
# smooth hot-forging model: Al 6061 by Johnson-Cook at 723 K with adiabatic heating, regularised Coulomb
# friction, smooth penalty contact and elastic stops.
MODELS = {
    "paper": {},
    "hot": {
        "material": "al6061",
        "temperature": 723.0,
        "friction_law": "regularised_coulomb",
        "contact_law": "smooth_penalty",
        "die_stop": "contact",
    },
}


def impression_setup(size: str, model: str = "paper", **overrides) -> Setup:
    """The ``impression-die-2d`` scene at ``size`` (a key of :data:`IMPRESSION_SIZES`) with the forging
    ``model`` (a key of :data:`MODELS`) and ``overrides``."""
    if size not in IMPRESSION_SIZES:
        raise ValueError(f"unknown size {size!r}; known sizes: {sorted(IMPRESSION_SIZES)}")
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; known models: {sorted(MODELS)}")
    return build("impression-die-2d", **{**IMPRESSION_SIZES[size], **MODELS[model], **overrides})


def model_setting():
    """The ``model`` field of an impression-die script's settings: a key of :data:`MODELS`."""
    return setting(
        "paper", "forging model of optim.common.MODELS ('hot': the smooth hot-forging laws)", choices=tuple(MODELS)
    )


def setting(default, help: str, **argparse_kw):
    """A field of a settings dataclass: its ``default``, and the ``help`` and argparse keywords of its option
    (by default ``type`` is the default's, a bool is a flag and a tuple takes one float per element)."""
    return field(default=default, metadata={"help": help, **argparse_kw})


def size_setting():
    """The ``size`` field of an impression-die script's settings: a key of :data:`IMPRESSION_SIZES`."""
    return setting("full", "scene size of optim.common.IMPRESSION_SIZES", choices=tuple(IMPRESSION_SIZES))


def command_line(cls, doc: str, argv=None, *, quick: dict | None = None, extra: Callable | None = None):
    """Parse ``argv`` into ``(cls(...), args)``: an option ``--name-with-dashes`` per field of the settings
    dataclass ``cls`` (:func:`setting`), ``--quick`` (the fields of ``quick`` for those not given) where
    ``quick`` is given, ``--out DIR`` and what ``extra(parser)`` adds."""
    parser = argparse.ArgumentParser(description=doc.split("\n")[0])
    if quick is not None:
        shown = ", ".join(f"{k}={v}" for k, v in quick.items())
        parser.add_argument("--quick", action="store_true", help=f"smoke-test settings: {shown}")
    for f in fields(cls):
        kw = dict(f.metadata)
        text = kw.pop("help")
        if isinstance(f.default, bool):
            kw.setdefault("action", "store_true")
        elif isinstance(f.default, tuple):
            kw.setdefault("nargs", len(f.default))
            kw.setdefault("type", float)
        elif f.default is not None and "choices" not in kw:
            kw.setdefault("type", type(f.default))
        shown = (
            ""
            if f.default is None
            else f" (default {' '.join(map(str, f.default)) if isinstance(f.default, tuple) else f.default})"
        )
        parser.add_argument("--" + f.name.replace("_", "-"), default=argparse.SUPPRESS, help=text + shown, **kw)
    parser.add_argument("--out", default=None, metavar="DIR", help="write the result's JSON and plot into DIR")
    if extra is not None:
        extra(parser)
    args = parser.parse_args(argv)
    given = {f.name: getattr(args, f.name) for f in fields(cls) if hasattr(args, f.name)}
    given = {k: tuple(v) if isinstance(v, list) else v for k, v in given.items()}
    base = quick if quick is not None and args.quick else {}
    return cls(**{**base, **given}), args


def command(module: str, argv=None) -> str:
    """The command line that ran ``module`` with ``argv`` (the process's own arguments by default)."""
    return " ".join([f"python -m {module}", *(sys.argv[1:] if argv is None else argv)])


def write_json(path: str, result: dict) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    print(f"wrote {path}")


def write_outputs(out: str | None, stem: str, record: dict, plot: Callable | None = None) -> list[str]:
    """``record`` as ``out/stem.json`` and ``plot(path)`` as ``out/stem.png``; without ``out`` nothing is
    written (and that is said). Returns the paths written."""
    if out is None:
        print(f"nothing written (pass --out DIR to write {stem}.json{' and .png' if plot else ''})")
        return []
    paths = [os.path.join(out, f"{stem}.json")]
    write_json(paths[0], record)
    if plot is not None:
        paths.append(os.path.join(out, f"{stem}.png"))
        plot(paths[1])
        print(f"wrote {paths[1]}")
    return paths


@dataclass
class SearchResult:
    """What an impression-die script's search returns: its ``settings`` (with ``size`` and ``method``), the
    scene, the :class:`Search`, and the script's own fields (a subclass's). :meth:`record` is what ``--out``
    writes: the command line, the scene, the search's outcome and history, and the subclass's
    :meth:`fields_record`."""

    settings: Any
    setup: Setup
    search: Search

    def fields_record(self) -> dict:
        return {}

    def record(self, command: str | None = None) -> dict:
        """Everything as JSON-ready values."""
        s, setup, res = self.settings, self.setup, self.search.res
        return {
            "command": command,
            "size": s.size,
            "scene": IMPRESSION_SIZES[s.size],
            "dx": setup.facts.dx,
            "n_particles": int(setup.state.x.shape[0]),
            "n_steps": setup.n_steps,
            "method": s.method,
            "iterations": res.n_iter,
            "converged": res.converged,
            "criterion": self.search.criterion,
            "wall_time_s": res.wall_time_s,
            "history": res.history,
            **self.fields_record(),
        }


def adam_search(problem, start: dict, *, lr: float, n_iter: int, tol: float, tolerance: str):
    """Adam restarted with half its step at every crossing of the loss's kink (:func:`~optim.problem.restarted_adam`:
    the constraint's boundary for a ``[loss, violation]`` problem, else each coordinate's gradient sign), from
    ``start``, stopping once every coordinate is bracketed within ``tol`` by iterates on either side
    (``tolerance`` says that in the parameters' units) or is stationary at a bound. Returns the
    :class:`~optim.problem.OptimResult` (its best iterate) and the stopping criterion met, or why none was."""
    res = minimize(problem, start, optimizer=restarted_adam(lr), n_iter=n_iter, tol=tol, stop="bracket")
    if not res.converged:
        return res, f"not converged: {n_iter} iterations (best iterate kept)"
    side = "the constraint's boundary" if "violation" in res.history[-1] else "the gradient's sign change"
    return res, f"the last iterates on either side of {side} within {tolerance}"


def report_search(res, criterion: str) -> None:
    """Print whether the search converged, in how many iterations and by which criterion."""
    state = f"converged in {res.n_iter}" if res.converged else f"not converged after {res.n_iter}"
    print(f"{state} iterations ({criterion}; {res.wall_time_s:.1f} s)")


class Search(NamedTuple):
    """A search's result (``res``), the stopping criterion met or why none was, and for the bracketed search
    its bracket's ends in the parameter's units (``None`` for Adam)."""

    res: OptimResult
    criterion: str
    bracket: list | None


def search(
    method: str,
    constraint,
    loss,
    start: dict,
    *,
    tol: float,
    n_iter: int,
    max_step: float,
    lr: float,
    tolerance: str,
    unit_value: Callable,
) -> Search:
    """``method`` ``"newton"``: :func:`~optim.problem.least_feasible` on ``constraint`` (converged when its
    bracket is at most ``tol`` wide, normalised; ``tolerance`` says that in the parameter's units); ``"adam"``:
    :func:`adam_search` on ``loss``, to the same tolerance. ``unit_value(u)``: the parameter at the normalised
    bracket end ``u``. Reports the outcome."""
    if method == "newton":
        res = least_feasible(constraint, start, tol=tol, max_evals=n_iter, max_step=max_step)
        criterion = f"{res.criterion}, i.e. {tolerance}" if res.converged else res.criterion
        found = Search(res, criterion, [None if u is None else unit_value(u) for u in res.bracket])
    elif method == "adam":
        found = Search(*adam_search(loss, start, lr=lr, n_iter=n_iter, tol=tol, tolerance=tolerance), None)
    else:
        raise ValueError(f"method={method!r}; known methods: 'newton', 'adam'")
    report_search(found.res, found.criterion)
    return found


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
