"""Seeded fuzz of the command line's contract.

A deterministic mutation table over the shipped configurations and a small
``matrices`` model: delete a key, a wrong type, negative, zero, huge, the
strings "nan"/"inf", an empty list, an unknown key, a wrong case name, a
nested table.  Every subcommand runs in process on mutants (``search`` in its own test below).
The contract: exit 0 or 2; never a traceback or an "internal error"; exit 2
prints one ``error: `` line naming the file; ``--json`` with exit 0 prints
valid JSON (no NaN); nothing is written outside tmp_path.
"""

from __future__ import annotations

import json
import math
import random
import tomllib
from collections import Counter
from pathlib import Path

import pytest

from cmsoc.cli import main
from helpers import CONFIGS, ROOT, chain_model

SEED = 13
N_CASES = 150
COMMANDS = ("modes", "structural", "control", "verify", "maneuver", "export")
KINDS = ("delete", "wrong-type", "negative", "zero", "huge", "nan-string", "inf", "empty-list", "unknown-key",
         "wrong-case-name", "nested-table")
NAME = "fuzzed.toml"


def _chain_toml() -> str:
    """The config text of the small spring-chain ``matrices`` model (helpers.chain_model)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        return chain_model(Path(d)).read_text(encoding="utf-8")


MATRICES_TOML = _chain_toml()


# -- a small TOML writer (every nested table inline) --------------------------------------------
def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def dumps(doc: dict) -> str:
    scalars = [f"{_key(k)} = {_value(v)}" for k, v in doc.items()
               if not isinstance(v, dict) and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))]
    out = scalars
    for k, v in doc.items():
        if isinstance(v, dict):
            out.append(f"\n[{_key(k)}]")
            out += [f"{_key(kk)} = {_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                out.append(f"\n[[{_key(k)}]]")
                out += [f"{_key(kk)} = {_value(vv)}" for kk, vv in item.items()]
    return "\n".join(out) + "\n"


# -- the mutation table ---------------------------------------------------------------------------
def _paths(node, prefix=()):
    """Every (path, value) below ``node``: table keys and list items, 4 levels deep at most."""
    if len(prefix) >= 4:
        return
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield prefix + (k,), v
        yield from _paths(v, prefix + (k,))


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


def _mutate(doc: dict, path: tuple, kind: str, rng: random.Random) -> dict:
    doc = json.loads(json.dumps(doc))                  # a deep copy (the configs hold no NaN)
    parent, key = _get(doc, path[:-1]), path[-1]
    value = parent[key]
    if kind == "delete":
        del parent[key]
    elif kind == "wrong-type":
        parent[key] = 1 if isinstance(value, str) else "x"
    elif kind == "negative":
        parent[key] = -abs(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else -1
    elif kind == "zero":
        parent[key] = 0 if isinstance(value, int) else 0.0
    elif kind == "huge":
        parent[key] = 1_000_000 if isinstance(value, int) and not isinstance(value, bool) else 1e300
    elif kind == "nan-string":
        parent[key] = rng.choice(["nan", "inf", "-inf"])
    elif kind == "inf":
        parent[key] = rng.choice([math.inf, -math.inf, math.nan])
    elif kind == "empty-list":
        parent[key] = []
    elif kind == "unknown-key":
        target = value if isinstance(value, dict) else parent
        if isinstance(target, dict):
            target["colour"] = 1
        else:
            parent[key] = {"colour": 1}
    elif kind == "wrong-case-name":
        parent[key] = "Case1" if isinstance(value, str) else ["nocase"]
    elif kind == "nested-table":
        parent[key] = {"a": {"b": [1, {"c": 2}]}}
    return doc


def _bases(tmp_path: Path) -> dict[str, dict]:
    bases = {name: tomllib.loads((CONFIGS / f"{name}.toml").read_text(encoding="utf-8"))
             for name in ("frame", "gantry", "beam", "mast")}
    bases["matrices"] = tomllib.loads(MATRICES_TOML)
    return bases


def _write_matrices(folder: Path) -> None:
    chain_model(folder)                     # M.mtx, K.mtx, dofs.txt (and its own config, unused here)


def mutation_table(tmp_path: Path, n: int = N_CASES, seed: int = SEED):
    """[(id, base, toml text, command, argv extras)] — the same for every run (seeded)."""
    rng = random.Random(seed)
    bases = _bases(tmp_path)
    names = sorted(bases)
    numeric = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)
    fits = {"negative": numeric, "zero": numeric, "huge": numeric, "inf": numeric,
            "wrong-case-name": lambda v: isinstance(v, str)}
    table = []
    for i in range(n):
        base = names[i % len(names)]
        kind = KINDS[(i // len(names)) % len(KINDS)]
        want = fits.get(kind, lambda v: True)
        pool = [p for p, v in _paths(bases[base]) if want(v) and
                (kind != "wrong-case-name" or p[-1] in ("case", "name"))]
        path = rng.choice(pool or [p for p, _ in _paths(bases[base])])
        command = COMMANDS[rng.randrange(len(COMMANDS))]
        as_json = rng.random() < 0.5
        doc = _mutate(bases[base], path, kind, rng)
        table.append((f"{i:03d}-{base}-{kind}-{'.'.join(map(str, path))}", base, dumps(doc), command, as_json))
    return table


def _snapshot() -> dict:
    return {str(p.relative_to(ROOT)): p.stat().st_mtime_ns
            for d in (ROOT, CONFIGS, ROOT / "tests", ROOT / "tests" / "data") for p in d.iterdir() if p.is_file()}


def _case_folder(folder: Path, base: str, text: str) -> tuple[Path, Path]:
    """One mutant's folder: its config (and the matrices a ``matrices`` model reads)."""
    folder.mkdir()
    if base == "matrices":
        _write_matrices(folder)
    cfg = folder / NAME
    cfg.write_text(text, encoding="utf-8")
    return folder, cfg


def _contract(code: int, cap, as_json: bool) -> list[str]:
    """What a run broke of the contract: exit 0 or 2, no traceback, one error line naming the file,
    valid JSON (no NaN) when asked."""
    why = []
    if code not in (0, 2):
        why.append(f"exit {code}")
    if "Traceback" in cap.err or "internal error" in cap.err:
        why.append("traceback / internal error")
    if code == 2:
        lines = cap.err.strip("\n").splitlines()
        if len(lines) != 1 or not lines[0].startswith("error: ") or NAME not in lines[0]:
            why.append(f"stderr is not one 'error: {NAME}: ...' line")
    if code == 0 and as_json:
        try:
            json.loads(cap.out, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
        except ValueError as err:
            why.append(f"invalid JSON ({err})")
    return why


def test_writer_round_trips():
    for name in ("frame", "gantry", "beam", "mast"):
        doc = tomllib.loads((CONFIGS / f"{name}.toml").read_text(encoding="utf-8"))
        assert tomllib.loads(dumps(doc)) == doc


@pytest.mark.slow
def test_fuzz_cli_contract(tmp_path, capsys, monkeypatch):
    """~150 seeded mutants through every subcommand but search; prints the outcome table."""
    monkeypatch.chdir(tmp_path)
    before = _snapshot()
    outcomes: Counter = Counter()
    failures = []
    for k, (case_id, base, text, command, as_json) in enumerate(mutation_table(tmp_path)):
        folder, cfg = _case_folder(tmp_path / f"c{k:03d}", base, text)
        argv = [command, str(cfg)] + (["--json"] if as_json else []) + \
            (["--out", str(folder / "exported")] if command == "export" else [])
        code = main(argv)
        cap = capsys.readouterr()
        outcomes[(command, code)] += 1
        why = _contract(code, cap, as_json)
        if why:
            failures.append(f"{case_id} [{' '.join(argv[:1] + argv[2:])}]: {'; '.join(why)}\n{cap.err[-800:]}")
    written = {p.name for p in tmp_path.iterdir()} - {f"c{k:03d}" for k in range(N_CASES)}
    table = "\n".join(f"  {cmd:<10} " + "  ".join(f"exit {c}: {outcomes[(cmd, c)]:>3}" for c in (0, 1, 2))
                      for cmd in COMMANDS)
    with capsys.disabled():
        print(f"\nfuzz: {sum(outcomes.values())} runs (seed {SEED})\n{table}")
    assert not failures, "\n\n".join(failures)
    assert not written, f"files written outside the case folders: {sorted(written)}"
    assert _snapshot() == before, "the run wrote into the repository"
    assert sum(outcomes.values()) == N_CASES


SEARCH_CASES = 25
MATRICES_SEARCH = MATRICES_TOML + '''
[search]
candidates = ["A1", "A2"]
modes = 3
actuators = [1, 2]
top = 2
'''


def search_table(n: int = SEARCH_CASES, seed: int = SEED + 1):
    """Mutants of the [search] tables (and a few model keys) of the four configs and a matrices model."""
    rng = random.Random(seed)
    bases = {name: tomllib.loads((CONFIGS / f"{name}.toml").read_text(encoding="utf-8"))
             for name in ("frame", "gantry", "beam", "mast") if "search" in
             tomllib.loads((CONFIGS / f"{name}.toml").read_text(encoding="utf-8"))}
    bases["matrices"] = tomllib.loads(MATRICES_SEARCH)
    if "mast" in bases:                                   # the mast's groups, smaller: the contract, not the search
        bases["mast"]["search"].update(modes=2, actuators=[1, 2])
    names = sorted(bases)
    table = []
    for i in range(n):
        base = names[i % len(names)]
        kind = KINDS[(i // len(names)) % len(KINDS)]
        pool = [p for p, _ in _paths(bases[base]) if p[0] == "search"] or [p for p, _ in _paths(bases[base])]
        if i % 5 == 4:                                     # now and then a model key
            pool = [p for p, _ in _paths(bases[base]) if p[0] == "model"] or pool
        path = rng.choice(pool)
        doc = _mutate(bases[base], path, kind, rng)
        table.append((f"s{i:03d}-{base}-{kind}-{'.'.join(map(str, path))}", base, dumps(doc), rng.random() < 0.5))
    return table


@pytest.mark.slow
def test_fuzz_search_contract(tmp_path, capsys, monkeypatch):
    """Seeded mutants through ``search`` (report folders in tmp_path): exit 0 or 2, no traceback, one
    message naming the file, valid JSON, nothing written outside the case folders."""
    monkeypatch.chdir(tmp_path)
    before = _snapshot()
    outcomes: Counter = Counter()
    failures = []
    for k, (case_id, base, text, as_json) in enumerate(search_table()):
        folder, cfg = _case_folder(tmp_path / f"s{k:03d}", base, text)
        argv = ["search", str(cfg), "--quiet", "--top", "2", "--out", str(folder / "report")] + \
            (["--json"] if as_json else [])
        code = main(argv)
        cap = capsys.readouterr()
        outcomes[code] += 1
        why = _contract(code, cap, as_json)
        if code == 0 and not (folder / "report" / "report.html").is_file():
            why.append("exit 0 without a report")
        if why:
            failures.append(f"{case_id}: {'; '.join(why)}\n{cap.err[-800:]}")
    written = {p.name for p in tmp_path.iterdir()} - {f"s{k:03d}" for k in range(SEARCH_CASES)}
    with capsys.disabled():
        print(f"\nsearch fuzz: {sum(outcomes.values())} runs (seed {SEED + 1}): " +
              ", ".join(f"exit {c}: {outcomes[c]}" for c in (0, 1, 2)))
    assert not failures, "\n\n".join(failures)
    assert not written, f"files written outside the case folders: {sorted(written)}"
    assert _snapshot() == before
