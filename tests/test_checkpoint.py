"""The one checkpoint module (cmsoc.engine.checkpoint) under both distributed routes: the exhaustive
route's checkpoint and branch and bound's are written, read and refused by the same code, with the
same messages, and the files written before the module existed (tests/data/checkpoints/: a v2
exhaustive checkpoint and a v1 branch-and-bound checkpoint, written by the code of commit d4dabdd from
the problems below) still load.  No cluster: the chunks and subtrees are computed in-process, as the
workers compute them."""

from __future__ import annotations

import io
import json
import re

import numpy as np
import pytest

from cmsoc.engine import checkpoint as ck
from cmsoc.errors import InputError
from cmsoc.placement import bnb_dask, exhaustive_dask
from cmsoc.placement.bnb import BnBOptions, branch_and_bound, root_children
from cmsoc.placement.enumerate import chunk_plan, exhaustive_chunk, merge_chunks
from cmsoc.placement.tally import Tally
from cmsoc.placement.scoring import Scorer
from helpers import DATA

LEGACY = DATA / "checkpoints"


class Exhaustive:
    """C(14, 2) in 3 chunks, the first two finished (the legacy file's problem)."""

    def __init__(self, n_cand: int = 14):
        self.scorer = Scorer(np.random.default_rng(11).normal(size=(n_cand, 3)), 2)
        self.tally = Tally(top_k=4, seed=3, sample_size=50)
        self.plan = chunk_plan(n_cand, 2, 3, chunk=20)
        self.done = {p.index: exhaustive_chunk(self.scorer, p, 4, 3, sample_size=50) for p in self.plan[:2]}
        self.key = exhaustive_dask.fingerprint(self.scorer, self.tally, self.plan, None)
        self.about = exhaustive_dask._describe(self.scorer, self.tally, self.plan)

    def write(self, path):
        exhaustive_dask.save_checkpoint(path, self.key, self.plan, self.done, self.about)
        return path

    def read(self, path):
        return exhaustive_dask.load_checkpoint(path, self.key, self.plan, self.about, self.scorer)

    def same(self, got) -> None:
        assert sorted(got) == sorted(self.done)
        a = merge_chunks(Tally(top_k=4, seed=3, sample_size=50), self.scorer, self.done.values())
        b = merge_chunks(Tally(top_k=4, seed=3, sample_size=50), self.scorer, got.values())
        assert (a.n_evaluated, a.n_degenerate, a.degenerate_examples) == (b.n_evaluated, b.n_degenerate,
                                                                        b.degenerate_examples)
        for f in ("front", "top", "best_kappa", "sample"):
            for g in ("sets", "lam", "kappa"):
                assert np.array_equal(getattr(getattr(a, f), g), getattr(getattr(b, f), g)), (f, g)


class BranchAndBound:
    """16 candidates, n_a = 2, κ: 8 subtrees, the first five finished (the legacy file's problem)."""

    def __init__(self, n_cand: int = 16):
        self.P = np.random.default_rng(12).normal(size=(n_cand, 3))
        self.scorer = Scorer(self.P, 2)
        self.tasks = bnb_dask._with_rest(root_children(self.P, 2, "kappa", scorer=self.scorer, depth=1), 8, ())
        self.done = {}
        for i, (req, exc, _, _) in enumerate(self.tasks[:5]):
            r = branch_and_bound(self.P, 2, "kappa", BnBOptions(require=req, exclude=exc, warm_start=False),
                                 scorer=self.scorer)
            self.done[i] = bnb_dask._Outcome(i, r.best_set, float(r.best_value), r.status, float(r.bound), r.nodes,
                                             r.pruned, r.scored, r.n_new)
        self.key = bnb_dask._fingerprint(self.P, 2, "kappa", BnBOptions(), self.tasks)
        self.about = bnb_dask._about(self.P, 2, "kappa", BnBOptions(), self.tasks)

    def write(self, path):
        bnb_dask._save(path, self.key, self.tasks, self.done, self.about)
        return path

    def read(self, path):
        return bnb_dask._load(path, self.key, self.tasks, self.scorer, "kappa", self.about)

    def same(self, got) -> None:
        assert got == self.done                      # frozen dataclasses: every field equal


ROUTES = {"exhaustive": (Exhaustive, exhaustive_dask.ROUTE, "ck.npz"),
          "branch_and_bound": (BranchAndBound, bnb_dask.ROUTE, "ck.json")}


@pytest.fixture(scope="module")
def cases():
    return {name: make() for name, (make, _, _) in ROUTES.items()}


def refusal(case, path) -> str:
    """The --resume message refusing ``path``, with the file's name replaced by FILE."""
    with pytest.raises(InputError) as e:
        case.read(path)
    assert e.value.field == "--resume" and str(path) in e.value.message, e.value
    return e.value.message.replace(str(path), "FILE")


def test_both_routes_write_and_read_through_the_one_module(cases, tmp_path, monkeypatch):
    """Each route's writer and reader go through cmsoc.engine.checkpoint.save and .load (spied on, not
    replaced), and the one loader reads both files as they are: the route's payload, its arrays."""
    calls = []
    for name in ("save", "load"):
        real = getattr(ck, name)
        monkeypatch.setattr(ck, name, lambda *a, _real=real, _name=name, **k: calls.append((_name, a[1])) or
                            _real(*a, **k))
    for name, (_, route, file) in ROUTES.items():
        case = cases[name]
        path = case.write(tmp_path / file)
        case.same(case.read(path))
        raw = ck.load(path, route, case.key)                       # the same loader, without the route's reader
        assert raw.route == route and raw.problem == case.about and raw.payload["done"]
        assert bool(raw.arrays) == route.arrays
    assert calls == [(op, route) for _, route, _ in ROUTES.values() for op in ("save", "load", "load")]


def test_a_damaged_checkpoint_of_either_route_is_refused_with_the_same_message(cases, tmp_path):
    """Changed after it was written (a count in the header, the checksum kept), another version of the
    format, empty: one message for both routes, naming the file and --resume."""
    said = {}
    for name, (_, route, file) in ROUTES.items():
        case = cases[name]
        path = case.write(tmp_path / file)
        header, arrays = read(path)
        said.setdefault("changed", []).append(refusal(case, write(path, dict(header, done=header["done"][:1]), arrays)))
        header = dict(header, version=99)
        header["checksum"] = ck._checksum(header, arrays)
        message = refusal(case, write(path, header, arrays))
        said.setdefault("version", []).append(message.replace(f"reads {route.version}", "reads N"))
        path.write_bytes(b"")
        said.setdefault("empty", []).append(refusal(case, path).replace(route.title, "ROUTE"))
    assert said["changed"][0] == said["changed"][1] == ("FILE does not match its checksum: it was changed or damaged "
                                                        "after it was written; " + ck.AFRESH)
    assert said["version"][0] == said["version"][1] and "another version of cmsoc (checkpoint format 99" in \
        said["version"][0]
    assert said["empty"][0] == said["empty"][1] == f"FILE is not a cmsoc ROUTE checkpoint (an empty file); {ck.AFRESH}"


def test_content_damage_under_a_valid_checksum_is_refused_by_either_route_alike(cases, tmp_path):
    """A finished task listed twice, re-checksummed (a tampering that knows the format): the shared
    check (:func:`cmsoc.engine.checkpoint.check_done`) refuses it in the same words."""
    said = []
    for name, (_, route, file) in ROUTES.items():
        case = cases[name]
        path = case.write(tmp_path / file)
        header, arrays = read(path)
        header["done"] = header["done"] + header["done"][:1]
        header["checksum"] = ck._checksum(header, arrays)
        said.append(re.sub(r"\b(chunk|task)\b", "TASK", refusal(case, write(path, header, arrays))))
    assert said[0] == said[1] == f"FILE is not a valid checkpoint: a TASK is listed as finished twice; {ck.AFRESH}"


def test_another_problems_or_another_routes_checkpoint_is_refused_naming_the_difference(cases, tmp_path):
    for name, (make, route, file) in ROUTES.items():
        path = cases[name].write(tmp_path / file)
        other = make(n_cand=15 if name == "exhaustive" else 17)
        message = refusal(other, path)
        assert "is the checkpoint of another problem (n_cand 1" in message and " there, 1" in message, message
    with pytest.raises(InputError, match=r"not a cmsoc exhaustive-search checkpoint \(a 'cmsoc-bnb-checkpoint' file"):
        cases["exhaustive"].read(tmp_path / "ck.json")
    with pytest.raises(InputError, match=r"not a cmsoc branch-and-bound checkpoint \(a 'cmsoc-exhaustive-checkpoint'"):
        cases["branch_and_bound"].read(tmp_path / "ck.npz")


@pytest.mark.parametrize("name, file", [("exhaustive", "exhaustive_v2.npz"), ("branch_and_bound", "bnb_v1.json")])
def test_checkpoints_written_before_the_one_module_still_load(cases, name, file):
    """The files users already have: the same format and version, the same fingerprint (the problem
    rebuilt from its seed: rounded, so another BLAS kernel still matches), the same content."""
    case = cases[name]
    case.same(case.read(LEGACY / file))


# -- the files, read and written as a tampering that knows the format would ------------------------------
def read(path) -> tuple[dict, dict]:
    data = path.read_bytes()
    if not data.startswith(b"PK"):
        return json.loads(data), {}
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return json.loads(str(z["meta"])), {k: z[k] for k in z.files if k != "meta"}


def write(path, header: dict, arrays: dict):
    if path.suffix == ".json":
        path.write_text(json.dumps(header))
    else:
        buf = io.BytesIO()
        np.savez(buf, meta=np.array(json.dumps(header)), **arrays)
        path.write_bytes(buf.getvalue())
    return path
