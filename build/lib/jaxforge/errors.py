"""Input validation on the host, before anything compiles, and the simulator's error types."""

from __future__ import annotations

import numpy as np


class SimulationError(RuntimeError):
    """A rollout produced a state that cannot be continued (non-finite values, escaped particles)."""


def _values(v) -> np.ndarray:
    return np.asarray(v, dtype=float).reshape(-1)


def require_finite(**named) -> None:
    """Raise ``ValueError`` naming the first argument that holds a NaN or infinity."""
    for name, v in named.items():
        if v is None:
            continue
        if not np.all(np.isfinite(_values(v))):
            raise ValueError(f"parameter {name}={v} is not finite")


def require_positive(**named) -> None:
    """Raise ``ValueError`` naming the first argument that is not strictly positive."""
    for name, v in named.items():
        vals = _values(v)
        if not np.all(vals > 0.0):
            raise ValueError(f"parameter {name}={v} must be > 0")
