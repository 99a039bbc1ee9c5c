"""The two jax-md modules the engine uses, ``partition`` (cell and neighbour lists) and ``space``.

``import jax_md`` runs the package's ``__init__``, which imports every jax-md model (rigid bodies, neural
network potentials through e3nn-jax and scipy.signal, ...): 15-25 s on a 2-core machine before jaxforge could
answer anything. The modules here are loaded on their own: while they import, ``jax_md`` is a bare package
module holding only its search path, which is then taken out of ``sys.modules`` again, so a later
``import jax_md`` (by the user) runs the real package and reuses these same submodules.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types


def _load():
    if "jax_md" in sys.modules:
        return importlib.import_module("jax_md.partition"), importlib.import_module("jax_md.space")
    spec = importlib.util.find_spec("jax_md")
    if spec is None or spec.submodule_search_locations is None:
        raise ImportError("jaxforge needs jax-md: pip install jax-md")
    bare = types.ModuleType("jax_md")
    bare.__path__ = list(spec.submodule_search_locations)
    bare.__spec__ = spec
    sys.modules["jax_md"] = bare
    try:
        return importlib.import_module("jax_md.partition"), importlib.import_module("jax_md.space")
    finally:
        del sys.modules["jax_md"]


partition, space = _load()

__all__ = ["partition", "space"]
