"""The ``jaxforge`` command line.

``jaxforge run SCENE [--set KEY=VALUE ...] [--out DIR] [--resume]`` runs a built-in scene with a progress
bar and writes into ``DIR`` (default ``runs/SCENE``): ``result.h5`` (written as the run goes, layout in
:mod:`jaxforge.io`), ``result.xmf`` (opens the particles over time in ParaView), ``summary.json`` (the
outcomes of :func:`jaxforge.outcomes.summarize`) and the pictures ``plastic_strain.png``, ``strata.png`` and
``die_position.png``. ``--resume`` continues an interrupted run in ``DIR`` to the result it would have had
uninterrupted. ``jaxforge scenes`` lists the scenes with their parameters.

Values of ``--set`` are read by the parameter's type: numbers (optionally followed by the parameter's own
unit, e.g. ``width=0.56m``), booleans (``true``/``false``, ``yes``/``no``, ``1``/``0``, any case), or text
(:mod:`jaxforge.overrides`). Every value is checked, and the scene built, before anything compiles; a bad one
is reported in one line with exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tqdm import tqdm

from jaxforge import io, outcomes, overrides, plots
from jaxforge.errors import SimulationError
from jaxforge.scenes import get_scene, list_scenes, resolve
from jaxforge.solver import simulate, validate

EXIT_USAGE = 2
EXIT_FAILED = 1
EXIT_INTERRUPTED = 130
DEFAULT_CHUNK_SAVES = 10
SUMMARY_NAME = "summary.json"


class UsageError(ValueError):
    """A command-line input that cannot be used; reported in one line with exit status 2."""


def parse_value(scene: str, key: str, text: str):
    """The value of ``--set key=text`` for ``scene``, read by the type of the parameter's default
    (:mod:`jaxforge.overrides`).

    Unknown keys are returned as text, for :func:`jaxforge.scenes.resolve` to reject with the known ones.
    """
    return parse_sets(scene, [f"{key}={text}"])[key]


def parse_sets(scene: str, items: list[str]) -> dict:
    """``--set`` items ``KEY=VALUE`` as a dict of values (see :func:`parse_value`)."""
    try:
        return overrides.parse_scene_sets(scene, items)
    except ValueError as e:
        raise UsageError(str(e)) from None


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jaxforge", description="SPH simulation of metal forging.")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scene and write its result files")
    run.add_argument("scene", help="scene name (see `jaxforge scenes`)")
    run.add_argument(
        "--set",
        dest="sets",
        metavar="KEY=VALUE",
        nargs="+",
        action="extend",
        default=[],
        help="scene parameter values",
    )
    run.add_argument("--out", type=Path, help="output folder (default runs/SCENE)")
    run.add_argument("--resume", action="store_true", help="continue the interrupted run in --out")
    run.add_argument("--overwrite", action="store_true", help="replace an earlier run's result in --out")
    run.add_argument("--steps", type=int, help="number of steps instead of the scene's (a multiple of save_every)")
    run.add_argument(
        "--chunk-saves",
        type=int,
        help=f"frames per compiled chunk, written to disk after each (default {DEFAULT_CHUNK_SAVES})",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.set_defaults(func=_run)
    scenes = sub.add_parser("scenes", help="list the scenes with their parameters")
    scenes.add_argument("name", nargs="?", help="show only this scene")
    scenes.set_defaults(func=_scenes)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``jaxforge`` console script; returns the exit status."""
    args = _build_parser().parse_args(argv)
    try:
        return args.func(args)
    except UsageError as e:
        print(f"jaxforge: error: {e}", file=sys.stderr)
        return EXIT_USAGE


def _scenes(args) -> int:
    try:
        scenes = [get_scene(args.name)] if args.name else list_scenes()
    except ValueError as e:
        raise UsageError(str(e)) from None
    for sc in scenes:
        print(f"{sc.name}: {sc.help}")
        rows = []
        for name, p in sc.parameters.items():
            rng = "" if p.lo is None and p.hi is None else f"[{p.lo}, {p.hi}]"
            rows.append((name, repr(p.default), p.unit, rng, p.help))
        widths = [
            max([len(h)] + [len(r[i]) for r in rows]) for i, h in enumerate(("parameter", "default", "unit", "range"))
        ]
        for r in [("parameter", "default", "unit", "range", "meaning")] + rows:
            print("  " + "  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4])
        print()
    return 0


def _prepare(args):
    """Everything checked before anything compiles: ``(setup, values, n_steps, chunk_saves, h5 path)``."""
    try:
        scene = get_scene(args.scene)
        overrides = parse_sets(args.scene, args.sets)
        out = args.out if args.out is not None else Path("runs") / args.scene
        h5_path = out / io.RESULT_NAME
        if args.resume:
            if not h5_path.exists():
                raise UsageError(f"--resume: no run to continue, {h5_path} does not exist")
            try:
                info = io.read_info(h5_path)
            except OSError as e:
                raise UsageError(f"--resume: cannot read {h5_path}: {e}") from None
            if info.scene != args.scene:
                raise UsageError(f"--resume: {h5_path} is a run of scene {info.scene!r}, not {args.scene!r}")
            values = resolve(args.scene, info.values)
            changed = {k: v for k, v in resolve(args.scene, overrides).items() if k in overrides and v != values[k]}
            if changed:
                raise UsageError(
                    "--resume continues the run as it was started; it cannot change "
                    + ", ".join(f"{k} (run has {values[k]!r}, given {v!r})" for k, v in changed.items())
                )
            for flag, given, stored in (
                ("--steps", args.steps, info.n_steps),
                ("--chunk-saves", args.chunk_saves, info.chunk_saves),
            ):
                if given is not None and given != stored:
                    raise UsageError(f"--resume: {flag} {given} differs from the run's {stored}")
            n_steps, chunk_saves = info.n_steps, info.chunk_saves
        else:
            if h5_path.exists() and not args.overwrite:
                raise UsageError(f"{h5_path} exists; pass --resume to continue that run or --overwrite to replace it")
            values = resolve(args.scene, overrides)
            n_steps = args.steps
            chunk_saves = DEFAULT_CHUNK_SAVES if args.chunk_saves is None else args.chunk_saves
        setup = scene.build(**values)
        n_steps = setup.n_steps if n_steps is None else n_steps
        if n_steps <= 0 or n_steps % setup.save_every:
            raise UsageError(
                f"--steps {n_steps} must be a positive multiple of the scene's save_every={setup.save_every}"
            )
        if chunk_saves <= 0:
            raise UsageError(f"--chunk-saves must be positive, got {chunk_saves}")
        if not args.resume:
            validate(setup.config, setup.params, setup.state)
    except UsageError:
        raise
    except ValueError as e:
        raise UsageError(str(e)) from None
    return setup, values, n_steps, chunk_saves, h5_path


def _run(args) -> int:
    setup, values, n_steps, chunk_saves, h5_path = _prepare(args)
    scene = get_scene(args.scene)
    out = h5_path.parent
    out.mkdir(parents=True, exist_ok=True)
    if args.resume:
        try:
            rf = io.ResultFile.resume(h5_path)
        except (OSError, ValueError) as e:
            raise UsageError(f"--resume: cannot continue from {h5_path}: {e}") from None
        try:
            restart = rf.restart(setup)
        except ValueError as e:
            rf.close()
            raise UsageError(f"--resume: cannot continue from {h5_path}: {e}") from None
    else:
        # An earlier run's summary and pictures must not sit beside a new run that may stop early.
        for name in (SUMMARY_NAME, io.XDMF_NAME, *plots.PICTURES):
            (out / name).unlink(missing_ok=True)
        units = {k: p.unit for k, p in scene.parameters.items()}
        rf = io.ResultFile.create(
            h5_path, scene=args.scene, values=values, units=units, setup=setup, n_steps=n_steps, chunk_saves=chunk_saves
        )
    with rf:
        info = rf.info()
        remaining = n_steps - info.steps_done
        if remaining > 0:
            state, nbrs = restart if args.resume else (setup.state, None)
            wall0, t0 = float(rf.h5.attrs["wall_time_s"]), time.perf_counter()
            bar = tqdm(total=n_steps, initial=info.steps_done, unit="step", desc=args.scene, disable=args.no_progress)

            def on_chunk(state, traj, nbrs):
                rf.append(state, traj, nbrs, wall0 + time.perf_counter() - t0)
                bar.update(len(traj.die_t))
                bar.set_postfix_str(f"t={float(state.t):.4g} s")

            try:
                result = simulate(
                    setup.config,
                    setup.params,
                    state,
                    n_steps=remaining,
                    save_every=setup.save_every,
                    chunk_saves=chunk_saves,
                    on_chunk=on_chunk,
                    neighbors=nbrs,
                    restart=nbrs is not None,
                    chunk_neighbors=True,
                )
            except KeyboardInterrupt:
                bar.close()
                done = rf.info()
                print(
                    f"jaxforge: interrupted; {done.n_frames} frames ({done.steps_done} of {n_steps} steps) kept in "
                    f"{h5_path}; continue with: jaxforge run {args.scene} --out {out} --resume",
                    file=sys.stderr,
                )
                return EXIT_INTERRUPTED
            except SimulationError as e:
                bar.close()
                print(f"jaxforge: the simulation failed: {e}; frames so far are in {h5_path}", file=sys.stderr)
                return EXIT_FAILED
            bar.close()
            rf.add_reallocations(result.n_reallocations)
        run = io.read_result(rf.h5, setup)
        summary = io.json_ready(outcomes.summarize(setup, run))
        rf.finish(summary)
        io.write_xdmf(rf.h5)
    (out / SUMMARY_NAME).write_text(json.dumps({"scene": args.scene, "parameters": values, **summary}, indent=2))
    pictures = plots.write_pictures(out, h5_path, setup, run.trajectory, args.scene)
    print(
        f"{args.scene}: {n_steps} steps, {summary['n_particles']} particles, wall time {summary['wall_time_s']:.1f} s"
    )
    for key in (
        "closed",
        "closure_time_s",
        "fill_fraction",
        "flash_mass_fraction",
        "peak_working_force_N",
        "impact_force_N",
        "max_plastic_strain",
        "lap_particle_count",
    ):
        if key in summary:
            print(f"  {key}: {summary[key]}")
    print(f"wrote {h5_path}, {out / io.XDMF_NAME}, {out / SUMMARY_NAME}, " + ", ".join(p.name for p in pictures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
