"""The driver's compiled calls shorter than a chunk (``simulate(call_steps=...)``), which give the command
line its progress and its prompt Ctrl-C: the same arithmetic as one call per chunk, and an interrupt hands
over the chunk's finished frames."""

import jax
import numpy as np
import pytest

from jaxforge import estimate
from jaxforge.scenes import build
from jaxforge.solver import simulate


@pytest.fixture(scope="module")
def setup():
    return build("upsetting-2d", dx=0.02, reduction=0.02)


@pytest.fixture(scope="module")
def whole(setup):
    return simulate(setup.config, setup.params, setup.state, n_steps=300, save_every=setup.save_every, chunk_saves=2)


def test_short_calls_give_the_same_run_bit_for_bit(setup, whole):
    progress = []
    short = simulate(
        setup.config,
        setup.params,
        setup.state,
        n_steps=300,
        save_every=setup.save_every,
        chunk_saves=2,
        call_steps=10,
        on_progress=progress.append,
    )
    assert progress == list(range(10, 301, 10))
    for a, b in zip(
        jax.tree_util.tree_leaves((whole.trajectory, whole.state)),
        jax.tree_util.tree_leaves((short.trajectory, short.state)),
    ):
        assert a.shape == b.shape and np.array_equal(a, b)


def test_interrupt_hands_over_the_finished_frames_of_the_chunk(setup, whole):
    chunks = []

    def stop_at_170(steps):
        if steps == 170:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        simulate(
            setup.config,
            setup.params,
            setup.state,
            n_steps=300,
            save_every=setup.save_every,
            chunk_saves=4,
            call_steps=10,
            on_progress=stop_at_170,
            on_chunk=lambda state, traj: chunks.append((state, traj)),
            keep_trajectory=False,
        )
    # Chunk 1 (frames 1-4) runs to step 200: at step 170 only frames 1-3 (150 steps) are finished.
    ((state, traj),) = chunks
    assert traj.die_t.shape == (150,) and traj.frames["x"].shape[0] == 3
    np.testing.assert_array_equal(traj.frames["x"], whole.trajectory.frames["x"][:3])
    np.testing.assert_array_equal(traj.die_force, whole.trajectory.die_force[:150])
    np.testing.assert_array_equal(state.x, whole.trajectory.frames["x"][2])


def test_calls_take_about_a_second_by_the_estimate():
    assert estimate.call_steps(565, 1e-3) == 565  # prime: no divisor near a second, and the frame is short
    assert estimate.call_steps(600, 0.01) == 100
    assert estimate.call_steps(50, 1e-4) == 50
    assert estimate.call_steps(7919, 1e-2) == 1  # prime, and the frame takes 79 s
