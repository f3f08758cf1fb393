"""``SubOptions``: the common behaviour of the frozen option groups of ``SteeringConfig`` (``kalman``, ``cueing``).

An option group is a frozen dataclass (``@dataclass(frozen=True, eq=False)`` on a subclass) whose
instances remember which keys were given (the field ``given``). ``to_dict()`` returns exactly those,
so a result file holds the options as the user wrote them; attributes give the effective values. For
code written against the plain dicts these groups replace, ``opts["key"]`` (effective value),
``opts.get("key")``, ``keys()``, ``items()``, ``in``, ``len``, truthiness, ``dict(opts)`` and ``==`` with
a dict behave as on the dict of the given keys.

This module imports nothing from the package.
"""
from __future__ import annotations

import dataclasses

__all__ = ["SubOptions"]


class SubOptions:
    """Base class of an option group; subclasses set ``_DEFAULTS`` (key → default) and ``_LABEL``."""

    _DEFAULTS: dict = {}
    _HELP: dict = {}
    _LABEL = "options"

    def _given_from_values(self) -> tuple:
        """The keys whose values differ from the defaults (the ``given`` of a direct construction)."""
        return tuple(k for k in self._DEFAULTS if getattr(self, k) != self._DEFAULTS[k])

    def _set_given(self) -> None:
        given = self._given_from_values() if self.given is None else tuple(self.given)
        object.__setattr__(self, "given", given)

    def to_dict(self) -> dict:
        """The options as given (JSON-ready), the inverse of ``from_dict``."""
        return {k: self[k] for k in self.given}

    def replace(self, **changes):
        """A copy with some options set (added to the given ones)."""
        return self.from_dict({**self.to_dict(), **changes})

    @classmethod
    def describe(cls) -> list:
        """(key, default, help) of every option, for the options table."""
        return [(k, v, cls._HELP[k]) for k, v in cls._DEFAULTS.items()]

    @classmethod
    def coerce(cls, value):
        """``value`` as an instance: itself, or a dict read with ``from_dict`` (None: the defaults)."""
        if isinstance(value, cls):
            return value
        if value is None:
            return cls()
        if isinstance(value, dict):
            return cls.from_dict(value)
        raise ValueError(f"{cls._LABEL} must be a dict of options or {cls.__name__}, got {type(value).__name__}")

    # ------------------------------------------------------------------ dict compatibility
    def __getitem__(self, key):
        if key not in self._DEFAULTS:
            raise KeyError(f"unknown {self._LABEL} option {key!r}; known: {sorted(self._DEFAULTS)}")
        return getattr(self, key)

    def get(self, key, default=None):
        """The effective value of option ``key`` (``default`` for an unknown name)."""
        return self[key] if key in self._DEFAULTS else default

    def keys(self) -> list:
        """The names given (the keys of the old dict)."""
        return list(self.given)

    def items(self) -> list:
        """(name, value) of the options given."""
        return [(k, self[k]) for k in self.given]

    def __iter__(self):
        return iter(self.given)

    def __len__(self) -> int:
        return len(self.given)

    def __contains__(self, key) -> bool:
        return key in self.given

    def __eq__(self, other):
        if isinstance(other, dict):  # as the old dict of options: the options given
            return self.to_dict() == other
        if other.__class__ is not self.__class__:
            return NotImplemented
        return dataclasses.astuple(self) == dataclasses.astuple(other)

    def __hash__(self):
        return hash(dataclasses.astuple(self))
