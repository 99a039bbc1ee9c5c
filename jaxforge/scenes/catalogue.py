"""The built-in scenes' names, help and parameters, read without importing the scenes (and with them jax).

``catalogue.json`` beside this module is written from the registered scenes by
``python -m jaxforge.scenes.catalogue`` and holds a digest of the scene modules' sources and of the modules that
register the names their text parameters allow (kernels, die laws, flow materials). :func:`load` gives
``None`` when the sources no longer match it, and the callers then import the scenes, so an edited scene is
never described from a stale catalogue (only more slowly until the file is written again).
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path

from jaxforge import scenes

PATH = Path(__file__).with_name("catalogue.json")


# Beside the scene modules, the modules that register the names the scenes' text parameters allow.
_REGISTERING = ("kernels.py", "contact", "materials/library.py")


def digest() -> str:
    """SHA-256 of the built-in scene modules' sources and of the modules registering their allowed names."""
    root = PATH.parent.parent
    files = [PATH.parent / f"{mod}.py" for mod in scenes._BUILTIN]
    for entry in _REGISTERING:
        files += sorted((root / entry).glob("*.py")) if (root / entry).is_dir() else [root / entry]
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _build(name: str, **values):
    return scenes.get_scene(name).build(**values)


def _scene(name: str, entry: dict) -> scenes.Scene:
    params = {
        k: scenes.Parameter(**(p | {"choices": tuple(p.get("choices", ()))})) for k, p in entry["parameters"].items()
    }
    return scenes.Scene(name, entry["help"], functools.partial(_build, name), params)


@functools.lru_cache(maxsize=1)
def _read() -> dict | None:
    try:
        data = json.loads(PATH.read_text())
    except (OSError, ValueError):
        return None
    if data.get("digest") != digest():
        return None
    return {name: _scene(name, entry) for name, entry in data["scenes"].items()}


def load() -> dict[str, scenes.Scene] | None:
    """The built-in scenes by name, from ``catalogue.json``; ``None`` when it is missing or stale."""
    return _read()


def _builtin_names(p: scenes.Parameter) -> list[str]:
    """The names ``p`` allows that jaxforge itself defines (not those registered by a user's code in this
    process): its fixed ``choices`` and the registry entries defined in a ``jaxforge`` module."""
    names = set(p.choices)
    for name, entry in p.registered(load=True).items():
        defined = entry.__module__ if isinstance(entry, type) or callable(entry) else type(entry).__module__
        if defined.split(".")[0] == "jaxforge":
            names.add(name)
    return sorted(names)


def entries() -> dict:
    """The catalogue's contents from the registered built-in scenes (imports them)."""
    scenes._load_builtin()
    out = {}
    for sc in scenes.list_scenes():
        if sc.build.__module__.startswith("jaxforge.scenes."):
            out[sc.name] = {
                "help": sc.help,
                "parameters": {
                    k: {"default": p.default, "unit": p.unit, "help": p.help, "lo": p.lo, "hi": p.hi}
                    | ({"choices": _builtin_names(p), "registry": p.registry} if p.names() else {})
                    for k, p in sc.parameters.items()
                },
            }
    return {"digest": digest(), "scenes": out}


def write() -> Path:
    """Write ``catalogue.json`` from the registered built-in scenes."""
    PATH.write_text(json.dumps(entries(), indent=1) + "\n")
    _read.cache_clear()
    return PATH


if __name__ == "__main__":
    print(f"wrote {write()}")
