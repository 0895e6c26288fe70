"""Named tolerances and size limits, in one place.

Every threshold a stage compares against lives here, with the reason for its
value.  Relative tolerances are measured against a scale named in the comment
(never absolute), so results do not depend on units.

================  =========  ==================================================
name              value      meaning
================  =========  ==================================================
RANK_RTOL         1e-10      a singular value below RANK_RTOL·σ_max (of the
                             column-normalised matrix) counts as zero: the
                             relative rank of B̂, of C̃, and the vanishing-minor
                             test of the structural stage
SYMMETRY_RTOL     1e-10      |A − Aᵀ| ≤ SYMMETRY_RTOL·max|A| for M and K
DEFINITE_RTOL     1e-12      M's smallest eigenvalue must exceed this × its largest
SEMIDEFINITE_RTOL 1e-10      K's smallest eigenvalue may fall this × max|λ| below 0
GEOMETRY_RTOL     1e-9       two points closer than this × the model size coincide
LENGTH_RTOL       1e-12      a line or actuator shorter than this × the model size
ROUTE_AGREEMENT   1e-6       routes (a) and (b) may differ this much (relative) in
                             the poles before a diagnostic says so
RESIDUAL_WARN     1e-8       a Riccati/operator residual or a maneuver's terminal
                             error above this is reported as inaccurate
COUPLING_RTOL     1e-9       off-diagonal modal damping above this × max|Δ|
                             couples the modes
IMAG_AXIS_RTOL    1e-9       a Hamiltonian root with |Re| ≤ this × |λ|max lies
                             on the imaginary axis
DENSE_EIG_LIMIT   3000       DOFs up to which M and K are checked by a dense
                             eigenvalue computation
FULL_SPILLOVER_LIMIT 600     DOFs up to which the closed loop is also formed on
                             the full model (all modes): a dense eigen-
                             decomposition of order 2·n_dof (measured below)
MAX_CANDIDATES    1,000,000   search candidates (node pairs, positions) beyond which
                             the search refuses with the count (give max_length)
RELAXATION_CANDIDATES 20,000  candidates up to which the convex κ bound is computed
                             (0.1 s at 5,000; 0.3–1.5 s at 20,000 for n_a = 3–10;
                             skipped, and said, beyond)
DEFECTIVE_LOAD_STEP 1e-4     [s] the verification force of a defective closed loop
                             (repeated roots) is sampled at most this far apart
THREADED_FROM_DOFS 500       the eigen-solution of a model with this many DOFs or
                             more runs on every core (the mast, 1086 DOFs: 0.10 s
                             on 2 threads vs 0.16 s on 1); smaller work single-threaded
SCHEDULER_TIMEOUT 10         [s] to reach a Dask scheduler (and its first worker)
                             before the search stops with bad input
PARETO_RTOL       1e-9       Pareto dominance compares |ln λ| and ln κ on a grid of
                             this (relative in λ, κ): mirror images stay alike
VERIFY_FREQUENCY_FACTOR 3    without [verification] modes, the verification
                             model keeps every mode up to this × ω_{n_m}
                             (at least n_m + 2)
MAGNITUDE_LIMIT   1e150      a number of the configuration, or the largest
                             entry of M or K, must lie within
                             [1/MAGNITUDE_LIMIT, MAGNITUDE_LIMIT] in absolute
                             value (or be 0): the stages multiply two such
                             numbers (K − σM, ω²·M, norms), which must stay
                             inside the float range 1e±308
MAX_DOFS          1,000,000  a frame mesh with more DOFs is refused before it
                             is meshed: assembly and the shift-invert
                             eigen-solution then take minutes and GiBs
BYTES_PER_DOF     1500       measured peak memory of meshing + eigen-solution
                             of a frame2d (frame3d: ×4), for the estimate the
                             refusal quotes
MODES_MEMORY_LIMIT 8 GiB     the mode shapes Φ (n_dof × count, float64) and
                             the ~4 working copies the stages make must fit
                             here (a third of a 24 GiB workstation)
PEAK_SEARCH_SAMPLES 2e6      samples at most in the closed loop's peak-force
                             search (a pole with α → 0 would ask for 50/α s)
RIGID_RTOL        1e-15      a mode is rigid when |ω²| ≤ ε_K·|φ|ᵀ|K||φ| (+ the
                             backward error of matrices from a file), ε_K =
                             max(RIGID_RTOL, the file's rounding): modal.rigid_tolerance
STILL_RTOL        1e-9       an output whose peak is below this × ‖row‖·‖x(0)‖
                             does not move (no settling time of rounding noise)
EMPTY_RTOL        1e-12      a Nastran g-set DOF with neither mass nor stiffness
                             (diagonal below this × the largest of its kind)
PARALLEL_RTOL     1e-9       a bar's orientation vector parallel to its axis
RIGID_MOTION_RTOL 1e-8       a rigid-body motion survives a deck's constraints
F06_RIGID_RTOL    1e-6       an f06 eigenvalue within this × the first elastic
                             one is a rigid mode's printed noise
FINGERPRINT_BITS, CHECKPOINT_RTOL, PROPAGATOR_*, MANEUVER_TERMINAL_LIMIT,
COLLOCATION_CHECK_*, TRANSIENT_BLOCK: checkpoints, propagators, maneuvers and
                             transients (each explained where it is defined below)
RICCATI_*, MAX_LINE_DIVISIONS, LOCAL_NEIGHBOURHOOD, LOCAL_MAX_SCORED: the control
                             stage's work estimate, the divisions of one line, the
                             local search's neighbourhood and budget (measured below)
================  =========  ==================================================
"""

from __future__ import annotations

import numpy as np

RANK_RTOL = 1e-10
SYMMETRY_RTOL = 1e-10
DEFINITE_RTOL = 1e-12
SEMIDEFINITE_RTOL = 1e-10
GEOMETRY_RTOL = 1e-9
LENGTH_RTOL = 1e-12
ROUTE_AGREEMENT = 1e-6
RESIDUAL_WARN = 1e-8
COUPLING_RTOL = 1e-9
IMAG_AXIS_RTOL = 1e-9
DENSE_EIG_LIMIT = 3000
# FULL_SPILLOVER_LIMIT: the sensor loop closed on every mode is a dense eigen-decomposition (with vectors, for
# the residual poles' modes) of order 2·n_dof.  Measured, one BLAS thread: 5.8 s at 600 DOFs, 22 s at 1,000,
# 72 s at 1,500 (≈ 2.7e-9 s × (2·n_dof)³; 2,000 DOFs, the former limit, ~3 min).
FULL_SPILLOVER_LIMIT = 600
VERIFY_FREQUENCY_FACTOR = 3.0
DEFECTIVE_LOAD_STEP = 1e-4
PARETO_RTOL = 1e-9
MAX_CANDIDATES = 1_000_000
RELAXATION_CANDIDATES = 20_000
MAGNITUDE_LIMIT = 1e150
MAX_DOFS = 1_000_000
BYTES_PER_DOF = 1500
MODES_MEMORY_LIMIT = 8 * 2**30
PEAK_SEARCH_SAMPLES = 2_000_000
SCHEDULER_TIMEOUT = 10.0
THREADED_FROM_DOFS = 500
# -- Nastran decks (cmsoc.model.nastran, cmsoc.model.f06) ----------------------------------------------
# A DOF of the g-set is empty (no mass, no stiffness: Nastran's AUTOSPC) when its reduced diagonal is at most
# EMPTY_RTOL of the largest diagonal of its kind (translations, rotations, scalar points).
EMPTY_RTOL = 1e-12
# A rigid-body motion survives the constraints when its least-squares residual in range(T) is below this
# (relative to the motion's norm).
RIGID_MOTION_RTOL = 1e-8
# A vector is parallel to a bar when |x × v| ≤ PARALLEL_RTOL |v|.
PARALLEL_RTOL = 1e-9
# An f06 eigenvalue is a rigid mode's (printed rounding noise) when |λ| ≤ F06_RIGID_RTOL × the first elastic
# one: the f06 prints ω² to 7 digits, rigid ones as ±1e-7 where the elastic ones are 1e5 (notes.md).
F06_RIGID_RTOL = 1e-6

# An output whose peak over a trajectory is within STILL_RTOL of ‖row‖·‖x(0)‖ does not move (its samples are
# the rounding of the modal coordinates, ~1e-15): it gets no settling time (cmsoc.control.output_settling_time).
STILL_RTOL = 1e-9
TINY = 1e-300          # guards divisions by a norm that may be exactly zero


def relative_rank(A: np.ndarray, rtol: float = RANK_RTOL, normalise_columns: bool = True) -> int:
    """Numerical rank of ``A`` relative to its largest singular value.

    Parameters
    ----------
    A : (m, n) array_like
    rtol : float
        Singular values ``σ ≤ rtol·σ_max`` count as zero.
    normalise_columns : bool
        Scale every column to unit norm first, so that the rank does not depend
        on the units of the columns (actuator forces, sensor types).  Zero
        columns stay zero.

    Returns
    -------
    int
        The number of singular values above ``rtol·σ_max`` (0 for a zero matrix).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    if A.size == 0:
        return 0
    if normalise_columns:
        A = A / np.maximum(np.linalg.norm(A, axis=0), TINY)
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0


def magnitude_ok(x: float) -> bool:
    """``x`` is 0 or within [1/MAGNITUDE_LIMIT, MAGNITUDE_LIMIT] in absolute value (and finite)."""
    a = abs(x)
    return a == 0 or 1.0 / MAGNITUDE_LIMIT <= a <= MAGNITUDE_LIMIT


def gib(nbytes: float) -> str:
    """``nbytes`` in GiB, for messages."""
    return f"{nbytes / 2**30:,.1f} GiB"


# -- worst peak over an energy ellipsoid of initial states (cmsoc.envelope) ----------------------------
# ENVELOPE_RTOL: relative tolerance of the worst peak max_t ‖W^{-1/2} e^{Aᵀt} c‖ (the force an actuator is
# sized for).  Far tighter than sizing needs, yet cheap: near a maximum the value error is quadratic in the
# time error (½hδ² ≤ rtol: δ ≈ 3e-5/|λ|, ~18 evaluations per refined interval), while the grid's own rounding
# (chained products of expm(Ã dt), ~1e-13 typically, ≲ 1e-10 in the worst case) stays below it; 1e-12
# could not be guaranteed, 1e-6 would save ~7 evaluations an interval.
ENVELOPE_RTOL = 1e-9
# ENVELOPE_STEP: grid step × the fastest |λ| of the closed loop: 0.1 puts ~60 samples on the fastest
# period, so between two samples of a nearly normal loop g² can exceed the larger sample by ~0.5 % at most
# (the bounds of the envelope docstring) and only the one or two intervals at a maximum are refined.
ENVELOPE_STEP = 0.1
# ENVELOPE_MAX_SAMPLES: grid samples at most (the sample budget).  A pole with α → 0 asks for a horizon
# ~ln(bound/peak)/α.  The worst case, 1e6 samples, takes (one BLAS thread) ~0.5 s at n = 3 modes and r = 6
# rows, ~3 s at n = 30, r = 6, ~12 s at n = 100, r = 6; the thesis frame needs ≤ 12,224 (0.2 s at n = 100).
ENVELOPE_MAX_SAMPLES = 1_000_000
# ENVELOPE_EIG_COND: eigenvector condition number of W^{-1/2}AᵀW^{1/2} up to which the tail bound from the
# modal coefficients a_k is used (as Flow does); beyond, the Lyapunov bound (rounding of a_k ~ cond·eps).
ENVELOPE_EIG_COND = 1e8
# ENVELOPE_FALLBACK_DECAYS: without any tail bound (the Lyapunov check fails too: nearly unstable A) the
# grid runs to this many slowest time constants 1/α_min (e^-50 ≈ 2e-22), as peak_abs does.
ENVELOPE_FALLBACK_DECAYS = 50.0
# ENVELOPE_MAX_REFINE: grid intervals refined per row at most (a strongly non-normal loop can leave many
# within the band between samples); beyond, the result's rtol states the gap the others leave.
ENVELOPE_MAX_REFINE = 64

# -- the eigen-solution (cmsoc.modal) -------------------------------------------------------------------
# RIGID_RTOL: a mode is rigid (ω = 0) when its ω² is below RIGID_RTOL × ν, ν = |φ|ᵀ|K||φ| the stiffness
# the (mass-normalised) mode shape actually engages: ω² = φᵀKφ cannot be told from the rounding of that sum.
# The computed ω² of a true rigid mode is ~ p·ε·|σ| ≤ 1e-4·p·ε·ν (σ the first shift, p ≲ 1e4 the size), so
# 1e-15 leaves a margin of 1e3 below; a supported frame's first mode has ω²/ν ≈ π⁴/(64 m⁴) with m elements
# per member (1.5e-10 at m = 400, 9e-15 at m = 2,000): 1e-15 keeps meshes to ~3,500 elements a member
# elastic.  It does not depend on the smallest mass (the 1e-13·max(K_ii/M_ii) rule did: tiny masses made
# every mode "rigid").
RIGID_RTOL = 1e-15
# EIG_RTOL: the relative accuracy in ω² the dense route aims at.  LAPACK's error in the shift-inverted
# problem M φ = μ (K − σM) φ is ε·μ_max absolute, i.e. ε·(ω² − σ)²/((ω₀² − σ)·ω²) relative in ω², which
# grows with ω² (2e-6 at the top of a 54-DOF spectrum spanning 1e13); the direct problem K φ = ω² M φ errs
# by ε·ω_max²/ω².  Modes whose inverse-route estimate exceeds EIG_RTOL are taken from the direct route where
# its estimate is smaller, and a first shift far from the lowest elastic ω² is replaced by −ω₁².
EIG_RTOL = 1e-12
# SHIFT_RATIO: the first shift (−1e-4 × the smallest K_ii/M_ii) is re-placed at −ω₁² (ω₁ the lowest
# elastic mode found) when |σ|/ω₁² lies outside [1/SHIFT_RATIO, SHIFT_RATIO] and a low mode's estimate
# exceeds EIG_RTOL: one more dense solve, only for such spectra (fine meshes, stiff parts).
SHIFT_RATIO = 1e3

# TRANSIENT_MEMORY_LIMIT: the arrays of one verification transient (cmsoc.verify.transient_bytes: the times,
# the response, the passive response, the control stage's response and the error on the same grid, and for a
# sampled force its samples and stepped modal states) must fit here; the work is estimated from t_end/dt and
# t_end/load_step and refused with the number before anything is allocated.  With the ~0.2 GiB the process's
# libraries take, a verification stays under 1 GiB (issue #34's bound: the chain's dt = 1e-7, 1e7 samples of
# 4 modes, passed the former 2 GiB guard and peaked at 1.8 GiB after 30 s).  1e6 samples of 10 modes and 3
# outputs take ~0.15 GiB.
TRANSIENT_MEMORY_LIMIT = 768 * 2**20
# MANEUVER_MEMORY_LIMIT: a collocation or QP maneuver's grid is refused before it is built when its
# estimated memory exceeds this.  Measured on the gantry (n = 2 modes, 1 actuator): CasADi collocation of
# degree 3 takes ~6 KB per decision variable (4,710 intervals: 0.59 GB, 13 s); the QP with its
# shortest-horizon bisection ~20 KB per variable (11,800 intervals: 1.1 GB, 94 s).
MANEUVER_MEMORY_LIMIT = 2 * 2**30
COLLOCATION_BYTES_PER_VARIABLE = 6e3
QP_BYTES_PER_VARIABLE = 2e4
# CROSS_CHECK_MAX_MODES: the control stage cross-checks route (b)'s poles by route (a) up to this n_m;
# route (a)'s pencil has order 4·n_m and its ordered QZ is the cost (n_m = 60: ~7 s of a 22 s control
# case on a loaded 2-core machine; n_m = 200: the 95 s and 2.5 GiB the fuzzer met).  Beyond, a note says so.
CROSS_CHECK_MAX_MODES = 50

# -- the placement search's own limits (cmsoc.placement.methods) ------------------------------------------
# MAX_CHECKED_SETS: the best sets of a group that may go through the control stage — the tally's top-K,
# max(check count, top), or every set of a smaller group (a top beyond the sets means all of them).  Each
# check is a Riccati solution and a peak-force search: 50–130 ms a set measured (frame, beam, mast; a loaded
# 2-core machine), so 1,000 take 1–2 min, while `--top 1000000` had the mast's 9,870- and 457,310-set groups
# checked for hours.  Beyond, the group is refused with the number before any of its sets is scored.
MAX_CHECKED_SETS = 1000
# CHECK_SECONDS: [s] the time of one such check that the refusal quotes (the upper part of the measured range).
CHECK_SECONDS = 0.1
# ESTIMATE_AFTER: [s] an exhaustive run of more than ESTIMATE_ABOVE sets is timed for this long (from its
# first progress report: start-up and the first block left out) before its rate is extrapolated to the sets
# left, in a note; long enough for ~20 blocks (0.1 s each) or a few Dask chunks.  Its filters start warm
# (enumerate.WARM_FROM), so the rate is steady: within 1.1-1.4x of the whole run's (beam C(16000, 2), mast
# C(141, 5)), where a timed trial slice had been 30-45x off.
ESTIMATE_AFTER = 2.0
# DECISION_TIE_RTOL: checked sets whose criterion values (peak force, t_ef, cost, stroke, utilisation)
# agree within this are tied and the better by the objective is taken: such values come from different
# floating-point paths (two strokes of the thesis frame differ by one unit in the 16th digit), so without
# it the run's rounding would pick the recommendation.
DECISION_TIE_RTOL = 1e-9

# -- checkpoints (cmsoc.engine.checkpoint, for cmsoc.placement.exhaustive_dask and bnb_dask) ----------------
# The fingerprint of a checkpoint hashes the participation rounded to FINGERPRINT_BITS bits relative to its
# largest entry (2⁻²⁴ ≈ 6e-8): the same problem computed with another BLAS kernel (OPENBLAS_CORETYPE), whose
# entries differ in the last bits (~1e-15 of the largest), hashes alike; a changed model does not.
FINGERPRINT_BITS = 24
# A stored κ (or score) is the set's own when it equals the set's rescored value to this (relative): the
# checkpoint's values are rescored on resume, and another BLAS kernel changes them in the last bits only.
CHECKPOINT_RTOL = 1e-9


def rounded_bytes(a) -> bytes:
    """``a`` quantised to FINGERPRINT_BITS bits of its largest |entry| (its shape and scale's exponent
    included), for fingerprints that do not depend on the last bits of a computation."""
    a = np.ascontiguousarray(a, np.float64)
    top = float(np.max(np.abs(a))) if a.size else 0.0
    if not np.isfinite(top) or top == 0.0:
        return repr((a.shape, top)).encode()
    exp = int(np.frexp(top)[1])
    q = np.rint(np.ldexp(a, FINGERPRINT_BITS - exp)).astype(np.int64)
    q[q == 0] = 0                                            # −0 and +0 alike
    return repr((a.shape, exp)).encode() + q.tobytes()

# -- maneuvers (cmsoc.maneuver) --------------------------------------------------------------------------
# The exact maneuver's propagator steps a block over N = span·‖M‖/θ anchors, formed on demand from the √N
# powers of one step's exponential: up to PROPAGATOR_MAX_STEPS anchors as long as the powers take at most
# PROPAGATOR_MEMORY (else every sample takes its own expm); samples are evaluated PROPAGATOR_BATCH at a time.
PROPAGATOR_MAX_STEPS = 10**10
PROPAGATOR_MEMORY = 128 * 2**20
PROPAGATOR_BATCH = 4096
# The exact solution of a maneuver that misses rest at t_f by more than MANEUVER_TERMINAL_LIMIT (relative to
# ‖x(0)‖) is no answer: the horizon is far too short for the boundary-value problem to be solved in floating
# point (t_f = 2e-8 s on the gantry: it missed rest by 1.5 and reported 1.5e17 N) — refused, naming the horizon.
MANEUVER_TERMINAL_LIMIT = 1e-3
# The exact maneuver's collocation cross-check resolves at most this many periods of the fastest mode over the
# horizon (its 400 intervals, 2 per period); a longer horizon skips it with a note (10 modes over 10⁴ s: IPOPT
# ran for minutes on a mesh that could not resolve the motion).  Its IPOPT run gets COLLOCATION_CHECK_SECONDS.
COLLOCATION_CHECK_PERIODS = 200
COLLOCATION_CHECK_SECONDS = 20.0

# -- verification transients (cmsoc.verify) ----------------------------------------------------------------
# The modal route evaluates its closed forms TRANSIENT_BLOCK samples at a time: only the results (the modal
# states, the outputs, the passive outputs) grow with the samples, as the estimate before the run counts them
# (the exponentials e^{λt} of every sample at once took as much again: dt = 1e-7 passed the guard, then 3 GiB).
TRANSIENT_BLOCK = 65_536

# -- the control stage's size (cmsoc.control) -----------------------------------------------------------
# RICCATI_SECONDS_PER_ORDER3: [s] the control stage's dense solution of n_m modes and n_a actuators costs about
# this × N³, N = 4·n_m + n_a the order of the extended Hamiltonian pencil that scipy's solve_continuous_are
# orders by QZ (with the Hamiltonian's eigenvalues of check_solvable, order 4·n_m, before it).  Measured on the
# 2-core development machine, one BLAS thread (the command line's), random modal problems n_a = 2:
# n_m = 100: 0.84 s (1.3e-8·N³), 150: 2.2 s (9.9e-9), 200: 5.8 s (1.1e-8), 300: 29.7 s (1.7e-8: N = 1,202
# leaves the cache); n_m = 600 (N = 2,402) then takes ~4 min, the fuzz's "over 120 s unannounced".  The
# upper end is taken, so that the estimate errs long.
RICCATI_SECONDS_PER_ORDER3 = 1.7e-8
# RICCATI_TIME_LIMIT: [s] a control-stage solution estimated above this is refused before it starts, with the
# estimate (n_m ≈ 360 modes with 2 actuators); one estimated above RICCATI_NOTE_SECONDS runs and says so in
# its notes (route (a)'s pencil has the same order 4·n_m and is estimated alike).
RICCATI_TIME_LIMIT = 60.0
# NEWMARK_TIME_LIMIT: [s] a Newmark/HHT run whose first NEWMARK_PROBE_STEPS steps, timed, extrapolate to more than
# this is refused there (naming verification.dt, with the estimate): a step costs ~29 µs on the thesis frame (114
# DOFs) and 16–25 ms on the 100,800-DOF tower, so --dt 1e-7 on the frame (4e6 steps) asked for 115 s unannounced
# (estimated 230 s from its first steps: the estimate errs high by up to 2×, the first steps being the slowest);
# 120 s keeps the tower's 1,000 steps (estimated 64 s, 18–25 s run) and refuses the frame's 4e6.
NEWMARK_TIME_LIMIT = 120.0
# SPREAD_LIMIT: the Hamiltonian's fastest root may outrun the slow scale s (the structure's fastest rate, the
# spectral radius of A, or the slowest root of H when that is faster) by this factor at most.  A tiny effort
# weight R against the state weights makes a root |λ| ≈ √(Qv/R) (energy form: ω√(b/c)), and the slow roots
# of H are then computed with a relative error of about ε·(|λ|max/s)², ε = 2.2e-16: measured on a 2-DOF chain
# (one actuator, the energy form, c = 1e-6 ... 1e-14), the control stage's routes (a) and (b) disagreed on
# the poles by 2.6e-11, 6.3e-9, 1.1e-5, 2.5e-4, 9.2e-3 at spreads 7e2, 7e3, 7e4, 7e5, 7e6 — ε·spread² within a
# factor 10.  The split behind the exact maneuver then goes wrong: at a spread of 2.2e7 its hyperbolicity test
# (1e-8·|λ|max) took the slow roots for centre roots and the "solution" met x(t_f) = 0 with a negative cost;
# at 7e7 the stabilising Riccati solution was unstable; beyond, expm overflowed to NaN.  2e6 keeps
# ε·spread² ≤ 1e-3 = MANEUVER_TERMINAL_LIMIT (the 2-DOF chain down to c ≈ 2e-13).  The horizon plays no
# part: each hyperbolic part is propagated from the end where it decays, so |λ|·t_f ≫ 700 is harmless.
SPREAD_LIMIT = 2e6
NEWMARK_PROBE_STEPS = 256
RICCATI_NOTE_SECONDS = 5.0

# -- meshing (cmsoc.model.mesh) -------------------------------------------------------------------------------
# MAX_LINE_DIVISIONS: elements one [[lines]] entry is meshed into at most.  A line's element stiffness grows as
# divisions³ (bending, 12EI/L_e³) while its first bending mode does not, so K's rounding (ε·‖K‖) swamps the
# low modes: a simply supported 10 m steel line (frame2d) has ω₁ off by 6e-6 (relative) at 1,000 elements,
# 2.3e-4 at 3,000, 1.1e-3 at 6,000, and from 8,000 on the modal analysis finds zero-frequency modes and calls
# the supported line a mechanism (150,000: "the model is a mechanism", after 18 s); the RIGID_RTOL note
# above puts the edge at ~3,500 elements a member.  Refused before meshing, as a size limit.
MAX_LINE_DIVISIONS = 4000

# -- the placement search's local search (cmsoc.placement.local_search) --------------------------------------------
# LOCAL_NEIGHBOURHOOD: swap sets one descent step scores at most.  The whole swap neighbourhood has
# n_a·(n_cand − n_a) sets (the frame's 779 node pairs, n_a = 2: 1,554); beyond this a seeded sample of the
# candidates outside the set is swapped in (a million beam positions, n_a = 2: 2e6 sets a step, 5 s a step
# to build, score and remember, and the set of seen sets grew to 3 GiB in 59 s).
LOCAL_NEIGHBOURHOOD = 50_000
# LOCAL_MAX_SCORED: scorings (repeats included) of one local search, all its starts together; it stops there
# with the best it has (its result is heuristic either way).  It bounds the time (0.3 µs a set at n_m = 2,
# n_a = 2; 6 µs at 10 modes, 5 actuators: 1.5–30 s) and the memory of the seen sets it counts once (8 bytes a
# set: 40 MiB at most).  Without the sampled neighbourhood the worst case was restarts·steps·n_a·(n − n_a):
# 4.2 million at the mast's 141 candidates and n_a = 10 — the same order.
LOCAL_MAX_SCORED = 5_000_000
