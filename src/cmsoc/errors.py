"""The one exception hierarchy of cmsoc.

* :class:`CmsocError` — the base of everything cmsoc raises on purpose.
* :class:`InputError` — the user's input is wrong: a bad value, an unknown
  name, an impossible model.  It carries the *field* that is wrong
  (``"lines[3].divisions"``, ``"actuators.F1.between"``, ``"--dt"``); the
  configuration layer adds the *file*.  The command line exits with status 2.
* :class:`SolverError` — the input is valid but the numerics failed or the
  physics is degenerate (a defective closed loop, a resonance, no feasible
  horizon).  Stages turn it into a diagnostic in their result.
* :class:`ControlError` — a :class:`SolverError` of the control stage (an
  undamped mode the actuators cannot see, roots on the imaginary axis).

Anything else that escapes is a bug (status 1).  ``InputError`` and
``SolverError`` still derive from :class:`ValueError` so that callers written
against the first releases keep working, but cmsoc itself catches the narrow
classes only.
"""

from __future__ import annotations


class CmsocError(Exception):
    """Base class of the exceptions cmsoc raises on purpose."""


class InputError(CmsocError, ValueError):
    """A user error: a bad value, an unknown name, an impossible model.

    Parameters
    ----------
    field : str or None
        The configuration field or command-line option that is wrong.
    message : str
        What is wrong, in the user's terms.
    file : str, optional
        The configuration (or data) file the field belongs to.
    """

    def __init__(self, field: str | None, message: str, file: str | None = None):
        self.field = field
        self.message = message
        self.file = file
        super().__init__(str(self))

    def with_file(self, file: str) -> "InputError":
        """The same error, naming ``file`` unless it already names one."""
        return InputError(self.field, self.message, file=self.file or file)

    def __str__(self) -> str:
        field = '""' if self.field == "" else self.field        # an empty key still names a field
        where = ": ".join(_cut(p, PART_LIMIT) for p in (self.file, field) if p)
        return _cut(f"{where}: {self.message}" if where else self.message, MESSAGE_LIMIT)


MESSAGE_LIMIT = 393     # characters of a message: with the CLI's "error: " an error line stays within 400
PART_LIMIT = 120        # of a file name or a field


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


class SolverError(CmsocError, ValueError):
    """Valid input, but the numerical method failed or the physics is degenerate."""


class ControlError(SolverError):
    """The control stage has no (unique, stabilising) solution for this problem."""
