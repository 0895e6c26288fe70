"""What several test modules share: paths, the frozen config texts and their mutation, running the
command line in process and as a subprocess, the small ``matrices`` model, degenerate participation
rows.  Test modules import it (``from helpers import ...``); no test module imports another, and the
fixtures (the shipped studies, loaded once per session) are in conftest.py.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
DATA = Path(__file__).resolve().parent / "data"
# Public reference data (Nastran decks with f06, benchmark matrices, MESP instances) in ../shared/data beside
# the checkout (CI has it); read there, never copied into the project.  Tests that need them skip without.
SHARED_DATA = ROOT.parent / "shared" / "data"


def shared_data(*parts: str) -> Path:
    """A path in ../shared/data, or a skip naming what is missing."""
    import pytest

    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"public reference data {path} not present (../shared/data beside the checkout)")
    return path

# Frozen copies of the shipped configs (tests/data/), so that editing configs/ does not move the targets
# of the mutations below.
FRAME = (DATA / "frame.toml").read_text(encoding="utf-8")
GANTRY = (DATA / "gantry.toml").read_text(encoding="utf-8")
BEAM = (DATA / "beam.toml").read_text(encoding="utf-8")
BASES = {"frame": FRAME, "gantry": GANTRY, "beam": BEAM}

NAME = "mutant.toml"          # distinctive, so "names the file" is a real check

# Snippets of the frozen frame config that mutations edit.
FRAME_SUPPORTS = '[[supports]]              # d,1,all / d,12,all\nnodes = ["k1", "k2"]\ndofs = "all"\n'
FRAME_SIGN_DOFS = 'sign_dofs = ["27.ux", "2.ux", "2.ux", "-24.uy"]\n'
FRAME_LINE2 = 'from = "k2"\nto = "k4"\nsection = "member"\ndivisions = 5\n'      # lines[2]


# -- config texts ---------------------------------------------------------------------------------
def mutate(base: str, *edits: tuple[str, str], append: str = "") -> str:
    """``base`` (a name of :data:`BASES` or a text) with (old, new) replacements, each of which must
    match exactly once, and ``append`` added at the end."""
    text = BASES.get(base, base)
    for old, new in edits:
        assert text.count(old) == 1, f"mutation target {old!r} occurs {text.count(old)} times"
        text = text.replace(old, new)
    return text + ("\n" + append if append else "")


def write_config(tmp_path: Path, text: str, name: str = NAME) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def with_search(study, **changes):
    """The study with fields of its [search] settings replaced.  It shares the original's modes (the
    same model and sign rule: the same modes), which dataclasses.replace alone would compute again."""
    from cmsoc.analysis import share_analysis

    return share_analysis(dataclasses.replace(study, search=dataclasses.replace(study.search, **changes)), study)


# -- the command line in process ------------------------------------------------------------------
def run_cli(capsys, *argv) -> tuple[int, str, str]:
    """Run ``cmsoc-place ARGV`` in process: (status, stdout, stderr)."""
    from cmsoc.cli import main
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def assert_bad_input(code: int, out: str, err: str, *needles: str) -> str:
    """Status 2, one 'error:' line on stderr mentioning every needle, no traceback, nothing on stdout."""
    assert code == 2, f"status {code}, stderr:\n{err}"
    assert "Traceback" not in err, err
    lines = err.strip("\n").splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert lines[0].startswith("error:"), err
    for needle in needles:
        assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"
    assert out == "", f"nothing is printed on stdout for bad input, got:\n{out}"
    return lines[0]


def _no_nan(token: str):
    raise AssertionError(f"non-finite JSON token {token!r}")


def parse_json(out: str) -> dict:
    """stdout must be exactly one JSON object without NaN/Infinity."""
    obj = json.loads(out, parse_constant=_no_nan)
    assert isinstance(obj, dict)
    return obj


# -- the command line as a subprocess -------------------------------------------------------------
def subprocess_env(**extra: str) -> dict:
    """The environment of a subprocess that imports cmsoc as this process does."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path), **extra}


def wait_ready(proc: subprocess.Popen, ready: Path, timeout: float = 120.0) -> None:
    """Wait until ``proc`` (or a process it started) has written its readiness line to ``ready``
    (``CMSOC_READY_FILE``, see :mod:`cmsoc.interrupts`): its SIGINT handler is in place, and with
    ``CMSOC_READY_AT`` the named computation has begun.  Fails if the process ends first."""
    deadline = time.monotonic() + timeout
    while not (ready.exists() and ready.read_text(encoding="utf-8").startswith("ready ")):
        if proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"the process ended (status {proc.returncode}) before it was ready:\n{err}")
        assert time.monotonic() < deadline, f"no readiness line in {timeout} s"
        time.sleep(0.005)                    # polling the file, not a guess at the start-up time


# -- models ---------------------------------------------------------------------------------------
def chain_model(folder: Path, K: np.ndarray | None = None, M: np.ndarray | None = None, *, n: int = 4,
                extra: str = "", mass: str = "M.mtx", stiffness: str = "K.mtx", dofs: str = "dofs.txt") -> Path:
    """A small ``matrices`` model (spring chain, 2 actuators, cases c1 and c2) in ``folder``."""
    import scipy.io
    import scipy.sparse as sp

    folder.mkdir(parents=True, exist_ok=True)
    if K is None:
        K = 100.0 * (2 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1))
    if M is None:
        M = np.eye(n)
    scipy.io.mmwrite(str(folder / "K.mtx"), sp.csr_matrix(K))
    scipy.io.mmwrite(str(folder / "M.mtx"), sp.csr_matrix(M))
    (folder / "dofs.txt").write_text("".join(f"d{i}\n" for i in range(n)), encoding="utf-8")
    lines = ['title = "chain"', "[model]", 'type = "matrices"']
    lines += [f'{k} = "{v}"' for k, v in (("mass", mass), ("stiffness", stiffness), ("dofs", dofs)) if v]
    text = "\n".join(lines) + f'''
[actuators]
A1 = {{ vector = {{ "d0" = 1.0 }} }}
A2 = {{ vector = {{ "d{n - 1}" = 1.0 }} }}
[control]
outputs = ["d0", "d{n - 1}"]
t_end = 1.0
[[cases]]
name = "c1"
actuators = ["A1"]
modes = 2
[[cases]]
name = "c2"
actuators = ["A1", "A2"]
modes = 3
[maneuver]
case = "c1"
horizon = 2.0
[verification]
case = "c2"
{extra}'''
    path = folder / NAME
    path.write_text(text, encoding="utf-8")
    return path


def damage_row(b, kind: str, i: int, j: int, *, n_a: int = 0, rng=None) -> None:
    """Make row i of the participations ``b`` one of the scorer's degenerate cases, in place:
    ``zero``, ``dup`` (= row j), ``opp`` (= −row j), ``blind`` (zero in the first n_a modes),
    ``tiny`` (1e-6 × row j), ``triple`` (3 × row j) or ``int`` (small integers: exact ties)."""
    if kind == "zero":
        b[i] = 0.0
    elif kind == "dup":
        b[i] = b[j]
    elif kind == "opp":
        b[i] = -b[j]
    elif kind == "blind":
        b[i, :n_a] = 0.0
    elif kind == "tiny":
        b[i] = 1e-6 * b[j]
    elif kind == "triple":
        b[i] = 3.0 * b[j]
    elif kind == "int":
        b[i] = rng.integers(-2, 3, b.shape[1])
    else:
        raise ValueError(kind)


def dense_omega2(model) -> np.ndarray:
    """ω² of the dense reduced M, K with the massless DOFs condensed statically (an independent route to
    cmsoc.modal: scipy's eigh on the condensed pencil)."""
    import scipy.linalg as sl

    K, M = model.stiffness.toarray(), model.mass.toarray()
    s = model.massless
    m = np.setdiff1d(np.arange(model.n_dof), s)
    if len(s):
        K = K[np.ix_(m, m)] - K[np.ix_(m, s)] @ np.linalg.solve(K[np.ix_(s, s)], K[np.ix_(s, m)])
    return sl.eigh(K, M[np.ix_(m, m)], eigvals_only=True)
