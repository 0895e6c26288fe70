"""OpenSees cross-check: the thesis frame built in OpenSeesPy, its M and K imported as matrices.

OpenSees' elasticBeamColumn with ``-cMass`` has the same consistent mass
(ρAL/6 axial, ρAL/420 cubic Hermite bending, no rotary inertia) and the same
Euler–Bernoulli stiffness as cmsoc's frame2d element, so the two models are
the same matrices up to assembly rounding: frequencies agree with
``ops.eigen`` and with the native model to 1e-8 relative (ARPACK/LAPACK
eigenvalues of a 114-DOF problem; observed ~1e-13), λ and κ to 1e-8 too.

openseespy is in the ``test`` extra; :func:`cmsoc.interop.opensees.import_opensees`
preloads its bundled BLAS/LAPACK so no LD_LIBRARY_PATH is needed.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.io

from cmsoc.config import load_study
from cmsoc.structural import actuator_set

ROOT = Path(__file__).resolve().parents[1]
RTOL = 1e-8


@pytest.fixture(scope="module")
def opensees_frame(frame):
    from cmsoc.interop.opensees import import_opensees, mass_stiffness
    ops = import_opensees()
    mesh = frame.model.mesh
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for k, (x, y) in enumerate(mesh.coords):
        ops.node(k + 1, float(x), float(y))
    for kp in ("k1", "k2"):
        ops.fix(mesh.keypoint_nodes[kp], 1, 1, 1)
    ops.geomTransf("Linear", 1)
    secs = {"member": (76e-6, 4585.33e-12), "top": (0.0357e-2, 1.01501e-4)}
    E, rho = 7.17e10, 2800.0
    for e, (i, j) in enumerate(mesh.elements):
        A, Iz = secs[mesh.element_section[e]]
        ops.element("elasticBeamColumn", e + 1, int(i), int(j), A, E, Iz, 1, "-mass", rho * A, "-cMass")
    M, K, pairs = mass_stiffness(ops)
    ops.wipeAnalysis()
    eig = np.sqrt(np.array(ops.eigen("-fullGenLapack", 4)))
    ops.wipe()
    return M, K, pairs, eig


@pytest.fixture(scope="module")
def imported(frame, opensees_frame, tmp_path_factory):
    M, K, pairs, _ = opensees_frame
    out = tmp_path_factory.mktemp("opensees")
    scipy.io.mmwrite(str(out / "M.mtx"), M, precision=17)
    scipy.io.mmwrite(str(out / "K.mtx"), K, precision=17)
    (out / "dofs.csv").write_text("".join(f"{n},{d}\n" for n, d in pairs))
    mesh = frame.model.mesh
    (out / "nodes.csv").write_text("".join(f"{k + 1},{x!r},{y!r}\n" for k, (x, y) in enumerate(mesh.coords.tolist())))
    text = (ROOT / "configs" / "frame.toml").read_text()
    cfg = out / "opensees.toml"
    cfg.write_text('[model]\ntype = "matrices"\nmass = "M.mtx"\nstiffness = "K.mtx"\ndofs = "dofs.csv"\n'
                   'nodes = "nodes.csv"\n' + text[text.index("[modes]"):text.index("[search]")])
    return load_study(cfg)


def test_opensees_matrices_match_native(frame, opensees_frame):
    M, K, pairs, _ = opensees_frame
    assert [f"{n}.{d}" for n, d in pairs] == list(frame.model.dof_labels)
    for ours, theirs in ((frame.model.mass, M), (frame.model.stiffness, K)):
        assert abs(ours - theirs).max() <= 1e-12 * abs(ours).max()


def test_opensees_frequencies(frame, opensees_frame, imported):
    eig = opensees_frame[3]
    np.testing.assert_allclose(imported.modes.omega, eig, rtol=RTOL)
    np.testing.assert_allclose(imported.modes.omega, frame.modes.omega, rtol=RTOL)


def test_opensees_table_5_1_case1(frame, imported):
    c = frame.case("case1")
    a = actuator_set(frame.model, frame.modes, frame.actuator_list(c.actuators), c.modes)
    b = actuator_set(imported.model, imported.modes, imported.actuator_list(c.actuators), c.modes)
    assert b.rate_parameter == pytest.approx(a.rate_parameter, rel=RTOL)
    assert b.effort_parameter == pytest.approx(a.effort_parameter, rel=RTOL)
