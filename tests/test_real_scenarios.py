"""Robust placement's model side (issue 20 item 4): ``[[scenarios]]`` and the new ``[search]`` keys parsed and
refused, each scenario's model and modes, the MAC matching, and the candidates' participation per scenario.

Targets are closed forms (density scaled by s: ω/√s and mass-normalised shapes /√s; stiffness scaled by s:
ω·√s and the same shapes), an exact permutation (two uncoupled columns whose first bending modes swap
order), and an independent route (the thesis frame with the scaled section written into the file and
solved as a nominal model).  Tolerances: the dense eigensolver resolves ω and the mass-normalised shapes of
well separated modes to a few ulps times their condition (ω_j/min gap ≲ 10 here), so the relative errors
stay below 1e-12; RTOL = 1e-9 leaves three orders of margin and is still a million times below any effect
tested (factors differ from 1 by ≥ 1 %).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest
import scipy.sparse as sp

from cmsoc.config import Scenario, SearchSettings, load_study, study_from_dict
from cmsoc.errors import InputError
from cmsoc.mac import MAC_MIN, mac_matrix, match_modes, matching_window
from cmsoc.placement.candidates import build_candidates
from cmsoc.placement.scenarios import scenario_model, scenario_modes, scenario_participations
from helpers import BEAM, FRAME, FRAME_LINE2, assert_bad_input, chain_model, run_cli, write_config
from cmsoc.analysis import analysis

RTOL = 1e-9
# The search of configs/frame.toml (the frozen frame copy has none): node pairs, mirror images skipped and
# equal participations merged (modes 1-3 are antisymmetric: 393 classes of the 779 pairs; 779 with mode 4).
FRAME_S = FRAME + '''
[search]
modes = [3, 4]
actuators = [1, 2]
candidates = "node_pairs"
symmetry = { axis = "x", at = 0.5 }
merge_equivalent = true
'''


def _frame(*scenarios, **search) -> dict:
    raw = tomllib.loads(FRAME_S)
    raw["scenarios"] = [{"name": n, "scale": s} for n, s in scenarios]
    raw["search"].update(search)
    return raw


def _toml_scenarios(*scenarios) -> str:
    out = ""
    for name, scale in scenarios:
        body = ", ".join(f'"{k}" = {v}' for k, v in scale.items())
        out += f'\n[[scenarios]]\nname = "{name}"\nscale = {{ {body} }}\n'
    return out


def _same_up_to_column_signs(a: np.ndarray, b: np.ndarray, rtol: float = RTOL) -> None:
    """a == b · diag(±1), to rtol of the largest entry (column signs are a convention; |det| ignores them)."""
    signs = np.sign(np.einsum("ij,ij->j", a, b))
    np.testing.assert_allclose(a, b * signs, rtol=0, atol=rtol * np.abs(b).max())


# -- parsing and refusals ----------------------------------------------------------------------------
def test_scenarios_and_search_keys_parse():
    study = study_from_dict(_frame(("heavy top", {"sections.top.area": 1.25, "materials.al.density": 1.1}),
                                   robust="worst", near_optimal=0.05, near_optimal_max=500), "f.toml")
    assert [s.name for s in study.scenarios] == ["heavy top"]
    assert study.scenarios[0].scale == {"sections.top.area": 1.25, "materials.al.density": 1.1}
    assert study.scenarios[0].field == "scenarios[0]"
    s = study.search
    assert (s.robust, s.near_optimal, s.near_optimal_max) == ("worst", 0.05, 500)
    d = SearchSettings()
    assert (d.robust, d.near_optimal, d.near_optimal_max) == ("nominal", None, 10_000)


def test_unquoted_dotted_keys_mean_the_same():
    text = FRAME + '\n[[scenarios]]\nname = "a"\nscale = { sections.top.area = 1.25 }\n'
    study = study_from_dict(tomllib.loads(text), "f.toml")
    assert study.scenarios[0].scale == {"sections.top.area": 1.25}


BAD_SCALES = [
    ({"sections.topx.area": 1.1}, 'scenarios[1].scale."sections.topx.area"', "unknown section 'topx'"),
    ({"materials.steel.E": 1.1}, 'scenarios[1].scale."materials.steel.E"', "unknown material 'steel'"),
    ({"sections.top.material": 1.1}, 'scenarios[1].scale."sections.top.material"', "is not a number"),
    ({"sections.top.Iy": 1.1}, 'scenarios[1].scale."sections.top.Iy"', "has no entry 'Iy'"),
    ({"sections.top.area": 0}, 'scenarios[1].scale."sections.top.area"', "must be positive"),
    ({"sections.top.area": -1.25}, 'scenarios[1].scale."sections.top.area"', "must be positive"),
    ({"sections.top.area": float("nan")}, 'scenarios[1].scale."sections.top.area"', "must be a number"),
    ({"sections.top.area": float("inf")}, 'scenarios[1].scale."sections.top.area"', "must be a number"),
    ({"sections.top.area": "big"}, 'scenarios[1].scale."sections.top.area"', "must be a number"),
    ({"sections.top.area": True}, 'scenarios[1].scale."sections.top.area"', "must be a number"),
    ({"stiffness": 1.1}, 'scenarios[1].scale."stiffness"', "a frame2d model scales"),
    ({"point_masses.0.mass": 1.1}, 'scenarios[1].scale."point_masses.0.mass"', "no point masses"),
    ({"top.area": 1.1}, 'scenarios[1].scale."top.area"', "not a property a scenario scales"),
    ({"sections.area": 1.1}, 'scenarios[1].scale."sections.area"', "not a property a scenario scales"),
    ({}, "scenarios[1].scale", "at least one property"),
]


@pytest.mark.parametrize("scale, field, words", BAD_SCALES)
def test_a_bad_scale_is_refused_naming_file_and_field(scale, field, words):
    raw = _frame(("fine", {"materials.al.E": 1.0}), ("bad", scale))
    with pytest.raises(InputError) as e:
        study_from_dict(raw, "mutant.toml")
    assert e.value.file == "mutant.toml" and e.value.field == field, str(e.value)
    assert words in e.value.message, str(e.value)


@pytest.mark.parametrize("scenarios, search, field, words", [
    ([("a", {"materials.al.E": 1.1}), ("a", {"materials.al.E": 0.9})], {}, "scenarios[1].name", "duplicate"),
    ([("", {"materials.al.E": 1.1})], {}, "scenarios[0].name", "non-empty"),
    ([], {"robust": "worst"}, "search.robust", "needs [[scenarios]]"),
    ([], {"robust": "bogus"}, "search.robust", "one of nominal, worst"),
    ([], {"near_optimal": -0.1}, "search.near_optimal", "must not be negative"),
    ([], {"near_optimal": float("inf")}, "search.near_optimal", "must be a number"),
    ([], {"near_optimal": 0.1, "near_optimal_max": 0}, "search.near_optimal_max", "positive integer"),
    ([], {"near_optimal": 0.1, "near_optimal_max": 2.5}, "search.near_optimal_max", "integer"),
    ([], {"near_optimal": 0.1, "near_optimal_max": 10**7}, "search.near_optimal_max", "exceed the limit"),
    ([], {"near_optimal_max": 100}, "search.near_optimal_max", "applies with near_optimal"),
])
def test_bad_scenarios_and_search_keys(scenarios, search, field, words):
    with pytest.raises(InputError) as e:
        study_from_dict(_frame(*scenarios, **search), "mutant.toml")
    assert e.value.file == "mutant.toml" and e.value.field == field, str(e.value)
    assert words in e.value.message, str(e.value)


def test_a_scaled_model_the_builder_refuses_names_the_scenario(tmp_path):
    text = FRAME.replace("density = 2800.0", "density = 2800.0\nnu = 0.33")
    raw = tomllib.loads(text)
    raw["scenarios"] = [{"name": "n", "scale": {"materials.al.nu": 2.0}}]
    with pytest.raises(InputError) as e:
        study_from_dict(raw, "mutant.toml")
    assert e.value.field == "scenarios[0].scale" and "materials.al.nu" in e.value.message, str(e.value)


def test_the_command_line_exits_2_on_a_bad_scenario(tmp_path, capsys):
    path = write_config(tmp_path, FRAME + _toml_scenarios(("bad", {"sections.topx.area": 1.1})))
    assert_bad_input(*run_cli(capsys, "modes", path), "mutant.toml", 'scenarios[0].scale."sections.topx.area"')
    path = write_config(tmp_path, FRAME_S.replace("[search]", '[search]\nrobust = "worst"'))
    assert_bad_input(*run_cli(capsys, "modes", path), "mutant.toml", "search.robust")


def test_settings_built_in_python_check_themselves():
    s = SearchSettings()
    for key, value, words in [("robust", "bogus", "one of nominal, worst"), ("near_optimal", -1.0, "negative"),
                              ("near_optimal", float("nan"), "number"), ("near_optimal_max", 0, "positive"),
                              ("near_optimal_max", True, "integer"), ("near_optimal_max", 10**9, "limit")]:
        with pytest.raises(InputError, match=words) as e:
            dataclasses.replace(s, **{key: value})
        assert e.value.field == f"search.{key}"
    with pytest.raises(InputError, match="must be positive") as e:
        Scenario(name="x", scale={"materials.al.E": 0.0}, field="scenarios[3]")
    assert e.value.field == 'scenarios[3].scale."materials.al.E"'
    with pytest.raises(InputError, match="must be a table"):
        Scenario(name="x", scale=[("materials.al.E", 2.0)])
    ok = Scenario(name="x", scale={"materials.al.E": 2})
    assert ok.scale["materials.al.E"] == 2.0 and isinstance(ok.scale["materials.al.E"], float)


def test_a_study_built_in_python_checks_its_scenarios(frame):
    with pytest.raises(InputError) as e:
        dataclasses.replace(frame, search=dataclasses.replace(frame.search, robust="worst"))
    assert e.value.field == "search.robust"
    sc = Scenario(name="a", scale={"materials.al.E": 1.1})
    with pytest.raises(InputError) as e:
        dataclasses.replace(frame, scenarios=(sc, dataclasses.replace(sc, field="scenarios[1]")))
    assert e.value.field == "scenarios[1].name" and "duplicate" in e.value.message
    with pytest.raises(InputError, match="must be a Scenario"):
        dataclasses.replace(frame, scenarios=({"name": "a"},))
    # scenarios added in Python to a study read from a file: rebuilt from the file's tables
    added = dataclasses.replace(frame, scenarios=(sc,))
    (sm,) = scenario_participations(added, 3)
    np.testing.assert_allclose(sm.omega, frame.modes.omega[:3] * math.sqrt(1.1), rtol=RTOL)
    assert sm.to_dict() == {"name": "a", "mac": pytest.approx([1.0] * 3, abs=RTOL),
                            "omega": pytest.approx(list(sm.omega), rel=0), "modes": [1, 2, 3]}
    # the model keeps its spec: without the file's tables a scenario scales the spec all the same
    bare = dataclasses.replace(frame, scenarios=(sc,), tables=None)
    scaled = scenario_model(bare, sc)
    assert abs(scaled.stiffness - frame.model.stiffness * 1.1).max() <= 1e-12 * abs(frame.model.stiffness).max()


# -- closed forms ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def frame_scenarios():
    s = 1.21                                             # √s = 1.1
    return study_from_dict(_frame(("unit", {"sections.top.area": 1.0, "materials.al.E": 1.0}),
                                  ("dense", {"materials.al.density": s}), ("stiff", {"materials.al.E": s})),
                           "frame.toml")


def _nominal(study, n_m):
    cfg = study.search
    return build_candidates(study.model, analysis(study).modes_upto(n_m), cfg.candidates, study.actuators, n_m, cfg)


def test_factors_of_one_reproduce_the_nominal_participation(frame_scenarios):
    n_m = 4
    nominal = _nominal(frame_scenarios, n_m)
    unit = scenario_participations(frame_scenarios, n_m)[0]
    assert unit.name == "unit" and unit.participation.shape == nominal.participation.shape == (779, 4)
    _same_up_to_column_signs(unit.participation, nominal.participation)
    np.testing.assert_allclose(unit.omega, frame_scenarios.modes.omega[:n_m], rtol=RTOL)
    np.testing.assert_allclose(unit.mac, 1.0, rtol=0, atol=RTOL)
    assert not unit.swapped


def test_density_scales_omega_and_participation_by_one_over_root_s(frame_scenarios):
    """Every mass of the frame is member density: M → sM, so ω → ω/√s and the mass-normalised Φ → Φ/√s."""
    n_m = 4
    nominal = _nominal(frame_scenarios, n_m)
    dense = scenario_participations(frame_scenarios, n_m)[1]
    np.testing.assert_allclose(dense.omega, frame_scenarios.modes.omega[:n_m] / 1.1, rtol=RTOL)
    np.testing.assert_allclose(dense.participation, nominal.participation / 1.1, rtol=0,
                               atol=RTOL * np.abs(nominal.participation).max())     # signs aligned, not just |.|
    np.testing.assert_array_equal(dense.order, np.arange(n_m))


def test_stiffness_scales_omega_by_root_s_and_keeps_the_shapes(frame_scenarios):
    n_m = 4
    nominal = _nominal(frame_scenarios, n_m)
    stiff = scenario_participations(frame_scenarios, n_m)[2]
    np.testing.assert_allclose(stiff.omega, frame_scenarios.modes.omega[:n_m] * 1.1, rtol=RTOL)
    np.testing.assert_allclose(stiff.participation, nominal.participation, rtol=0,
                               atol=RTOL * np.abs(nominal.participation).max())


def test_matrices_and_beam_models_scale_their_whole_matrices(tmp_path):
    """``stiffness`` / ``mass`` of a matrices model (K → sK, M → sM) and of the ss_beam (EI, mass per length)."""
    path = chain_model(tmp_path, extra='[search]\nmodes = 3\ncandidates = ["A1", "A2"]\n'
                       + _toml_scenarios(("k", {"stiffness": 4.0}), ("m", {"mass": 4.0}),
                                         ("both", {"stiffness": 4.0, "mass": 4.0})))
    study = load_study(path)
    nom = _nominal(study, 3).participation
    k, m, both = scenario_participations(study, 3)
    w = analysis(study).modes.omega[:3]
    np.testing.assert_allclose(k.omega, 2 * w, rtol=RTOL)
    np.testing.assert_allclose(m.omega, w / 2, rtol=RTOL)
    np.testing.assert_allclose(both.omega, w, rtol=RTOL)
    np.testing.assert_allclose(k.participation, nom, atol=RTOL * abs(nom).max(), rtol=0)
    np.testing.assert_allclose(m.participation, nom / 2, atol=RTOL * abs(nom).max(), rtol=0)
    with pytest.raises(InputError, match="has no \\[sections\\]") as e:
        load_study(chain_model(tmp_path / "bad", extra=_toml_scenarios(("s", {"sections.a.area": 2.0}))))
    assert e.value.field == 'scenarios[0].scale."sections.a.area"'

    beam = study_from_dict(tomllib.loads(BEAM + _toml_scenarios(("m", {"mass": 4.0}), ("k", {"stiffness": 9.0}))),
                           "beam.toml")
    nom = _nominal(beam, 2).participation
    m, k = scenario_participations(beam, 2)
    np.testing.assert_allclose(m.omega, beam.modes.omega[:2] / 2, rtol=RTOL)
    np.testing.assert_allclose(m.participation, nom / 2, rtol=RTOL)
    np.testing.assert_allclose(k.omega, beam.modes.omega[:2] * 3, rtol=RTOL)
    np.testing.assert_allclose(k.participation, nom, rtol=RTOL)


def test_a_point_mass_scales_a_massless_cantilever_in_closed_form():
    """A massless column (density 0, condensed statically) with a tip mass m: ω = √(3EI/(L³m)) sideways and
    √(EA/(Lm)) along it (cubic elements are exact for a tip load); the mass ×4 halves both."""
    E, A, I, L, m = 2.0e11, 1e-4, 1.0e-8, 1.0, 2.0
    text = f'''
[model]
type = "frame2d"
[materials.steel]
E = {E}
density = 0.0
[sections.a]
material = "steel"
area = {A}
Iz = {I}
[keypoints]
a0 = [0.0, 0.0]
a1 = [0.0, {L}]
[[lines]]
from = "a0"
to = "a1"
section = "a"
divisions = 3
[[supports]]
nodes = ["a0"]
[[point_masses]]
node = "a1"
mass = {m}
[actuators]
FX = {{ node = "a1", direction = [1.0, 0.0] }}
FY = {{ node = "a1", direction = [0.0, 1.0] }}
[search]
modes = 2
candidates = ["FX", "FY"]
'''
    study = study_from_dict(tomllib.loads(text + _toml_scenarios(("heavy", {"point_masses.0.mass": 4.0}))), "tip.toml")
    exact = np.sqrt([3 * E * I / (L**3 * m), E * A / (L * m)])
    np.testing.assert_allclose(analysis(study).modes_upto(2).omega[:2], exact, rtol=RTOL)
    (heavy,) = scenario_participations(study, 2)
    np.testing.assert_allclose(heavy.omega, exact / 2, rtol=RTOL)
    nominal = _nominal(study, 2).participation           # φ at the tip = 1/√m: |B̂| = diag(1/√m)
    np.testing.assert_allclose(abs(nominal), np.diag([m**-0.5] * 2), atol=RTOL * m**-0.5)
    np.testing.assert_allclose(heavy.participation, nominal / 2, rtol=0, atol=RTOL * m**-0.5)
    with pytest.raises(InputError, match="no point mass '1'") as e:
        study_from_dict(tomllib.loads(text + _toml_scenarios(("x", {"point_masses.1.mass": 2.0}))), "tip.toml")
    assert e.value.field == 'scenarios[0].scale."point_masses.1.mass"'


# -- MAC matching ------------------------------------------------------------------------------------
def _two_columns(Iz_b: float = 1.2e-8, link: float | None = None) -> str:
    """Two cantilever columns of sections a and b (1 m, 4 elements), 2 m apart, optionally linked at the top
    by a pin-like bar of area ``link``; the candidates are horizontal forces at the tops."""
    text = f'''
[model]
type = "frame2d"
[materials.steel]
E = 2.0e11
density = 7800.0
[sections.a]
material = "steel"
area = 1e-4
Iz = 1.0e-8
[sections.b]
material = "steel"
area = 1e-4
Iz = {Iz_b}
[sections.link]
material = "steel"
area = {link or 1e-9}
Iz = 1e-14
[keypoints]
a0 = [0.0, 0.0]
a1 = [0.0, 1.0]
b0 = [2.0, 0.0]
b1 = [2.0, 1.0]
[[lines]]
from = "a0"
to = "a1"
section = "a"
divisions = 4
[[lines]]
from = "b0"
to = "b1"
section = "b"
divisions = 4
[[supports]]
nodes = ["a0", "b0"]
[actuators]
FA = {{ node = "a1", direction = [1.0, 0.0] }}
FB = {{ node = "b1", direction = [1.0, 0.0] }}
[search]
modes = 2
candidates = ["FA", "FB"]
'''
    if link is not None:
        text += '[[lines]]\nfrom = "a1"\nto = "b1"\nsection = "link"\ndivisions = 1\n'
    return text


def test_mac_matching_recovers_two_modes_that_swap_order():
    """Column a's first bending mode is below column b's (Iz 1.0 vs 1.2); scaling a's Iz by 1.44 raises its ω
    by 1.2, above b's (×√1.2 ≈ 1.095): the scenario's modes 1 and 2 are the nominal 2 and 1.  The columns
    are uncoupled, so the shapes are unchanged (Iz is stiffness only) and the match is exact."""
    raw = tomllib.loads(_two_columns())
    raw["scenarios"] = [{"name": "a stiffer", "scale": {"sections.a.Iz": 1.44}}]
    study = study_from_dict(raw, "two.toml")
    w = analysis(study).modes.omega[:2]
    assert w[1] / w[0] == pytest.approx(math.sqrt(1.2), rel=1e-9)
    (sm,) = scenario_participations(study, 2)
    np.testing.assert_array_equal(sm.order, [1, 0])
    assert sm.swapped
    np.testing.assert_allclose(sm.mac, 1.0, atol=RTOL)
    np.testing.assert_allclose(sm.omega, [1.2 * w[0], w[1]], rtol=RTOL)
    nominal = _nominal(study, 2).participation            # FA moves column a only, FB column b only
    assert abs(nominal[0, 0]) > 0 and abs(nominal[1, 1]) > 0 and nominal[0, 1] == nominal[1, 0] == 0
    np.testing.assert_allclose(sm.participation, nominal, rtol=0, atol=RTOL * abs(nominal).max())
    own = scenario_modes(study, study.scenarios[0], 2)[0]
    assert own.omega[0] > own.omega[1]              # in the nominal order, not ascending


def test_a_mode_without_counterpart_is_refused_naming_scenario_and_mode():
    """Two equal columns linked by a soft bar: the nominal modes are the in-phase and anti-phase
    combinations; stiffening one column localises them (MAC ≈ ½ each), which is no longer the same mode."""
    raw = tomllib.loads(_two_columns(Iz_b=1.0e-8, link=1e-10))
    raw["scenarios"] = [{"name": "a stiffer", "scale": {"sections.a.Iz": 1.2}}]
    study = study_from_dict(raw, "two.toml")
    with pytest.raises(InputError) as e:
        scenario_participations(study, 2)
    err = e.value
    assert err.file == "two.toml" and err.field == "scenarios[0]"
    assert "'a stiffer'" in err.message and "nominal mode" in err.message and f"< {MAC_MIN}" in err.message


def test_rigid_modes_of_a_free_frame_are_matched_as_a_subspace():
    """Without supports the two linked columns have three rigid modes (ω = 0), whose shapes are any basis of the
    rigid motions; with column a 30 % heavier the solver's basis differs (MAC 0.94 mode by mode), and the
    rotation onto the nominal basis brings each rigid mode's MAC above 0.998."""
    text = _two_columns(link=1e-6).replace('[[supports]]\nnodes = ["a0", "b0"]\n', "").replace("modes = 2", "modes = 5")
    raw = tomllib.loads(text)
    raw["scenarios"] = [{"name": "dense a", "scale": {"sections.a.area": 1.3}}]
    study = study_from_dict(raw, "free.toml")
    assert analysis(study).modes_upto(5).n_rigid == 3
    modes, match = scenario_modes(study, study.scenarios[0], 5)
    assert match.mac[:3].min() > 0.998 and modes.n_rigid == 3
    np.testing.assert_array_equal(modes.omega[:3], 0.0)


def test_match_modes_on_a_permuted_rotated_basis():
    """An independent check of the numerics: a random M-orthonormal basis Φ, its columns permuted and
    sign-flipped, is matched back exactly (MAC 1); a pair of repeated modes rotated by 30° has MAC cos²30° =
    0.75 each before the Procrustes rotation and 1 after it; the MAC of any shape against a complete
    nominal basis sums to 1."""
    rng = np.random.default_rng(0)
    n = 8
    A = rng.standard_normal((n, n))
    M = A @ A.T + n * np.eye(n)
    L = np.linalg.cholesky(M)
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    phi = np.linalg.solve(L.T, Q)                       # ΦᵀMΦ = I
    np.testing.assert_allclose(phi.T @ M @ phi, np.eye(n), atol=1e-12)
    perm = np.array([2, 0, 1, 4, 3, 5, 7, 6])
    signs = np.array([1, -1, 1, -1, -1, 1, 1, -1])
    psi = phi[:, perm] * signs
    m = match_modes(phi[:, :4], psi, M)
    np.testing.assert_array_equal(perm[m.order], np.arange(4))
    np.testing.assert_allclose(m.shapes, phi[:, :4], atol=1e-12)
    np.testing.assert_allclose(m.mac, 1.0, atol=1e-12)
    np.testing.assert_allclose(mac_matrix(phi, psi, sp.csr_matrix(M)).sum(axis=0), 1.0, atol=1e-12)

    c, s = math.cos(math.pi / 6), math.sin(math.pi / 6)
    rot = phi.copy()
    rot[:, [0, 1]] = phi[:, [0, 1]] @ np.array([[c, -s], [s, c]])
    omega = np.array([1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    plain = match_modes(phi[:, :3], rot, M, omega)
    np.testing.assert_allclose(plain.mac[:2], c**2, atol=1e-12)
    grouped = match_modes(phi[:, :3], rot, M, omega, groups=[(0, 1)])
    np.testing.assert_allclose(grouped.mac, 1.0, atol=1e-12)
    np.testing.assert_allclose(grouped.shapes, phi[:, :3], atol=1e-12)
    split = match_modes(phi[:, :3], rot, M, omega + np.array([0, 0.1, 0, 0, 0, 0, 0, 0]), groups=[(0, 1)])
    np.testing.assert_allclose(split.mac[:2], c**2, atol=1e-12)     # distinct ω: shapes are unique, not rotated
    assert matching_window(3, 100) == 8 and matching_window(3, 5) == 5 and matching_window(3, 2) == 3


def test_a_scenario_that_splits_a_merged_class_is_refused():
    """The frame's right bottom column given its own section ``col`` (equal to ``member``, so the nominal frame
    is symmetric and a pair and its mirror image merge): stiffening it alone splits the merged classes, which
    is refused by name; without merge_equivalent the same scenario is fine (the worst case does not skip
    mirror images, so symmetry may stay), and a symmetric scenario keeps the classes."""
    col = FRAME_LINE2.replace('section = "member"', 'section = "col"')
    text = FRAME_S.replace(FRAME_LINE2, col).replace(
        "[keypoints]", '[sections.col]\nmaterial = "al"\narea = 76e-6\nIz = 4585.33e-12\n\n[keypoints]')
    raw = tomllib.loads(text + _toml_scenarios(("stiff column", {"sections.col.Iz": 1.2})))
    with pytest.raises(InputError) as e:
        scenario_participations(study_from_dict(raw, "mutant.toml"), 3)
    err = e.value
    assert err.file == "mutant.toml" and err.field == "search.merge_equivalent", str(err)
    assert "'stiff column' splits a merged class" in err.message
    del raw["search"]["merge_equivalent"]
    (sm,) = scenario_participations(study_from_dict(raw, "mutant.toml"), 3)
    assert sm.participation.shape == (779, 3)
    symmetric = study_from_dict(tomllib.loads(text + _toml_scenarios(("all", {"sections.col.Iz": 1.2,
                                                                              "sections.member.Iz": 1.2}))), "m.toml")
    assert scenario_participations(symmetric, 3)[0].participation.shape == (393, 3)


# -- the thesis frame end to end ---------------------------------------------------------------------
def test_thesis_frame_scenarios_against_the_scaled_file(tmp_path):
    """Scenarios scaling section properties of configs/frame.toml (node pairs, merge_equivalent, symmetry):
    the participation through scenario_participations equals the candidates of the same frame with the
    scaled values written into the file and solved as a nominal model (an independent route through the
    reader, the modal analysis and the sign rule), row by row by name, up to column signs."""
    scales = {"heavy top": {"sections.top.area": 1.25}, "stiff members": {"sections.member.Iz": 1.15},
              "light members": {"sections.member.area": 0.9, "sections.top.Iz": 1.3}}
    path = write_config(tmp_path, FRAME_S + _toml_scenarios(*scales.items()), "frame.toml")
    study = load_study(path)
    n_m = 3
    got = scenario_participations(study, n_m)
    nominal = _nominal(study, n_m)
    assert [g.name for g in got] == list(scales)
    base = tomllib.loads(FRAME)
    for g in got:
        assert g.participation.shape == nominal.participation.shape
        assert g.mac.min() > 0.99 and g.omega.shape == (n_m,)
        raw = tomllib.loads(FRAME_S)
        for key, f in scales[g.name].items():
            _, sec, prop = key.split(".")
            raw["sections"][sec][prop] = base["sections"][sec][prop] * f
        direct = study_from_dict(raw, "scaled.toml")
        ref = _nominal(direct, n_m)
        rows = {name: i for i, name in enumerate(ref.names)}
        assert set(nominal.names) <= set(rows)
        idx = [rows[name] for name in nominal.names]
        _same_up_to_column_signs(g.participation, ref.participation[idx])
        np.testing.assert_allclose(g.omega, direct.modes.omega[:n_m], rtol=RTOL)
    # excluded candidates are left out in the same order as the search leaves them out
    cut = study_from_dict(_frame(("heavy top", {"sections.top.area": 1.25}), exclude=["F1", "4-35"]), "f.toml")
    full = scenario_participations(cut, n_m, candidates=nominal)[0]
    drop = scenario_participations(cut, n_m)[0]
    keep = [i for i, name in enumerate(nominal.names) if name not in ("F1", "4-35")]
    assert drop.participation.shape[0] == len(nominal) - 2
    np.testing.assert_allclose(drop.participation, full.participation[keep], rtol=0, atol=1e-15)
