"""The package's shape, as issue #31 states it, kept by tests: the layers' imports, no import circle (between
modules, and between the top-level files and folders of src/cmsoc), the objectives told apart in one module,
short functions in the engine and the application; the one tree driver (a toy branching against brute force);
a study that is data only (its modes in its analysis); [search] by role."""

from __future__ import annotations

import ast
import dataclasses
import functools
import itertools
import time
from pathlib import Path

import numpy as np
import pytest

import cmsoc
from cmsoc.analysis import analysis, share_analysis
from cmsoc.engine.tree import Children, Tree
from cmsoc.errors import InputError
from cmsoc.settings import SEARCH_ROLES, ExecutionRole, MethodRole, SearchSettings

SRC = Path(cmsoc.__file__).parent
NUMERICAL = ("model", "modal", "structural", "control", "engine")          # arrays and models in, results out
APPLICATION = ("config", "config_model", "settings", "cases", "report", "cli")
FUNCTION_LINES = 60                    # code lines (the docstring not counted) of a function in engine/, placement/


def _modules() -> dict[str, Path]:
    out = {}
    for p in SRC.rglob("*.py"):
        name = ".".join(p.relative_to(SRC.parent).with_suffix("").parts)
        out[name.removesuffix(".__init__")] = p
    return out


def _imports(path: Path) -> set[str]:
    """The cmsoc modules ``path`` imports, function-level imports included (relative ones resolved)."""
    pkg = path.relative_to(SRC.parent).with_suffix("").parts
    pkg = pkg if path.name == "__init__.py" else pkg[:-1]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = list(pkg[:len(pkg) - node.level + 1]) if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


MODULES = _modules()


@functools.cache
def edges() -> dict[str, set[str]]:
    """Module → the cmsoc modules it imports: parsed once, when a test first asks (at collection it cost
    every pytest-xdist worker 1 s of CPU, also the workers that run none of these tests)."""
    return {m: {t for t in _imports(p) if t in MODULES and t != m} for m, p in MODULES.items()}


def _top(module: str) -> str:
    """The top-level file or folder of src/cmsoc a module belongs to (``cmsoc.placement.bnb`` → placement)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _circle(edges: dict[str, set[str]]) -> list[str] | None:
    """One circle of the graph, or None."""
    state: dict[str, int] = {}

    def visit(m, path):
        state[m] = 1
        for t in sorted(edges.get(m, ())):
            if state.get(t) == 1:
                return path[path.index(t):] + [t]
            if t not in state:
                found = visit(t, path + [t])
                if found:
                    return found
        state[m] = 2
        return None

    for m in sorted(edges):
        if m not in state:
            found = visit(m, [m])
            if found:
                return found
    return None


def test_no_import_circle_between_modules():
    assert _circle(edges()) is None, "import circle: " + " -> ".join(_circle(edges()))


def test_no_import_circle_between_the_top_level_files_and_folders():
    """As the issue measured the package: src/cmsoc's files and folders as nodes, an import of any module of
    one from any module of another as an edge."""
    tops: dict[str, set[str]] = {}
    for m, ts in edges().items():
        for t in ts:
            a, b = _top(m), _top(t)
            if a and b and a != b:
                tops.setdefault(a, set()).add(b)
    assert _circle(tops) is None, "circle between folders and files: " + " -> ".join(_circle(tops))


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _top(m) in NUMERICAL))
def test_the_numerical_layer_imports_no_configuration(module):
    bad = {t for t in edges()[module] if _top(t) in APPLICATION}
    assert not bad, f"{module} imports {sorted(bad)}"


def _compares_to(node: ast.AST, word: str) -> bool:
    """``x == "word"``, ``x != "word"``, ``x in ("word", ...)`` and the like."""
    if not isinstance(node, ast.Compare):
        return False
    for side in [node.left, *node.comparators]:
        if isinstance(side, ast.Constant) and side.value == word:
            return True
        if isinstance(side, (ast.Tuple, ast.List, ast.Set)) and any(
                isinstance(e, ast.Constant) and e.value == word for e in side.elts):
            return True
    return False


def test_the_objectives_are_told_apart_in_one_module():
    """No comparison with "kappa" (nor "score" as an objective) outside placement/objective.py: code asks the
    Objective value (issue #31, item 3)."""
    found = []
    for m, p in MODULES.items():
        if m == "cmsoc.placement.objective":
            continue
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if _compares_to(node, "kappa"):
                found.append(f"{p.relative_to(SRC)}:{node.lineno}")
    assert not found, f'"kappa" compared outside placement/objective.py: {found}'


@pytest.mark.parametrize("folder", ["engine", "placement"])
def test_no_long_function_in_the_engine_and_the_application(folder):
    long = []
    for p in sorted((SRC / folder).glob("*.py")):
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                body = node.body
                doc = isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
                    and isinstance(body[0].value.value, str)
                start = body[0].end_lineno + 1 if doc and len(body) > 1 else node.lineno
                if node.end_lineno - start + 1 > FUNCTION_LINES:
                    long.append(f"{p.name}:{node.lineno} {node.name} ({node.end_lineno - start + 1} lines)")
    assert not long, f"functions over {FUNCTION_LINES} code lines: {long}"


# -- the tree driver -----------------------------------------------------------------------------------
class _Best:
    """The incumbent of the toy problem: the largest value offered."""

    def __init__(self):
        self.value, self.set = -np.inf, None

    def admits(self, bounds):
        return np.asarray(bounds) > self.value

    def offer(self, S, v):
        if v > self.value:
            self.value, self.set = v, S


class _Knapsack:
    """Choose r of n items, maximise Σ w_i − penalty·(|S ∩ odd| − 1)²: branch on the next item in/out, bound
    = chosen + the r' largest remaining weights (ignoring the penalty, which is ≥ 0): valid, not exact."""

    def __init__(self, w, r, penalty):
        self.w, self.r, self.penalty = np.asarray(w, float), r, penalty

    def value(self, S):
        odd = sum(1 for i in S if i % 2)
        return float(self.w[list(S)].sum()) - self.penalty * (odd - 1) ** 2

    def bound(self, S, k):
        rest = np.sort(self.w[k:])[::-1][:self.r - len(S)]
        return float(self.w[list(S)].sum() + rest.sum())

    def root(self, tree):
        return Children(np.array([self.bound((), 0)]), np.array([_comb(len(self.w), self.r)]), [((), 0)])

    def expand(self, tree, child):
        ch, i = child
        S, k = ch.data[i]
        n, left = len(self.w), self.r - len(S)
        if left == 0 or n - k == left:                      # one leaf
            S = S if left == 0 else S + tuple(range(k, n))
            tree.incumbent.offer(S, self.value(S))
            tree.count(scored=1)
            return None
        kids = [(S + (k,), k + 1), (S, k + 1)]
        leaves = [_comb(n - k - 1, left - 1), _comb(n - k - 1, left)]
        keep = [j for j in range(2) if leaves[j]]
        return Children(np.array([self.bound(*kids[j]) for j in keep]), np.array([leaves[j] for j in keep]),
                        [kids[j] for j in keep])


def _comb(n, k):
    from math import comb
    return comb(n, k) if 0 <= k <= n else 0


@pytest.mark.parametrize("best_first", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_the_tree_driver_finds_the_brute_force_optimum_and_counts_every_leaf(seed, best_first):
    rng = np.random.default_rng(seed)
    n, r = int(rng.integers(6, 13)), int(rng.integers(1, 5))
    prob = _Knapsack(rng.random(n), r, penalty=float(rng.random()))
    brute = max(prob.value(S) for S in itertools.combinations(range(n), r))
    tree = Tree(prob, _Best(), best_first=best_first, max_open=3)     # a small budget: the dive is used too
    assert tree.open_bound() == np.inf
    assert tree.search() == -np.inf
    assert tree.incumbent.value == pytest.approx(brute, abs=1e-12)
    assert tree.pruned + tree.scored == _comb(n, r)


@pytest.mark.parametrize("best_first", [False, True])
def test_a_stopped_search_bounds_every_leaf_and_resumes(best_first):
    rng = np.random.default_rng(3)
    prob = _Knapsack(rng.random(14), 5, penalty=0.3)
    brute = max(prob.value(S) for S in itertools.combinations(range(14), 5))
    tree = Tree(prob, _Best(), best_first=best_first)
    bound = tree.search(node_limit=4)
    assert tree.nodes == 4 and bound > -np.inf
    assert max(bound, tree.incumbent.value) >= brute - 1e-12            # the open bound covers what is left
    assert tree.search(time.perf_counter() - 1.0, at_least=2) > -np.inf and tree.nodes == 6
    assert tree.search() == -np.inf and tree.incumbent.value == pytest.approx(brute)
    assert tree.pruned + tree.scored == _comb(14, 5)


# -- a study is data only ---------------------------------------------------------------------------------
GANTRY = Path(__file__).resolve().parents[1] / "configs" / "gantry.toml"


def test_a_study_holds_no_computed_state():
    study = cmsoc.load_study(GANTRY)
    an = analysis(study)
    assert an is analysis(study)
    assert study.modes.count == study.mode_count
    assert an.modes_upto(1) is an.modes_upto(study.mode_count)                         # solved once, kept
    assert not [k for k in vars(study) if "cache" in k or k.startswith("_")]          # nothing kept on the study
    other = dataclasses.replace(study, title="another")                              # another study ...
    assert analysis(other) is not an                                                 # ... with its own analysis
    assert share_analysis(other, study) is other and analysis(other) is an
    with pytest.raises(ValueError):
        share_analysis(dataclasses.replace(study, mode_count=study.mode_count + 1), study)


# -- [search] by role ------------------------------------------------------------------------------------
def test_every_search_key_belongs_to_a_role_and_roles_check_themselves():
    keys = {f.name for f in dataclasses.fields(SearchSettings)}
    in_roles = [f.name for r in SEARCH_ROLES for f in dataclasses.fields(r)]
    assert keys == set(in_roles)
    assert {k for k in in_roles if in_roles.count(k) > 1} == {"check_top", "robust"}   # read by two roles
    s = SearchSettings(modes=(3, 4), actuators=(2,), method="branch_and_bound", workers=2, time_limit=5.0)
    assert s.method_role == MethodRole(modes=(3, 4), actuators=(2,), method="branch_and_bound", time_limit=5.0)
    assert s.execution == ExecutionRole(workers=2) and s.execution.distributed
    with pytest.raises(InputError) as err:
        MethodRole(method="bogus")                       # checked as SearchSettings checks the key
    assert err.value.field == "search.method"
