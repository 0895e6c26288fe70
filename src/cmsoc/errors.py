"""Exceptions that the command line turns into exit status 2 (bad input).

Numerical code raises :class:`InputError` with the *field* that is wrong
(``"lines[3].divisions"``, ``"actuators.F1.between"``); the configuration
layer adds the *file*.  Everything else that goes wrong is a bug (status 1).
"""

from __future__ import annotations


class InputError(ValueError):
    """A user error: a bad value, an unknown name, an impossible model."""

    def __init__(self, field: str | None, message: str, file: str | None = None):
        self.field = field
        self.message = message
        self.file = file
        super().__init__(str(self))

    def with_file(self, file: str) -> "InputError":
        return InputError(self.field, self.message, file=self.file or file)

    def __str__(self) -> str:
        where = ": ".join(p for p in (self.file, self.field) if p)
        return f"{where}: {self.message}" if where else self.message
