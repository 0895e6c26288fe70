"""The issue's hard smooth case on a real model: a simply supported aluminium strip (frame2d),
a point-moment actuator at each interior node, n_a = n_m.

Closed form: a moment at x_j drives mode k through the nodal rotation φ_k'(x_j) ∝ k cos(kπx_j/L);
the cubic (Hermite) elements give it to ~1e-8 here, so the strip's participation is the
benchmark's cos beam times one constant c per mode (same mass normalisation), κ_strip = κ_beam/c^n_a,
and the optimum set is the beam's — or its mirror image (x → L − x flips the sign of the even
modes: the same |det|, the tie broken by rounding)."""

from pathlib import Path

import numpy as np
import pytest

from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.placement.scoring import Scorer
from cmsoc.analysis import analysis

STRIP = '''title = "simply supported aluminium strip"
[model]
type = "frame2d"
[materials.al]
E = 7.0e10
density = 2700.0
[sections.s]
material = "al"
area = 1e-4
Iz = 1e-10
[keypoints]
k1 = [0.0, 0.0]
k2 = [1.0, 0.0]
[[lines]]
from = "k1"
to = "k2"
section = "s"
divisions = {divisions}
[[supports]]
nodes = ["k1"]
dofs = ["ux", "uy"]
[[supports]]
nodes = ["k2"]
dofs = ["uy"]
[modes]
count = {n_m}
'''


def strip(tmp: Path, divisions: int, n_m: int):
    """The rotation participation (interior nodes by x, modes) of the strip, and the nodes' x."""
    from cmsoc.config import load_study

    path = tmp / f"strip{divisions}.toml"
    path.write_text(STRIP.format(divisions=divisions, n_m=n_m))
    study = load_study(path)
    model = study.model
    modes = analysis(study).compute_modes(n_m)
    rz = [model.node_dof(n, "rz") for n in range(1, len(model.mesh.coords) + 1)]
    x = model.mesh.coords[:, 0]
    P = model.transform[rz].toarray() @ modes.shapes[:, :n_m]
    inner = np.flatnonzero((x > 1e-9) & (x < 1 - 1e-9))
    inner = inner[np.argsort(x[inner])]
    return P[inner], x[inner]


def cos_beam(x: np.ndarray, n_m: int) -> np.ndarray:
    k = np.arange(1, n_m + 1)
    return np.cos(np.pi * np.outer(x, k)) * k


@pytest.mark.slow
@pytest.mark.parametrize("divisions", [101, 401])
def test_strip_optimum_is_the_closed_forms(tmp_path, divisions):
    """100 positions: the strip's optimum by cluster branching, the cos beam's by member
    branching — two trees, two models; 400 positions, n_a = 5 (the issue's 28 s): proven, the
    optimum's mirror image the same κ to rounding."""
    n_a = 5
    P, x = strip(tmp_path, divisions, n_a)
    B = cos_beam(x, n_a)
    c = np.einsum("ij,ij->j", P, B) / np.einsum("ij,ij->j", B, B)
    assert np.linalg.norm(P - B * c) <= 1e-6 * np.linalg.norm(P)         # the closed form (FE: ~4e-9)
    r = branch_and_bound(P, n_a, "kappa", BnBOptions(branching="cluster"))    # (auto may close in its probe)
    assert r.proven and r.branching == "cluster" and r.pruned + r.scored == r.total
    mirror = tuple(sorted(len(x) - 1 - i for i in r.best_set))
    k_mirror = Scorer(P, n_a)(np.array([mirror])).kappa[0]
    assert k_mirror == pytest.approx(r.best_value, rel=1e-9)
    if divisions == 101:
        ref = branch_and_bound(B, n_a, "kappa", BnBOptions(branching="member"))
        assert ref.proven and r.best_set in (ref.best_set, tuple(sorted(len(x) - 1 - i for i in ref.best_set)))
        assert r.best_value * abs(np.prod(c)) == pytest.approx(ref.best_value, rel=1e-6)
