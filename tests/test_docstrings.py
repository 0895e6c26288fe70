"""Every public parameter is documented, and nothing documented is stale (issue #31, item 6; the idea
of python-control's ``docstrings_test.py``).

For each public name — ``cmsoc.__all__`` (classes and functions; the exceptions are documented by
:mod:`cmsoc.errors` as a whole), the callables of ``cmsoc.engine.__all__`` and of
``cmsoc.analysis.__all__`` — every parameter of its signature (not ``self``/``cls``, ``_private``
ones, ``*args`` or ``**kwargs``) must be an entry of its docstring's numpydoc ``Parameters``,
``Attributes`` or ``Other Parameters`` section: a line ``name : type`` (or ``a, b : type``) at the
section's indentation (``**overrides`` alone, as numpydoc writes it, may document a ``**kwargs``).
A name merely mentioned in prose does not count, since a reader looks the parameter up in the
table.  The reverse holds too: an entry of ``Parameters`` or ``Other Parameters``
that the signature does not have is stale (a renamed or removed argument), and so is an ``Attributes``
entry that is neither a parameter nor an attribute of the class (a property, say).  Every entry
but ``*args``/``**kwargs`` states a type after its colon.

A class is read as numpydoc reads it: its own docstring, and its ``__init__``'s when the class
writes one.  The parser is the few lines below (numpydoc is not a dependency); it reads the
headings numpydoc does: a section name underlined with dashes.
"""

from __future__ import annotations

import inspect
import re

import pytest

import cmsoc
import cmsoc.analysis
import cmsoc.engine

SECTIONS = ("Parameters", "Attributes", "Other Parameters")
PARAMETER_SECTIONS = ("Parameters", "Other Parameters")     # entries that must be in the signature
UNDERLINE = re.compile(r"-{3,}\s*$")
# an entry: one or more names (``a, b``, ``**overrides``), then `` : type`` or nothing
ENTRY = re.compile(r"^(?P<names>\*{0,2}[A-Za-z_]\w*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s*(?::\s*(?P<type>.*))?$")


def public_objects() -> dict[str, object]:
    """``module.name`` -> object for the names under test (exceptions and constants left out)."""
    out = {}
    for module, names in ((cmsoc, cmsoc.__all__), (cmsoc.engine, cmsoc.engine.__all__),
                          (cmsoc.analysis, cmsoc.analysis.__all__)):
        for name in names:
            if name.startswith("__"):
                continue
            obj = getattr(module, name)
            if inspect.isclass(obj) and issubclass(obj, BaseException):
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                out[f"{module.__name__}.{name}"] = obj
    return out


def sections(doc: str) -> dict[str, list[tuple[str, str | None]]]:
    """The entries ``(name, type or None)`` of each parameter-like section of a (dedented) docstring
    (``*args``, ``**kwargs`` keep their stars)."""
    lines = doc.splitlines()
    out: dict[str, list[tuple[str, str | None]]] = {}
    heading = None
    i = 0
    while i < len(lines):
        line = lines[i]
        if i + 1 < len(lines) and line.strip() and UNDERLINE.match(lines[i + 1].strip()) \
                and len(lines[i + 1].strip()) >= len(line.strip()) - 1:
            heading = line.strip() if line.strip() in SECTIONS else None
            if heading is not None:
                out.setdefault(heading, [])
            i += 2
            continue
        if heading is not None and line.strip() and not line[0].isspace():
            m = ENTRY.match(line.strip())
            if m is not None:
                typ = m.group("type")
                for name in m.group("names").split(","):
                    out[heading].append((name.strip(), typ.strip() if typ is not None else None))
        i += 1
    return out


def docstring(obj) -> str:
    """The docstring numpydoc reads: a class's own, then its ``__init__``'s if the class writes one."""
    doc = inspect.getdoc(obj) or ""
    if inspect.isclass(obj):
        init = obj.__dict__.get("__init__")
        own = getattr(init, "__doc__", None)
        if own and init.__qualname__.startswith(obj.__qualname__ + "."):   # not a dataclass's generated one
            doc += "\n\n" + inspect.cleandoc(own)
    return doc


def parameters(obj) -> tuple[list[str], set[str]]:
    """(the parameters that must be documented, every parameter name of the signature)."""
    sig = inspect.signature(obj)
    skip = (inspect.Parameter.VAR_POSITIONAL, inspect.Parameter.VAR_KEYWORD)
    required = [p.name for p in sig.parameters.values()
                if p.name not in ("self", "cls") and not p.name.startswith("_") and p.kind not in skip]
    return required, set(sig.parameters)


def problems(obj) -> list[str]:
    """What is wrong with ``obj``'s parameter documentation, in words (empty: nothing)."""
    required, names = parameters(obj)
    found = sections(docstring(obj))
    documented = {name.lstrip("*") for entries in found.values() for name, _ in entries}
    out = [f"parameter {p!r} is not an entry of {'/'.join(SECTIONS)}" for p in required if p not in documented]
    for heading, entries in found.items():
        for entry, typ in entries:
            name = entry.lstrip("*")
            stale = name not in names and (heading in PARAMETER_SECTIONS or not hasattr(obj, name))
            if stale:
                out.append(f"{heading} entry {name!r} is not in the signature {inspect.signature(obj)}")
            if not typ and not entry.startswith("*"):            # numpydoc: ``**kwargs`` takes no type
                out.append(f"{heading} entry {name!r} states no type (``{name} : type``)")
    return out


OBJECTS = public_objects()
# Names whose module another change owns, documented there: strict, so that the entry goes once it passes.
PENDING: dict[str, str] = {}          # qualname -> why it is not documented yet (a strict xfail until it is)


@pytest.mark.parametrize("qualname", [pytest.param(q, marks=pytest.mark.xfail(reason=PENDING[q], strict=True))
                                      if q in PENDING else q for q in sorted(OBJECTS)])
def test_every_parameter_documented(qualname):
    found = problems(OBJECTS[qualname])
    assert not found, f"{qualname}: " + "; ".join(found)


def test_the_names_are_found():
    """The test reaches the stages, the settings and the engine (a broken ``__all__`` would empty it)."""
    for name in ("cmsoc.SearchSettings", "cmsoc.run_search", "cmsoc.FrameSpec", "cmsoc.engine.solve_mesp",
                 "cmsoc.analysis.Analysis"):
        assert name in OBJECTS
    assert not any(name.endswith("Error") for name in OBJECTS)


# -- the parser itself: each rule on a docstring that breaks it ----------------------------------
def _f(a, b, *args, _hidden=None, c=1, **kwargs):
    """Summary.

    Parameters
    ----------
    a, b : int
        Both.
    c : int
        The text ``d : int`` inside a description is not an entry.

    Returns
    -------
    x : float
    """


def _g(a, b, c):
    """Summary naming c in prose only.

    Parameters
    ----------
    a : float
    gone : float
        Renamed away.
    b
        No type.
    """


class _Result:
    """Summary.

    Attributes
    ----------
    value : float
    share : float
        A property: an attribute, not a parameter.
    nothing : int
        Neither.
    """

    def __init__(self, value):
        """Not the place for ``Parameters`` here, so ``value`` is documented by the class."""

    @property
    def share(self):
        return 1.0


def test_parser_reads_numpydoc_entries():
    assert sections(inspect.getdoc(_f)) == {"Parameters": [("a", "int"), ("b", "int"), ("c", "int")]}
    assert problems(_f) == []                         # *args, **kwargs and _hidden need no entry


def test_prose_does_not_count_and_stale_entries_are_found():
    assert problems(_g) == ["parameter 'c' is not an entry of Parameters/Attributes/Other Parameters",
                            f"Parameters entry 'gone' is not in the signature {inspect.signature(_g)}",
                            "Parameters entry 'b' states no type (``b : type``)"]
    assert problems(_Result) == [f"Attributes entry 'nothing' is not in the signature {inspect.signature(_Result)}"]
    assert "parameter 'a' is not an entry" in "; ".join(problems(lambda a: None))
