"""The host-side driver: :func:`simulate` runs a rollout in jitted chunks, validating input first, growing the
neighbour list and replaying a chunk when it overflowed, and raising diagnostics with a clear message.

Each compiled call runs (and compiles) in a worker thread while the calling thread waits in short slices, so
Ctrl-C (``KeyboardInterrupt``) reaches the caller at once, not when the call returns; the call is then left to
finish in the background, its result unused."""

from __future__ import annotations

import functools
import threading
import time
from typing import Callable, NamedTuple

import jax
import numpy as np

from jaxforge.model import Config, Params, State
from jaxforge.solver.diagnostics import raise_diagnostics
from jaxforge.solver.neighbors import allocate_neighbors, regrow_neighbors
from jaxforge.solver.rollout import Trajectory, rollout
from jaxforge.solver.validate import validate


class RunResult(NamedTuple):
    """Result of :func:`simulate`: final ``state``, the whole ``trajectory`` as NumPy arrays (``None`` where
    it was not kept), the number of neighbour-list re-allocations, and wall time [s]."""

    state: State
    trajectory: Trajectory
    n_reallocations: int
    wall_time_s: float


@functools.lru_cache(maxsize=None)
def _compiled_rollout(config: Config, n_saves: int, save_every: int):
    return jax.jit(functools.partial(rollout, config, n_saves=n_saves, save_every=save_every))


def _wait(fn, *args):
    """``fn(*args)`` computed in a worker thread; the caller waits in slices of 0.1 s, so that a
    ``KeyboardInterrupt`` is raised in it within that time."""
    box = {}
    # jax.enable_x64 is a thread-local setting: the worker runs under the caller's.
    x64 = bool(jax.config.jax_enable_x64)

    def work():
        try:
            with jax.enable_x64(x64):
                box["out"] = jax.block_until_ready(fn(*args))
        except BaseException as e:  # handed to the caller below
            box["error"] = e

    worker = threading.Thread(target=work, name="jaxforge-rollout", daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.1)
    if "error" in box:
        raise box["error"]
    return box["out"]


def _concat(pieces):
    return jax.tree_util.tree_map(lambda *a: np.concatenate(a), *pieces)


def simulate(
    config: Config,
    params: Params,
    state: State,
    *,
    n_steps: int,
    save_every: int = 100,
    chunk_saves: int = 10,
    capacity_multiplier: float = 1.5,
    on_chunk: Callable | None = None,
    neighbors=None,
    restart: bool = False,
    chunk_neighbors: bool = False,
    call_steps: int | None = None,
    on_progress: Callable[[int], None] | None = None,
    keep_trajectory: bool = True,
) -> RunResult:
    """Run ``n_steps`` (a multiple of ``save_every``) in jitted chunks of ``chunk_saves`` frames.

    After each compiled call the neighbour list's overflow bit is checked on the host; on overflow the list
    is re-allocated with more room and the call replayed from its start. ``on_chunk(state, trajectory)``
    receives each finished chunk (for progress and incremental output); with ``chunk_neighbors=True`` it is
    called as ``on_chunk(state, trajectory, nbrs)`` with the chunk's final neighbour list (for restart files).

    ``call_steps`` (a divisor of ``save_every``): run each chunk as compiled calls of that many steps rather
    than as one call, for progress and interruption every few seconds; the arithmetic of the steps is the
    same, and a call that overflows replays only itself, so the chunks' boundaries do not change the result.
    On ``KeyboardInterrupt`` the frames of the current chunk finished so far are then handed to
    ``on_chunk`` as a shorter chunk before the interrupt goes on. ``on_progress(steps)`` is called after each
    call with the number of steps done in this run. ``keep_trajectory=False``: the chunks are not kept (for
    callers that store them through ``on_chunk``) and the result's ``trajectory`` is ``None``.

    ``neighbors`` is the list to start from (allocated from ``state`` when ``None``). ``restart=True`` says
    that ``state`` continues an earlier run with these ``params``: the start-of-run checks of :func:`validate`
    are skipped, since mid-run particles legitimately press into the dies, and only its diagnostics are raised.
    """
    if n_steps <= 0 or save_every <= 0 or n_steps % save_every:
        raise ValueError(f"n_steps={n_steps} must be a positive multiple of save_every={save_every}")
    if call_steps is not None and (call_steps <= 0 or save_every % call_steps):
        raise ValueError(f"call_steps={call_steps} must be a positive divisor of save_every={save_every}")
    t0 = time.perf_counter()
    nbrs = allocate_neighbors(config, state, capacity_multiplier) if neighbors is None else neighbors
    if restart:
        raise_diagnostics(config, state.diag)
    else:
        validate(config, params, state, nbrs)
    n_saves_total = n_steps // save_every
    chunks, reallocations, done, steps = [], 0, 0, 0

    def hand_over(state, frames, dies, nbrs):
        traj = Trajectory(_concat(frames), *_concat(dies))
        if keep_trajectory:
            chunks.append(traj)
        if on_chunk is not None:
            on_chunk(state, traj, nbrs) if chunk_neighbors else on_chunk(state, traj)

    while done < n_saves_total:
        n = min(chunk_saves, n_saves_total - done)
        # (frames per call, steps per frame) of each call of the chunk.
        calls = [(n, save_every)] if call_steps is None else [(1, call_steps)] * (n * save_every // call_steps)
        frames, dies, chunk_steps = [], [], 0
        kept = (state, nbrs, 0)  # the state, list and frame count at the chunk's last finished frame
        try:
            for n_saves, every in calls:
                while True:
                    run = _compiled_rollout(config, n_saves, every)
                    new_state, new_nbrs, traj = _wait(run, params, state, nbrs)
                    if not bool(new_nbrs.did_buffer_overflow):
                        break
                    reallocations += 1
                    nbrs = regrow_neighbors(config, state, nbrs, capacity_multiplier, reallocations)
                raise_diagnostics(config, new_state.diag)
                state, nbrs = new_state, new_nbrs
                dies.append(tuple(np.asarray(a) for a in traj[1:]))
                chunk_steps += n_saves * every
                steps += n_saves * every
                if chunk_steps % save_every == 0:
                    frames.append(jax.tree_util.tree_map(np.asarray, traj.frames))
                    kept = (state, nbrs, len(dies))
                if on_progress is not None:
                    on_progress(steps)
        except KeyboardInterrupt:
            kept_state, kept_nbrs, n_dies = kept
            if frames:
                hand_over(kept_state, frames, dies[:n_dies], kept_nbrs)
            raise
        hand_over(state, frames, dies, nbrs)
        done += n
    trajectory = _concat(chunks) if keep_trajectory else None
    return RunResult(state, trajectory, reallocations, time.perf_counter() - t0)
