"""The three kinds of input, kept apart (GUIDE.md section 1):

* :class:`Config` — static, hashable: dimension, kernel, which terms run, dies' shapes and kinds of motion,
  neighbour-list cutoff and domain. It fixes shapes and compiled code.
* :class:`Params` — traced pytree: every physical constant, the time step, the dies' velocities, masses,
  force schedules and friction. Differentiable and vmappable without recompiling.
* :class:`State` — traced pytree: particles, the dies' kinematics and diagnostics.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from jaxforge import energy
from jaxforge.geometry import Shape
from jaxforge.kernels import get_kernel
from jaxforge.materials import Material

MOTIONS = ("fixed", "velocity", "force")
SAVEABLE_FIELDS = ("x", "v", "rho", "pressure", "S", "von_mises", "eps_p", "x0", "material_id")


@dataclass(frozen=True)
class DieSpec:
    """A rigid die: its shape at time 0 and how it moves.

    ``motion`` is ``"fixed"``, ``"velocity"`` (prescribed velocity, optionally stopping after a stroke)
    or ``"force"`` (Newton's law for a die of given mass under the applied force schedule, gravity
    and the workpiece's contact reaction, constrained to move along ``axis`` like a press ram).
    """

    name: str
    shape: Shape
    motion: str = "fixed"
    axis: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.motion not in MOTIONS:
            raise ValueError(f"die {self.name!r}: unknown motion {self.motion!r}; known motions: {list(MOTIONS)}")
        if self.motion == "force":
            if self.axis is None or len(self.axis) != self.shape.dim:
                raise ValueError(f"die {self.name!r}: a force-driven die needs an axis of length {self.shape.dim}")
            n = float(np.linalg.norm(self.axis))
            if not np.isfinite(n) or n == 0.0:
                raise ValueError(f"die {self.name!r}: axis {self.axis} must be a non-zero finite vector")
            object.__setattr__(self, "axis", tuple(float(a) / n for a in self.axis))


@dataclass(frozen=True)
class Config:
    """Static configuration of a simulation.

    Attributes:
        dim: 2 (plane strain) or 3.
        domain: ``(lo, hi)`` corners of the region particles may occupy; leaving it is an error.
        cutoff: neighbour cutoff radius, at least the kernel support ``2h`` for the largest ``h`` used.
        skin: neighbour-list skin (jax-md ``dr_threshold``); the list is rebuilt only when a particle
            has moved more than half of it.
        dies: the rigid dies.
        kernel: kernel name, see :data:`jaxforge.kernels.KERNELS`.
        artificial_viscosity, artificial_stress, plasticity: terms switched on; an off term is not computed.
        save_fields: particle fields stored in saved frames, from :data:`SAVEABLE_FIELDS`.
        gradient_correction: multiply the velocity gradient by the inverse of the kernel's moment matrix
            (:func:`jaxforge.physics.gradient_correction`), so that it is exact for linear velocity fields
            at free surfaces too; without it a rigidly spinning body gets a spurious strain rate there.
        die_ghosts: complete the kernel of particles near a die with their mirror images across it
            (:mod:`jaxforge.boundary`); not combined with ``gradient_correction``.
        density_diffusion: Molteni-Colagrossi density diffusion of strength ``Params.delta``
            (:func:`jaxforge.boundary.density_diffusion`), against the continuity equation's checkerboard mode.
        momentum_correction: the stress divergence with kernel gradients corrected by the moment matrix
            (:func:`jaxforge.physics.momentum_sum`'s ``correction``, die images included), so that particles
            with cut-off kernels at a free surface carry their share of the stress; not combined with
            ``track_energy``.
        track_energy: accumulate each particle's plastic work and the work done against artificial viscosity
            and stress, contact damping and friction in ``state.fields`` (:mod:`jaxforge.energy`); off, none of
            it is computed or stored.
    """

    dim: int
    domain: tuple[tuple[float, ...], tuple[float, ...]]
    cutoff: float
    skin: float = 0.0
    dies: tuple[DieSpec, ...] = ()
    kernel: str = "wendland_c2"
    artificial_viscosity: bool = True
    artificial_stress: bool = False
    plasticity: bool = True
    save_fields: tuple[str, ...] = ("x", "eps_p", "von_mises", "pressure")
    gradient_correction: bool = False
    track_energy: bool = False
    die_ghosts: bool = False
    density_diffusion: bool = False
    momentum_correction: bool = False

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim}")
        get_kernel(self.kernel)
        lo, hi = (tuple(float(c) for c in corner) for corner in self.domain)
        if len(lo) != self.dim or len(hi) != self.dim or not all(h > l for l, h in zip(lo, hi)):
            raise ValueError(f"domain must be two corners of length {self.dim} with hi > lo, got {self.domain}")
        object.__setattr__(self, "domain", (lo, hi))
        if not (np.isfinite(self.cutoff) and self.cutoff > 0):
            raise ValueError(f"cutoff must be finite and > 0, got {self.cutoff}")
        if not (np.isfinite(self.skin) and self.skin >= 0):
            raise ValueError(f"skin must be finite and >= 0, got {self.skin}")
        for d in self.dies:
            if d.shape.dim != self.dim:
                raise ValueError(f"die {d.name!r} is {d.shape.dim}D in a {self.dim}D simulation")
        names = [d.name for d in self.dies]
        if len(set(names)) != len(names):
            raise ValueError(f"die names must be unique, got {names}")
        if self.die_ghosts and self.gradient_correction:
            raise ValueError("die_ghosts and gradient_correction cannot be combined")
        if self.die_ghosts and not self.dies:
            raise ValueError("die_ghosts needs at least one die")
        if self.die_ghosts and self.track_energy:
            raise ValueError("track_energy does not account for the work of die ghosts; switch one off")
        if self.momentum_correction and self.track_energy:
            raise ValueError("track_energy does not account for momentum_correction; switch one off")
        bad = [f for f in self.save_fields if f not in SAVEABLE_FIELDS]
        if bad:
            raise ValueError(f"unknown save_fields {bad}; known fields: {list(SAVEABLE_FIELDS)}")

    def replace(self, **changes) -> "Config":
        return dataclasses.replace(self, **changes)

    def die_index(self, name: str) -> int:
        for i, d in enumerate(self.dies):
            if d.name == name:
                return i
        raise ValueError(f"unknown die {name!r}; dies: {[d.name for d in self.dies]}")


class DieParams(NamedTuple):
    """Traced parameters of one die (those its motion does not use are ignored).

    Attributes:
        velocity: prescribed velocity ``(dim,)`` [m/s] for ``motion="velocity"``.
        stroke: distance [m] after which a prescribed-velocity die stops (``inf``: never); for a
            force-driven die, the travel along its axis at which it lands on a hard stop and rests.
        ramp: time [s] over which a prescribed-velocity die accelerates uniformly to ``velocity``.
        mass: die (ram) mass [kg] for ``motion="force"``.
        force_times, force_values: applied force schedule ``F(t)`` along the die's axis [s], [N],
            piecewise linear between knots and constant beyond them.
        friction: Coulomb friction coefficient on this die's surface (0 = frictionless).
    """

    velocity: jnp.ndarray
    stroke: jnp.ndarray
    ramp: jnp.ndarray
    mass: jnp.ndarray
    force_times: jnp.ndarray
    force_values: jnp.ndarray
    friction: jnp.ndarray


def die_params(
    dim: int,
    *,
    velocity=None,
    stroke=float("inf"),
    ramp=0.0,
    mass=1.0,
    force=0.0,
    force_times=None,
    friction=0.0,
) -> DieParams:
    """Convenience constructor: ``force`` is a constant or a sequence of knot values at ``force_times``."""
    force_values = jnp.atleast_1d(jnp.asarray(force, dtype=float))
    if force_times is None:
        if force_values.shape[0] != 1:
            raise ValueError("a force schedule with several values needs force_times of the same length")
        force_times = jnp.zeros(1)
    force_times = jnp.atleast_1d(jnp.asarray(force_times, dtype=float))
    if force_times.shape != force_values.shape:
        raise ValueError(f"force_times {force_times.shape} and force values {force_values.shape} differ in shape")
    return DieParams(
        velocity=jnp.zeros(dim) if velocity is None else jnp.asarray(velocity, dtype=float),
        stroke=jnp.asarray(stroke, dtype=float),
        ramp=jnp.asarray(ramp, dtype=float),
        mass=jnp.asarray(mass, dtype=float),
        force_times=force_times,
        force_values=force_values,
        friction=jnp.asarray(friction, dtype=float),
    )


class Params(NamedTuple):
    """Traced parameters.

    Attributes:
        material: :class:`Material`, each constant of shape ``(n_materials,)`` indexed by ``State.material_id``.
        h: smoothing length [m]. dx: particle spacing [m] (contact radius ``dx/2``, artificial-stress ``W(dx)``).
        dt: time step [s]. gravity: ``(dim,)`` [m/s^2].
        alpha, beta: Monaghan artificial viscosity coefficients.
        art_eps, art_n: Monaghan/Gray artificial stress coefficient and exponent.
        contact_stiffness: die penalty stiffness as a multiple of ``m (c_L / dx)^2``.
        contact_damping: die contact damping ratio.
        dies: one :class:`DieParams` per die in ``Config.dies``.
        delta: density-diffusion coefficient (``Config.density_diffusion``).
    """

    material: Material
    h: jnp.ndarray
    dx: jnp.ndarray
    dt: jnp.ndarray
    gravity: jnp.ndarray
    alpha: jnp.ndarray
    beta: jnp.ndarray
    art_eps: jnp.ndarray
    art_n: jnp.ndarray
    contact_stiffness: jnp.ndarray
    contact_damping: jnp.ndarray
    dies: tuple[DieParams, ...]
    delta: jnp.ndarray


def make_params(
    *,
    material: Material,
    dx: float,
    dt: float,
    dim: int,
    h_factor: float = 1.3,
    gravity=None,
    alpha: float = 1.0,
    beta: float = 1.0,
    art_eps: float = 0.3,
    art_n: float = 4.0,
    contact_stiffness: float = 1.0,
    contact_damping: float = 0.5,
    dies: tuple[DieParams, ...] = (),
    delta: float = 0.1,
) -> Params:
    """Params with the usual defaults: ``h = h_factor * dx``, no gravity, alpha = beta = 1."""
    mat = Material(*(jnp.atleast_1d(jnp.asarray(c, dtype=float)) for c in material))
    return Params(
        material=mat,
        h=jnp.asarray(h_factor * dx, dtype=float),
        dx=jnp.asarray(dx, dtype=float),
        dt=jnp.asarray(dt, dtype=float),
        gravity=jnp.zeros(dim) if gravity is None else jnp.asarray(gravity, dtype=float),
        alpha=jnp.asarray(alpha, dtype=float),
        beta=jnp.asarray(beta, dtype=float),
        art_eps=jnp.asarray(art_eps, dtype=float),
        art_n=jnp.asarray(art_n, dtype=float),
        contact_stiffness=jnp.asarray(contact_stiffness, dtype=float),
        contact_damping=jnp.asarray(contact_damping, dtype=float),
        dies=tuple(dies),
        delta=jnp.asarray(delta, dtype=float),
    )


class DieState(NamedTuple):
    """Kinematics of the dies: ``offset`` from the shape's initial place, ``velocity``, and ``force``, the
    workpiece's contact reaction on each die [N]; each of shape ``(n_dies, dim)``."""

    offset: jnp.ndarray
    velocity: jnp.ndarray
    force: jnp.ndarray


class Diagnostics(NamedTuple):
    """Flags raised once at the API boundary.

    ``nonfinite_step``: first step whose state was non-finite (-1: none), with the field index into
    :data:`CHECKED_FIELDS` and the particle. ``max_penetration``: the deepest any particle centre has been
    inside a die [m] (negative: never touched). ``escaped_particle``: first particle that left the domain (-1).
    """

    nonfinite_step: jnp.ndarray
    nonfinite_field: jnp.ndarray
    nonfinite_particle: jnp.ndarray
    max_penetration: jnp.ndarray
    escaped_particle: jnp.ndarray


CHECKED_FIELDS = ("x", "v", "rho", "S", "eps_p")


class State(NamedTuple):
    """Simulation state. Particle arrays have leading length ``N``.

    ``S`` is the deviatoric stress, ``(N, dim, dim)``; in 2D plane strain the out-of-plane component is
    ``S_zz = -trace(S)``, since the deviator is traceless in 3D. ``fields`` holds extra per-particle
    history arrays that are carried along unchanged (Lagrangian), e.g. strata labels, and the energy
    accumulators that ``Config.track_energy`` adds to.
    """

    x: jnp.ndarray
    v: jnp.ndarray
    rho: jnp.ndarray
    S: jnp.ndarray
    eps_p: jnp.ndarray
    mass: jnp.ndarray
    material_id: jnp.ndarray
    x0: jnp.ndarray
    fields: dict
    dies: DieState
    t: jnp.ndarray
    step: jnp.ndarray
    diag: Diagnostics


def init_state(
    config: Config,
    params: Params,
    x,
    *,
    mass=None,
    v=None,
    material_id=None,
    fields: dict | None = None,
    dtype=None,
) -> State:
    """Stress-free state at reference density. ``mass`` defaults to ``rho0 dx^dim`` (2D: per unit depth).
    With ``config.track_energy`` the energy accumulators start at zero in ``fields``."""
    dtype = jnp.asarray(x).dtype if dtype is None else dtype
    x = jnp.asarray(x, dtype)
    n, dim = x.shape
    if dim != config.dim:
        raise ValueError(f"positions have dimension {dim}, config has {config.dim}")
    mid = jnp.zeros(n, jnp.int32) if material_id is None else jnp.asarray(material_id, jnp.int32)
    rho0 = params.material.rho0[mid].astype(dtype)
    if mass is None:
        mass = rho0 * params.dx**dim
    nd = len(config.dies)
    fields = {} if fields is None else dict(fields)
    if config.track_energy:
        fields.update({f: jnp.zeros(n, dtype) for f in energy.tracked_fields(config) if f not in fields})
    return State(
        x=x,
        v=jnp.zeros_like(x) if v is None else jnp.broadcast_to(jnp.asarray(v, dtype), x.shape),
        rho=rho0,
        S=jnp.zeros((n, dim, dim), dtype),
        eps_p=jnp.zeros(n, dtype),
        mass=jnp.broadcast_to(jnp.asarray(mass, dtype), (n,)),
        material_id=mid,
        x0=x,
        fields=fields,
        dies=DieState(*(jnp.zeros((nd, dim), dtype) for _ in range(3))),
        t=jnp.zeros((), dtype),
        step=jnp.zeros((), jnp.int32),
        diag=Diagnostics(
            nonfinite_step=jnp.array(-1, jnp.int32),
            nonfinite_field=jnp.array(-1, jnp.int32),
            nonfinite_particle=jnp.array(-1, jnp.int32),
            max_penetration=jnp.array(-jnp.inf, dtype),
            escaped_particle=jnp.array(-1, jnp.int32),
        ),
    )


__all__ = [
    "Config",
    "DieSpec",
    "DieParams",
    "die_params",
    "Params",
    "make_params",
    "State",
    "DieState",
    "Diagnostics",
    "init_state",
    "CHECKED_FIELDS",
    "SAVEABLE_FIELDS",
]
