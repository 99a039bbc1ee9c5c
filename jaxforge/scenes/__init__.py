"""Built-in scenes, by name. A scene turns documented keyword parameters into a :class:`Setup`.

Register a scene with :func:`register`; look it up with :func:`get_scene` (unknown names list the known
ones) and build it with :func:`build`, which rejects unknown keys and values of the wrong type or range
before anything compiles.

The built-in scenes import jax. Their names, help and parameters are also kept in a catalogue
(:mod:`jaxforge.scenes.catalogue`) that :func:`describe`, :func:`describe_all` and :func:`resolve` read
without importing them, so that the command line lists scenes and checks inputs at once.
"""

from __future__ import annotations

import difflib
import importlib
import sys
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

if TYPE_CHECKING:
    from jaxforge.model import Setup


@dataclass(frozen=True)
class Parameter:
    """One scene parameter: default value, unit, meaning, and an optional closed range ``[lo, hi]``.

    A text parameter may name its allowed values: ``choices``, and the keys of ``registry``
    (``"module:TABLE"``, a dict of registered names). The catalogue keeps the registry's built-in keys among
    ``choices``; the live table is read as well once its module is imported, so names a user registers count.
    """

    default: Any
    unit: str
    help: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple = ()
    registry: str | None = None

    def check(self, scene: str, name: str, value, typed: str | None = None):
        """``value`` as the parameter's type, or a one-line ``ValueError`` that names ``typed`` (what was
        typed, when ``value`` was read from text) and what is allowed."""
        kind = type(self.default)
        given = f"{name}={_shown(typed)}" if typed is not None else f"{name}={value!r}"
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        if kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"scene {scene!r}: {name} must be true or false, got {value!r}")
            return value
        if kind in (int, float):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"scene {scene!r}: {name} must be a number [{self.unit}], got {value!r}")
            if value != value or (value in (float("inf"), float("-inf")) and typed is None):
                raise ValueError(f"scene {scene!r}: {given} is not a finite number")
            # An infinity read from text is a number too large for a float: out of any range.
            lo = float("-inf") if self.lo is None else self.lo
            hi = float("inf") if self.hi is None else self.hi
            if value in (float("inf"), float("-inf")) or not lo <= value <= hi:
                if typed is None or _number_text(typed, "") == value:
                    given += unit
                elif _number_text(typed, self.unit) != value:
                    given += f" ({value:g}{unit})"
                raise ValueError(f"scene {scene!r}: {given} is out of range; allowed: {self.allowed()}")
            if kind is int and int(value) != value:
                raise ValueError(f"scene {scene!r}: {name} must be a whole number, got {_shown(typed or repr(value))}")
            return kind(value)
        if not isinstance(value, kind):
            raise ValueError(f"scene {scene!r}: {name} must be of type {kind.__name__}, got {value!r}")
        names = self.names()
        if names and _name_key(value) not in {_name_key(n) for n in names}:
            close = difflib.get_close_matches(value, names, 1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"scene {scene!r}: unknown {name} {_shown(value)!r}{hint}; allowed: {', '.join(names)}")
        return value

    def names(self) -> list[str]:
        """The allowed text values (none: any text), sorted."""
        return sorted(set(self.choices) | set(self.registered()))

    def registered(self, load: bool = False) -> dict:
        """The live table of ``registry`` (empty without one), if its module is imported or ``load``."""
        if self.registry is None:
            return {}
        module, table = self.registry.split(":")
        if module not in sys.modules and not load:
            return {}
        return getattr(importlib.import_module(module), table)

    def allowed(self) -> str:
        """The closed range as text with the unit, e.g. ``0.0001 to 1.0 m``."""
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        if self.hi is None:
            return f"at least {self.lo}{unit}"
        if self.lo is None:
            return f"at most {self.hi}{unit}"
        return f"{self.lo} to {self.hi}{unit}"


def _unknown(kind: str, name: str, known) -> str:
    close = difflib.get_close_matches(name, list(known), 1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return f"unknown {kind} {name!r}{hint}; known {kind}s: {sorted(known)}"


def _name_key(text: str) -> str:
    # Names are compared as the material library reads them; a registry's exact key is checked when the scene
    # builds, so this never refuses a name that the scene would accept.
    return text.lower().replace("-", "").replace(" ", "")


def _shown(text: str) -> str:
    return text if len(text) <= 40 else f"{text[:30]}... ({len(text)} characters)"


def _number_text(text: str, unit: str):
    """The number in ``text`` if it is one, alone or followed by ``unit``, else ``None``."""
    if unit and text.endswith(unit):
        text = text[: -len(unit)]
    try:
        return float(text)
    except ValueError:
        return None


@dataclass(frozen=True)
class Scene:
    name: str
    help: str
    build: Callable[..., Setup]
    parameters: dict = field(default_factory=dict)


SCENES: dict[str, Scene] = {}


def register(name: str, help: str, **parameters: Parameter):
    """Decorator registering ``fn(**values) -> Setup`` as scene ``name`` with its parameters."""

    def deco(fn):
        if name in SCENES:
            raise ValueError(f"scene {name!r} is registered twice")
        SCENES[name] = Scene(name, help, fn, dict(parameters))
        return fn

    return deco


def get_scene(name: str) -> Scene:
    _load_builtin()
    try:
        return SCENES[name]
    except KeyError:
        raise ValueError(_unknown("scene", name, SCENES)) from None


def describe(name: str) -> Scene:
    """Scene ``name`` as registered, or, for a built-in scene not imported yet, from the catalogue (its
    ``build`` then imports the scene). Unknown names list the known ones."""
    from jaxforge.scenes import catalogue

    if name in SCENES:
        return SCENES[name]
    known = catalogue.load()
    if known is None:
        return get_scene(name)
    if name not in known:
        raise ValueError(_unknown("scene", name, set(known) | set(SCENES)))
    return known[name]


def describe_all() -> list[Scene]:
    """Every scene (see :func:`describe`), by name."""
    from jaxforge.scenes import catalogue

    known = catalogue.load()
    if known is None:
        return list_scenes()
    known = {**known, **SCENES}
    return [known[k] for k in sorted(known)]


def resolve(name: str, overrides: dict | None = None) -> dict:
    """Full, checked parameter values of scene ``name`` with ``overrides`` applied."""
    scene = describe(name)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(scene.parameters))
    if unknown:
        close = {k: difflib.get_close_matches(k, scene.parameters, 1) for k in unknown}
        hint = "".join(f" (did you mean {c[0]!r} for {k!r}?)" for k, c in close.items() if c)
        raise ValueError(f"scene {name!r}: unknown parameter(s) {unknown}{hint}; known: {sorted(scene.parameters)}")
    values = {k: p.default for k, p in scene.parameters.items()}
    for k, v in overrides.items():
        values[k] = scene.parameters[k].check(name, k, v)
    return values


def build(name: str, **overrides) -> Setup:
    """Build scene ``name`` with its defaults and ``overrides``."""
    return get_scene(name).build(**resolve(name, overrides))


def list_scenes() -> list[Scene]:
    _load_builtin()
    return [SCENES[k] for k in sorted(SCENES)]


_BUILTIN = ("upsetting", "validation", "press", "impression_die", "components", "flash")


def _load_builtin():
    for mod in _BUILTIN:
        importlib.import_module(f"jaxforge.scenes.{mod}")


def __getattr__(name: str):
    # The scene modules import ``Setup`` from here; it is loaded with them, not with the catalogue.
    if name == "Setup":
        from jaxforge.model import Setup

        return Setup
    raise AttributeError(f"module 'jaxforge.scenes' has no attribute {name!r}")
