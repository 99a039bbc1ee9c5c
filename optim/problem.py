"""A differentiable rollout-to-objective function and the optax loop that minimises it.

:class:`Problem` couples a :class:`~optim.params.ParameterSpace` with an objective of the rollout's
:class:`Outcome`. Its functions of the normalised coordinates ``z`` are jitted once; the neighbour list is
allocated outside jit for the starting point, and after every evaluation its overflow flag is checked on the
host: on overflow the list is re-allocated with more room and the evaluation repeated. Diagnostics
(non-finite state, escaped particle) are raised as :class:`~jaxforge.SimulationError`.

:func:`minimize` runs an optax optimiser on ``z`` with the box ``[0, 1]`` projected after every step, prints
progress, and stops with :class:`NonFiniteGradient` naming the iteration and parameter if a gradient is not
finite, instead of continuing from NaN. :func:`restarted_adam` is Adam whose step halves, restarting, at each
crossing of an exact penalty loss's kink, for :func:`minimize`'s stopping test on the bracket of iterates on
either side (:func:`bracket_widths`). :func:`least_feasible` finds the smallest uniform coordinate at which a
scalar constraint is met, by a bracketed Newton search on its reverse-mode derivative. :class:`Smoothed` puts
the gradient of a Gaussian smoothing of an objective, from forward runs, in place of its reverse mode.
"""

from __future__ import annotations

import itertools
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from jaxforge.model import Params, State
from jaxforge.solver import Trajectory, allocate_neighbors, raise_diagnostics, regrow_neighbors, rollout, validate
from optim.params import ParameterSpace


class NonFiniteGradient(FloatingPointError):
    """An optimisation step produced a non-finite loss or gradient."""


class Outcome(NamedTuple):
    """What an objective sees: the run's ``params``, final ``state`` and ``trajectory``, and the parameter
    ``values`` it ran with."""

    params: Params
    state: State
    trajectory: Trajectory
    values: dict


class Problem:
    """Objective ``objective(outcome)`` of a rollout of ``space.setup`` as a function of ``z``.

    Args:
        space: the parameters and their map onto the scene.
        objective: ``fn(Outcome) -> array`` (a scalar for :meth:`value_and_grad`); traced, so it must use
            ``jax.numpy``.
        n_steps, save_every: run length (default: the space's ``n_steps`` and the scene's ``save_every``;
            ``n_steps`` must be a multiple of ``save_every``).
        checkpoint: rematerialise each saved interval in reverse mode (memory ~ frames + interval length).
        capacity_multiplier: neighbour-list headroom for the compressed blank.
    """

    def __init__(
        self,
        space: ParameterSpace,
        objective: Callable,
        *,
        n_steps: int | None = None,
        save_every: int | None = None,
        checkpoint: bool = True,
        capacity_multiplier: float = 2.0,
    ):
        self.space = space
        self.objective = objective
        self.n_steps = space.n_steps if n_steps is None else int(n_steps)
        self.save_every = space.setup.save_every if save_every is None else int(save_every)
        if self.n_steps <= 0 or self.save_every <= 0 or self.n_steps % self.save_every:
            raise ValueError(f"n_steps={self.n_steps} must be a positive multiple of save_every={self.save_every}")
        if self.n_steps > space.n_steps:
            raise ValueError(f"n_steps={self.n_steps} exceeds the {space.n_steps} steps the space was checked for")
        self.checkpoint = checkpoint
        self.capacity_multiplier = capacity_multiplier
        self.nbrs = None
        self.n_reallocations = 0
        self._value = jax.jit(self._fn)
        self._value_and_grad = jax.jit(jax.value_and_grad(self._lead, has_aux=True))
        self._jacobian = jax.jit(jax.jacrev(self._fn, has_aux=True))
        self._run = jax.jit(self._run_fn)

    def _outcome(self, z, nbrs):
        values = self.space.from_unit(z)
        params, state = self.space.apply(values)
        n_saves = self.n_steps // self.save_every
        state, nbrs, traj = rollout(
            self.space.setup.config,
            params,
            state,
            nbrs,
            n_saves=n_saves,
            save_every=self.save_every,
            checkpoint=self.checkpoint,
        )
        return Outcome(params, state, traj, values), nbrs.did_buffer_overflow

    def _fn(self, z, nbrs):
        out, overflow = self._outcome(z, nbrs)
        return self.objective(out), (overflow, out.state.diag)

    def _lead(self, z, nbrs):
        value, aux = self._fn(z, nbrs)
        return (value if value.ndim == 0 else value[0]), (value, aux)

    def _run_fn(self, z, nbrs):
        out, overflow = self._outcome(z, nbrs)
        return out, (overflow, out.state.diag)

    def z(self, values: dict) -> jnp.ndarray:
        """Normalised coordinates of ``values``; checks them, and validates the scene there before compiling."""
        z = self.space.to_unit(values)
        params, state = self.space.apply(self.space.from_unit(z))
        if self.nbrs is None:
            self.nbrs = allocate_neighbors(self.space.setup.config, state, self.capacity_multiplier)
        validate(self.space.setup.config, params, state, self.nbrs)
        return z

    def _call(self, fn, z, aux=lambda result: result[1]):
        z = jnp.asarray(z)
        if self.nbrs is None:
            self.z(self.space.from_unit(z))
        while True:
            result = fn(z, self.nbrs)
            overflow, diag = aux(result)
            if not bool(overflow):
                raise_diagnostics(self.space.setup.config, diag)
                return result
            self.n_reallocations += 1
            _, state = self.space.apply(self.space.from_unit(z))
            self.nbrs = regrow_neighbors(
                self.space.setup.config, state, self.nbrs, self.capacity_multiplier, self.n_reallocations
            )

    def value(self, z):
        """Objective at ``z``."""
        return self._call(self._value, z)[0]

    def value_and_grad(self, z):
        """``(objective, d objective / dz)`` at ``z`` for a scalar objective; for a vector one, the derivative
        of its first entry."""
        (_, (value, _)), grad = self._call(self._value_and_grad, z, aux=lambda result: result[0][1][1])
        return value, grad

    def jacobian(self, z):
        """Reverse-mode Jacobian of a vector objective with respect to ``z``, shape ``objective.shape + z.shape``."""
        return self._call(self._jacobian, z)[0]

    def outcome(self, z) -> Outcome:
        """The full :class:`Outcome` at ``z`` (for plots and reports)."""
        return self._call(self._run, z)[0]


def hermite_nodes(n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the ``n_nodes``-point Gauss-Hermite rule for ``E[g(eps)]``, ``eps ~ N(0, 1)``."""
    if n_nodes < 2:
        raise ValueError(f"n_nodes={n_nodes} must be >= 2")
    x, w = np.polynomial.hermite.hermgauss(n_nodes)
    return np.sqrt(2.0) * x, w / np.sqrt(np.pi)


class Smoothed:
    """The Gaussian smoothing ``f_sigma(z) = E[f(z + sigma eps)]``, ``eps ~ N(0, I)``, of a scalar ``problem``
    (of the first entry of a vector one, the loss of ``[loss, violation]``), with its exact gradient
    ``E[f(z + sigma eps) eps] / sigma`` (Stein's identity), both by Gauss-Hermite quadrature
    (:func:`hermite_nodes`): ``n_nodes`` per coordinate, their tensor product, one forward run each (no
    reverse mode).

    For an objective whose discrete map is rough on a scale far below ``sigma`` (kinks and jumps that the
    pathwise derivative cannot see), this gradient follows the trend over ``sigma``; the quadrature is exact
    for polynomials of degree up to ``2 n_nodes - 2``. It stands in for ``problem`` wherever
    :meth:`value_and_grad` is called (:func:`minimize`). ``sigma`` is in normalised coordinates; the nodes
    reach ``sigma * max|hermite_nodes(n_nodes)[0]|`` (2.33 sigma for 4 nodes) beyond ``z``, so also beyond the
    box ``[0, 1]``, and the scene must run there too.
    """

    def __init__(self, problem: Problem, sigma: float, n_nodes: int = 4):
        if not (np.isfinite(sigma) and sigma > 0):
            raise ValueError(f"sigma={sigma} must be finite and > 0")
        self.problem, self.space, self.sigma = problem, problem.space, float(sigma)
        self._nodes, self._weights = hermite_nodes(n_nodes)

    def z(self, values: dict) -> jnp.ndarray:
        """Normalised coordinates of ``values``, checked as by :meth:`Problem.z`."""
        return self.problem.z(values)

    def value_and_grad(self, z):
        """``(f_sigma(z), grad f_sigma(z))``."""
        z = np.asarray(z, float)
        grid = np.array(list(itertools.product(self._nodes, repeat=z.size)))
        weights = np.prod(np.array(list(itertools.product(self._weights, repeat=z.size))), axis=1)
        f = np.array([np.ravel(self.problem.value(jnp.asarray(z + self.sigma * eps)))[0] for eps in grid], float)
        return jnp.asarray(weights @ f), jnp.asarray((weights * f) @ grid / self.sigma)


class RestartedAdamState(NamedTuple):
    """State of :func:`restarted_adam`, per coordinate: Adam's moments and their counts since the last restart,
    the step's factor, and the last side (or sign of the last non-zero gradient)."""

    mu: jnp.ndarray
    nu: jnp.ndarray
    count: jnp.ndarray
    scale: jnp.ndarray
    sign: jnp.ndarray


def restarted_adam(
    learning_rate: float, *, factor: float = 0.5, b1: float = 0.9, b2: float = 0.999, eps: float = 1e-8
) -> optax.GradientTransformationExtraArgs:
    """Adam on an array of parameters whose step is cut by ``factor`` each time the iterate crosses a kink of
    the loss, Adam being restarted there (its moments and bias corrections reset).

    The crossing is seen as a change of ``side``, an extra argument of ``update``: the sign of a constraint's
    violation at the iterate (> 0 violated), for an exact penalty loss whose kink is the constraint's
    boundary; all coordinates restart together. Without ``side``, a change of sign of a coordinate's gradient
    restarts that coordinate alone (for a gradient whose sign can be trusted). Other extra arguments are
    ignored, as optax's chains expect.

    After a crossing the iterates bracket the kink, and a fresh Adam of the cut step goes back: restarting
    the moments stops the momentum gathered on one side from carrying the iterate far past it, and makes the
    first steps after a restart ``learning_rate * scale`` long whatever the gradient's magnitude on that side.
    Between crossings the momentum averages the gradient as Adam's does. So the step falls only where the
    iterates bracket the kink, and geometrically there, as in bisection: the step control of Rprop
    (Riedmiller & Braun 1993), on Adam with its momentum restarted as O'Donoghue & Candes (2015) restart
    accelerated gradients."""
    if not 0.0 < factor < 1.0:
        raise ValueError(f"factor={factor} must lie in (0, 1)")

    def init(params):
        zeros = jnp.zeros_like(params)
        return RestartedAdamState(zeros, zeros, jnp.zeros(params.shape, jnp.int32), jnp.ones_like(params), zeros)

    def update(grads, state, params=None, *, side=None, **extra_args):
        sign = jnp.sign(grads) if side is None else jnp.full_like(grads, jnp.sign(side))
        flip = sign * state.sign < 0
        keep = ~flip
        count = jnp.where(keep, state.count, 0) + 1
        mu = b1 * jnp.where(keep, state.mu, 0.0) + (1 - b1) * grads
        nu = b2 * jnp.where(keep, state.nu, 0.0) + (1 - b2) * grads**2
        scale = jnp.where(flip, factor * state.scale, state.scale)
        mu_hat = mu / (1 - b1 ** count.astype(mu.dtype))
        nu_hat = nu / (1 - b2 ** count.astype(nu.dtype))
        step = -learning_rate * scale * mu_hat / (jnp.sqrt(nu_hat) + eps)
        return step, RestartedAdamState(mu, nu, count, scale, jnp.where(sign != 0, sign, state.sign))

    return optax.GradientTransformationExtraArgs(init, update)


def bracket_widths(history: list) -> np.ndarray:
    """Per coordinate, how far the latest iterate of ``history`` (:func:`minimize`'s entries, with ``z``,
    ``grad`` and, for a constrained loss, ``violation``) lies from the latest earlier one on the other side of
    the kink: of the constraint's boundary where the entries have a ``violation``, else of the coordinate's
    gradient sign; ``inf`` where no such iterate exists yet. 0 where the coordinate is stationary at the
    latest iterate: its gradient points out of the box ``[0, 1]`` at a bound, or (without a constraint) is
    zero. With a constraint that holds only where it is met: a violated iterate is not an answer, whatever
    the gradient says."""
    last = history[-1]
    z, g = np.asarray(last["z"]), np.asarray(last["grad"])
    constrained = "violation" in last
    widths = np.full(z.shape, np.inf)
    for i in range(z.size):
        pinned = (z[i] <= 0.0 and g[i] > 0) or (z[i] >= 1.0 and g[i] < 0)
        if (pinned and not (constrained and last["violation"] > 0)) or (g[i] == 0 and not constrained):
            widths[i] = 0.0
            continue
        for h in reversed(history[:-1]):
            if constrained:
                other = (h["violation"] > 0) != (last["violation"] > 0)
            else:
                other = h["grad"][i] * g[i] < 0
            if other:
                widths[i] = abs(z[i] - h["z"][i])
                break
    return widths


class OptimResult(NamedTuple):
    """Result of :func:`minimize`: best ``values`` found and their ``z`` and ``loss``; ``history`` holds one
    dict per iteration (loss, values, gradient norm; normalised ``z`` and gradient ``grad``, and the
    ``violation`` of a constrained loss); ``n_iter`` iterations run; ``converged``: whether the stopping test
    was met; ``wall_time_s``."""

    values: dict
    z: np.ndarray
    loss: float
    history: list
    n_iter: int
    converged: bool
    wall_time_s: float


def to_host(values: dict) -> dict:
    """Parameter values as plain floats or lists (JSON-ready)."""
    out = {}
    for k, v in values.items():
        a = np.asarray(v, float)
        out[k] = float(a) if a.ndim == 0 else a.tolist()
    return out


def _check_finite(where: str, what: str, value: float, grad: np.ndarray, labels: list, values: dict) -> None:
    """Raise :class:`NonFiniteGradient` naming ``where`` and the first non-finite entry of ``value`` or ``grad``."""
    if not np.isfinite(value):
        raise NonFiniteGradient(f"{where}: the {what} is {value} at {values}")
    bad = np.nonzero(~np.isfinite(grad))[0]
    if bad.size:
        raise NonFiniteGradient(
            f"{where}: the gradient with respect to {labels[bad[0]]} is {grad[bad[0]]} at {values}; stopped"
        )


def minimize(
    problem: Problem,
    start: dict,
    *,
    optimizer: optax.GradientTransformation | None = None,
    n_iter: int = 50,
    tol: float = 1e-4,
    patience: int = 3,
    stop: str = "moved",
    print_fn: Callable | None = print,
) -> OptimResult:
    """Minimise ``problem`` from the physical values ``start`` with an optax optimiser (default Adam, step 0.05
    in normalised units), projecting onto the bounds after every step.

    The objective is the loss, or ``[loss, violation]`` for an exact penalty loss of a constraint violated
    where ``violation > 0``: its side of the boundary is then passed to the optimiser's ``update`` as the
    extra argument ``side`` (:func:`restarted_adam`) and kept in the history.

    Stops after ``n_iter`` iterations, or by the test ``stop``: ``"moved"``, once the largest change of ``z``
    has stayed below ``tol`` for ``patience`` iterations in a row; ``"bracket"``, once every coordinate is
    bracketed within ``tol`` (:func:`bracket_widths`: the latest iterate and the latest one on the other side
    of the constraint's boundary, or of the gradient's sign), or is stationary. Of one coordinate, such a
    bracket holds the boundary, or a minimum of a loss whose gradient has the sign of its trend. The
    history's entries keep ``z`` and ``grad`` for that test.
    Raises ``ValueError`` for a bad starting point or test before anything compiles, and
    :class:`NonFiniteGradient` if the loss or gradient becomes non-finite.
    """
    if n_iter < 1:
        raise ValueError(f"n_iter={n_iter} must be >= 1")
    if stop not in ("moved", "bracket"):
        raise ValueError(f"stop={stop!r}; known tests: 'moved', 'bracket'")
    optimizer = optax.adam(0.05) if optimizer is None else optimizer
    labels = problem.space.labels()
    z = problem.z(start)
    opt_state = optimizer.init(z)
    history, best, still, converged = [], None, 0, False
    t0 = time.perf_counter()
    for it in range(n_iter):
        value, grad = problem.value_and_grad(z)
        value, g = np.atleast_1d(np.asarray(value, float)), np.asarray(grad)
        loss = float(value[0])
        values = to_host(problem.space.from_unit(z))
        _check_finite(f"iteration {it}", "loss", loss, g, labels, values)
        history.append(
            {
                "iteration": it,
                "loss": loss,
                "values": values,
                "grad_norm": float(np.linalg.norm(g)),
                "z": np.asarray(z, float).tolist(),
                "grad": g.astype(float).tolist(),
            }
        )
        extra = {}
        if value.size > 1:
            history[-1]["violation"] = float(value[1])
            if isinstance(optimizer, optax.GradientTransformationExtraArgs):
                extra["side"] = 1.0 if value[1] > 0 else -1.0
        if best is None or loss < best[0]:
            best = (loss, np.asarray(z), values)
        width = float(np.max(bracket_widths(history))) if stop == "bracket" else None
        if print_fn is not None:
            shown = ", ".join(f"{k}={_fmt(v)}" for k, v in values.items())
            widest = "" if width is None else f"  bracket {width:.3g}"
            print_fn(f"iter {it:3d}  loss {loss:.6g}  |grad| {np.linalg.norm(g):.3g}{widest}  {shown}")
        if width is not None and width <= tol:
            converged = True
            break
        updates, opt_state = optimizer.update(grad, opt_state, z, **extra)
        z_new = optax.projections.projection_box(optax.apply_updates(z, updates), 0.0, 1.0)
        still = still + 1 if float(jnp.max(jnp.abs(z_new - z))) < tol else 0
        z = z_new
        if stop == "moved" and still >= patience:
            converged = True
            break
    return OptimResult(best[2], best[1], best[0], history, len(history), converged, time.perf_counter() - t0)


def lbfgsb(
    problem: Problem,
    start: dict,
    *,
    max_evals: int = 30,
    ftol: float = 1e-7,
    gtol: float = 1e-6,
    print_fn: Callable | None = print,
) -> OptimResult:
    """Minimise the scalar ``problem`` from the physical values ``start`` with SciPy's L-BFGS-B in the box
    ``[0, 1]`` of ``z``, each evaluation one reverse-mode gradient through the rollout (quasi-Newton steps
    follow a narrow valley, where parameters trade against each other, that costs Adam many iterations).

    ``history`` holds one entry per evaluation (``max_evals`` at most, line-search trials included);
    ``converged`` is SciPy's ``ftol``/``gtol`` test. Raises ``ValueError`` for a bad starting point and
    :class:`NonFiniteGradient` if the loss or a gradient entry is not finite.
    """
    from scipy.optimize import minimize as scipy_minimize

    labels = problem.space.labels()
    z0 = problem.z(start)
    history = []
    t0 = time.perf_counter()

    def fun(z):
        zj = jnp.asarray(z, z0.dtype)
        loss, grad = problem.value_and_grad(zj)
        loss, g = float(loss), np.asarray(grad, float)
        values = to_host(problem.space.from_unit(zj))
        _check_finite(f"evaluation {len(history)}", "loss", loss, g, labels, values)
        history.append(
            {"iteration": len(history), "loss": loss, "values": values, "grad_norm": float(np.linalg.norm(g))}
        )
        history[-1]["z"] = np.asarray(z, float).tolist()
        if print_fn is not None:
            shown = ", ".join(f"{k}={_fmt(v)}" for k, v in values.items())
            print_fn(f"eval {len(history) - 1:3d}  loss {loss:.6g}  |grad| {np.linalg.norm(g):.3g}  {shown}")
        return loss, g

    sol = scipy_minimize(
        fun,
        np.asarray(z0, float),
        jac=True,
        method="L-BFGS-B",
        bounds=[(0.0, 1.0)] * int(z0.size),
        options={"maxfun": max_evals, "ftol": ftol, "gtol": gtol},
    )
    best = min(history, key=lambda h: h["loss"])
    return OptimResult(
        best["values"],
        np.asarray(best["z"]),
        best["loss"],
        history,
        len(history),
        bool(sol.success),
        time.perf_counter() - t0,
    )


class BoundaryResult(NamedTuple):
    """Result of :func:`least_feasible`: the smallest feasible ``values`` found, their ``z`` and constraint
    ``value`` (<= 0) and its ``gradient`` with respect to ``z``; ``bracket``: ``(u_infeasible, u_feasible)`` of
    the uniform coordinate (``None`` for a side not found); ``history`` holds one dict per evaluation;
    ``n_iter`` evaluations; ``converged`` and the ``criterion`` met (or why not); ``wall_time_s``."""

    values: dict
    z: np.ndarray
    value: float
    gradient: np.ndarray
    bracket: tuple
    history: list
    n_iter: int
    converged: bool
    criterion: str
    wall_time_s: float


def least_feasible(
    problem: Problem,
    start: dict,
    *,
    tol: float,
    max_evals: int = 12,
    max_step: float = 0.5,
    print_fn: Callable | None = print,
) -> BoundaryResult:
    """Smallest uniform coordinate ``u`` in ``[0, 1]`` (``z = u * ones``) at which the scalar constraint
    ``problem`` is feasible, ``c(u) <= 0``, for a constraint that falls as ``u`` grows (blank size against a
    fill deficit; a flat force schedule against the closure gap).

    A safeguarded Newton search on ``c`` with the reverse-mode derivative ``dc/du = sum(dc/dz)``: until a
    feasible and an infeasible point are known it takes Newton steps towards the boundary, at most
    ``max_step`` long; then it keeps the bracket ``[u_infeasible, u_feasible]`` and takes the Newton step from
    the latest point when it lands inside, bisecting otherwise or when the bracket has not halved in two
    evaluations. Every step is at least ``tol / 2``, so a Newton step onto the boundary is followed by one
    that closes the bracket. Converged when the bracket is at most ``tol`` wide, or when ``u = 0`` is
    feasible; not converged when ``u = 1`` is infeasible or after ``max_evals`` evaluations. The answer is
    the feasible end of the bracket (the smallest feasible point evaluated).

    Raises ``ValueError`` for a bad starting point or one whose normalised coordinates differ, and
    :class:`NonFiniteGradient` if the constraint or its gradient is not finite.
    """
    if max_evals < 1:
        raise ValueError(f"max_evals={max_evals} must be >= 1")
    if not 0.0 < tol < 1.0 or not 0.0 < max_step <= 1.0:
        raise ValueError(f"tol={tol} must lie in (0, 1) and max_step={max_step} in (0, 1]")
    z_start = np.asarray(problem.space.to_unit(start), float)
    if np.ptp(z_start) > 1e-6:
        raise ValueError(f"start {start} has normalised coordinates {z_start}; they must all be equal")
    labels = problem.space.labels()
    z0 = problem.z(start)
    ones = jnp.ones_like(z0)
    u, a, b, best = float(z_start[0]), None, None, None
    history, widths = [], []
    converged, criterion = False, f"not converged: {max_evals} evaluations without a bracket of width <= {tol:g}"
    t0 = time.perf_counter()
    for k in range(max_evals):
        z = u * ones
        c, grad = problem.value_and_grad(z)
        c, g = float(c), np.asarray(grad, float)
        values = to_host(problem.space.from_unit(z))
        _check_finite(f"evaluation {k}", "constraint", c, g, labels, values)
        slope = float(g.sum())
        feasible = c <= 0.0
        if feasible and (b is None or u < b):
            b, best = u, (values, np.asarray(z, float), c, g)
        if not feasible and (a is None or u > a):
            a = u
        history.append(
            {
                "iteration": k,
                "u": u,
                "value": c,
                "slope": slope,
                "feasible": feasible,
                "values": values,
                "bracket": [a, b],
            }
        )
        if print_fn is not None:
            shown = ", ".join(f"{n}={_fmt(v)}" for n, v in values.items())
            print_fn(
                f"eval {k:3d}  c {c:.5g}  dc/du {slope:.4g}  {'feasible' if feasible else 'infeasible'}  "
                f"bracket [{_fmt_u(a)}, {_fmt_u(b)}]  {shown}"
            )
        if a is not None and b is not None and b - a <= tol:
            converged, criterion = True, f"bracket [{a:.6g}, {b:.6g}] of the normalised coordinate, width <= {tol:g}"
            break
        if feasible and u <= 1e-6:
            converged, criterion = True, "feasible at the lower bound"
            break
        if not feasible and u >= 1.0 - 1e-6:
            criterion = "not converged: infeasible at the upper bound"
            break
        newton = u - c / slope if slope < 0.0 else None
        if a is not None and b is not None:
            widths.append(b - a)
            stalled = len(widths) >= 3 and widths[-1] > 0.5 * widths[-3]
            p = newton if newton is not None and a < newton < b and not stalled else 0.5 * (a + b)
            p = min(max(p, a + 0.5 * tol), b - 0.5 * tol)
        elif feasible:
            p = newton if newton is not None and newton >= u - max_step else u - max_step
            p = max(min(p, u - 0.5 * tol), 0.0)
        else:
            p = newton if newton is not None and newton <= u + max_step else u + max_step
            p = min(max(p, u + 0.5 * tol), 1.0)
        u = float(p)
    wall = time.perf_counter() - t0
    if best is None:
        return BoundaryResult(None, None, None, None, (a, b), history, len(history), False, criterion, wall)
    return BoundaryResult(*best, (a, b), history, len(history), converged, criterion, wall)


def _fmt_u(u) -> str:
    return "-" if u is None else f"{u:.5g}"


def _fmt(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}"
