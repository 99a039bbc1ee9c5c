"""Process optimisation (optim/): gradients of every objective against finite differences, calibration, the
stopping test of the bracketed constraint search, the clear errors for bad input, and the scripts' command
lines over their library functions.

All of this module runs in float64 (gradients are compared with central differences, which need it). The
scenes are tiny (16 and 96 particles, a few hundred steps) so that the compiled programs stay few: one
reverse-mode Jacobian and one forward function per scene, plus the calibration's fit.
"""

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import jaxforge as jf
from jaxforge.scenes.impression_die import scaled_blank
from optim import (
    NonFiniteGradient,
    ParameterSpace,
    Problem,
    Smoothed,
    bracket_widths,
    lbfgsb,
    least_feasible,
    minimize,
    objectives,
    restarted_adam,
)
from optim.calibrate import calibrate, measure_curve

FD_STEP = 1e-5  # in normalised units (the whole bound range is 1)
RTOL = 0.02


@pytest.fixture(scope="module", autouse=True)
def float64():
    with jax.enable_x64(True):
        yield


def central_differences(problem, z):
    cols = []
    for i in range(z.size):
        e = jnp.zeros_like(z).at[i].set(FD_STEP)
        cols.append((np.asarray(problem.value(z + e)) - np.asarray(problem.value(z - e))) / (2 * FD_STEP))
    return np.stack(cols, -1)


def assert_gradients_match(jac, fd, labels, names):
    """Each objective's derivative with respect to each parameter within 2 % of the central difference.

    Entries below 1e-3 of their objective's largest derivative are compared against that floor instead (a
    relative error of a derivative that is zero up to round-off is meaningless)."""
    jac, fd = np.atleast_2d(jac), np.atleast_2d(fd)
    assert np.all(np.isfinite(jac))
    for row, (g, f) in enumerate(zip(jac, fd)):
        floor = 1e-3 * np.max(np.abs(f))
        assert floor > 0, f"{names[row]} does not depend on any parameter"
        for i, label in enumerate(labels):
            err = abs(g[i] - f[i])
            assert err <= RTOL * max(abs(f[i]), floor), f"d {names[row]} / d {label}: AD {g[i]:.6g}, FD {f[i]:.6g}"


# --- upsetting: yield stress, hardening, friction ------------------------------------------------------------

UPSET = dict(dx=0.05, reduction=0.1, speed=20.0)
TRUTH = {"sigma_y": 60e6, "H": 400e6}
MATERIAL_BOUNDS = {"sigma_y": (10e6, 300e6), "H": (10e6, 3000e6)}


@pytest.fixture(scope="module")
def upset():
    return jf.build_scene("upsetting-2d", **UPSET)


@pytest.fixture(scope="module")
def measured():
    """A force-stroke curve of the true material simulated at dx = 0.04 m (the fit runs at 0.05 m), 1 % noise."""
    setup = jf.build_scene("upsetting-2d", **{**UPSET, "dx": 0.04})
    strokes = np.linspace(0.15, 0.9, 12) * UPSET["reduction"] * setup.facts.blank_height
    return measure_curve(setup, TRUTH, strokes, noise=0.01)


def plane_strain_curve(setup, strokes, sigma_y, H):
    """Rigid-plastic frictionless plane-strain upsetting force per metre."""
    h0, w0 = setup.facts.blank_height, setup.facts.blank_width
    h = h0 - strokes
    flow = sigma_y + H * (2 / np.sqrt(3)) * np.log(h0 / h)
    return (2 / np.sqrt(3)) * flow * w0 * h0 / h


def test_material_and_friction_gradients_match_finite_differences(upset):
    strokes = np.linspace(0.15, 0.9, 12) * UPSET["reduction"] * upset.facts.blank_height
    force = plane_strain_curve(upset, strokes, **TRUTH)
    space = ParameterSpace(upset, {**MATERIAL_BOUNDS, "friction": (0.0, 0.5)})
    die, axis = upset.facts.driven_die, (0.0, -1.0)
    names = ["force-stroke misfit", "mean press force", "plastic strain spread"]

    def objective(out):
        return jnp.stack(
            [
                objectives.force_stroke_misfit(out, upset.config, die, strokes, force, np.max(force), axis),
                jnp.mean(objectives.press_force(out, upset.config, die, axis)) / 1e6,
                objectives.plastic_strain_spread(out),
            ]
        )

    problem = Problem(space, objective)
    z = problem.z({"sigma_y": 50e6, "H": 200e6, "friction": 0.2})
    jac = np.asarray(problem.jacobian(z))
    assert_gradients_match(jac, central_differences(problem, z), space.labels(), names)


@pytest.mark.slow
def test_calibration_fits_a_curve_from_another_resolution(upset, measured):
    """Fit at dx = 0.05 m to a noisy curve simulated at dx = 0.04 m, starting 40 % below the truth in both.

    What this shows: the fit reproduces the measurement at least as well as the true values do on the fit's
    model, and the misfit falls tenfold. What it does not show, and why: recovery of the values themselves.
    The two resolutions give different forces for the same material (the blank is only 4 and 5 particles
    wide, and the artificial viscosity's stress scales with h), so the truth is not the minimiser of the
    misfit at the fit's resolution, and the two parameters trade against each other along the misfit's
    valley. A bound on the recovered values would have to be chosen to pass, so none is asserted; recovery is
    shown by ``python -m optim.calibrate`` on a finer, well-posed case (README)."""
    strokes, force = measured
    start = {"sigma_y": 36e6, "H": 240e6}
    problem, res = calibrate(upset, strokes, force, start, MATERIAL_BOUNDS, max_evals=20, print_fn=None)
    truth_misfit, _ = problem.value_and_grad(problem.z(TRUTH))
    assert res.loss <= float(truth_misfit)
    assert res.loss < 0.1 * res.history[0]["loss"]


# --- impression die: force schedule, blank size, friction ---------------------------------------------------

PRESS = dict(dx=0.05, modulus_scale=0.001, blank_width=0.60, gap=0.0, end_time=0.006, n_frames=3, cutoff_scale=1.1)


@pytest.fixture(scope="module")
def press():
    return jf.build_scene("impression-die-2d", **PRESS)


def test_schedule_blank_and_friction_gradients_match_finite_differences(press):
    t_run = press.n_steps * float(press.params.dt)
    space = ParameterSpace(
        press,
        {"force_knots": (0.0, 8e5), "blank_width": (0.58, 0.68), "blank_height": (0.38, 0.42), "friction": (0.0, 0.5)},
        knot_times=np.linspace(0.0, t_run, 3),
        blank_fn=scaled_blank,
    )
    names = ["peak force", "press work", "closure gap", "least gap", "fill fraction", "flash mass fraction"]
    problem = Problem(space, objectives.impression_outcomes(space))
    z = problem.z({"force_knots": [3e5, 6e5, 5e5], "blank_width": 0.64, "blank_height": 0.41, "friction": 0.2})
    jac, fd = np.asarray(problem.jacobian(z)), central_differences(problem, z)
    # No metal has reached the flash lands in this short run: the smooth flash has no tail, so it and both of
    # its derivatives are exactly zero.
    assert float(np.asarray(problem.value(z))[-1]) == 0.0
    assert np.all(jac[-1] == 0.0) and np.all(fd[-1] == 0.0)
    assert_gradients_match(jac[:-1], fd[:-1], space.labels(), names[:-1])


# --- errors -------------------------------------------------------------------------------------------------


def test_bad_input_is_a_clear_error(upset, press):
    with pytest.raises(ValueError, match="unknown parameter name.*known parameters"):
        ParameterSpace(upset, {"yield": (1.0, 2.0)})
    with pytest.raises(ValueError, match="inverted"):
        ParameterSpace(upset, {"sigma_y": (100e6, 10e6)})
    with pytest.raises(ValueError, match="log normalisation needs lo > 0"):
        ParameterSpace(upset, {"H": (0.0, 1e9)}, log=("H",))
    t_run = press.n_steps * float(press.params.dt)
    with pytest.raises(ValueError, match="longer than the run"):
        ParameterSpace(press, {"force_knots": (0.0, 8e5)}, knot_times=[0.0, 2 * t_run])
    with pytest.raises(ValueError, match="exactly one force-driven die"):
        ParameterSpace(upset, {"force": (0.0, 1e6)})
    space = ParameterSpace(upset, MATERIAL_BOUNDS)
    problem = Problem(space, lambda out: jnp.sum(out.state.eps_p))
    with pytest.raises(ValueError, match="sigma_y=nan is not finite"):
        minimize(problem, {"sigma_y": float("nan"), "H": 1e8}, n_iter=1)
    with pytest.raises(ValueError, match="outside its bounds"):
        minimize(problem, {"sigma_y": 5e6, "H": 1e8}, n_iter=1)
    with pytest.raises(ValueError, match=r"unknown parameter name\(s\) \['friction'\]"):
        minimize(problem, {"sigma_y": 5e7, "H": 1e8, "friction": 0.1}, n_iter=1)
    assert problem.nbrs is None  # every check ran before a neighbour list was allocated or anything compiled


class _Quadratic:
    """A stand-in problem (no rollout) whose gradient turns NaN at the third iteration, to test the loop."""

    def __init__(self, space):
        self.space = space
        self.calls = 0

    def z(self, values):
        return self.space.to_unit(values)

    def value_and_grad(self, z):
        self.calls += 1
        g = 2.0 * (z - 0.3)
        if self.calls == 3:
            g = g.at[1].set(jnp.nan)
        return jnp.sum((z - 0.3) ** 2), g


def test_non_finite_gradient_stops_with_a_message(upset):
    space = ParameterSpace(upset, MATERIAL_BOUNDS)
    problem = _Quadratic(space)
    with pytest.raises(NonFiniteGradient, match="iteration 2: the gradient with respect to H is nan"):
        minimize(problem, {"sigma_y": 50e6, "H": 1e8}, optimizer=optax.sgd(0.1), n_iter=10, print_fn=None)
    assert problem.calls == 3


class _Boundary:
    """A stand-in constraint (no rollout) ``c(u) = fn(u)`` of the uniform coordinate, with its exact
    derivative spread evenly over ``z`` (or a wrong one, ``slope_sign=-1``), to test the bracketed search."""

    def __init__(self, space, fn, dfn, slope_sign=1.0):
        self.space, self.fn, self.dfn, self.slope_sign = space, fn, dfn, slope_sign
        self.calls = 0

    def z(self, values):
        return self.space.to_unit(values)

    def value_and_grad(self, z):
        self.calls += 1
        u = float(jnp.mean(z))
        g = self.slope_sign * self.dfn(u) / z.size
        return jnp.asarray(self.fn(u)), jnp.full_like(z, g)


@pytest.fixture(scope="module")
def knot_space(press):
    t_run = press.n_steps * float(press.params.dt)
    return ParameterSpace(press, {"force_knots": (0.0, 8e5)}, knot_times=np.linspace(0.0, t_run, 3))


@pytest.mark.parametrize("slope_sign", [1.0, -1.0], ids=["exact slope", "wrong-signed slope"])
def test_least_feasible_brackets_the_boundary(knot_space, slope_sign):
    """c(u) = 0.3^2 - u^2 falls with u and changes sign at u = 0.3: the search from u = 1 must end with a
    bracket of width <= tol around 0.3 and return its feasible end. With the exact slope Newton's steps get
    there in a handful of evaluations; with a wrong-signed slope (as a bad gradient would be) the search must
    still converge, by capped steps (u = 1, 0.5, 0: three evaluations) and bisection of the bracket of width
    0.5 (ceil(log2(0.5 / tol)) more)."""
    tol = 1e-3
    problem = _Boundary(knot_space, lambda u: 0.09 - u**2, lambda u: -2 * u, slope_sign)
    res = least_feasible(problem, {"force_knots": [8e5] * 3}, tol=tol, max_evals=20, print_fn=None)
    a, b = res.bracket
    assert res.converged and res.criterion.startswith("bracket")
    assert b - a <= tol and a < 0.3 <= b
    assert res.value <= 0 and np.allclose(res.values["force_knots"], b * 8e5, rtol=1e-5)
    assert all(h["feasible"] == (h["value"] <= 0) for h in res.history)
    assert res.n_iter == problem.calls <= (6 if slope_sign > 0 else 3 + int(np.ceil(np.log2(0.5 / tol))))


def test_least_feasible_stops_at_the_bounds_and_the_limit(knot_space):
    start = {"force_knots": [4e5] * 3}
    at_zero = least_feasible(_Boundary(knot_space, lambda u: -1 - u, lambda u: -1.0), start, tol=1e-3, print_fn=None)
    assert at_zero.converged and at_zero.criterion == "feasible at the lower bound" and at_zero.bracket[1] == 0.0
    never = least_feasible(_Boundary(knot_space, lambda u: 1 - 0.1 * u, lambda u: -0.1), start, tol=1e-3, print_fn=None)
    assert not never.converged and "infeasible at the upper bound" in never.criterion and never.values is None
    short = least_feasible(
        _Boundary(knot_space, lambda u: 0.09 - u**2, lambda u: 1.0), start, tol=1e-6, max_evals=4, print_fn=None
    )
    assert not short.converged and short.n_iter == 4 and short.criterion.startswith("not converged")
    with pytest.raises(ValueError, match="must all be equal"):
        least_feasible(_Boundary(knot_space, abs, abs), {"force_knots": [4e5, 5e5, 4e5]}, tol=1e-3)
    nan = _Boundary(knot_space, lambda u: 0.3 - u, lambda u: float("nan"))
    with pytest.raises(NonFiniteGradient, match=r"evaluation 0: the gradient with respect to force_knots\[0\] is nan"):
        least_feasible(nan, start, tol=1e-3, print_fn=None)
    # The same check stops L-BFGS-B at its first evaluation.
    with pytest.raises(NonFiniteGradient, match=r"evaluation 0: the gradient with respect to force_knots\[0\] is nan"):
        lbfgsb(nan, start, print_fn=None)


class _Map:
    """A stand-in objective (no rollout) ``fn(z)`` of the normalised coordinates, with forward values only."""

    def __init__(self, space, fn):
        self.space, self.fn = space, fn

    def z(self, values):
        return self.space.to_unit(values)

    def value(self, z):
        return jnp.asarray(self.fn(np.asarray(z, float)))


def test_smoothed_gradient_is_exact_for_polynomials(knot_space):
    """For f = z0^3 + 2 z0 z1 + z2^2 the Gaussian smoothing is z0^3 + 3 sigma^2 z0 + 2 z0 z1 + z2^2 + sigma^2,
    and the 4-node Gauss-Hermite rule (exact to degree 6) gives it and its gradient to rounding."""
    sigma = 0.1
    smooth = Smoothed(_Map(knot_space, lambda z: z[0] ** 3 + 2 * z[0] * z[1] + z[2] ** 2), sigma, n_nodes=4)
    z = np.array([0.3, 0.6, 0.2])
    value, grad = smooth.value_and_grad(z)
    s2 = sigma**2
    assert float(value) == pytest.approx(z[0] ** 3 + 3 * s2 * z[0] + 2 * z[0] * z[1] + z[2] ** 2 + s2, rel=1e-12)
    np.testing.assert_allclose(np.asarray(grad), [3 * z[0] ** 2 + 3 * s2 + 2 * z[1], 2 * z[0], 2 * z[2]], rtol=1e-12)
    with pytest.raises(ValueError, match="sigma"):
        Smoothed(smooth.problem, 0.0)
    with pytest.raises(ValueError, match="n_nodes"):
        Smoothed(smooth.problem, 0.1, n_nodes=1)


def test_smoothed_gradient_follows_the_trend_of_a_rough_map(knot_space):
    """f(u) = u + a sin(2 pi u / p), u the mean coordinate, ripples on a scale p far below sigma: its pathwise
    derivative 1 + (2 pi a / p) cos(2 pi u / p) is -5.3 at a trough of the cosine, the wrong sign for the
    trend 1; the smoothed one is 1 + 2 pi a / p exp(-(2 pi sigma / p)^2 / 2) cos(...), which is 1 (the ripple
    term is damped by exp(-8e5)), and 4 nodes give it within their aliasing error, about a / sigma. An Adam search on the smoothed
    loss (u - 0.3)^2 + a sin(2 pi u / p) reaches the trend's minimum u = 0.3."""
    a, p, sigma = 1e-4, 1e-4, 0.02

    def ripple(z):
        u = np.mean(z)
        return a * np.sin(2 * np.pi * u / p)

    u = 0.5 * p * (1 + 2 * 3000)  # a trough of the cosine
    assert 1 + 2 * np.pi * a / p * np.cos(2 * np.pi * u / p) < -5
    z = np.full(3, u)
    _, grad = Smoothed(_Map(knot_space, lambda z: np.mean(z) + ripple(z)), sigma).value_and_grad(z)
    # d f / d u spread over the three coordinates of the uniform u.
    assert float(np.sum(grad)) == pytest.approx(1.0, abs=10 * a / sigma)
    loss = Smoothed(_Map(knot_space, lambda z: np.sum((z - 0.3) ** 2) + ripple(z)), sigma)
    res = minimize(
        loss,
        {"force_knots": [8e5] * 3},
        optimizer=optax.adam(optax.cosine_decay_schedule(0.1, 100)),
        n_iter=100,
        tol=1e-3,
        print_fn=None,
    )
    assert res.converged
    np.testing.assert_allclose(res.z, 0.3, atol=0.01)


def test_restarted_adam_halves_its_step_at_each_crossing():
    """Right after a restart Adam's step is +-lr * scale whatever the gradient's size (its moments are reset),
    and the scale halves at each change of side; between changes the momentum carries on as Adam's does."""
    opt = restarted_adam(0.1)
    z = jnp.zeros(2)
    state = opt.init(z)
    # (gradient, side): three on one side, two on the other, one back; magnitudes 1e-2 to 1e3.
    steps = []
    for g, side in [((1e-2, 1e3), -1), ((2e-2, 5e2), -1), ((1e-2, 1e3), -1), ((-1e3, -1e-2), 1), ((-1.0, -1.0), 1)]:
        update, state = opt.update(jnp.asarray(g), state, z, side=side)
        steps.append(np.asarray(update))
    update, state = opt.update(jnp.asarray((3.0, 0.01)), state, z, side=-1)
    steps.append(np.asarray(update))
    np.testing.assert_allclose(steps[0], [-0.1, -0.1], rtol=1e-5)
    np.testing.assert_allclose(steps[3], [0.05, 0.05], rtol=1e-5)
    np.testing.assert_allclose(steps[5], [-0.025, -0.025], rtol=1e-5)
    assert np.all(np.asarray(state.scale) == 0.25)
    # Between crossings: Adam's bias-corrected step, the same sign, not the restart's.
    assert np.all(steps[1] < 0) and np.all(steps[4] > 0) and not np.allclose(steps[1], steps[0])
    # Without ``side`` each coordinate restarts on its own gradient's sign change.
    state = opt.init(z)
    _, state = opt.update(jnp.asarray((1.0, 1.0)), state, z)
    update, state = opt.update(jnp.asarray((-1.0, 2.0)), state, z)
    assert list(np.asarray(state.scale)) == [0.5, 1.0] and float(update[0]) == pytest.approx(0.05, rel=1e-6)


def test_bracket_widths_trust_a_bound_only_where_the_constraint_is_met():
    """At the lower bound with the gradient pushing down, a coordinate is stationary (width 0) where the
    constraint is met or there is none, but not at a violated iterate: the penalty's gradient there may have
    the wrong sign (as reverse mode through a rough map can), and the iterate is no answer."""

    def entry(z, g, violation=None):
        h = {"z": [z], "grad": [g]}
        return h if violation is None else {**h, "violation": violation}

    assert bracket_widths([entry(0.5, -1.0, 0.1), entry(0.0, 2.0, 0.3)])[0] == np.inf
    assert bracket_widths([entry(0.5, -1.0, 0.1), entry(0.0, 2.0, -0.3)])[0] == 0.0
    assert bracket_widths([entry(0.5, -1.0), entry(0.0, 2.0)])[0] == 0.0
    # Away from the bounds: the distance to the latest iterate on the other side.
    history = [entry(0.2, -1.0, 0.1), entry(0.6, 1.0, -0.1), entry(0.5, 1.0, -0.2), entry(0.3, -3.0, 0.05)]
    assert bracket_widths(history)[0] == pytest.approx(0.2)
    assert bracket_widths([{k: v for k, v in h.items() if k != "violation"} for h in history])[0] == pytest.approx(0.2)


class _Penalty:
    """A stand-in exact penalty loss (no rollout) of one coordinate, ``[u + 5 max(0, c), c]`` with the
    constraint ``c = 0.37 - u`` (met from u = 0.37), whose gradient on the violated side is noisy as a reverse-mode
    one through a rough map can be: the constraint's slope times 1 + N(0, 1), the wrong sign in about one
    iterate of five; or, ``kink_only``, the loss ``|u - 0.3|`` alone with its exact gradient."""

    def __init__(self, space, kink_only=False, seed=0):
        self.space, self.kink_only, self.rng = space, kink_only, np.random.default_rng(seed)

    def z(self, values):
        return self.space.to_unit(values)

    def value_and_grad(self, z):
        u = float(z[0])
        if self.kink_only:
            return jnp.asarray(abs(u - 0.3)), jnp.asarray([np.sign(u - 0.3)])
        c = 0.37 - u
        slope = 1.0 - (5.0 * (1.0 + self.rng.normal()) if c > 0 else 0.0)
        return jnp.asarray([u + 5.0 * max(c, 0.0), c]), jnp.asarray([slope])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_restarted_adam_converges_to_a_kink_by_its_bracket(upset, seed):
    """From u = 1, restarted Adam must stop by the bracket test with the last iterates on either side of the
    boundary u = 0.37 within tol, the answer within tol of it, in far fewer iterations than the limit, despite
    the noisy gradient on the violated side; on |u - 0.3|, with its gradient's sign changes, likewise. Plain
    Adam does not."""
    tol = 1e-3
    space = ParameterSpace(upset, {"sigma_y": (10e6, 300e6)})
    start = {"sigma_y": 300e6}
    for problem, kink in ((_Penalty(space, seed=seed), 0.37), (_Penalty(space, kink_only=True), 0.3)):
        res = minimize(
            problem, start, optimizer=restarted_adam(0.15), n_iter=60, tol=tol, stop="bracket", print_fn=None
        )
        assert res.converged and res.n_iter < 45
        assert float(bracket_widths(res.history)[0]) <= tol
        last = res.history[-1]
        if "violation" in last:
            other = next(h for h in reversed(res.history) if (h["violation"] > 0) != (last["violation"] > 0))
        else:
            other = next(h for h in reversed(res.history) if h["grad"][0] * last["grad"][0] < 0)
        ends = sorted((last["z"][0], other["z"][0]))
        assert ends[0] <= kink <= ends[1] and ends[1] - ends[0] <= tol
        assert abs(float(res.z[0]) - kink) <= tol
    # Adam with a constant step keeps stepping across the kink: no bracket that narrow.
    plain = minimize(
        _Penalty(space, seed=seed), start, optimizer=optax.adam(0.15), n_iter=60, tol=tol, stop="bracket", print_fn=None
    )
    assert not plain.converged
    with pytest.raises(ValueError, match="stop='nearby'"):
        minimize(problem, start, stop="nearby", print_fn=None)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sigma", "0"], r"--sigma=0.0 must be > 0"),
        (["--lo", "-0.1"], r"--lo=-0.1 m must be > 0"),
        (["--lo", "0.44", "--hi", "0.36", "--start", "0.4"], "inverted"),
        (["--start", "0.5"], "outside its bounds"),
    ],
)
def test_blank_size_refuses_bad_input_before_it_runs(argv, message):
    from optim import blank_size

    with pytest.raises(ValueError, match=message):
        blank_size.main(["--quick", *argv])


def test_script_settings_come_from_the_command_line_and_files_only_from_out(tmp_path, monkeypatch):
    """A script's options are its settings dataclass's fields (``--quick`` filling those not given); its
    ``main`` calls the library function once and writes only into ``--out DIR``."""
    from optim import blank_size, common, force_schedule

    def parse(module, cls, argv):
        return common.command_line(cls, module.__doc__, argv, quick=module.QUICK)

    s, args = parse(blank_size, blank_size.BlankSizeSettings, ["--quick", "--force", "2e6"])
    assert s == blank_size.BlankSizeSettings(size="coarse", force=2e6) and args.out is None
    assert parse(blank_size, blank_size.BlankSizeSettings, ["--quick", "--size", "quick"])[0].size == "quick"
    s, _ = parse(force_schedule, force_schedule.ForceScheduleSettings, ["--constant", "3e5", "4e5", "--knots", "3"])
    assert s.constant == (3e5, 4e5) and s.knots == 3 and s.size == "full"

    calls = []

    class Found:
        def record(self, command=None):
            return {"command": command}

        def plot(self, path):
            Path(path).write_text("plot")

    monkeypatch.setattr(blank_size, "find_blank_size", lambda settings: calls.append(settings) or Found())
    monkeypatch.chdir(tmp_path)
    blank_size.main(["--quick"])
    assert calls == [blank_size.BlankSizeSettings(size="coarse")] and list(tmp_path.iterdir()) == []
    blank_size.main(["--quick", "--out", str(tmp_path / "out")])
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "optim_blank_size_coarse.json",
        "optim_blank_size_coarse.png",
    ]
    record = json.loads((tmp_path / "out" / "optim_blank_size_coarse.json").read_text())
    assert record["command"].startswith("python -m optim.blank_size --quick --out")
