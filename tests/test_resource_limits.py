"""Resource estimates before work, and the size and hang causes of issue #34, one regression each.

* the control stage's dense solution (a Riccati solve of 600 modes ran over 120 s unannounced): its work
  estimated from the pencil's order and refused beyond RICCATI_TIME_LIMIT, before any of it is computed;
* the verification stage: the modal closed form evaluated through one propagator per grid (no full modal
  states kept), the load-step recurrence run in compiled code (a Python loop per step before), Newmark's
  force in blocks, the full-model loop not decomposed twice, and the memory estimate counting what the
  stage holds (it was ~2× low: ``--dt 1e-7`` passed the guard and took 1.8–3 GiB);
* the local search's seen sets (3 GiB in 59 s for a million beam positions): 8 bytes a set, a sampled
  neighbourhood and a budget of scorings;
* ``state_space``: its DOF limit checked before anything is allocated, and arguments of the wrong kind
  named;
* sizes declared in files and meshes: a Matrix Market file named ``.dat`` read by its header like a
  ``.mtx``, and a line of 150,000 divisions refused as a size limit, not called a mechanism.
"""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

import cmsoc
from cmsoc import control as ctl
from cmsoc import verify as vf
from cmsoc.control.problem import solution_seconds
from cmsoc.errors import InputError
from cmsoc.tolerances import LOCAL_MAX_SCORED, RICCATI_TIME_LIMIT, TRANSIENT_MEMORY_LIMIT
from helpers import assert_bad_input, chain_model, parse_json, run_cli


# -- the control stage's size ------------------------------------------------------------------------
def _modal_problem(n: int, n_a: int = 2) -> ctl.ModalProblem:
    rng = np.random.default_rng(0)
    omega = np.sort(rng.uniform(1.0, 100.0, n))
    return ctl.ModalProblem(omega, rng.standard_normal((n, n_a)), omega**2, np.ones(n), np.ones(n),
                            np.diag(0.01 * omega))


def test_a_riccati_solve_of_600_modes_is_refused_with_its_estimate_before_it_starts():
    """600 modes, 2 actuators: a pencil of order 2,402, ~4 min measured; refused in no time, with the order,
    the estimate and the limit.  Both routes and the checked solve refuse alike."""
    p = _modal_problem(600)
    assert solution_seconds(600, 2) > RICCATI_TIME_LIMIT
    for call in (lambda: ctl.solve(p), lambda: ctl.solve(p, "operator"), lambda: ctl.solve_checked(p),
                 lambda: ctl.riccati_route(p)):
        start = time.perf_counter()
        with pytest.raises(InputError) as err:
            call()
        assert time.perf_counter() - start < 1.0
        assert err.value.field == "modes"
        assert "2,402" in err.value.message and "limit of 60 s" in err.value.message


def test_a_small_control_stage_is_not_refused_and_a_long_one_says_so():
    """The estimate grows as the order³: 20 modes are far below the limit and solve as before; the note of
    a long (allowed) solve appears only above RICCATI_NOTE_SECONDS."""
    assert solution_seconds(20, 2) < 0.1 < solution_seconds(100, 2) < solution_seconds(300, 2)
    law, _, notes = ctl.solve_checked(_modal_problem(20))
    assert np.all(law.poles.real < 0)
    assert not any("estimated at" in n for n in notes)


def test_the_control_command_refuses_a_400_mode_case_naming_the_modes(tmp_path, capsys):
    """The command line: a 400-DOF spring chain with every mode controlled is refused (exit 2, one line)
    with the estimate, before the solve; the time is the modal analysis's."""
    n = 400
    path = chain_model(tmp_path, n=n)
    text = path.read_text(encoding="utf-8").replace("modes = 3", f"modes = {n}")
    path.write_text(text, encoding="utf-8")
    start = time.perf_counter()
    code, out, err = run_cli(capsys, "control", path, "--case", "c2")
    assert time.perf_counter() - start < 20
    # the control stage's "modes" passed on by cases.control_case as the case's field, with the file
    assert_bad_input(code, out, err, "error: mutant.toml: cases[1].modes: ", f"n_m = {n} modes", "limit of 60 s")


# -- the verification stage ----------------------------------------------------------------------------
def _modal_case(seed: int = 3):
    """Seven modes of every kind: rigid (undamped, damped), under-damped, undamped, critical (a repeated
    root), over-damped, lightly damped; two actuators; a closed-form force of six decaying exponentials."""
    rng = np.random.default_rng(seed)
    omega = np.array([0.0, 0.0, 1.0, 5.0, 10.0, 20.0, 40.0])
    delta = np.array([0.0, 0.3, 2.0, 0.0, 20.0, 45.0, 0.8])
    phiB = rng.normal(size=(7, 2))
    x0 = rng.normal(size=14)
    force = vf.ExponentialForce(rng.normal(size=(2, 6)) + 1j * rng.normal(size=(2, 6)),
                                -rng.uniform(1, 5, 6) + 1j * rng.uniform(1, 50, 6))
    return omega, delta, phiB, x0, force


def test_the_closed_form_through_one_propagator_equals_it_sample_by_sample():
    """On a uniform grid a block is e^{μt₀}·e^{μjΔt} (one propagator); on any other grid e^{μt} is taken per
    sample.  The two agree to rounding on the same times, for every kind of mode."""
    omega, delta, phiB, x0, force = _modal_case()
    t = np.arange(0.0, 2.0 + 5e-6, 1e-5)
    uniform = vf.modal_transient(omega, delta, phiB, x0, force, t).states
    jittered = t.copy()
    jittered[1::2] += 1e-3 * 1e-5                    # off the grid: the per-sample route, at the shifted times
    direct = vf.modal_transient(omega, delta, phiB, x0, force, jittered).states
    response = vf.forced_response(omega, delta, phiB, x0, force)
    odd = np.arange(len(t)) % 2 == 0                   # the samples the jitter left in place
    scale = np.abs(uniform).max()
    assert np.abs(uniform[odd] - direct[odd]).max() <= 1e-12 * scale
    # at t = 0 the closed form is the initial state; its derivative obeys the modal equations
    np.testing.assert_allclose(response.evaluate(np.zeros(1))[0], x0, rtol=0, atol=1e-12 * np.abs(x0).max())


def _stepped(omega, delta, phiB, x0, force: vf.SampledForce) -> np.ndarray:
    """The exact linear-load recurrence step by step (the loop the stage ran before)."""
    n = len(omega)
    states = np.empty((len(force.times), 2 * n))
    states[0] = x0
    for j, h in enumerate(np.diff(force.times)):
        E, G0, G1 = vf._propagators(omega, delta, float(h))
        x = np.stack([states[j, :n], states[j, n:]], axis=1)
        f0, f1 = phiB @ force.values[j], phiB @ force.values[j + 1]
        nxt = np.einsum("nij,nj->ni", E, x) + G0 * f0[:, None] + G1 * f1[:, None]
        states[j + 1, :n], states[j + 1, n:] = nxt[:, 0], nxt[:, 1]
    return states


def test_the_load_step_recurrence_in_runs_equals_the_step_by_step_loop():
    """A schedule of two load steps and an irregular tail (steps too short for a run): the runs stepped by
    first-order recurrences in each mode's Schur form agree with the step-by-step loop to rounding."""
    omega, delta, phiB, x0, force = _modal_case()
    grid = vf.load_step_grid(0.6, [(1e-4, 0.1), (1e-3, 0.5)])
    tail = 0.6 + np.cumsum(np.random.default_rng(1).uniform(1e-4, 1e-3, 40))
    times = np.concatenate([grid, tail])
    sampled = vf.SampledForce(times, force(times))
    got = vf.modal_transient(omega, delta, phiB, x0, sampled).states
    ref = _stepped(omega, delta, phiB, x0, sampled)
    assert np.abs(got - ref).max() <= 1e-10 * np.abs(ref).max()


def test_a_million_load_steps_take_seconds_not_a_minute():
    """The 600-DOF chain's --load-step 1e-5 over 10 s (1e6 steps) took 55 s in a Python loop a step.  Now
    4e5 steps of 4 modes take 0.5 s on an idle 2-core machine (the loop: ≥ 10 µs a step, ≥ 4 s); the
    bound leaves room for a loaded machine (2 s was exceeded under a full parallel run)."""
    omega, delta = np.array([1.0, 7.0, 20.0, 45.0]), np.array([0.02, 0.1, 0.0, 0.9])
    phiB = np.random.default_rng(2).normal(size=(4, 1))
    times = vf.load_step_grid(4.0, 1e-5)
    force = vf.SampledForce(times, np.sin(3.0 * times)[:, None])
    start = time.perf_counter()
    r = vf.modal_transient(omega, delta, phiB, np.ones(8), force)
    assert time.perf_counter() - start < 4.0
    assert r.states.shape == (400_001, 8) and np.all(np.isfinite(r.states))


def test_the_transient_memory_estimate_is_not_low(frame):
    """verify_case at dt = 1e-6 (400,001 samples): the traced peak stays within the estimate that the
    stage refuses by (transient_bytes: results, passive response, the control stage's response and error
    on the grid) plus the blocks' temporaries; the estimate is not absurdly high either."""
    from cmsoc.cases import verify_case

    case = frame.case("verify2")
    verify_case(frame, case, modes=4, dt=1e-3)                     # modes and control stage cached
    tracemalloc.start()
    r = verify_case(frame, case, modes=4, dt=1e-6)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    samples, n_out = len(r.times), len(r.outputs)
    assert samples == 400_001
    estimate = vf.transient_bytes(samples, 4, case.modes, n_out)
    assert peak <= estimate + 48 * 2**20, (peak / 2**20, estimate / 2**20)
    assert estimate <= 4 * peak


def test_the_chains_dt_1e7_is_refused_before_any_work(tmp_path, capsys):
    """dt = 1e-7 over 1 s on the fuzz's spring chain: 1e7 samples passed the former guard and took 1.8 GiB
    in 30 s; refused now, in well under a second, with the samples and the size."""
    path = chain_model(tmp_path)
    start = time.perf_counter()
    code, out, err = run_cli(capsys, "verify", path, "--dt", "1e-7")
    assert time.perf_counter() - start < 5
    assert_bad_input(code, out, err, "mutant.toml", "--dt", "10,000,001 samples", "GiB", "more than the limit")


def test_earlier_cases_held_count_towards_the_limit():
    """A command that holds every case before it prints: the cases before count (stored_bytes)."""
    samples = 3_000_000
    alone = vf.check_transient_size(samples, 4, 2, 2, dt=2e-7, t_end=0.6)
    assert alone < TRANSIENT_MEMORY_LIMIT
    kept = 3 * vf.stored_bytes(samples, 2)
    with pytest.raises(InputError) as err:
        vf.check_transient_size(samples, 4, 2, 2, dt=2e-7, t_end=0.6, kept=kept, kept_cases=3)
    assert err.value.field == "verification.dt" and "the 3 case(s) before it" in err.value.message


def test_newmark_force_in_blocks_equals_the_force_a_step_at_a_time(frame):
    """Newmark evaluates the closed-form force for a block of steps; a force that takes one time at a time
    is still called step by step.  Both give the same integration."""
    from cmsoc.cases import control_case

    cc = control_case(frame, frame.case("verify2"))
    m = frame.model
    B = m.input_matrix(frame.actuator_list(["F2"]))
    F = vf.control_force(cc.flow, cc.law.gains)
    system = vf.SecondOrderSystem(M=m.mass, K=m.stiffness, B=B, rows=m.dof_rows(["7.ux"]))
    from cmsoc.analysis import analysis

    phi = analysis(frame).modes_upto(2).shapes[:, :2]
    u0, v0 = phi @ cc.x0[:2], phi @ cc.x0[2:]
    blocked = vf.newmark(system, F, u0, v0, 1e-4, 0.05)
    one_by_one = vf.newmark(system, lambda t: F(float(np.asarray(t).ravel()[0])), u0, v0, 1e-4, 0.05)
    # the same to rounding (a force evaluated on a vector of times differs in its last bits)
    np.testing.assert_allclose(blocked.outputs, one_by_one.outputs, rtol=0, atol=1e-12 * np.abs(blocked.outputs).max())


def test_the_full_model_loop_is_not_decomposed_twice(frame):
    """With n_v = every mode the sensor loop on the full model is the n_v-mode loop: one eigen-decomposition
    of order 2·n_dof, not two (5.8 s each at 600 DOFs)."""
    from cmsoc.cases import verify_case

    r = verify_case(frame, frame.case("spill2"), modes=frame.model.max_modes, method="modal", outputs=["7.ux"])
    assert r.closed_loop_full is r.closed_loop


# -- verify: every case, one at a time; figures of long series (issue #34's last verify reproduction) --------
def _chain_of_cases(tmp_path, count: int = 4, dt: float = 5e-6) -> Path:
    """The spring chain with no [verification] case (every case runs), ``count`` cases of 3 modes and
    1/dt + 1 samples each."""
    cases = "".join(f'[[cases]]\nname = "k{i}"\nactuators = ["A1", "A2"]\nmodes = 3\n' for i in range(count - 2))
    path = chain_model(tmp_path, extra=f"dt = {dt}\nt_end = 1.0\n{cases}")
    path.write_text(path.read_text(encoding="utf-8").replace('[verification]\ncase = "c2"\n', "[verification]\n"),
                    encoding="utf-8")
    return path


def test_every_case_is_verified_one_at_a_time(tmp_path, capsys):
    """`verify` of every case holds one case's histories at a time: at dt = 1e-7 the frame's nine cases of
    4 million samples took 2.0 GB (3.1 GB with --plots) held together, now 0.6 GB.  Four cases of 200,001
    samples: the traced peak stays within one case's transient (transient_bytes) and one case's stored
    histories (plus the blocks' temporaries, ~5 MiB), below the three cases' histories the former command
    held beside the fourth's transient."""
    path = _chain_of_cases(tmp_path)
    run_cli(capsys, "verify", path, "--dt", "1e-3", "--quiet")          # imports and caches before tracing
    tracemalloc.start()
    code, out, err = run_cli(capsys, "verify", path, "--quiet", "--json")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert code == 0, err
    cases = parse_json(out)["cases"]
    assert [c["name"] for c in cases] == ["c1", "c2", "k0", "k1"]
    assert all(c["max_abs_error"] is not None for c in cases)
    samples, n_v = 200_001, 4                     # 1/dt + 1; the chain's 4 modes (n_v's default, at most the DOFs)
    one_case = vf.transient_bytes(samples, n_v, 3, 2) + vf.stored_bytes(samples, 2)
    held_before = 3 * vf.stored_bytes(samples, 2) + vf.transient_bytes(samples, n_v, 3, 2)
    assert peak <= one_case + 8 * 2**20 < held_before, (peak / 2**20, one_case / 2**20, held_before / 2**20)


def test_the_summarised_view_prints_what_the_full_results_print(frame):
    """VerifyView.summarised forms each error line while the histories exist and keeps the cases without
    them: its text and JSON are the full results' exactly."""
    from cmsoc.cases import verify_case
    from cmsoc.report.views import VerifyView

    results = [verify_case(frame, frame.case(name), dt=1e-3) for name in ("verify2", "spill2")]
    full, kept = VerifyView(tuple(results)), VerifyView.summarised(iter(results))
    assert kept.lines() == full.lines() and kept.to_dict() == full.to_dict()
    assert all(len(r.times) == 0 and r.response.shape == (0, 2) for r in kept.cases)
    assert all(len(r.times) == 401 for r in results)                  # the results themselves untouched


def test_an_envelope_keeps_every_runs_extremes_exactly():
    """A long series (1,000,003 samples: the last run shorter) with one spike up and one down: at most 2·bins
    points, in time order, each run's min and max exactly (so the series' own extremes at their times);
    a short series is drawn as it is."""
    from cmsoc.report.plots import ENVELOPE_BINS, envelope

    rng = np.random.default_rng(5)
    n = 1_000_003
    t = np.linspace(0.0, 1.0, n)
    y = np.sin(40 * t) + 0.01 * rng.standard_normal(n)
    y[123_457], y[876_543] = 7.0, -3.0
    te, ye = envelope(t, y)
    assert len(te) <= 2 * ENVELOPE_BINS and np.all(np.diff(te) >= 0)
    assert ye.max() == 7.0 and te[np.argmax(ye)] == t[123_457]
    assert ye.min() == -3.0 and te[np.argmin(ye)] == t[876_543]
    k = -(-n // ENVELOPE_BINS)
    runs = [y[lo:lo + k] for lo in range(0, n, k)]
    assert len(te) == 2 * len(runs)
    np.testing.assert_array_equal(ye[0::2].clip(max=ye[1::2]), [r.min() for r in runs])     # each pair: min, max
    np.testing.assert_array_equal(np.maximum(ye[0::2], ye[1::2]), [r.max() for r in runs])
    short = np.arange(2 * ENVELOPE_BINS, dtype=float)
    assert envelope(short, short)[1] is short


def test_verify_figures_are_envelopes_with_a_placed_legend(tmp_path, capsys):
    """--plots of 100,001 samples: the figures written, each line at most 2·ENVELOPE_BINS points, the
    legend's place given (matplotlib warns on stderr when its default "best" is slow: it was, for every
    case at 4 million points), and nothing on stderr."""
    import cmsoc
    from cmsoc.cases import verify_case
    from cmsoc.report.plots import ENVELOPE_BINS, verification_figures

    path = _chain_of_cases(tmp_path, count=2, dt=1e-5)
    code, _, err = run_cli(capsys, "verify", path, "--case", "c1", "--quiet", "--plots", tmp_path / "figs")
    assert code == 0 and err == "", err
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        f"c1_{k}.{e}" for k in ("verification", "verification_difference") for e in ("png", "svg")]
    study = cmsoc.load_study(path)
    r = verify_case(study, study.case("c1"))
    assert len(r.times) == 100_001
    figs = verification_figures(r)
    lines = [line for fig in figs.values() for ax in fig.axes for line in ax.get_lines()]
    assert len(lines) == 8 and all(len(line.get_xdata()) <= 2 * ENVELOPE_BINS for line in lines)
    legend = figs["verification"].axes[0].get_legend()
    assert legend is not None and not legend._loc_used_default


def test_the_load_step_count_is_the_grids_length_without_the_grid():
    """The estimate before work counts the load-step grid's samples without building it: one step, a
    schedule, a step that does not divide t_end, a schedule that ends before t_end."""
    for t_end, steps in ((1.0, 1e-3), (0.6, [(1e-4, 0.1), (1e-3, 0.5)]), (1.0, 0.3), (1.0, [(0.01, 0.25)]),
                         (0.4, [(1e-4, 0.05), (1e-3, 0.4)])):
        assert vf.load_step_samples(t_end, steps) == len(vf.load_step_grid(t_end, steps))
    assert vf.load_step_samples(10.0, 1e-12) == 10**13 + 1                   # counted, not allocated


def test_a_defective_loops_sampled_force_is_refused_naming_dt():
    """A closed loop with repeated roots has its force sampled at min(dt, DEFECTIVE_LOAD_STEP): a grid too
    large is the time step's (or t_end's) doing, not a load step the user gave."""
    args = (4e6 + 1, 40, 3, 2, 1)
    with pytest.raises(InputError) as err:
        vf.check_transient_size(*args, sampled=True, dt=1e-7, t_end=0.4, step_given=False)
    assert err.value.field == "verification.dt" and "repeated roots" in err.value.message
    with pytest.raises(InputError) as err:
        vf.check_transient_size(*args, sampled=True, dt=1e-7, t_end=0.4)
    assert err.value.field == "verification.load_step"


# -- the local search -------------------------------------------------------------------------------------
def test_seen_sets_count_each_set_once_exact_and_hashed():
    """Exact keys (n^{n_a} < 2⁶³) and hashed ones (beyond): the first of equal rows is new, a row met before
    is not, across calls and the merges of the sorted runs."""
    from cmsoc.placement.local_search import SeenSets

    rng = np.random.default_rng(0)
    for n, k in ((1000, 3), (10**6, 4)):
        seen, met = SeenSets(n), set()
        for _ in range(40):
            sets = np.sort(rng.integers(0, min(n, 60), size=(50, k)), axis=1)   # many repeats
            mask = seen.fresh(sets)
            expect = []
            for row in map(tuple, sets):
                expect.append(row not in met)
                met.add(row)
            assert mask.tolist() == expect
        assert len(seen) == len(met)


def test_a_million_positions_local_search_is_bounded():
    """A million candidates, n_a = 2 (the fuzz's beam `positions = 1e6`: 3 GiB in 59 s): each step scores a
    sample of the 2e6-set neighbourhood, the search stops at its budget, each set is tallied once, and the
    memory stays small.  A budget of 400,000 scorings keeps the test fast; the default is LOCAL_MAX_SCORED."""
    from cmsoc.placement.local_search import local_search
    from cmsoc.placement.scoring import Scorer
    from cmsoc.placement.tally import Tally

    class Counting(Scorer):
        def __call__(self, sets):
            self.__dict__.setdefault("calls", []).append(len(sets))
            return super().__call__(sets)

    n = 1_000_000
    x = np.arange(1, n + 1) / (n + 1)
    scorer = Counting(np.stack([np.sin(np.pi * x), np.sin(2 * np.pi * x)], axis=1), 2)
    tracemalloc.start()
    start = time.perf_counter()
    t = local_search(scorer, Tally(top_k=3), seed=0, neighbourhood=20_000, max_scored=400_000)
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert max(scorer.calls[1:]) <= 20_000                       # the sampled neighbourhoods (after the pool)
    assert sum(scorer.calls) <= 400_000 + 20_000                 # the budget, give or take the last step
    assert t.n_evaluated <= sum(scorer.calls)
    assert seconds < 10 and peak < 256 * 2**20, (seconds, peak / 2**20)
    assert LOCAL_MAX_SCORED * 8 < 64 * 2**20                     # the seen sets at the default budget


# -- state_space -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("study_arg, case_arg, field", [
    ("gantry", None, "case"), ("gantry", 1.5, "case"), ("gantry", "nope", "case"), ("gantry", "frame", "case"),
    (None, "caseB", "study"), (2.0, "caseB", "study"), ("a string", "caseB", "study"),
])
def test_state_space_names_a_wrong_argument(request, gantry, study_arg, case_arg, field):
    """None, a float, an unknown name, a case of another study (the frame's), or no study at all: an
    InputError naming the argument, never an AttributeError."""
    study = gantry if study_arg == "gantry" else study_arg
    case = request.getfixturevalue("frame").case("case1") if case_arg == "frame" else case_arg
    with pytest.raises(InputError) as err:
        cmsoc.state_space(study, case)
    assert err.value.field == field


def test_state_space_dof_limit_is_checked_before_anything_is_allocated(tmp_path):
    """A frame of 2,103 DOFs: coordinates="dof" is refused at once with the size (5,982 DOFs ended in a
    MemoryError); the modal coordinates still work."""
    path = tmp_path / "long.toml"
    path.write_text(LONG_LINE.format(divisions=700), encoding="utf-8")
    study = cmsoc.load_study(path)
    assert study.model.n_dof > 2000
    tracemalloc.start()
    with pytest.raises(InputError) as err:
        cmsoc.state_space(study, "c", coordinates="dof")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert err.value.field == "coordinates" and "2,000 DOFs" in err.value.message and "GiB" in err.value.message
    assert peak < 16 * 2**20
    assert cmsoc.state_space(study, "c").A.shape == (2, 2)


LONG_LINE = '''title = "a long line"
[model]
type = "frame2d"
[materials.steel]
E = 2.1e11
density = 7850.0
[sections.s]
material = "steel"
area = 1e-3
Iz = 1e-6
[keypoints]
a = [0.0, 0.0]
b = [10.0, 0.0]
[[lines]]
from = "a"
to = "b"
section = "s"
divisions = {divisions}
[[supports]]
nodes = ["a", "b"]
dofs = ["ux", "uy"]
[modes]
count = 2
[actuators]
P = {{ vector = {{ "3.uy" = 1.0 }} }}
[[cases]]
name = "c"
actuators = ["P"]
modes = 1
initial_modal = [0.01]
'''


# -- sizes declared in files and meshes ----------------------------------------------------------------
@pytest.mark.parametrize("header, needle", [
    ("%%MatrixMarket matrix coordinate real symmetric\n100000000 100000000 1\n1 1 1.0\n",
     "100,000,000 × 100,000,000 is above the limit of 1,000,000 DOFs"),
    ("%%MatrixMarket matrix coordinate real general\n4 4 100000000\n1 1 1.0\n", "100,000,000 entries"),
    ("%%MatrixMarket matrix array real general\n40000 40000\n1.0\n", "needs 11.9 GiB"),
])
def test_a_matrix_market_file_named_dat_is_refused_by_its_header(tmp_path, capsys, header, needle):
    """Whatever its name, a Matrix Market file is read by its header first: 1e8 × 1e8 declared in a `.dat`
    (killed at 3 GiB before) is refused with its size, as the `.mtx` spelling is; so are more entries than
    the file holds and a dense body of GiBs."""
    path = chain_model(tmp_path)
    (tmp_path / "K.dat").write_text(header, encoding="utf-8")
    path.write_text(path.read_text(encoding="utf-8").replace('"K.mtx"', '"K.dat"'), encoding="utf-8")
    tracemalloc.start()
    code, out, err = run_cli(capsys, "modes", path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert_bad_input(code, out, err, "mutant.toml", "model.stiffness", "K.dat", needle)
    assert peak < 64 * 2**20


def test_a_line_of_150000_divisions_is_a_size_limit_not_a_mechanism(tmp_path, capsys):
    """450,000 DOFs on one line: below MAX_DOFS, but no longer resolvable in floating point (from 8,000
    elements a supported line shows zero-frequency modes).  Refused at once as a size limit, naming the
    line's divisions — not "the model is a mechanism" after 18 s."""
    path = tmp_path / "line.toml"
    path.write_text(LONG_LINE.format(divisions=150_000), encoding="utf-8")
    start = time.perf_counter()
    code, out, err = run_cli(capsys, "modes", path)
    assert time.perf_counter() - start < 5
    line = assert_bad_input(code, out, err, "line.toml", "lines[0].divisions", "150,000", "size limit of 4,000")
    assert "mechanism: " not in line and "no stiffness" not in line


def test_a_line_at_the_division_limit_meshes():
    from cmsoc.model.mesh import LineSpec, mesh_lines

    mesh = mesh_lines({"a": np.zeros(2), "b": np.array([10.0, 0.0])}, [LineSpec("a", "b", "s", 4000)])
    assert mesh.elements.shape == (4000, 2)


def test_a_newmark_run_estimated_past_the_limit_is_refused_from_its_first_steps(monkeypatch):
    """`verify --method newmark --dt 1e-7` of the thesis frame (4e6 steps) ran 115 s unannounced: its first
    NEWMARK_PROBE_STEPS steps are timed and the run, extrapolated past NEWMARK_TIME_LIMIT, refused there with
    the estimate (here with the limit lowered, on a short run, so that the test takes milliseconds)."""
    import scipy.sparse as sp

    monkeypatch.setattr(vf, "NEWMARK_TIME_LIMIT", 1e-6)
    M = sp.identity(3, format="csr")
    K = sp.csr_matrix(np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]]))
    system = vf.SecondOrderSystem(M=M, K=K, B=np.zeros((3, 1)), rows=np.eye(3))
    force = lambda t: np.zeros((np.size(t), 1)) if np.ndim(t) else np.zeros((1, 1))
    with pytest.raises(InputError) as err:
        vf.newmark(system, force, np.ones(3), np.zeros(3), 1e-3, 10.0)
    assert err.value.field == "verification.dt" and "10,000 steps of 3 DOFs would take about" in err.value.message
    monkeypatch.setattr(vf, "NEWMARK_TIME_LIMIT", 120.0)
    assert vf.newmark(system, force, np.ones(3), np.zeros(3), 1e-3, 10.0).outputs.shape == (10_001, 3)
