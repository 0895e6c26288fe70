"""FE models against closed-form physics: cantilevers, torsion, rigid bodies, imports."""

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from cmsoc.config import load_study
from cmsoc.modal import modal_analysis, strain_energy_percent
from cmsoc.model.frame import PointMass, RigidBody, Section, Support, build_frame
from cmsoc.model.lumped import build_lumped
from cmsoc.model.matrices import MatrixFiles, build_matrices
from cmsoc.model.mesh import LineSpec, mesh_lines
from cmsoc.analysis import analysis

BETA_L = (1.8751, 4.6941, 7.8548)       # clamped-free beam roots, cos βL cosh βL = −1 (5 digits)
E, RHO, L = 210e9, 7850.0, 2.0


def cantilever(kind, direction, n=20, Iy=None, Iz=2e-8, A=1e-4, J=3e-8, G=80e9, masses=(), bodies=()):
    d = np.asarray(direction, float)
    kp = {"a": np.zeros(len(d)), "b": L * d / np.linalg.norm(d)}
    mesh = mesh_lines(kp, [LineSpec("a", "b", "s", n)])
    sec = Section(E=E, density=RHO, area=A, Iz=Iz, Iy=Iz if Iy is None else Iy, J=J, G=G)
    dofs = ("ux", "uy", "rz") if kind == "frame2d" else ("ux", "uy", "uz", "rx", "ry", "rz")
    return build_frame(kind, mesh, {"s": sec}, [Support(1, dofs)], masses, bodies)


def bending_omegas(I, A=1e-4):
    return np.array([b**2 * np.sqrt(E * I / (RHO * A * L**4)) for b in BETA_L])


def closest(found, target):
    return found[np.argmin(np.abs(found - target))]


def test_cantilever_frame2d():
    """First three bending frequencies from βL within 0.1 % (20 elements)."""
    modes = modal_analysis(cantilever("frame2d", [1.0, 0.0]), 3)
    np.testing.assert_allclose(modes.omega, bending_omegas(2e-8), rtol=1e-3)


def test_cantilever_frame2d_inclined_is_rotation_invariant():
    a = modal_analysis(cantilever("frame2d", [1.0, 0.0]), 6).omega
    b = modal_analysis(cantilever("frame2d", [0.6, -0.8]), 6).omega
    np.testing.assert_allclose(a, b, rtol=1e-10)


@pytest.mark.parametrize("direction", [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 2.0, -2.0]])
def test_cantilever_frame3d_both_planes(direction):
    """Iy ≠ Iz: each bending plane gives its own βL frequencies within 0.1 %."""
    Iy, Iz = 5e-8, 2e-8
    modes = modal_analysis(cantilever("frame3d", direction, Iy=Iy, Iz=Iz), 12)
    for I in (Iy, Iz):
        for target in bending_omegas(I):
            assert closest(modes.omega, target) == pytest.approx(target, rel=1e-3)


def test_torsion_frame3d():
    """Fixed-free shaft: ω_k = (2k−1)π/(2L)·sqrt(GJ/(ρ Ip)), Ip = Iy + Iz; within 0.5 %."""
    G, J, I = 80e9, 4e-8, 2e-8
    modes = modal_analysis(cantilever("frame3d", [0, 0, 1], Iz=I, J=J, G=G), 20)
    for k in (1, 2):
        target = (2 * k - 1) * np.pi / (2 * L) * np.sqrt(G * J / (RHO * 2 * I))
        assert closest(modes.omega, target) == pytest.approx(target, rel=5e-3)


def test_tip_mass_via_rigid_link_equals_mass_at_node():
    """A point mass on a rigid body's master at zero offset is the same as on the node itself;
    with an offset along the axis it lowers the frequency (rotary inertia of the offset)."""
    n_tip = 2          # the end keypoint is node 2 (interior nodes come after it)
    direct = cantilever("frame2d", [1, 0], masses=[PointMass(n_tip, 0.5, (0.0,))])
    w_direct = modal_analysis(direct, 3).omega

    def with_offset(dx):
        kp = {"a": np.zeros(2), "b": np.array([L, 0.0]), "p": np.array([L + dx, 0.0])}
        mesh = mesh_lines(kp, [LineSpec("a", "b", "s", 20)])
        sec = Section(E=E, density=RHO, area=1e-4, Iz=2e-8)
        p = mesh.keypoint_nodes["p"]
        return build_frame("frame2d", mesh, {"s": sec}, [Support(1, ("ux", "uy", "rz"))],
                           [PointMass(p, 0.5, (0.0,))], [RigidBody(p, (mesh.keypoint_nodes["b"],))])

    assert with_offset(0.0).n_dof == direct.n_dof
    np.testing.assert_allclose(modal_analysis(with_offset(0.0), 3).omega, w_direct, rtol=1e-10)
    assert modal_analysis(with_offset(0.3), 1).omega[0] < w_direct[0]


def test_free_frame3d_has_six_rigid_modes_with_rigid_body():
    kp = {"a": np.zeros(3), "b": np.array([1.0, 0, 0]), "c": np.array([1.0, 1.0, 0]), "p": np.array([0.5, 0.5, 0.2])}
    mesh = mesh_lines(kp, [LineSpec("a", "b", "s", 4), LineSpec("b", "c", "s", 4)])
    sec = Section(E=E, density=RHO, area=1e-4, Iz=2e-8, Iy=3e-8, J=4e-8, G=80e9)
    p = mesh.keypoint_nodes["p"]
    model = build_frame("frame3d", mesh, {"s": sec}, [], [PointMass(p, 1.0, (0.1, 0.1, 0.1))],
                        [RigidBody(p, (mesh.keypoint_nodes["a"], mesh.keypoint_nodes["c"]))])
    modes = modal_analysis(model, 8)
    assert modes.n_rigid == 6
    assert np.all(modes.omega[:6] == 0) and modes.omega[6] > 0
    # total mass seen by a rigid translation: members + point mass
    ux = np.zeros(model.n_full)
    ux[0::6] = 1.0
    t = np.linalg.lstsq(model.transform.toarray(), ux, rcond=None)[0]
    total = t @ (model.mass @ t)
    assert total == pytest.approx(RHO * 1e-4 * 2.0 + 1.0, rel=1e-10)


def test_lanczos_matches_dense():
    model = cantilever("frame3d", [1.0, 1.0, 0.0], n=120, Iy=5e-8)
    dense = modal_analysis(model, 10, solver="dense")
    sparse = modal_analysis(model, 10, solver="lanczos")
    # κ(K) ≈ 1e13 for 120 short 3D elements: both routes resolve ω to ~1e-8 relative
    np.testing.assert_allclose(sparse.omega, dense.omega, rtol=1e-7)
    assert dense.residual < 1e-10
    # same shapes up to the (deterministic) sign rule; repeated roots excepted
    distinct = np.flatnonzero(np.min(np.abs(np.subtract.outer(dense.omega, dense.omega)) + np.eye(10) * 1e9, 1)
                              > 1e-6 * dense.omega)
    np.testing.assert_allclose(sparse.shapes[:, distinct], dense.shapes[:, distinct], atol=1e-6)
    assert sparse.residual < 1e-10 and sparse.orthogonality < 1e-10


def test_auto_solver_switches_to_lanczos():
    from cmsoc.modal import DENSE_LIMIT
    model = cantilever("frame3d", [1, 0, 0], n=DENSE_LIMIT // 6 + 10)
    assert modal_analysis(model, 4).solver == "lanczos"
    assert modal_analysis(cantilever("frame3d", [1, 0, 0], n=20), 4).solver == "dense"


def test_sign_rule_default_and_sign_dofs(frame):
    """Default rule: each mode's largest translational component is positive."""
    model = frame.model
    m = modal_analysis(model, 4)
    full = model.to_full(m.shapes)
    trans = np.where(model.translational[:, None], full, 0.0)
    for i in range(4):
        j = int(np.argmax(np.abs(trans[:, i]) >= np.abs(trans[:, i]).max() * (1 - 1e-6)))
        assert full[j, i] > 0
    flipped = modal_analysis(model, 2, sign_dofs=["-27.ux", "-2.ux"])
    np.testing.assert_allclose(flipped.shapes, -frame.modes.shapes[:, :2], atol=1e-12)


def test_strain_energy_sums_to_100_percent(frame):
    mesh = frame.model.mesh
    shares = strain_energy_percent(frame.model, frame.modes, {f"L{ln.index}": ln.elements for ln in mesh.lines})
    np.testing.assert_allclose(sum(shares.values()), 100.0, rtol=1e-9)
    # mode 1 sways the frame: the columns carry the energy, the rigid top member almost none
    assert shares["L8"][0] < 1e-3


def test_matrices_import_mtx_and_npz(frame, tmp_path):
    """An exported M, K (Matrix Market and .npz) reproduces the frame's frequencies."""
    M, K = frame.model.mass, frame.model.stiffness
    scipy.io.mmwrite(str(tmp_path / "M.mtx"), M)
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), K)
    sp.save_npz(tmp_path / "K.npz", K)
    (tmp_path / "dofs.txt").write_text("\n".join(frame.model.dof_labels))
    for kfile in ("K.mtx", "K.npz"):
        files = MatrixFiles(mass=tmp_path / "M.mtx", stiffness=tmp_path / kfile, dofs=tmp_path / "dofs.txt")
        model = build_matrices(files)
        np.testing.assert_allclose(modal_analysis(model, 4).omega, frame.modes.omega, rtol=1e-10)
        assert model.dof_labels[0] == frame.model.dof_labels[0]


def test_matrices_config_relative_paths(frame, tmp_path):
    scipy.io.mmwrite(str(tmp_path / "M.mtx"), frame.model.mass)
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), frame.model.stiffness)
    (tmp_path / "dofs.txt").write_text("\n".join(frame.model.dof_labels))
    cfg = tmp_path / "imported.toml"
    cfg.write_text('[model]\ntype = "matrices"\nmass = "M.mtx"\nstiffness = "K.mtx"\ndofs = "dofs.txt"\n'
                   '[actuators]\nP = { vector = { "27.ux" = 1.0 } }\n'
                   '[[cases]]\nname = "c"\nactuators = ["P"]\nmodes = 3\n')
    study = load_study(cfg)
    np.testing.assert_allclose(analysis(study).modes.omega, frame.modes.omega[:3], rtol=1e-10)


def test_lumped_rigid_body_modes_allowed():
    model = build_lumped([[1.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]])
    modes = modal_analysis(model, 2)
    assert modes.n_rigid == 2 and np.all(modes.omega == 0)
