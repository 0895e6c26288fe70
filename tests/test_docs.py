"""The docs cannot drift: every transcript of docs/cli.md (a fenced ``$ cmsoc-place ...`` command and
the output printed under it) is run in process and compared with what the command prints now, and
the README's Python examples run and print what their comments say.

What is compared, for each transcript:

* the exit status (0, or the ``$ echo $?`` line that follows);
* the first output line, exactly; and every line when the transcript is not marked
  ``(abbreviated)`` or ``(reformatted)``;
* the counts (``393 candidates``, ``77,421 sets evaluated``, ``7,277 degenerate``, ...);
* JSON: every key shown exists, in the order shown, with the integers, strings, ``null``,
  ``true`` and ``false`` shown; a transcript that is whole JSON also has exactly the keys shown and
  its numbers to 1e-6 relative.

Two things change from run to run and are not compared: numbers at rounding level (below 1e-12 in
magnitude: residuals, route agreements, a real part of 3e-14; the docs say so) and the seconds of a
search group.  The report folders of the transcripts (``/tmp/docs_beam``) are folders under
tmp_path.  Transcripts that take 3 s or more are marked slow (SLOW).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from helpers import ROOT

DOCS = ROOT / "docs"
README = ROOT / "README.md"

# transcripts that take about 3 s or more in process: the frame's node-pair search (2.6-4.0 s each on a
# loaded 2-core host; every other transcript 0.01-2.2 s)
SLOW = {
    "search configs/frame.toml --out /tmp/docs_frame --quiet",
    "search configs/frame.toml --out /tmp/docs_frame --quiet --json",
}


@dataclass
class Transcript:
    doc: str
    line: int                    # of the command in the doc
    command: str                 # after "$ cmsoc-place "
    note: str                    # "", "abbreviated", "reformatted"
    output: list[str] = field(default_factory=list)
    status: int = 0

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line} {self.command}"

    @property
    def whole(self) -> bool:
        return not self.note


NOTE = re.compile(r"\s{2,}\((abbreviated|reformatted)[^)]*\)\s*$")


def fenced_blocks(path: Path):
    """(line number of the first line, info string, lines) of every fenced block."""
    lines = path.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^```(\w*)\s*$", lines[i])
        if m:
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            yield i + 2, m.group(1), lines[i + 1:j]
            i = j
        i += 1


def transcripts(path: Path) -> list[Transcript]:
    found = []
    for first, info, block in fenced_blocks(path):
        current = None
        for k, text in enumerate(block):
            if text.startswith("$ "):
                if text.startswith("$ cmsoc-place "):
                    m = NOTE.search(text)
                    current = Transcript(path.name, first + k, text[len("$ cmsoc-place "):m.start() if m else None]
                                         .strip(), m.group(1) if m else "")
                    found.append(current)
                elif text.strip() == "$ echo $?" and current is not None:
                    current.status = int(block[k + 1])
                    current = None
                else:
                    current = None
            elif current is not None:
                current.output.append(text)
        for t in found:
            while t.output and not t.output[-1].strip():
                t.output.pop()
    return found


CLI = transcripts(DOCS / "cli.md")


def test_the_doc_has_transcripts():
    """The parser finds the transcripts (a doc without any would make every check below vacuous), and
    every SLOW entry is one of them."""
    commands = {t.command for t in CLI}
    assert len(commands) == len(CLI), "a command shown twice (the test ids are the commands)"
    assert len(CLI) >= 30 and {"modes configs/frame.toml", "search configs/beam.toml --out /tmp/docs_beam --quiet",
                                "structural configs/frame.toml --case nope"} <= commands
    assert SLOW <= commands
    assert all(t.output for t in CLI), [t.id for t in CLI if not t.output]


# -- running a transcript ----------------------------------------------------------------------------
def run(t: Transcript, tmp: Path, monkeypatch) -> tuple[int, str, str, dict[str, str]]:
    """Run the transcript's command in process in ``tmp``: (status, stdout, stderr, the doc's paths →
    the paths used)."""
    from cmsoc.cli import main

    monkeypatch.chdir(tmp)                        # relative outputs (--plots figs) land in tmp
    paths = {}
    argv = []
    for arg in shlex.split(t.command):
        if arg.startswith("configs/"):
            arg = str(ROOT / arg)
        elif arg.startswith("/tmp/"):
            paths[arg] = str(tmp / Path(arg).name)
            arg = paths[arg]
        argv.append(arg)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue(), paths


TINY = re.compile(r"[-+]?\d+(?:\.\d+)?e[-+]?\d+")
SECONDS = re.compile(r", \d+(?:\.\d+)? s\)")


def normalised(line: str, paths: dict[str, str]) -> str:
    """A line with the doc's paths as the doc writes them, rounding-level numbers as '≈0' and a search
    group's seconds as '<t> s'."""
    for doc_path, used in paths.items():
        line = line.replace(used, doc_path)
    line = TINY.sub(lambda m: "≈0" if abs(float(m.group())) < 1e-12 else m.group(), line)
    return SECONDS.sub(", <t> s)", line).rstrip()


COUNT = re.compile(r"\b(\d{1,3}(?:,\d{3})+|\d+) (candidates|sets evaluated|sets|degenerate|DOFs|modes|intervals|"
                   r"checked sets)\b")


def _params():
    return [pytest.param(t, id=t.command, marks=[pytest.mark.slow] if t.command in SLOW else []) for t in CLI]


@pytest.mark.parametrize("t", _params())
def test_transcript(t, tmp_path, monkeypatch):
    code, out, err, paths = run(t, tmp_path, monkeypatch)
    assert code == t.status, f"{t.id}: status {code}, stderr:\n{err}"
    printed = (out if code == 0 else err).splitlines()
    if t.output[0].lstrip().startswith("{"):
        check_json(t, out, paths)
        return
    got = [normalised(line, paths) for line in printed]
    want = [normalised(line, {}) for line in t.output]
    assert got[:1] == want[:1], f"{t.id}: the first line drifted"
    if t.whole:
        assert got == want, f"{t.id}: the output drifted"
    text = "\n".join(got)
    for number, noun in COUNT.findall("\n".join(want)):
        assert f"{number} {noun}" in text, f"{t.id}: '{number} {noun}' not printed"


# -- JSON ------------------------------------------------------------------------------------------------
def _pairs(obj, found=None) -> dict[str, list]:
    """Every key of a JSON value, with every value it has anywhere."""
    found = {} if found is None else found
    if isinstance(obj, dict):
        for k, v in obj.items():
            found.setdefault(k, []).append(v)
            _pairs(v, found)
    elif isinstance(obj, list):
        for v in obj:
            _pairs(v, found)
    return found


def _key_orders(obj, found=None) -> list[list[str]]:
    found = [] if found is None else found
    if isinstance(obj, dict):
        found.append(list(obj))
        for v in obj.values():
            _key_orders(v, found)
    elif isinstance(obj, list):
        for v in obj:
            _key_orders(v, found)
    return found


def _subsequence(short: list[str], long: list[str]) -> bool:
    it = iter(long)
    return all(k in it for k in short)


SCALAR = re.compile(r'"(\w+)":\s*(-?\d+(?=[,}\s\]])|"[^"]*"|null|true|false)')


def _same_shape(doc, got, where="") -> None:
    """The same keys everywhere and the same numbers to 1e-6 relative (at rounding level: both tiny)."""
    if isinstance(doc, dict):
        assert isinstance(got, dict) and list(doc) == list(got), f"{where}: keys {list(doc)} vs {list(got)}"
        for k in doc:
            _same_shape(doc[k], got[k], f"{where}.{k}")
    elif isinstance(doc, list):
        assert isinstance(got, list) and len(doc) == len(got), f"{where}: length"
        for i, (a, b) in enumerate(zip(doc, got)):
            _same_shape(a, b, f"{where}[{i}]")
    elif isinstance(doc, float) and not isinstance(doc, bool):
        if abs(doc) < 1e-12:
            assert abs(got) < 1e-12, f"{where}: {got} is not at rounding level"
        else:
            assert got == pytest.approx(doc, rel=1e-6), f"{where}: {got} vs {doc}"
    else:
        assert doc == got, f"{where}: {got!r} vs {doc!r}"


def check_json(t: Transcript, out: str, paths: dict[str, str]) -> None:
    for doc_path, used in paths.items():
        out = out.replace(used, doc_path)
    got = json.loads(out)
    text = "\n".join(t.output)
    try:
        shown = json.loads(text)
    except json.JSONDecodeError:
        shown = None
    if shown is not None and t.whole:
        _same_shape(shown, got, t.id)
        return
    pairs = _pairs(got)
    for key in re.findall(r'"(\w+)":', text):
        assert key in pairs, f"{t.id}: key {key!r} is not in the output"
    for key, value in SCALAR.findall(text):
        assert json.loads(value) in pairs[key], f"{t.id}: {key} = {value} is not in the output"
    orders = _key_orders(got)
    for shown_order in re.findall(r"\{([^{}]*)", text):        # the keys of each object as the doc lists them
        keys = re.findall(r'"(\w+)":', shown_order)
        if len(keys) > 1:
            assert any(_subsequence(keys, o) for o in orders), f"{t.id}: keys in another order: {keys}"


# -- the README's Python examples ---------------------------------------------------------------------------
def python_blocks(path: Path) -> list[tuple[int, str]]:
    return [(first, "\n".join(lines)) for first, info, lines in fenced_blocks(path) if info == "python"]


def expected_print(comment: str) -> list[str] | None:
    """What a ``print(...)  # comment`` says it prints: leading numbers (``0.1468, 7.588``) or a literal
    array (``[[ 1. -1.]]``); None when the comment only describes."""
    comment = comment.strip()
    if comment.startswith("["):
        return [comment]
    m = re.match(r"^(-?\d[\d.e-]*(?:,\s*-?\d[\d.e-]*)*)(?:\s|$)", comment)
    return [x.strip() for x in m.group(1).split(",")] if m else None


def _significant(text: str) -> int:
    return len(text.lstrip("-").replace(".", "").lstrip("0").split("e")[0])


@pytest.mark.slow
@pytest.mark.parametrize("first, code", [pytest.param(f, c, id=f"README.md:{f}") for f, c in python_blocks(README)])
def test_readme_python(first, code, monkeypatch):
    monkeypatch.chdir(ROOT)                          # the examples name configs/... relative to the checkout
    printed = []

    def recorder(*args, **kwargs):
        printed.append((sys._getframe(1).f_lineno, " ".join(str(a) for a in args)))
    exec(compile(code, f"README.md:{first}", "exec"), {"__name__": "readme", "print": recorder})
    lines = code.splitlines()
    assert printed, "the example prints nothing"
    for lineno, text in printed:
        source = lines[lineno - 1]
        assert text.strip(), f"line {first + lineno - 1} printed nothing"
        if "#" not in source:
            continue
        want = expected_print(source.split("#", 1)[1])
        if want is None:
            continue
        if len(want) == 1 and want[0].startswith("["):
            assert " ".join(text.split()) == " ".join(want[0].split()), (source, text)
            continue
        values = [float(v) for v in re.split(r"[\s,]+", text.strip())]
        assert len(values) == len(want), (source, text)
        for v, w in zip(values, want):
            assert float(f"{v:.{_significant(w)}g}") == float(w), f"README line {first + lineno - 1}: {v} vs {w}"


def test_every_python_block_is_found():
    assert len(python_blocks(README)) >= 2
