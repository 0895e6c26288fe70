"""Round four of the fuzz (#34): each cause the fuzz found, reproduced as the issue describes it."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from cmsoc.errors import InputError
from cmsoc.placement import bnb_dask
from cmsoc.placement.bnb import BnBOptions, branch_and_bound, root_children
from cmsoc.placement.scoring import Scorer


def participation(n_cand: int, n_m: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n_cand, n_m))


# -- robust worst case: a set's κ is its worst model's κ for the objective κ -------------------------
def test_distributed_scorer_of_several_models_rates_the_objectives_worst_case():
    """The Dask route built its RobustScorer for the score whatever the objective: a best set's κ was
    the worst *score*'s model's κ, below the set's nominal κ and below its own κ bound."""
    rng = np.random.default_rng(3)
    P = [participation(20, 3, 1)]
    P.append(P[0] * (1 + 0.3 * rng.normal(size=P[0].shape)))
    P.append(P[0] * (1 + 0.3 * rng.normal(size=P[0].shape)))
    sets = np.array([[i, j] for i in range(20) for j in range(i + 1, 20)])
    per = [Scorer(p, 2)(sets) for p in P]
    worst = np.max([np.where(s.degenerate, np.inf, s.kappa) for s in per], axis=0)
    got = bnb_dask._scorer(P, 2, "kappa")(sets)
    assert np.array_equal(np.where(got.degenerate, np.inf, got.kappa), worst)
    assert np.all(got.kappa[~got.degenerate] >= per[0].kappa[~got.degenerate])      # never below the nominal's


# -- branch-and-bound checkpoints ----------------------------------------------------------------
B = participation(24, 3, 7)


def tasks_and_outcomes(P=B, n_a=2, objective="kappa"):
    """The tasks of the Dask route and their outcomes computed in-process (as the workers do)."""
    scorer = Scorer(np.asarray(P), n_a)
    tasks = bnb_dask._with_rest(root_children(P, n_a, objective, scorer=scorer, depth=2), 16, ())
    outs = {}
    for i, (req, exc, _, _) in enumerate(tasks):
        r = branch_and_bound(P, n_a, objective, BnBOptions(require=req, exclude=exc, warm_start=False), scorer=scorer)
        outs[i] = bnb_dask._Outcome(i, r.best_set, float(r.best_value), r.status, float(r.bound), r.nodes, r.pruned,
                                    r.scored, r.n_new)
    return scorer, tasks, outs


def write(path, key, tasks, outs, edit=None):
    bnb_dask._save(path, key, tasks, outs)
    if edit is not None:
        body = json.loads(path.read_text())
        body.pop("checksum")
        edit(body["done"])
        body["checksum"] = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
        path.write_text(json.dumps(body))
    return path


def test_bnb_fingerprint_ignores_the_last_bits_of_the_participation():
    """Another BLAS kernel (OPENBLAS_CORETYPE) changes the participation in its last bits: the same
    problem was refused on --resume as "another problem"."""
    scorer, tasks, _ = tasks_and_outcomes()
    opts = BnBOptions()
    noisy = B * (1 + 4e-16 * np.random.default_rng(0).standard_normal(B.shape))
    assert not np.array_equal(noisy, B)
    assert bnb_dask._fingerprint(B, 2, "kappa", opts, tasks) == bnb_dask._fingerprint(noisy, 2, "kappa", opts, tasks)
    assert bnb_dask._fingerprint(B, 2, "kappa", opts, tasks) != bnb_dask._fingerprint(B * (1 + 1e-4), 2, "kappa",
                                                                                      opts, tasks)


def test_bnb_checkpoint_intact_loads(tmp_path):
    scorer, tasks, outs = tasks_and_outcomes()
    path = write(tmp_path / "ck.json", "k", tasks, outs)
    assert bnb_dask._load(path, "k", tasks, scorer, "kappa").keys() == outs.keys()


def first_with_best(done):
    return next(d for d in done if d["best_set"] is not None)


@pytest.mark.parametrize("edit, words", [
    (lambda done: first_with_best(done).update(best_set=[0, 999]), "not 2 increasing indices of the 24 candidates"),
    (lambda done: first_with_best(done).update(best_value=first_with_best(done)["best_value"] / 2),
     "for its best set"),
    (lambda done: done[0].update(pruned=-5), "negative counts (pruned -5)"),
    (lambda done: done[0].update(scored=10**6), "more than its"),
    (lambda done: first_with_best(done).update(best_set=first_with_best(done)["best_set"][::-1]), "increasing"),
])
def test_bnb_checkpoint_content_is_checked_not_only_its_checksum(tmp_path, edit, words):
    """A checkpoint re-written with a valid checksum: a best set out of range ended in IndexError, κ halved
    was accepted (a wrong best κ, exit 0), negative counts reported "n_pruned −5"."""
    scorer, tasks, outs = tasks_and_outcomes()
    path = write(tmp_path / "ck.json", "k", tasks, outs, edit)
    with pytest.raises(InputError) as e:
        bnb_dask._load(path, "k", tasks, scorer, "kappa")
    assert e.value.field == "--resume" and str(path) in e.value.message and words in e.value.message, e.value.message


# -- exhaustive (Dask) checkpoints: stored κ rescored ------------------------------------------------
def test_exhaustive_checkpoint_with_every_kappa_halved_is_refused():
    """κ halved in the front, the top and the best together kept "best κ ≤ every κ" and was accepted."""
    from cmsoc.placement import exhaustive_dask as dist
    from cmsoc.engine.checkpoint import Damaged as _Damaged
    from cmsoc.placement.exhaustive_dask import _rescored

    scorer = Scorer(B, 2)
    sets = np.array([[0, 1], [2, 5]])
    s = scorer(sets)
    _rescored(scorer, sets, s.lam, s.kappa, "chunk 0: its top")          # its own values: fine
    with pytest.raises(_Damaged, match="κ"):
        _rescored(scorer, sets, s.lam, s.kappa / 2, "chunk 0: its top")
    assert dist.fingerprint.__doc__ and "rounded" in dist.fingerprint.__doc__


# -- maneuvers --------------------------------------------------------------------------------------
def modal_problem(n=3, n_a=2, R=1.0, w_max=30.0, seed=0):
    from cmsoc.control.problem import ModalProblem
    rng = np.random.default_rng(seed)
    omega = np.linspace(1.0, w_max, n)
    return ModalProblem(omega, rng.normal(size=(n, n_a)), np.zeros(n), np.zeros(n), np.full(n, R),
                        np.diag(0.02 * omega))


def x0_of(n):
    return np.r_[np.linspace(0.05, 0.01, n), np.zeros(n)]


def test_maneuver_far_shorter_than_the_fastest_period_is_refused_naming_the_horizon():
    """t_f = 2e-8 s exited 0 "feasible" with cost −9.9e15 (the gantry: 1.5e17 N, missing rest by 1.5)."""
    from cmsoc.maneuver import Request, plan
    p = modal_problem()
    with pytest.raises(InputError) as e:
        plan(p, x0_of(3), Request(horizon=2e-8))
    assert e.value.field == "maneuver.horizon" and "too short" in e.value.message and "2e-08 s" in e.value.message


@pytest.mark.parametrize("R", [1e-20, 1e-150, 1e150])
def test_maneuver_with_tiny_or_huge_effort_weights_is_the_same_maneuver(R):
    """R = 1e-150 ended in "internal error (ValueError: array must not contain infs or NaNs)"; R = 1e-20
    missed rest.  (Q, R) and (Q/c, R/c) have one optimal maneuver, the cost × c."""
    from cmsoc.maneuver import exact_maneuver
    ref = exact_maneuver(modal_problem(), x0_of(3), 3.0)
    got = exact_maneuver(modal_problem(R=R), x0_of(3), 3.0)
    assert got.info["terminal_error"] < 1e-8
    assert np.allclose(got.forces, ref.forces, rtol=1e-6, atol=1e-9 * np.abs(ref.forces).max())
    assert got.cost == pytest.approx(ref.cost * R, rel=1e-6)


@pytest.mark.slow
def test_maneuver_over_a_very_long_horizon_is_quick_and_small():
    """10 modes over t_f = 1e4 s ran over 120 s (IPOPT's check on a mesh that cannot resolve 10⁶ periods,
    and an expm per sample once the propagator had more than 2·10⁵ steps)."""
    import time
    import tracemalloc
    from cmsoc.maneuver import Request, plan
    p = modal_problem(n=10, n_a=3, w_max=300.0)
    t0 = time.perf_counter()
    tracemalloc.start()
    r = plan(p, x0_of(10), Request(horizon=1e4))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert time.perf_counter() - t0 < 20 and peak < 512 * 2**20
    assert r.feasible and any("collocation check skipped" in d for d in r.diagnostics)
    assert r.exact.info["terminal_error"] < 1e-6


def test_propagator_anchors_on_demand_match_expm():
    import scipy.linalg as la
    from cmsoc.maneuver.exact import _Propagator
    rng = np.random.default_rng(1)
    w = rng.uniform(1, 100, 4)
    M = la.block_diag(*[np.array([[-0.01 * x, x], [-x, -0.01 * x]]) for x in w])
    T = np.eye(8) + 0.1 * rng.normal(size=(8, 8))
    M = T @ M @ np.linalg.inv(T)
    c = rng.normal(size=8)
    p = _Propagator(M, c, 1e4)
    assert p.dense and p.steps > 10**6
    s = np.r_[0.0, np.sort(rng.uniform(0, 1e4, 50)), 1e4]
    ref = np.einsum("tij,j->ti", la.expm(s[:, None, None] * M[None]), c)
    assert np.abs(p(s) - ref).max() <= 1e-11 * np.abs(ref).max()


# -- the command line: outputs, messages -------------------------------------------------------------
from pathlib import Path  # noqa: E402

from cmsoc.cli import main  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("command, option", [("control", "--plots"), ("maneuver", "--plots"), ("search", "--out")])
def test_dangling_symlink_output_is_refused_and_its_target_not_created(tmp_path, capsys, monkeypatch, command, option):
    """--out or --plots naming a dangling symbolic link created the link's target (does/not/exist/...)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "link").symlink_to("does/not/exist")
    config = CONFIGS / ("beam.toml" if command == "search" else "gantry.toml")
    code, out, err = run(capsys, command, config, option, "link")
    assert code == 2 and f"{option}: link is a symbolic link to does/not/exist, which does not exist" in err
    assert err.count("\n") == 1 and not (tmp_path / "does").exists()


def test_mistyped_command_is_named_with_the_closest_one(capsys):
    """`cmsoc-place serach cfg.toml` blamed the file ("cfg.toml: No such command")."""
    code, out, err = run(capsys, "serach", CONFIGS / "beam.toml")
    assert code == 2 and err.startswith("error: no such command 'serach': did you mean 'search'?")
    assert "beam.toml" not in err


@pytest.mark.parametrize("data, words", [
    (b"\xff\xfe\x00\x01binary", "not a UTF-8 text file (byte 0xff at line 1, column 1): a binary file"),
    (b'[model]\nname = "caf\xe9"\n', "not a UTF-8 text file (byte 0xe9 at line 2, column 12): text in another encoding"),
])
def test_non_utf8_file_is_not_a_number_the_reader_cannot_convert(tmp_path, capsys, data, words):
    """A binary or Latin-1 file read "a number the TOML reader cannot convert (utf-8 codec ...)"."""
    path = tmp_path / "bad.toml"
    path.write_bytes(data)
    code, out, err = run(capsys, "modes", path)
    assert code == 2 and words in err and "cannot convert" not in err


def test_5000_digit_integer_names_its_field(tmp_path, capsys):
    path = tmp_path / "big.toml"
    path.write_text((CONFIGS / "beam.toml").read_text().replace("[search]", "[search]\ntop = " + "9" * 5000, 1))
    code, out, err = run(capsys, "modes", path)
    assert code == 2 and "search.top: a number the TOML reader cannot convert at line" in err


@pytest.mark.parametrize("where", ["[search]\n", ""])
def test_empty_key_names_its_table(tmp_path, capsys, where):
    """An empty key printed as `search.: unknown key`."""
    text = (CONFIGS / "beam.toml").read_text()
    text = text.replace("[search]\n", '[search]\n"" = 1\n', 1) if where else '"" = 1\n' + text
    path = tmp_path / "empty.toml"
    path.write_text(text)
    code, out, err = run(capsys, "modes", path)
    assert code == 2 and 'holds an empty key ("" = ...)' in err
    assert ("search: holds" in err) if where else ("the top level holds" in err)


def test_modal_transient_memory_is_the_results_only():
    """verify --dt 1e-7 passed the guard (which counts the results) and then took 3 GiB: e^{λt} of every sample
    at once.  Now the temporaries are blocks: the peak is the results' size plus a little."""
    import tracemalloc
    from cmsoc import verify as vf
    from cmsoc.control.response import Flow  # noqa: F401  (the control stage's closed form, blocked too)
    n, K, n_t = 6, 8, 400_000
    rng = np.random.default_rng(0)
    force = vf.ExponentialForce(rng.normal(size=(2, K)) + 0j, -rng.uniform(1, 5, K) + 1j * rng.uniform(1, 50, K))
    t = np.linspace(0, 1, n_t)
    tracemalloc.start()
    r = vf.modal_transient(np.linspace(1, 40, n), np.full(n, 0.1), rng.normal(size=(n, 2)), np.ones(2 * n), force, t)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert r.states.shape == (n_t, 2 * n)
    assert peak < r.states.nbytes + 64 * 2**20
