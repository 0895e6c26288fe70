"""Robust branch and bound on the thesis frame: the worst case over the nominal model and three
scenarios that scale section properties, n_a = 2 over its 779 node pairs, against a brute force
over all 303,031 pairs (each model's Scorer, the largest value: independent of RobustScorer)."""

from pathlib import Path

import numpy as np
import pytest

from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.placement.scoring import Scorer
from cmsoc.analysis import analysis

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = '''
[[scenarios]]
name = "stiff members"
scale = { "sections.member.Iz" = 1.2, "sections.member.area" = 1.1 }

[[scenarios]]
name = "heavy top"
scale = { "sections.top.area" = 1.25 }

[[scenarios]]
name = "soft members"
scale = { "sections.member.Iz" = 0.8 }
'''


@pytest.fixture(scope="module")
def frame_models(tmp_path_factory):
    from cmsoc.config import load_study
    from cmsoc.placement.candidates import build_candidates
    from cmsoc.placement.scenarios import scenario_participations

    path = tmp_path_factory.mktemp("robust") / "frame.toml"
    path.write_text((ROOT / "configs" / "frame.toml").read_text() + SCENARIOS)
    study = load_study(path)
    cands = build_candidates(study.model, analysis(study).compute_modes(3), "node_pairs", study.actuators, 3)
    return [cands.participation] + [s.participation for s in scenario_participations(study, 3, cands)]


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["kappa", "score"])
@pytest.mark.parametrize("branching", ["member", "cluster"])
def test_worst_case_optimum_equals_brute_force(frame_models, objective, branching):
    P = frame_models
    n = len(P[0])
    assert n == 779
    i, j = np.triu_indices(n, 1)                       # every pair, in lexicographic order
    sets = np.stack([i, j], axis=1)
    per = []
    for p in P:
        s = Scorer(p, 2)(sets)
        per.append(s.score if objective == "score" else np.where(s.degenerate | ~np.isfinite(s.kappa), np.inf, s.kappa))
    worst = np.max(per, axis=0)
    k = int(np.argmin(worst))
    r = branch_and_bound(P, 2, objective, BnBOptions(branching=branching))
    assert len(sets) == 303_031 and r.total == 303_031 and r.pruned + r.scored == r.total
    assert r.proven and r.branching == branching
    assert r.best_value == worst[k] and r.best_set == tuple(int(x) for x in sets[k])
    nominal = branch_and_bound(P[0], 2, objective)
    assert nominal.best_value <= r.best_value          # the worst case costs something, or nothing
