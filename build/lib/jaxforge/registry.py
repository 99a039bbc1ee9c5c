"""Registries of model classes by name, shared by every model kind: registering a name twice and asking for an
unknown one are errors that list the known names."""

from __future__ import annotations

from typing import Callable


def registry(kind: str, base: type) -> tuple[dict, Callable, Callable]:
    """``(table, register, get)`` for models of ``kind`` (a word for messages) derived from ``base``.

    ``register`` is a class decorator keyed by the class's ``name``; ``get(model)`` returns ``model`` itself if it
    is a ``base``, else a default instance of the class registered under that name.
    """
    table: dict[str, type] = {}

    def register(cls):
        if cls.name in table:
            raise ValueError(f"{kind} {cls.name!r} is registered twice")
        table[cls.name] = cls
        return cls

    def get(model):
        if isinstance(model, base):
            return model
        try:
            cls = table[model]
        except (KeyError, TypeError):
            raise ValueError(f"unknown {kind} {model!r}; known: {sorted(table)}") from None
        try:
            return cls()
        except TypeError as e:
            raise ValueError(
                f"{kind} {model!r} needs settings: give it as an object, {cls.__name__}(...) ({e})"
            ) from None

    return table, register, get
