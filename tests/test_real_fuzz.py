"""Seeded fuzz of the command line over every model format, every subcommand, option and path
mutations and config mutations (the breadth the fuzz report of test_fuzz.py asked for), with the mutation
classes of issue #34.

Nine models, each built once per module (when first used): the spring chain of ``helpers.chain_model`` as Matrix Market
with a ``node,dof`` map, as ``.npz``, as Abaqus ``*MATRIX GENERATE`` files, as a Nastran DMIG punch
with a scalar point and as Harwell–Boeing with an ANSYS mapping file; the thesis frame exported and
imported (``nodes.csv``, ``elements.csv``); the OpenSees portal frame (explicit nodes and elements, ties,
massless members, directional masses); the lumped gantry; a small frame3d from keypoints and lines
(written in inline tables).
One ``random.Random(SEED)`` draws (model, command, mutation) for every run of :func:`plan`: every
(model, command) pair, every value of every option, config and file mutation, then draws weighted toward
the cheap commands.  Each run is in process (``helpers.run_cli``) in a folder of its own, with ``TMPDIR``
pointed at a folder that must stay empty.

The mutations of issue #34: a config that is not UTF-8 text (latin-1 and cp1252 bytes, NUL, ESC, a lone
surrogate, random bytes, UTF-16, a byte-order mark) and model files with a latin-1 byte or a NUL in a line;
5,000-digit integers in the config and as option values; empty keys and empty strings; [search] with a huge
check_top over [[scenarios]] (robust = "worst"), decide = "cost", near_optimal with large ε; tiny maneuver
horizons (in [maneuver] and --horizon); tiny effort weights; ``--workers`` above the search's one group;
outputs (--out, --plots, the checkpoint of --resume) that are dangling symbolic links, a link out of the
run's folder and a link to itself.

The contract checked on every run: exit 0 or 2, never a traceback or "internal error"; exit 2 prints one
``error:`` line of at most 400 characters naming the config file (after any plausibility ``warning:`` lines,
which name it too), without an empty part in the field it names, control characters or Python's own words
(an exception's name, "codec can't decode"), and nothing on stdout; ``--json`` with exit 0 prints one JSON
object without NaN, with no negative cost or peak force (``search``: every group's n_evaluated ≤ n_sets,
and in a robust search no set's worst-case κ below its nominal κ);
nothing written outside the run's folder, nothing left in $TMPDIR, no temporary ``.*.old`` / ``.*.new``
(or other hidden) leftovers, every link stays the link it was and no dangling link's target is created, an
existing file named as an output folder is kept; every run ends within RUN_BUDGET (the hang guard: a run
still going then is interrupted and reported).  Violations found in the tool are listed in :data:`KNOWN`,
each with a run that must still show it (a strict xfail), so a fix shows up as a failure that asks for the
entry to be removed.  Two causes found by this fuzz run in a process of their own (what an in-process run
could not survive while they failed): a NUL byte in a Matrix Market file (it crashed scipy's reader) and a
search with 64 local workers (it hung).  A search on an unreachable Dask scheduler, with a connect budget of
1 s, is a test of its own.
"""

from __future__ import annotations

import dataclasses
import os
import random
import re
import shutil
import tempfile
import unicodedata
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from helpers import CONFIGS, DATA, NAME, ROOT, chain_model, parse_json, run_cli

SEED = 20240611
N_RUNS = 500
COMMANDS = ("modes", "structural", "control", "verify", "maneuver", "export", "search")
# after the runs that cover every (model, command) and every mutation value, the draws favour the commands
# that cost milliseconds: a maneuver's collocation check costs 0.1-0.3 s, a search's report figure 0.5 s
WEIGHTS = {"modes": 4, "structural": 4, "control": 3, "verify": 3, "maneuver": 1, "export": 4, "search": 0}


# -- the models ---------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Model:
    """A model of the fuzz: its folder (matrix and CSV files, copied into every run's folder) and its
    config text (written there as helpers.NAME)."""

    name: str
    folder: Path
    text: str


# the files a file mutation may damage, and the models without a mesh (their `modes --plots` writes no
# figure: the only --plots runs allowed to succeed, since a figure costs 0.3-0.7 s)
FILES = {"mtx": ("M.mtx", "K.mtx", "dofs.csv"), "npz": ("M.npz", "K.npz", "dofs.csv"),
         "abaqus": ("job_MASS1.mtx", "job_STIF1.mtx"), "dmig": ("model.pch",),
         "hb": ("M.hb", "K.hb", "K.MAPPING"),
         "imported": ("M.mtx", "K.mtx", "dofs.csv", "nodes.csv", "elements.csv"),
         "portal": (), "gantry": (), "frame3d": ()}
NO_MESH = ("mtx", "npz", "abaqus", "dmig", "hb", "gantry")
MODELS = tuple(FILES)
CASES = {**{m: ("c1", "c2", "s") for m in MODELS if m != "gantry"}, "gantry": ("caseA", "caseB", "caseC", "caseD")}

# The study of every model but the gantry is helpers.chain_model's (actuators A1 and A2 on two DOFs, cases
# c1 and c2, [maneuver] and [verification]) with the model's own actuators, a case s and a small [search].
CHAIN_N = 4
CHAIN_K = 100.0 * (2 * np.eye(CHAIN_N) - np.eye(CHAIN_N, k=1) - np.eye(CHAIN_N, k=-1))      # chain_model's
CHAIN_M = np.eye(CHAIN_N)
CHAIN_DOFS = tuple((str(i + 1), "ux") for i in range(CHAIN_N))          # nodes 1..4, ux: labels "1.ux", ...
DMIG_DOFS = CHAIN_DOFS[:-1] + (("104", "s"),)                           # the last DOF a scalar point "104.s"
CASE_S = '''
[[cases]]
name = "s"
actuators = ["{actuator}"]
modes = 2
initial_modal = [0.01, 0.0]
'''
SEARCH = '''[search]
candidates = {candidates}
modes = 2
actuators = [1]
top = 1
case = "{case}"
'''                                      # small: one group (n_m = 2, n_a = 1), one set checked


def study(folder: Path, dofs: tuple[str, str], actuators: str = "", candidates: str = '["A1", "A2"]',
          matrices: bool = False) -> str:
    """helpers.chain_model's config text after [model], its actuators A1 and A2 (and outputs) at ``dofs``,
    ``actuators`` added, a case s (of the first of them), a SEARCH over ``candidates``, a small collocation
    grid and a coarser verification step; with ``matrices`` its K.mtx and M.mtx are left in ``folder``."""
    scratch = folder / "chain_model"
    extra = CASE_S.format(actuator=actuators.partition(" ")[0] or "A1") + SEARCH.format(candidates=candidates, case="s")
    text = chain_model(scratch, n=CHAIN_N, extra=extra).read_text(encoding="utf-8")
    for name in ("K.mtx", "M.mtx") if matrices else ():
        (scratch / name).rename(folder / name)
    shutil.rmtree(scratch)
    body = text[text.index("[actuators]"):]
    for old, new in (("horizon = 2.0\n", "horizon = 2.0\nnodes = 4\n"),
                     ('[verification]\ncase = "c2"\n', '[verification]\ncase = "c2"\ndt = 1e-3\n'),
                     ('"d0"', f'"{dofs[0]}"'), (f'"d{CHAIN_N - 1}"', f'"{dofs[1]}"'),
                     ("[actuators]\n", f"[actuators]\n{actuators}")):
        body = body.replace(old, new)
    return body


def _chain_study(folder: Path, dofs=CHAIN_DOFS, matrices: bool = False) -> str:
    return study(folder, (".".join(dofs[0]), ".".join(dofs[-1])), matrices=matrices)


def _matrices_config(name: str, keys: str, body: str) -> str:
    return f'title = "spring chain ({name})"\n[model]\ntype = "matrices"\n{keys}\n{body}'


def _dof_map(folder: Path, dofs) -> None:
    (folder / "dofs.csv").write_text("node,dof\n" + "".join(f"{n},{d}\n" for n, d in dofs), encoding="utf-8")


def build_mtx(folder: Path) -> str:
    body = _chain_study(folder, matrices=True)
    _dof_map(folder, CHAIN_DOFS)
    return _matrices_config("Matrix Market", 'mass = "M.mtx"\nstiffness = "K.mtx"\ndofs = "dofs.csv"', body)


def build_npz(folder: Path) -> str:
    import scipy.sparse as sp
    sp.save_npz(folder / "K.npz", sp.csr_matrix(CHAIN_K))
    sp.save_npz(folder / "M.npz", sp.csr_matrix(CHAIN_M))
    _dof_map(folder, CHAIN_DOFS)
    return _matrices_config("npz", 'format = "npz"\nmass = "M.npz"\nstiffness = "K.npz"\ndofs = "dofs.csv"',
                            _chain_study(folder))


def build_abaqus(folder: Path) -> str:
    for fname, A in (("job_STIF1.mtx", CHAIN_K), ("job_MASS1.mtx", CHAIN_M)):      # one triangle, dof 1 = ux
        lines = [f"{i + 1}, 1, {j + 1}, 1, {float(A[i, j])!r}\n"
                 for i in range(CHAIN_N) for j in range(i + 1) if A[i, j]]
        (folder / fname).write_text("** *MATRIX GENERATE, lower triangle\n" + "".join(lines), encoding="utf-8")
    return _matrices_config("Abaqus", 'mass = "job_MASS1.mtx"\nstiffness = "job_STIF1.mtx"', _chain_study(folder))


def build_dmig(folder: Path) -> str:
    import pandas as pd
    from pyyeti.nastran import bulk
    idx = pd.MultiIndex.from_tuples([(int(n), 0 if d == "s" else 1) for n, d in DMIG_DOFS])   # 0: a scalar point
    bulk.wtdmig(str(folder / "model.pch"), {"KAAX": pd.DataFrame(CHAIN_K, index=idx, columns=idx),
                                             "MAAX": pd.DataFrame(CHAIN_M, index=idx, columns=idx)})
    return _matrices_config("DMIG", 'format = "nastran_dmig"\nmass = "model.pch"\nstiffness = "model.pch"',
                            _chain_study(folder, DMIG_DOFS))


def build_hb(folder: Path) -> str:
    import scipy.io
    import scipy.sparse as sp
    scipy.io.hb_write(str(folder / "K.hb"), sp.csc_matrix(CHAIN_K))
    scipy.io.hb_write(str(folder / "M.hb"), sp.csc_matrix(CHAIN_M))
    (folder / "K.MAPPING").write_text("Matrix Eqn   Node   DOF\n" + "".join(
        f"{i + 1:7d} {node:>7}     UX\n" for i, (node, _) in enumerate(CHAIN_DOFS)), encoding="utf-8")
    return _matrices_config("Harwell-Boeing", 'format = "harwell_boeing"\nmass = "M.hb"\nstiffness = "K.hb"\n'
                                              'dofs = "K.MAPPING"', _chain_study(folder))


def build_imported(folder: Path) -> str:
    """`cmsoc-place export configs/frame.toml` (M.mtx, K.mtx, dofs.csv, nodes.csv, elements.csv and model.toml,
    whose [model] table is used), with a member actuator and a search over the members."""
    import contextlib
    import io

    from cmsoc.cli import main
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["export", str(CONFIGS / "frame.toml"), "--out", str(folder)])
    assert code == 0, err.getvalue()
    text = (folder / "model.toml").read_text(encoding="utf-8")
    (folder / "model.toml").unlink()
    return f'title = "frame, exported and imported"\n{text}' + study(
        folder, ("27.ux", "7.ux"), "F2 = { between = [7, 13] }\n", '"members"')


def build_portal(folder: Path) -> str:
    """tests/data/real/portal_frame2d.toml (explicit nodes and elements, ties, massless members, masses
    in ux only) with a brace and a point force."""
    return (DATA / "real" / "portal_frame2d.toml").read_text(encoding="utf-8") + study(
        folder, ("23.ux", "14.ux"), "Br = { between = [4, 8] }\nN = { node = 14, direction = [1.0, 0.0] }\n",
        '["A1", "Br", "N"]')


FRAME3D = '''title = "An L of two rods with a tip mass, in inline tables"
lines = [{ from = "a", to = "b", section = "rod", divisions = 3 },
         { from = "b", to = "c", section = "rod", divisions = 2 }]
supports = [{ nodes = ["a"] }]
point_masses = [{ node = "c", mass = 2.0, inertia = [0.001, 0.001, 0.001] }]
[model]
type = "frame3d"
[materials]
steel = { E = 2.1e11, density = 7850.0, nu = 0.3 }
[sections]
rod = { material = "steel", diameter = 0.02 }
[keypoints]
a = [0.0, 0.0, 0.0]
b = [0.0, 0.0, 1.0]
c = [0.8, 0.0, 1.0]
[modes]
count = 4
'''


def build_frame3d(folder: Path) -> str:
    return FRAME3D + study(folder, ("c.ux", "c.uy"), 'X = { node = "c", direction = [1.0, 0.0, 0.0] }\n'
                                                    'D = { between = ["a", "c"] }\n', '"members"')


GANTRY = '''
[verification]
case = "caseB"
dt = 1e-3
t_end = 1.0
''' + SEARCH.format(candidates='["Fa", "Fd"]', case="caseB")


def build_gantry(folder: Path) -> str:
    """configs/gantry.toml (lumped) with a verification and a search over its two actuators."""
    text = (CONFIGS / "gantry.toml").read_text(encoding="utf-8")
    return text.replace("force_limit = 2.0", "nodes = 4\nforce_limit = 2.0", 1) + GANTRY


BUILDERS = {"mtx": build_mtx, "npz": build_npz, "abaqus": build_abaqus, "dmig": build_dmig, "hb": build_hb,
            "imported": build_imported, "portal": build_portal, "gantry": build_gantry, "frame3d": build_frame3d}


def _build(name: str, folder: Path) -> str:
    """Write model ``name``'s files into ``folder`` (created); its config text."""
    if name != "imported":                      # export creates its folder
        folder.mkdir(parents=True)
    return BUILDERS[name](folder)


class Models(dict):
    """The models by name, each built in a folder of its own below ``base`` when first asked for."""

    def __init__(self, base: Path):
        super().__init__()
        self.base = base

    def __missing__(self, name: str) -> Model:
        self[name] = Model(name, self.base / name, _build(name, self.base / name))
        return self[name]


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Models:
    return Models(tmp_path_factory.mktemp("real_fuzz_models"))


# -- the plan: one seeded draw of (model, command, mutation) per run ----------------------------------
# the option mutations of each command (kind = the option's name, without its dashes)
OPTION_KINDS = {
    "modes": ("count", "plots"),
    "structural": ("case",),
    "control": ("case", "plots", "t-end", "route"),
    "verify": ("case", "plots", "dt", "t-end", "load-step", "method", "modes"),
    "maneuver": ("case", "plots", "horizon", "method"),
    "export": ("out",),
    "search": ("out", "method", "top", "time-limit", "resume", "scheduler", "workers"),
}
OPTION_KINDS_ALL = tuple(dict.fromkeys(k for c in COMMANDS for k in OPTION_KINDS[c]))
CONFIG_KINDS = ("none", "huge", "tiny", "bigint", "longstr", "emptykey", "emptystr", "unknownkey", "bytes",
                "searchkeys", "tinyhorizon", "tinyweights")
FILE_KINDS = ("missing", "garbage", "truncated", "folder", "nonutf8", "nul")
# the config mutations that only one stage reads (the others load the file and ignore the value)
CONFIG_COMMANDS = {"searchkeys": ("search",), "tinyhorizon": ("maneuver",),
                   "tinyweights": ("control", "maneuver")}   # (verify and search: control's stage again)
METHODS = {"verify": ("modal", "newmark", "euler"), "maneuver": ("exact", "collocation", "qp", "shooting"),
           "search": ("auto", "exhaustive", "branch_and_bound", "local", "genetic")}
# Output targets: "link" is a link to a folder; "dangling" a link to does/not/exist, "up" a dangling link to
# a folder beside the run's, "loop" a link to itself: none of their targets may be created (made by execute).
TARGETS = ("", "/dev/null/x", "a" * 300, "afile", "afile/sub", "new/deeper/out", "link",
           "dangling", "dangling/sub", "up", "loop")
WRITTEN = ("new/deeper/out", "link")        # targets that can be written: --plots only where no figure is drawn
LINKS = {"link": "real", "dangling": "does/not/exist", "up": "../{run}.outside/out", "loop": "loop"}
BIG = "9" * 5000                # 5,000 digits: beyond Python's 4,300-digit limit of int(str)
COUNTS = (0, -1, 10 ** 6, "x", "9" * 400, BIG, 2)
STEPS = (0, -1, 1e-12, 1e12, "nan", 0.05)
# [search] keys added (and with "scen": robust = "worst" over one [[scenarios]] of the model, see SCALE):
# a huge check_top over scenarios, decide = "cost", near_optimal with large epsilons
SEARCH_KEYS = {"scen*top": 'robust = "worst"\ncheck_top = 1000000',
               "scen*bigtop": f'robust = "worst"\ncheck_top = {BIG}',
               "decide=cost": 'decide = "cost"\ncheck_top = 1000000',
               "near=1e6": "near_optimal = 1e6\nnear_optimal_max = 1000000",
               "near=1e150": "near_optimal = 1e150", "near=1e300": "near_optimal = 1e300",
               "near*bnb": 'near_optimal = 1000.0\nmethod = "branch_and_bound"',
               # bundles, regions and spacing (issue 32): tiny and huge spacings, regions of unknown
               # candidates or of a 5,000-digit count, node bundles on candidates that are not point forces
               "md=tiny": "min_distance = 1e-150", "md=huge": "min_distance = 1e6",
               "md*bnb": 'min_distance = 1e6\nmethod = "branch_and_bound"',
               "region=nope": 'regions = [{ name = "r", candidates = ["nope"], max = 1 }]',
               "region=big": f'regions = [{{ name = "r", candidates = ["nope"], exact = {BIG} }}]',
               "bundles": 'bundles = "node"'}
SCALE = {"portal": '"materials.steel.E" = 1.05', "frame3d": '"materials.steel.E" = 1.05', "gantry": '"mass" = 1.1'}
# the bytes a "bytes" mutation puts into a string of the config (cp1252: into a comment); binary, utf16 and
# bom replace or prefix the whole file
BYTES = {"latin1": "café".encode("latin-1"), "cp1252": "\u201cquoted\u201d".encode("cp1252"), "nul": b"\x00",
         "esc": b"\x1b[31m", "surrogate": b"\xed\xa0\x80"}
VALUES = {"count": COUNTS, "modes": COUNTS, "top": (0, -1, "x", 10 ** 6, BIG),   # --top: a report each success
          "case": ("nope", "", "c" * 500),                                          # and the model's CASES
          "t-end": STEPS, "dt": STEPS, "load-step": STEPS, "time-limit": (0, -1, "nan", 1e-12),
          "horizon": (1e-9, 2e-8, 1e-6, -1, 0.5),                                   # 1e9: below
          "route": ("riccati", "operator", "newton"), "plots": TARGETS, "out": TARGETS,
          "resume": ("bytes", "empty", "npz", "file", "dangling"),
          "scheduler": ("tcp://", "tls://x:1", "ucx://x:1", "tcp://x:99999"),
          "workers": (0, -1, 2, BIG),            # 2: more local workers than the search's one group (and 2-3 sets)
          "huge": ("1e300", "-1e300", "1e12"), "tiny": ("1e-300", "1e-12"),
          "bigint": (BIG, "-" + BIG, BIG + ".5", "1" + "0" * 4300),
          "longstr": ("x" * 5000,), "emptystr": ("",), "emptykey": ('"" = 1', '"" = { "" = 1 }', '[""]'),
          "unknownkey": ("colour = 1",), "none": (None,),
          "bytes": tuple(BYTES) + ("binary", "utf16", "bom"), "searchkeys": tuple(SEARCH_KEYS),
          "tinyhorizon": ("2e-8", "1e-6", "1e-3"),                                # [maneuver] horizon
          "tinyweights": ("1e-150", "1e-100", "1e-60", "1e-30", "1e-20")}         # the effort weight (gantry: R)
# (effort = 1e-12 is solved, with poles near 1e7 s⁻¹: control then costs 1-2 s on the chain, a fuzz run too many)
# --horizon 1e9 costs 3 s on seven of the models, 24 s on the gantry and 49 s on the frame3d: not in the
# plan (the long-horizon regression is tests/test_real_inputs.py::test_long_horizon_maneuver_has_no_closed_form).  --horizon 1e-9 costs
# IPOPT 1-3 s: covered once, not drawn again.
# --workers 2 starts a local Dask cluster (1-3 s): covered once too.
COSTLY = (("horizon", 1e-9), ("workers", 2))
PER_COMMAND = ("out", "t-end", "tinyweights")   # every value once per command it applies to; the others once
FAMILIES = {"option": 5, "config": 4, "file": 2}     # weights of the random draws' mutation families


@dataclasses.dataclass(frozen=True)
class Run:
    """One run of the plan: ``value`` is the option's value or the replacement text (None: a file
    mutation, or none); ``where`` in [0, 1) picks the occurrence, the file or the option it applies to."""

    index: int
    model: str
    command: str
    kind: str
    value: object
    where: float
    as_json: bool
    quiet: bool

    @property
    def label(self) -> str:
        """kind=value (long values shortened), as the messages and :data:`KNOWN` name the mutation."""
        v = self.value if not isinstance(self.value, str) or len(self.value) <= 12 else \
            f"{self.value[:3]}*{len(self.value)}"
        return f"{self.kind}={v}" if self.value is not None else self.kind


def family(kind: str) -> str:
    return "config" if kind in CONFIG_KINDS else "file" if kind in FILE_KINDS else "option"


def universe(kind: str) -> tuple:
    """Every value of ``kind``, on any model and command."""
    if kind == "method":
        return tuple(v for c in METHODS for v in METHODS[c])
    if kind == "case":
        return VALUES["case"] + tuple(dict.fromkeys(v for m in MODELS for v in CASES[m]))
    return VALUES.get(kind, (None,))


def applies(model: str, command: str, kind: str, value) -> bool:
    """Whether mutation (kind, value) can be tried on ``model`` with ``command`` (and is not too slow)."""
    if family(kind) == "option" and kind not in OPTION_KINDS[command] or family(kind) == "file" and not FILES[model]:
        return False
    if command not in CONFIG_COMMANDS.get(kind, (command,)):
        return False
    if kind == "method":
        return value in METHODS.get(command, ())
    if kind == "case":
        return value in VALUES["case"] + CASES[model]
    if kind == "plots" and value in WRITTEN:
        return command == "modes" and model in NO_MESH
    return True


def weight(model: str, command: str) -> float:
    """How often a coverage run goes to (model, command): by WEIGHTS, a search only where nothing else
    will do, and then rather on a model without a structure figure in its report."""
    w = WEIGHTS[command] or 0.01
    return w if command != "search" or model in NO_MESH else w / 10


def plan(n: int = N_RUNS, seed: int = SEED) -> list[Run]:
    """Every (model, command) once, every value of every mutation once (PER_COMMAND: once per command),
    in seeded order, on seeded models and commands (a search where only a search will do); then seeded
    draws (the commands by WEIGHTS, the mutation families by FAMILIES, the COSTLY values left out).
    --json half of the time, --quiet (search) half of it."""
    rng = random.Random(seed)
    pairs = [(m, c) for m in MODELS for c in COMMANDS]
    every = [(k, v) for k in OPTION_KINDS_ALL + CONFIG_KINDS + FILE_KINDS for v in universe(k)]

    def draw(model, command, kind=None, value=None):
        if kind is None:
            options = [k for k in OPTION_KINDS_ALL + CONFIG_KINDS + FILE_KINDS
                       if any(applies(model, command, k, v) and (k, v) not in COSTLY for v in universe(k))]
            fams = sorted({family(k) for k in options})
            fam = rng.choices(fams, [FAMILIES[f] for f in fams])[0]
            kind = rng.choice([k for k in options if family(k) == fam])
            value = rng.choice([v for v in universe(kind)
                                if applies(model, command, kind, v) and (kind, v) not in COSTLY])
        return model, command, kind, value

    todo = [draw(m, c) for m, c in pairs]
    for kind, value in every:
        fit = [p for p in pairs if applies(*p, kind, value)]
        for command in sorted({c for _, c in fit}) if kind in PER_COMMAND else [None]:
            some = [p for p in fit if command in (None, p[1])]
            todo.append(draw(*rng.choices(some, [weight(*p) for p in some])[0], kind, value))
    rng.shuffle(todo)
    while len(todo) < n:
        todo.append(draw(rng.choice(MODELS), rng.choices(COMMANDS, [WEIGHTS[c] for c in COMMANDS])[0]))
    return [Run(k, *t, rng.random(), rng.random() < 0.5, rng.random() < 0.5) for k, t in enumerate(todo)]


# -- applying a mutation ------------------------------------------------------------------------------
NUMBER = re.compile(r"(?<=[=\[,])(\s*)([-+]?\d[\d_]*(?:\.\d+)?(?:[eE][-+]?\d+)?)(?=\s*[,\]}#\n])")
STRING = re.compile(r'"([^"\n]*)"')
HEADER = re.compile(r"^\[.*$", re.MULTILINE)
HORIZON = re.compile(r"(\[maneuver\]\n(?:[^\[\n]*\n)*?horizon = )([^\s#]+)")


def _pick(matches: list, where: float):
    return matches[int(where * len(matches))]


def mutate_text(text: str, run: Run) -> tuple[str, str]:
    """The config text with ``run``'s config mutation applied, and what was changed."""
    if run.kind == "none":
        return text, "none"
    if run.kind in ("emptykey", "unknownkey"):
        at = _pick([0] + [m.end() + 1 for m in HEADER.finditer(text)], run.where)
        after = text[:at].rstrip("\n").rsplit("\n", 1)[-1] if at else "(top)"
        return text[:at] + f"{run.value}\n" + text[at:], f"{run.value!r} inserted after {after!r}"
    if run.kind in ("longstr", "emptystr"):
        m = _pick(list(STRING.finditer(text)), run.where)
        return text[:m.start(1)] + run.value + text[m.end(1):], f"string {m.group(0)!r} -> {len(run.value)} x's" \
            if run.value else f"string {m.group(0)!r} -> \"\""
    if run.kind == "searchkeys":
        scale = SCALE.get(run.model, '"stiffness" = 1.1')          # matrices models
        scenario = f'\n[[scenarios]]\nname = "perturbed"\nscale = {{ {scale} }}\n'
        added = SEARCH_KEYS[run.value]
        text = text.replace("[search]\n", f"[search]\n{added}\n", 1)
        return text + (scenario if run.value.startswith("scen") else ""), f"[search] {added!r}" + (
            f" and {scenario.strip()!r}" if run.value.startswith("scen") else "")
    if run.kind == "tinyhorizon":
        return HORIZON.sub(lambda m: m.group(1) + run.value, text, count=1), f"[maneuver] horizon = {run.value}"
    if run.kind == "tinyweights":
        if "R = [1.0, 1.0]" in text:                    # the gantry's cases give Qd, Qv and R
            return text.replace("R = [1.0, 1.0]", f"R = [{run.value}, {run.value}]"), f"every R = [{run.value}, ...]"
        weights = f"weights = {{ potential = 1.0, kinetic = 1.0, effort = {run.value} }}"
        return text.replace("[control]\n", f"[control]\n{weights}\n", 1), f"[control] {weights}"
    m = _pick(list(NUMBER.finditer(text)), run.where)
    line = text.count("\n", 0, m.start()) + 1
    new = run.value if len(run.value) < 20 else f"{run.value[0]}*{len(run.value)}"
    return text[:m.start(2)] + run.value + text[m.end(2):], f"line {line}: number {m.group(2)} -> {new}"


def mutate_bytes(text: str, run: Run) -> tuple[bytes, str]:
    """The config's bytes with ``run``'s "bytes" mutation (a file that is not UTF-8 text), and what was done."""
    data = text.encode("utf-8")
    if run.value == "binary":
        return random.Random(run.index).randbytes(300), "300 random bytes"
    if run.value == "utf16":
        return text.encode("utf-16"), "the config in UTF-16 (with its byte-order mark)"
    if run.value == "bom":
        return b"\xef\xbb\xbf" + data, "a UTF-8 byte-order mark first"
    if run.value == "cp1252":                   # a Windows editor's curly quotes in a comment after a header
        m = _pick(list(HEADER.finditer(text)), run.where)
        at = len(text[:m.end() + 1].encode("utf-8"))
        return data[:at] + b"# " + BYTES["cp1252"] + b"\n" + data[at:], f"a cp1252 comment after {m.group(0)!r}"
    m = _pick(list(STRING.finditer(text)), run.where)
    at = len(text[:m.start(1)].encode("utf-8"))
    return data[:at] + BYTES[run.value] + data[at:], f"{BYTES[run.value]!r} put into string {m.group(0)!r}"


# File mutations an in-process run could not survive (a crash of a library): none since a NUL byte in a Matrix
# Market file, which crashed scipy 1.17's reader on signal 11, is refused before it is read
# (test_a_nul_byte_in_a_matrix_market_file).
CRASHES: set = set()


def mutate_file(folder: Path, run: Run) -> str:
    """Damage one of the model's files in the run's copy; what was done."""
    name = _pick([f for f in FILES[run.model] if (run.kind, f) not in CRASHES], run.where)
    path = folder / name
    data = path.read_bytes()
    path.unlink()
    if run.kind in ("nonutf8", "nul"):          # a latin-1 "é" or a NUL byte in the middle of one line
        lines = data.split(b"\n")
        k = _pick(range(len(lines)), run.where * len(FILES[run.model]) % 1)
        half = len(lines[k]) // 2
        lines[k] = lines[k][:half] + (b"\xe9" if run.kind == "nonutf8" else b"\x00") + lines[k][half:]
        path.write_bytes(b"\n".join(lines))
        return f"{name}, line {k + 1}: {run.kind}"
    if run.kind == "garbage":
        path.write_bytes(random.Random(run.index).randbytes(300))
    elif run.kind == "truncated":
        path.write_bytes(data[:len(data) // 2])
    elif run.kind == "folder":
        path.mkdir()
    return f"{name}: {run.kind}"


def _resume(folder: Path, out: Path, variant: str) -> str:
    """A garbage checkpoint where `search --resume` looks for it (beside the report folder ``out``)."""
    ck = folder / out.parent / f".{out.name}.checkpoint"
    ck.parent.mkdir(parents=True, exist_ok=True)
    if variant == "dangling":
        ck.symlink_to("gone.checkpoint")
        return f"{ck.name} a link to gone.checkpoint, which does not exist"
    if variant == "file":
        ck.write_bytes(b"not a folder\n")
        return f"{ck.name} a file"
    ck.mkdir()
    path = ck / "checkpoint_nm2_na1.npz"
    if variant == "npz":
        np.savez(path, meta=np.zeros(3))
    else:
        path.write_bytes(b"" if variant == "empty" else random.Random(7).randbytes(400))
    return f"{ck.name}/{path.name}: {variant}"


def arguments(run: Run, folder: Path) -> tuple[list[str], str]:
    """The command line of ``run`` (its config is NAME in ``folder``, the working folder) and its option
    mutation, after preparing what that needs in ``folder``."""
    argv = [run.command, NAME] + (["--json"] if run.as_json else [])
    out = Path("report") if run.where < 0.5 else Path("reports") / Path(NAME).stem      # given, or the default
    if run.command == "export" and run.kind != "out":
        argv += ["--out", "exported"]
    if run.command == "search":
        argv += ["--quiet"] if run.quiet else []
        argv += ["--out", str(out)] if run.kind != "out" and run.where < 0.5 else []
    if run.kind not in OPTION_KINDS[run.command]:
        return argv, ""
    if run.kind == "resume":
        return argv + ["--resume"], f"--resume, {_resume(folder, out, run.value)}"
    argv += [f"--{run.kind}", str(run.value)] + (["--workers", "1"] if run.kind == "scheduler" else [])
    text = str(run.value)
    return argv, f"--{run.kind} {text[:40]}{'...' if len(text) > 40 else ''}"


# -- the contract -------------------------------------------------------------------------------------
def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime) of every file below ``folder``, and the folders."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for n in dirs + files:
            p = Path(root, n)
            st = p.lstat()
            out[str(p.relative_to(folder))] = (st.st_size, st.st_mtime_ns) if n in files else (-1, 0)
    return out


def _repository() -> dict[str, object]:
    """What a stray write into the repository would change: the names at the top and in configs/,
    reports/ and tests/data/, and the configs' and data files' times."""
    places = (ROOT, CONFIGS, ROOT / "reports", DATA, DATA / "real", DATA / "import")
    names = {str(d): sorted(p.name for p in d.iterdir() if p.name != "__pycache__") for d in places}
    times = {str(p): p.stat().st_mtime_ns for d in places[1:] for p in d.iterdir() if p.is_file()}
    return {"names": names, "times": times}


@dataclasses.dataclass
class Guard:
    """What must not change while the runs go on: the models' folder, the test folder (only the run
    folders in runs/ and an empty TMPDIR), the repository."""

    models: Path
    base: Path
    runs: Path
    tmpdir: Path

    def __post_init__(self):
        self.model_files, self.repo = _tree(self.models), _repository()

    def check(self, done: set[str], models: bool = False) -> list[str]:
        """What a run wrote where it should not (``models``: the models' folder too, a walk of it)."""
        why = []
        left = sorted(os.listdir(self.tmpdir))
        if left:
            why.append(f"left in $TMPDIR: {left[:5]}")
            shutil.rmtree(self.tmpdir)              # the next run starts from an empty one again
            self.tmpdir.mkdir()
        if models and _tree(self.models) != self.model_files:
            why.append("the models' folder changed")
            self.model_files = _tree(self.models)
        if set(os.listdir(self.runs)) != done or set(os.listdir(self.base)) != {"runs", "TMPDIR"}:
            why.append(f"written outside the run folder: {sorted(set(os.listdir(self.runs)) - done)} "
                       f"{sorted(set(os.listdir(self.base)) - {'runs', 'TMPDIR'})}")
        repo = _repository()
        if repo != self.repo:
            why.append("written into the repository")
            self.repo = repo
        return why


def _hidden(folder: Path) -> set[str]:
    """The hidden entries below ``folder`` (temporary files and folders), checkpoints left aside."""
    return {k for k in _tree(folder) if any(part.startswith(".") and not part.endswith(".checkpoint")
                                            for part in Path(k).parts)}


LONG_LINE = ": 'error: ' and a message cut at 400"        # how contract() words a KNOWN violation
# A run's time budget, the hang guard: issue #34's "a clear exit 2 (or a result) within 30 s".  The slowest
# planned runs (IPOPT at --horizon 1e-9, a search on a local Dask cluster) take 1-3 s on an idle 2-core machine
# and were measured at 10 s on one with a load of 11-18.  A run still going at the budget is interrupted
# (SIGALRM: where Python code runs next) and reported.
RUN_BUDGET = 30.0
# Python's own words in an error line: the message is the interpreter's, not one in the user's terms
PYTHON_WORDS = re.compile(r"codec can't (?:de|en)code|not supported between instances of|object has no attribute|"
                          r"invalid literal for|object is not (?:subscriptable|iterable|callable)|NoneType|"
                          r"\b[A-Z][A-Za-z]*(?:Error|Exception)\b")


class OverBudget(BaseException):
    """Raised into a run at RUN_BUDGET (a BaseException: the CLI's last line of defence does not catch it)."""


def timed_cli(capsys, argv: list[str]) -> tuple[int | None, str, str, float]:
    """``helpers.run_cli`` under the hang guard: (status, or None when interrupted at RUN_BUDGET; stdout;
    stderr; seconds).  Without SIGALRM (another OS, not the main thread) the time is only measured."""
    import signal
    import threading
    import time

    guard = hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()

    def alarm(signum, frame):
        raise OverBudget(f"over {RUN_BUDGET} s")

    old = signal.signal(signal.SIGALRM, alarm) if guard else None
    if guard:
        signal.setitimer(signal.ITIMER_REAL, RUN_BUDGET)
    t0 = time.monotonic()
    try:
        code, out, err = run_cli(capsys, *argv)
    except OverBudget:
        cap = capsys.readouterr()
        code, out, err = None, cap.out, cap.err
    finally:
        if guard:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)
    return code, out, err, time.monotonic() - t0


def _links(folder: Path) -> dict[str, tuple[str, bool]]:
    """The symbolic links in ``folder`` and in its reports/ (where execute and _resume make them): each
    one's target and whether that exists."""
    places = [p for p in (folder, folder / "reports") if p.is_dir() and not p.is_symlink()]
    return {str(p.relative_to(folder)): (os.readlink(p), p.exists())
            for place in places for p in place.iterdir() if p.is_symlink()}


def _field(line: str) -> str | None:
    """The field an error line names after the file (``error: FILE: FIELD: message``), if it names one."""
    rest = line[len(f"error: {NAME}: "):] if line.startswith(f"error: {NAME}: ") else ""
    field, sep, _ = rest.partition(": ")
    return field if sep and " " not in field else None


def _negative(doc, path: str = "") -> list[str]:
    """The costs and peak forces below 0 in a JSON document (both are non-negative by definition: J is an
    integral of a positive semi-definite form, a peak an absolute value)."""
    if isinstance(doc, list):
        return [w for i, v in enumerate(doc) for w in _negative(v, f"{path}[{i}]")]
    if not isinstance(doc, dict):
        return []
    bad = [f"{path}.{k} = {v:.4g}" for k, v in doc.items()
           if k in ("cost", "peak_force") and isinstance(v, (int, float)) and v < 0]
    bad += [f"{path}.{k}.{a} = {v:.4g}" for k, d in doc.items() if k == "peak_forces" and isinstance(d, dict)
            for a, v in d.items() if isinstance(v, (int, float)) and v < 0]
    return bad + [w for k, v in doc.items() for w in _negative(v, f"{path}.{k}")]


ROBUST_RTOL = 1e-9     # κ of one set, worst over the models vs nominal: rounding is ~1e-15, the miss 1 %


def _robust_below_nominal(doc: dict) -> list[str]:
    """The sets of a robust search ("worst" over the nominal model and the scenarios) whose worst-case κ is
    below their own nominal κ, which the worst case includes: (the robust best, its nominal figures) and
    (the nominal best's worst case, the nominal best) of each group's robust_comparison."""
    bad = []
    for g in doc.get("groups", []):
        rc = g.get("robust_comparison") or {}
        for worst, nominal in ((g.get("best"), rc.get("robust_best_nominal")),
                               (rc.get("nominal_best_worst"), rc.get("nominal_best"))):
            if worst and nominal and worst.get("actuators") == nominal.get("actuators") and \
                    worst["kappa"] < nominal["kappa"] * (1 - ROBUST_RTOL):
                bad.append(f"{worst['actuators']}: {worst['kappa']:.6g} < {nominal['kappa']:.6g}")
    return bad


def contract(run: Run, code: int | None, out: str, err: str, folder: Path, hidden_before: set[str],
             links: dict[str, tuple[str, bool]], seconds: float) -> list[str]:
    """What the run broke of the contract (see the module docstring); [] when nothing.  ``links``: the
    links of the run's folder before the run; ``code`` None: interrupted at RUN_BUDGET."""
    why = []
    if code is None or seconds > RUN_BUDGET:
        why.append(f"over the {RUN_BUDGET:g} s budget of a run (a hang): "
                   + ("interrupted" if code is None else f"{seconds:.1f} s"))
    if code not in (0, 2, None):
        why.append(f"exit {code}")
    if "Traceback" in err + out or "internal error" in err + out:
        kind = re.search(r"internal error \((\w+)", err + out)
        why.append("traceback / internal error" + (f" ({kind.group(1)})" if kind else ""))
    warnings = [w for w in err.splitlines() if w.startswith("warning: ")]      # plausibility: any number
    if any(len(w) > 400 or not w.startswith(f"warning: {NAME}: ") for w in warnings):
        why.append(f"a warning line over 400 characters or not naming {NAME}")
    if code == 2:
        lines = [w for w in err.strip("\n").splitlines() if not w.startswith("warning: ")]
        field = _field(lines[0]).removesuffix("...") if lines and _field(lines[0]) else None
        if len(lines) != 1 or not lines[0].startswith("error:"):
            why.append(f"stderr is {len(lines)} lines (besides warnings), not one 'error:' line")
        elif len(lines[0]) > 400:
            why.append(f"the error line is {len(lines[0])} characters long" +
                       (LONG_LINE if len(lines[0]) - len("error: ") <= 400 else ""))
        elif NAME not in lines[0]:
            why.append(f"the error line does not name {NAME}")
        elif field is not None and re.search(r"^\.|\.\.|\.$|\.\[|\[\]", field):
            why.append(f"the error line names a field with an empty part ({field})")
        elif any(unicodedata.category(c) in ("Cc", "Cs") for c in lines[0]):
            why.append("the error line holds control characters or lone surrogates")
        elif PYTHON_WORDS.search(lines[0]):
            why.append(f"the error line is in Python's words ({PYTHON_WORDS.search(lines[0]).group(0)})")
        if out:
            why.append("exit 2 with output on stdout")
    if code == 0 and run.as_json:
        try:
            doc = parse_json(out)
            bad = [g for g in doc.get("groups", []) if run.command == "search" and g["n_evaluated"] > g["n_sets"]]
            if bad:
                why.append(f"n_evaluated > n_sets in {[(g['n_modes'], g['n_actuators']) for g in bad]}")
            if _negative(doc):
                why.append(f"a negative cost or peak force: {', '.join(_negative(doc)[:3])}")
            if _robust_below_nominal(doc):
                why.append(f"a worst-case κ below the same set's nominal κ: {_robust_below_nominal(doc)[0]}")
        except (ValueError, AssertionError) as e:
            why.append(f"invalid JSON ({str(e)[:100]})")
    leftovers = sorted(_hidden(folder) - hidden_before)
    if leftovers:
        why.append(f"temporary leftovers {leftovers[:4]}")
    now = _links(folder)
    for name, (target, existed) in links.items():
        if name not in now or now[name][0] != target:
            why.append(f"the link {name} is no longer a link to {target}")
        elif not existed and now[name][1]:
            why.append(f"the target of the dangling link {name} was created ({target})")
    if (folder / "afile").read_bytes() != b"keep me\n":
        why.append("an existing file named as an output folder was changed")
    return why


class KnownViolation(AssertionError):
    """A run shows a KNOWN contract violation (the xfail of test_known_violations_still_happen)."""


@dataclasses.dataclass(frozen=True)
class Known:
    """A contract violation of the tool: the problems it shows as (a regex over contract()'s words), the
    runs it shows in (None: any command; a regex over Run.label; None: any model), a run of this module's
    models that shows it, and a command line that shows it (on a shipped config where one does)."""

    problem: str
    command: str | None
    label: str | None
    example: Run
    repro: str
    slow: bool = False          # the example takes seconds: a slow test
    model: str | None = None

    def explains(self, run: Run, problem: str) -> bool:
        return (re.fullmatch(self.problem, problem) is not None and self.command in (None, run.command)
                and (self.label is None or re.fullmatch(self.label, run.label) is not None)
                and self.model in (None, run.model))


def internal(error: str) -> str:
    """How contract() words an internal error of type ``error`` (the exit status and the error line)."""
    return rf"exit 1|traceback / internal error \({error}\)"


# Contract violations found by this fuzz (the tool is not changed here): the runs that show them pass, and
# test_known_violations_still_happen (strict xfail) fails as soon as one is fixed: then remove its entry.
KNOWN: dict[str, Known] = {
    # (none open.  Fixed since: tiny effort weights in maneuvers (NaN in the exact solve, a Python int in the
    # propagator's np.sqrt) and the DMIG reader's messages in Python's words: tests/test_fuzz_causes.py)
}
# Fixed since the fuzz found them: error lines of 407 characters (errors.MESSAGE_LIMIT now leaves room for the
# CLI's "error: "; tests/test_real_inputs.py::test_error_lines_stay_short), and an internal error of
# `maneuver` over long horizons (the closed-form basis overflowed; test_long_horizon_maneuver_has_no_closed_form).


def _describe(run: Run, argv: list[str], mutation: str, folder: Path) -> str:
    """The run, its mutation and how to repeat it (in its folder, which pytest keeps for a while)."""
    args = " ".join(a if len(a) <= 40 and a else repr(a[:20] + "...") if a else "''" for a in argv)
    return (f"run {run.index} (seed {SEED}): model {run.model}, command {run.command}, mutation {run.label}: "
            f"{mutation}\n  cd {folder} && cmsoc-place {args}")


def execute(run: Run, model: Model, folder: Path, capsys, monkeypatch) -> tuple[str, list[str], str, float]:
    """Run ``run`` in ``folder`` (created: the model's files, its mutated config, a file and the LINKS to
    aim outputs at): what it is, what it broke of the contract, its stderr, its time."""
    shutil.copytree(model.folder, folder)
    text, mutation = mutate_text(model.text, run) if run.kind in CONFIG_KINDS and run.kind != "bytes" else \
        (model.text, "")
    data, mutation = mutate_bytes(text, run) if run.kind == "bytes" else (text.encode("utf-8"), mutation)
    (folder / NAME).write_bytes(data)
    if run.kind in FILE_KINDS:
        mutation = mutate_file(folder, run)
    (folder / "afile").write_bytes(b"keep me\n")
    (folder / "real").mkdir()
    for name, target in LINKS.items():
        (folder / name).symlink_to(target.format(run=folder.name))
    argv, what = arguments(run, folder)
    hidden, links = _hidden(folder), _links(folder)
    monkeypatch.chdir(folder)
    code, out, err, seconds = timed_cli(capsys, argv)
    why = contract(run, code, out, err, folder, hidden, links, seconds)
    return _describe(run, argv, mutation or what, folder), why, err, seconds


def _isolated(tmp_path: Path, monkeypatch) -> tuple[Path, Path]:
    """An empty TMPDIR (environment and tempfile.tempdir, both restored when the test ends) and a folder
    for the runs' folders."""
    tmpdir, runs = tmp_path / "TMPDIR", tmp_path / "runs"
    tmpdir.mkdir()
    runs.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmpdir))
    monkeypatch.setattr(tempfile, "tempdir", str(tmpdir))
    return tmpdir, runs


def run_plan(runs: list[Run], models: Models, tmp_path: Path, capsys, monkeypatch,
             times: dict[int, float] | None = None) -> Counter:
    """Run ``runs``, asserting the contract but for the KNOWN violations; the outcomes and KNOWN counts
    (and each run's seconds in ``times``, by its index)."""
    for name in MODELS:
        models[name]                            # noqa: B018  (built before the guard takes its snapshot)
    tmpdir, folder_of_runs = _isolated(tmp_path, monkeypatch)
    guard = Guard(models.base, tmp_path, folder_of_runs, tmpdir)
    outcomes: Counter = Counter()
    failures, done = [], set()
    for run in runs:
        folder = folder_of_runs / f"r{run.index:03d}"
        done.add(folder.name)
        what, why, err, seconds = execute(run, models[run.model], folder, capsys, monkeypatch)
        why += guard.check(done)
        if times is not None:
            times[run.index] = seconds
        outcomes[run.command] += 1
        explained = {w: {name for name, k in KNOWN.items() if k.explains(run, w)} for w in why}
        outcomes.update(set().union(*explained.values()))
        why = [w for w, names in explained.items() if not names]
        if why:
            failures.append(f"{what}\n  broke: {'; '.join(why)}\n  stderr: {err[-700:]}")
    monkeypatch.chdir(tmp_path)
    failures += guard.check(done, models=True)
    assert not failures, f"{len(failures)} of {len(runs)} runs broke the contract:\n\n" + "\n\n".join(failures)
    return outcomes


# -- the tests ----------------------------------------------------------------------------------------
def test_plan_covers_every_model_command_and_mutation():
    """At least 500 runs, every (model, command) pair, every value of every mutation kind; seeded."""
    runs = plan()
    assert len(runs) == N_RUNS >= 500
    assert {(r.model, r.command) for r in runs} == {(m, c) for m in MODELS for c in COMMANDS}
    every = {(k, v) for k in OPTION_KINDS_ALL + CONFIG_KINDS + FILE_KINDS for v in universe(k)}
    assert {(r.kind, r.value) for r in runs} == every
    assert plan() == runs


@pytest.mark.slow
def test_real_fuzz_cli_contract(models, tmp_path, capsys, monkeypatch):
    """The plan's runs through the command line, each against the contract; prints the outcomes."""
    runs = plan()
    times: dict[int, float] = {}
    outcomes = run_plan(runs, models, tmp_path, capsys, monkeypatch, times)
    assert sum(outcomes[c] for c in COMMANDS) == len(runs) >= 500
    spent = Counter()
    for i, t in times.items():
        spent[runs[i].command] += t
    counts = ", ".join(f"{c} {outcomes[c]} ({spent[c]:.1f} s)" for c in COMMANDS)
    known = "".join(f"\n  KNOWN, {outcomes[k]} runs: {k}" for k in KNOWN)
    slow = ", ".join(f"{runs[i].command} {runs[i].model} {runs[i].label} {t:.1f} s"
                     for i, t in sorted(times.items(), key=lambda it: -it[1])[:3])
    with capsys.disabled():
        print(f"\nreal fuzz: {len(runs)} runs (seed {SEED}) in {sum(times.values()):.1f} s: {counts}{known}"
              f"\n  slowest: {slow}")


@pytest.mark.parametrize("name", [pytest.param(k, marks=[pytest.mark.slow] if KNOWN[k].slow else []) for k in KNOWN])
@pytest.mark.xfail(strict=True, raises=KnownViolation, reason="a contract violation of the tool, see KNOWN")
def _known_violations_still_happen(name, models, tmp_path, capsys, monkeypatch):
    """Each KNOWN violation, on its example run: it breaks the contract in the known way only."""
    known = KNOWN[name]
    _, runs = _isolated(tmp_path, monkeypatch)
    what, why, err, _ = execute(known.example, models[known.example.model], runs / "r", capsys, monkeypatch)
    monkeypatch.chdir(tmp_path)
    other = [w for w in why if not re.fullmatch(known.problem, w)]
    assert not other, f"{what}\n  broke: {'; '.join(other)}\n  stderr: {err[-700:]}"
    if why:
        raise KnownViolation(f"{name}: {what}: {'; '.join(why)}\n  reproduce: {known.repro}")


if KNOWN:          # every violation found so far is fixed: the test comes back with the next one the fuzz finds
    test_known_violations_still_happen = _known_violations_still_happen


@pytest.mark.parametrize("err, broke", [
    ("error: mutant.toml: actuators.A1.vector.\"\": holds an empty key\n", None),
    ("warning: mutant.toml: materials.steel.E: E = 2.95e+04 looks like MPa\nerror: mutant.toml: --case: unknown\n", None),
    (f"error: mutant.toml: actuators.A2.vector.{'x' * 100}...: not a DOF reference\n", None),
    ("error: mutant.toml: actuators.: holds an empty key\n", "names a field with an empty part"),
    ("error: mutant.toml: cases[].name: must be a non-empty string\n", "names a field with an empty part"),
    ("error: mutant.toml: model.mass: unknown DOF '\x1b[31m'\n", "control characters"),
    ("error: mutant.toml: model.mass: M.mtx: 'utf-8' codec can't decode byte 0xe9\n", "Python's words"),
    ("error: mutant.toml: model.mass: model.pch: malformed (ValueError: not enough values)\n", "Python's words"),
    ("warning: other.toml: E looks like MPa\nerror: mutant.toml: --case: unknown\n", "a warning line"),
    ("warning: mutant.toml: E\nerror: mutant.toml: --case: unknown\nerror: mutant.toml: again\n", "stderr is 2"),
])
def test_the_contract_reads_error_lines(err, broke, tmp_path):
    """The error-line clauses of contract() on stderr texts of exit 2: plausibility warnings before the
    line are fine, a field cut with "..." and a quoted empty key are fine; an empty part of a field, control
    characters, Python's own words and warnings that do not name the config are not."""
    (tmp_path / "afile").write_bytes(b"keep me\n")
    why = contract(Run(0, "mtx", "modes", "none", None, 0.0, False, False), 2, "", err, tmp_path, set(), {}, 0.1)
    assert (why == [] if broke is None else len(why) == 1 and broke in why[0]), why


def test_the_contract_sees_links_changed_and_targets_created(tmp_path):
    """A link replaced by a folder, a dangling link's target created, a link removed: each a violation."""
    (tmp_path / "afile").write_bytes(b"keep me\n")
    (tmp_path / "real").mkdir()
    for name, target in LINKS.items():
        (tmp_path / name).symlink_to(target.format(run=tmp_path.name))
    links = _links(tmp_path)
    run = Run(0, "mtx", "modes", "none", None, 0.0, False, False)
    assert contract(run, 0, "", "", tmp_path, set(), links, 0.1) == []
    (tmp_path / "does" / "not" / "exist").mkdir(parents=True)
    (tmp_path / "link").unlink()
    (tmp_path / "link").mkdir()
    (tmp_path / "loop").unlink()
    assert sorted(contract(run, 0, "", "", tmp_path, set(), links, 0.1)) == [
        "the link link is no longer a link to real", "the link loop is no longer a link to loop",
        "the target of the dangling link dangling was created (does/not/exist)"]


def test_the_hang_guard_interrupts_a_run(models, tmp_path, capsys, monkeypatch):
    """A run still going at RUN_BUDGET is interrupted and reported as over it (here a config reader that
    sleeps 10 s, under a budget of 0.2 s), and the alarm is gone for the next run."""
    import time

    import cmsoc.config
    _, runs = _isolated(tmp_path, monkeypatch)
    monkeypatch.setitem(globals(), "RUN_BUDGET", 0.2)
    read = cmsoc.config.load_study
    monkeypatch.setattr(cmsoc.config, "load_study", lambda *args, **kwargs: time.sleep(10))
    what, why, err, seconds = execute(Run(0, "gantry", "modes", "none", None, 0.0, False, False), models["gantry"],
                                      runs / "r0", capsys, monkeypatch)
    assert seconds < 5 and why == ["over the 0.2 s budget of a run (a hang): interrupted"], f"{what}: {why}"
    monkeypatch.setattr(cmsoc.config, "load_study", read)
    monkeypatch.setitem(globals(), "RUN_BUDGET", 30.0)
    what, why, err, seconds = execute(Run(1, "gantry", "modes", "none", None, 0.0, False, False), models["gantry"],
                                      runs / "r1", capsys, monkeypatch)
    time.sleep(0.3)                                 # an alarm left set would fire here, after 0.2 s
    monkeypatch.chdir(tmp_path)
    assert not why, f"{what}: {why}\n{err}"


@pytest.mark.slow
@pytest.mark.parametrize("address", ["tcp://192.0.2.1:8786", "tcp://127.0.0.1:9"])
def test_search_on_an_unreachable_scheduler(address, models, tmp_path, capsys, monkeypatch):
    """`search --scheduler ADDRESS --workers 1` on an unroutable address (TEST-NET-1) and on a closed port,
    with a connect budget of 1 s: the contract, within a bound of the budget (no hang)."""
    import time

    from cmsoc import tolerances
    monkeypatch.setattr(tolerances, "SCHEDULER_TIMEOUT", 1.0)
    _, runs = _isolated(tmp_path, monkeypatch)
    run = Run(0, "mtx", "search", "scheduler", address, 0.0, True, True)
    t0 = time.monotonic()
    what, why, err, _ = execute(run, models["mtx"], runs / "r", capsys, monkeypatch)
    seconds = time.monotonic() - t0
    monkeypatch.chdir(tmp_path)
    assert not why, f"{what}\n  broke: {'; '.join(why)}\n  stderr: {err[-700:]}"
    assert "--scheduler" in err and seconds < 30, f"{what}: {seconds:.1f} s for a budget of 1 s\n{err}"
    assert os.listdir(tmp_path / "TMPDIR") == []


# -- what an in-process run cannot survive: in a process of its own -----------------------------------
def _subprocess_run(model: Model, folder: Path) -> Path:
    """The model's files and config (NAME) in ``folder``, for a command run as a subprocess."""
    shutil.copytree(model.folder, folder)
    (folder / NAME).write_text(model.text, encoding="utf-8")
    return folder


@pytest.mark.slow
def test_a_nul_byte_in_a_matrix_market_file(models, tmp_path):
    """`modes` of the Matrix Market model whose M.mtx has a NUL byte after the first entry's value (a file
    damaged in transfer): exit 2 naming the file and model.mass.  In a process of its own: that byte ended
    the process on signal 11 in scipy.io.mmread before the reader refused non-ASCII data lines."""
    import subprocess
    import sys

    from helpers import subprocess_env
    folder = _subprocess_run(models["mtx"], tmp_path / "r")
    lines = (folder / "M.mtx").read_bytes().split(b"\n")
    size = next(i for i, line in enumerate(lines) if line and not line.startswith(b"%"))     # "4 4 4"
    lines[size + 1] += b"\x00"                                                                # "1 1 1\0"
    (folder / "M.mtx").write_bytes(b"\n".join(lines))
    proc = subprocess.run([sys.executable, "-m", "cmsoc.cli", "modes", NAME], cwd=folder, env=subprocess_env(),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, f"exit {proc.returncode} (a signal when negative)\n{proc.stderr[-700:]}"
    assert proc.stderr.count("error:") == 1 and "model.mass" in proc.stderr and "M.mtx" in proc.stderr, proc.stderr


WORKERS = 64        # local Dask workers asked of a search with one group of two sets


@pytest.mark.slow
def test_search_with_more_local_workers_than_cores_ends_in_time(models, tmp_path):
    """`search --workers 64` of the Matrix Market model (one group, two sets: --workers far above the
    groups, the sets and the cores): a result or exit 2 within RUN_BUDGET.  Every worker was started as a
    process of its own: on 2 cores 16 workers took 55 s and 64 did not end in 90 s (then "Timed out trying to
    connect" after 320 s); more local workers than cores are now refused with the count.  The run is stopped as soon as more than 2 × cores + 4 processes run
    below it (a nanny and a worker per Dask worker, the resource tracker): that many is what makes it hang.
    Stopped by SIGTERM to its process group (the resource tracker ignores it and then removes the
    semaphores the others leave), SIGKILL after 5 s."""
    import signal
    import subprocess
    import sys
    import time

    psutil = pytest.importorskip("psutil")
    from helpers import subprocess_env
    folder = _subprocess_run(models["mtx"], tmp_path / "r")
    limit = 2 * (os.cpu_count() or 1) + 4
    proc = subprocess.Popen([sys.executable, "-m", "cmsoc.cli", "search", NAME, "--quiet", "--json", "--workers",
                             str(WORKERS)], cwd=folder, env=subprocess_env(), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    t0, most = time.monotonic(), 0
    try:
        while proc.poll() is None and time.monotonic() - t0 < RUN_BUDGET and most <= limit:
            try:
                most = max(most, len(psutil.Process(proc.pid).children(recursive=True)))
            except psutil.Error:            # it ended between poll() and here
                pass
            time.sleep(0.1)
        seconds = time.monotonic() - t0
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if proc.poll() is not None:
                break
            os.killpg(proc.pid, sig)        # the session started for it: its Dask processes too
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                pass
        _, err = proc.communicate()
    assert most <= limit, f"{most} processes below `search --workers {WORKERS}` on {os.cpu_count()} cores " \
                          f"after {seconds:.1f} s"
    assert proc.returncode in (0, 2) and seconds < RUN_BUDGET, \
        f"exit {proc.returncode} after {seconds:.1f} s (budget {RUN_BUDGET:g} s)\n{err[-700:]}"
