"""Static, hashable configuration: it fixes shapes and compiled code (:class:`Config`, :class:`DieSpec`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from jaxforge.contact import ContactLaw, FrictionLaw, get_contact_law, get_friction_law
from jaxforge.geometry import Shape
from jaxforge.kernels import get_kernel
from jaxforge.materials import MaterialModel, get_material_model
from jaxforge.motions import Motion, get_motion
from jaxforge.terms import DensityRate, PairForce, Term, get_term

SAVEABLE_FIELDS = ("x", "v", "rho", "pressure", "S", "von_mises", "eps_p", "x0", "material_id")


@dataclass(frozen=True)
class DieSpec:
    """A rigid die: its shape at time 0 and how it moves.

    ``motion`` is a :class:`~jaxforge.motions.Motion` or the name of one that needs no settings
    (``"fixed"``, ``"velocity"``); a force-driven die is ``motions.Force(axis=...)``. Its traced parameters
    come from :meth:`make_params`.
    """

    name: str
    shape: Shape
    motion: Motion | str = "fixed"

    def __post_init__(self):
        motion = get_motion(self.motion)
        motion.check(self.name, self.shape.dim)
        object.__setattr__(self, "motion", motion)

    def make_params(self, **values):
        """This die's traced parameters (``friction`` and its motion's, see :mod:`jaxforge.motions`)."""
        return self.motion.params(self.shape.dim, **values)


@dataclass(frozen=True)
class Config:
    """Static configuration of a simulation.

    Physics, each a registered object (or its name):
        material_model: the deviatoric response after the elastic predictor (:mod:`jaxforge.materials`).
        terms: SPH terms added to the right-hand side, in order (:mod:`jaxforge.terms`); a term not listed
            is not computed.
        contact, friction: the die contact's normal and friction laws (:mod:`jaxforge.contact`).
        dies: the rigid dies, each with its motion (:mod:`jaxforge.motions`).

    Discretisation:
        dim: 2 (plane strain) or 3.
        domain: ``(lo, hi)`` corners of the region particles may occupy; leaving it is an error.
        cutoff: neighbour cutoff radius, at least the kernel support ``2h`` for the largest ``h`` used.
        skin: neighbour-list skin (jax-md ``dr_threshold``); the list is rebuilt only when a particle
            has moved more than half of it.
        kernel: kernel name, see :data:`jaxforge.kernels.KERNELS`.
        gradient_correction: multiply the velocity gradient by the inverse of the kernel's moment matrix
            (:func:`jaxforge.physics.gradient_correction`), so that it is exact for linear velocity fields
            at free surfaces too; without it a rigidly spinning body gets a spurious strain rate there, and
            a particle at a free surface strains less than its neighbours. With ``die_ghosts`` the moment
            matrix includes the die images.
        die_ghosts: complete the kernel of particles near a die with their mirror images across it
            (:mod:`jaxforge.boundary`).
        momentum_correction: the stress divergence with kernel gradients corrected by the moment matrix
            (:func:`jaxforge.physics.momentum_sum`'s ``correction``, die images included), so that particles
            with cut-off kernels at a free surface carry their share of the stress; not combined with
            ``track_energy``.

    Output:
        save_fields: particle fields stored in saved frames, from :data:`SAVEABLE_FIELDS`.
        track_energy: accumulate each particle's plastic work and the work done against each term, contact
            damping and friction in ``state.fields`` (:mod:`jaxforge.energy`); off, none of it is computed.
    """

    dim: int
    domain: tuple[tuple[float, ...], tuple[float, ...]]
    cutoff: float
    skin: float = 0.0
    dies: tuple[DieSpec, ...] = ()
    kernel: str = "wendland_c2"
    material_model: MaterialModel | str = "linear_hardening"
    terms: tuple[Term | str, ...] = ("artificial_viscosity",)
    contact: ContactLaw | str = "penalty"
    friction: FrictionLaw | str = "coulomb"
    save_fields: tuple[str, ...] = ("x", "eps_p", "von_mises", "pressure")
    gradient_correction: bool = False
    track_energy: bool = False
    die_ghosts: bool = False
    momentum_correction: bool = False

    def __post_init__(self):
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim}")
        get_kernel(self.kernel)
        object.__setattr__(self, "material_model", get_material_model(self.material_model))
        object.__setattr__(self, "contact", get_contact_law(self.contact))
        object.__setattr__(self, "friction", get_friction_law(self.friction))
        terms = tuple(get_term(t) for t in self.terms)
        names = [t.name for t in terms]
        if len(set(names)) != len(names):
            raise ValueError(f"terms must be unique, got {names}")
        object.__setattr__(self, "terms", terms)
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

    def term(self, name: str) -> Term | None:
        """The configured term called ``name``, or ``None`` if it is switched off."""
        return next((t for t in self.terms if t.name == name), None)

    @property
    def pair_forces(self) -> tuple[PairForce, ...]:
        return tuple(t for t in self.terms if isinstance(t, PairForce))

    @property
    def density_rates(self) -> tuple[DensityRate, ...]:
        return tuple(t for t in self.terms if isinstance(t, DensityRate))

    def energy_fields(self) -> tuple[str, ...]:
        """The per-particle energy accumulators ``track_energy`` keeps for these models and terms."""
        fields = ["energy_plastic"] if self.material_model.plastic else []
        fields += [t.energy_field for t in self.terms if t.energy_field]
        if self.dies:
            fields += ["energy_damping", "energy_friction"]
        return tuple(fields)


__all__ = ["Config", "DieSpec", "SAVEABLE_FIELDS"]
