"""The TOML table reader: typed getters that name the field, unknown keys reported at the end.

Used by :mod:`cmsoc.config` (the settings) and :mod:`cmsoc.config_model` (the model tables); the wording
of each message is the settings classes' (:mod:`cmsoc.settings`).
"""

from __future__ import annotations

from typing import Any

from .errors import InputError
from .settings import integer, number, numbers_, short, strings, text

_MISSING = object()


class Table:
    """A TOML table being read: typed getters, unknown keys reported at the end."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise InputError(path, f"must be a table, got {type(data).__name__}")
        self.data, self.path, self.used = data, path, set()

    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, kind: str = "any", default: Any = _MISSING):
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise InputError(self.field(key), "missing (required)")
            return default
        return check(self.data[key], kind, self.field(key))

    def table(self, key: str, default: Any = _MISSING) -> "Table | None":
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise InputError(self.field(key), "missing (required)")
            return default
        return Table(self.data[key], self.field(key))

    def finish(self, allowed: set[str] | None = None) -> None:
        allowed = self.used if allowed is None else allowed | self.used
        unknown = [k for k in self.data if k not in allowed]
        if unknown:
            hint = f" (expected one of: {', '.join(sorted(allowed))})" if allowed else ""
            raise InputError(self.field(unknown[0]), f"unknown key{hint}")


def check(v: Any, kind: str, where: str):
    """``v`` read as ``kind``: any, str, number (finite, within the magnitude limit), positive,
    nonnegative, int, posint, numbers, strings, list or table.  The wording of each message
    is the settings classes' (:mod:`cmsoc.settings`)."""
    if kind == "any":
        return v
    if kind == "str":
        return text(v, where)
    if kind in ("number", "positive", "nonnegative"):
        return number(v, where, kind)
    if kind in ("int", "posint"):
        return integer(v, where, kind)
    if kind == "numbers":
        if not isinstance(v, list):
            raise InputError(where, f"must be a list of numbers, got {short(v)}")
        return list(numbers_(v, where))
    if kind == "strings":
        if not isinstance(v, list):
            raise InputError(where, f"must be a list of strings, got {short(v)}")
        return list(strings(v, where))
    if kind == "list":
        if not isinstance(v, list):
            raise InputError(where, f"must be a list, got {short(v)}")
        return v
    if kind == "table":
        if not isinstance(v, dict):
            raise InputError(where, f"must be a table, got {short(v)}")
        return v
    raise AssertionError(kind)
