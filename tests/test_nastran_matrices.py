"""Exact Nastran matrices (OP4 / OP2 + USET): cmsoc.model.nastran_matrices.

Data: the Nastran (NX 9) runs pyyeti ships in ``pyyeti/tests``:

* ``nas2cam_extseout``: a Craig–Bampton assembly, residual a-set 54×54 = 22 + 8
  modal scalars of superelements 101 / 102 and 4 boundary grids (24 DOFs);
  ``assemble.out`` prints its eigenvalues.
* ``nastran_drm12``: ``drm12.op4`` holds data-recovery matrices only (MOUGV1 ...,
  no M or K); ``inboard_nas2cam.op4`` holds MAA / KAA 84×84 of superelement 102
  (24 boundary DOFs + 60 modal coordinates), ``inboard.out`` its fixed-interface
  eigenvalues.

Printed eigenvalues (``1.139316E+02``) have 7 significant digits: a printed value
is within half a unit of its 7th digit, 0.5·10^(e−6) for exponent e, of the
double-precision value Nastran computed — the tolerance used here (plus 1e-9
relative for the difference between LAPACK's and Nastran's solvers).
"""

from __future__ import annotations

import functools
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as la

from cmsoc.errors import InputError

pyyeti = pytest.importorskip("pyyeti")
from pyyeti.nastran import bulk, n2p, op2, op4  # noqa: E402

from cmsoc.model import nastran_matrices as nm  # noqa: E402
from cmsoc.model.nastran_matrices import NastranMatrices, read_nastran_matrices, rigid_noise  # noqa: E402
from cmsoc.model.readers import read_matrix_file  # noqa: E402

TESTS = Path(pyyeti.__file__).parent / "tests"
EXTSEOUT = TESTS / "nas2cam_extseout"
DRM12 = TESTS / "nastran_drm12"
N2C = EXTSEOUT / "nas2cam.op4"
FIELD = "model.matrices"
MP_DIGITS = 40
N_RIGID = 6
PRINTED_DIGITS = 7              # f06 eigenvalues: d.dddddd E±xx
SOLVER_RTOL = 1e-9              # LAPACK vs Nastran's eigensolver on the same double matrices
NASTRAN_RTOL = 1e-7             # Nastran's Lanczos λ (op4 lambda) vs the exact λ of its stored MAA/KAA
ELASTIC_RTOL_OP4 = 1e-8         # scipy eigh on the OP4 doubles vs the 40-digit solution
ELASTIC_RTOL_PUNCH = 1e-6       # ... on a 10-digit DMIG punch
PUNCH_DIGITS = 10               # pyyeti.nastran.bulk.wtdmig writes f"{x:16.9E}": 10 significant digits

needs_extseout = pytest.mark.skipif(not N2C.is_file(), reason="pyyeti's nas2cam_extseout data not installed")
needs_drm12 = pytest.mark.skipif(not (DRM12 / "inboard_nas2cam.op4").is_file(),
                                 reason="pyyeti's nastran_drm12 data not installed")


# -- helpers -------------------------------------------------------------------
def f06_eigenvalues(path: Path, after_augmentation: bool | None = None) -> dict[int, float]:
    """{mode: eigenvalue} of the first REAL EIGENVALUES table (its pages) of an f06/.out.

    ``after_augmentation``: True picks the tables headed AFTER AUGMENTATION, False BEFORE, None the first.
    """
    lines = path.read_text(errors="replace").splitlines()
    out: dict[int, float] = {}
    row = re.compile(r"^\s+(\d+)\s+(\d+)\s+(\S+E[+-]\d+)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)\s*$")
    k = 0
    while k < len(lines):
        if "R E A L   E I G E N V A L U E S" in lines[k]:
            tag = lines[k + 1]
            take = (after_augmentation is None or ("AFTER" in tag) == after_augmentation) and \
                ("AUGMENTATION" in tag or after_augmentation is None)
            k += 1
            while k < len(lines) and take:
                m = row.match(lines[k])
                if m:
                    mode = int(m.group(1))
                    if mode in out:
                        return out
                    out[mode] = float(m.group(3))
                elif out and lines[k].startswith("1"):
                    break               # a page break: the table may go on under the next header
                k += 1
            continue
        k += 1
    return out


def printed_tolerance(value: float, digits: int = PRINTED_DIGITS) -> float:
    """Half a unit in the last printed digit of ``value`` (``digits`` significant)."""
    exponent = np.floor(np.log10(abs(value))) if value else 0.0
    return 0.5 * 10.0 ** (exponent - (digits - 1))


@functools.lru_cache(maxsize=None)
def mp_eigenvalues(path: str, mass: str, stiffness: str) -> tuple:
    """The generalised eigenvalues at MP_DIGITS digits: eigsy(L⁻¹ K L⁻ᵀ), M = LLᵀ, all in mpmath (memory only)."""
    mpmath = pytest.importorskip("mpmath")
    m = read_nastran_matrices(Path(path), mass, stiffness)
    with mpmath.workdps(MP_DIGITS):
        M = mpmath.matrix(m.mass.toarray().tolist())
        K = mpmath.matrix(m.stiffness.toarray().tolist())
        L = mpmath.cholesky(M)
        Li = mpmath.inverse(L)
        A = Li * K * Li.T
        A = (A + A.T) / 2
        E = mpmath.eigsy(A, eigvals_only=True)
        vals = sorted(E[i] for i in range(E.rows))
        return tuple(vals)


def split(vals, n_rigid=N_RIGID):
    vals = np.sort(np.asarray(vals, dtype=float))
    return vals[:n_rigid], vals[n_rigid:]


def norm_ratio(m: NastranMatrices) -> float:
    return la.norm(m.stiffness.toarray(), 2) / la.norm(m.mass.toarray(), 2)


# -- 1. nas2cam_extseout SE 0 ----------------------------------------------------
@needs_extseout
def test_op4_matches_rdnas2cam_exactly():
    m = read_nastran_matrices(N2C)
    nas = op2.rdnas2cam(str(EXTSEOUT / "nas2cam"))
    assert m.size == 54
    assert np.array_equal(m.mass.toarray(), nas["maa"][0])
    assert np.array_equal(m.stiffness.toarray(), nas["kaa"][0])
    uset = nas["uset"][0]
    rows = list(uset.index[n2p.mksetpv(uset, "g", "a")])
    expect = tuple((str(g), "s" if c == 0 else ("ux", "uy", "uz", "rx", "ry", "rz")[c - 1]) for g, c in rows)
    assert m.dofs == expect
    # the CB layout: 22 modes of SE 101, 4 boundary grids, 8 modes of SE 102
    assert m.dofs[:22] == tuple((str(1995001 + i), "s") for i in range(22))
    assert m.dofs[22:28] == tuple(("3", d) for d in ("ux", "uy", "uz", "rx", "ry", "rz"))
    assert m.dofs[46:] == tuple((str(2995001 + i), "s") for i in range(8))
    assert 15.9 < m.digits < 16.0
    assert "nas2cam.op4" in m.source and "MAA, KAA (54×54)" in m.source and "USET (a-set" in m.source


@needs_extseout
def test_op4_names_case_insensitive_and_other_superelements():
    m = read_nastran_matrices(N2C, mass="maa", stiffness="Kaa")
    assert m.size == 54
    nas = op2.rdnas2cam(str(EXTSEOUT / "nas2cam"))
    for se in (101, 102):
        s = read_nastran_matrices(N2C, superelement=se)
        assert np.array_equal(s.mass.toarray(), nas["maa"][se])
        assert s.size == nas["maa"][se].shape[0] and f"superelement {se}" in s.source


@needs_extseout
@pytest.mark.slow
def test_op4_eigenvalues_against_40_digits_lambda_and_f06():
    m = read_nastran_matrices(N2C)
    exact = mp_eigenvalues(str(N2C), "MAA", "KAA")
    ex_rigid, ex_elastic = split(exact)
    scale = norm_ratio(m)                                    # ‖K‖/‖M‖ ≈ 6.3e4
    K, M = m.stiffness.toarray(), m.mass.toarray()
    w2, phi = la.eigh(K, M)
    rigid, elastic = split(w2)
    # 40 digits: the rigid ω² of the stored matrices themselves are ~1e-8 (the matrices are rounded to doubles)
    assert np.all(np.abs(ex_rigid) < 1e-6)
    assert np.all(np.abs(rigid) < 1e-12 * scale)              # measured 3.8e-13 · ‖K‖/‖M‖ (|ω²| ≤ 2.4e-8)
    assert ex_elastic[0] > 100.0
    assert np.max(np.abs(elastic / ex_elastic - 1)) < ELASTIC_RTOL_OP4    # measured 1.3e-10 (mode 7)
    # the rigid ω² of the stored matrices (40 digits) lie within the first-order bound of 16-digit storage;
    # LAPACK's own (backward) error on them is of the same size (|ω²| ≤ 3.2e-8 against the bound's 3.2e-8)
    noise = rigid_noise(K, M, phi, w2, m.digits)
    assert np.max(np.abs(ex_rigid)) <= np.max(noise[:N_RIGID])
    assert np.max(np.abs(rigid)) <= 10 * np.max(noise[:N_RIGID])
    # lambda of the op4 (Nastran's double-precision eigenvalues, signed)
    lam = np.sort(op4.load(str(N2C), "lambda", justmatrix=True)["lambda"].ravel())
    assert np.all(np.abs(lam[:N_RIGID]) < 1e-6)
    assert np.max(np.abs(lam[N_RIGID:] / ex_elastic - 1)) < NASTRAN_RTOL        # measured 5.1e-8
    # the printed table: 7 digits
    table = f06_eigenvalues(EXTSEOUT / "assemble.out")
    printed = np.array([table[k] for k in sorted(table)])
    assert len(printed) == 54
    assert np.all(np.abs(printed[:N_RIGID]) <= 1e-6 * printed[N_RIGID])     # printed noise: absolute
    for got, want in zip(lam[N_RIGID:], printed[N_RIGID:]):                   # the table prints lambda
        assert abs(got - want) <= printed_tolerance(want) * (1 + 1e-9)
    for got, want in zip(ex_elastic, printed[N_RIGID:]):                      # and the exact values
        assert abs(got - want) <= printed_tolerance(want) + NASTRAN_RTOL * abs(want)


@needs_extseout
def test_op2_matrix_khh_and_its_diagonal_is_the_f06_table(tmp_path):
    # assemble.op2 holds KHH (modal stiffness, 54×54) itself: read from the OP2, DOF order from a map
    dmap = tmp_path / "modes.csv"
    dmap.write_text("".join(f"{i + 1},s\n" for i in range(54)))
    m = read_nastran_matrices(EXTSEOUT / "assemble.op2", mass="KHH", stiffness="khh", dofs=dmap)
    assert m.size == 54 and m.dofs[0] == ("1", "s") and "modes.csv" in m.source
    # KHH of the assembly run is diagonal, its elastic entries within 1.1e-7 of NAS2CAM's lambda (the f06
    # table, BEFORE AUGMENTATION, matches lambda to its 7 digits; KHH is not bit-equal to it)
    lam = np.sort(op4.load(str(N2C), "lambda", justmatrix=True)["lambda"].ravel())
    K = m.stiffness.toarray()
    assert np.count_nonzero(K - np.diag(np.diag(K))) == 0
    diag = np.diag(K)
    assert np.max(np.abs(diag[N_RIGID:] / lam[N_RIGID:] - 1)) < 2e-7
    assert np.all(np.abs(diag[:N_RIGID]) < 1e-6)


# -- 2. the same matrices through a 10-digit DMIG punch ---------------------------
def write_punch(m: NastranMatrices, path: Path) -> None:
    import pandas as pd
    code = {"ux": 1, "uy": 2, "uz": 3, "rx": 4, "ry": 5, "rz": 6, "s": 0}
    idx = pd.MultiIndex.from_tuples([(int(g), code[d]) for g, d in m.dofs], names=["id", "dof"])
    bulk.wtdmig(str(path), {"MAA": pd.DataFrame(m.mass.toarray(), index=idx, columns=idx),
                            "KAA": pd.DataFrame(m.stiffness.toarray(), index=idx, columns=idx)})


@needs_extseout
def test_punch_format_has_10_significant_digits(tmp_path):
    m = read_nastran_matrices(N2C)
    pch = tmp_path / "se0.pch"
    write_punch(m, pch)
    value = re.compile(r"[-\s]\d\.(\d+)D[+-]\d+")
    mantissas = {len(v) for v in value.findall(pch.read_text())}
    assert mantissas == {PUNCH_DIGITS - 1}


@needs_extseout
@pytest.mark.slow
def test_punch_eigenvalues_and_why_lapack_fails(tmp_path):
    m = read_nastran_matrices(N2C)
    pch = tmp_path / "se0.pch"
    write_punch(m, pch)
    Mf = read_matrix_file(pch, "nastran_dmig", "model.mass", "mass")
    Kf = read_matrix_file(pch, "nastran_dmig", "model.stiffness", "stiffness")
    assert Mf.dofs == Kf.dofs and set(Mf.dofs) == set(m.dofs)
    assert Mf.dofs[:24] != m.dofs[:24]          # the punch comes back grid first: 3, 11, 19, 27, then the scalars
    M, K = Mf.matrix.toarray(), Kf.matrix.toarray()
    order = [m.dofs.index(d) for d in Mf.dofs]
    M0, K0 = m.mass.toarray()[np.ix_(order, order)], m.stiffness.toarray()[np.ix_(order, order)]
    assert np.max(np.abs(M - M0)) <= 5e-10 * np.max(np.abs(M0))      # 10 digits: ≤ half a unit in the 10th
    assert np.max(np.abs(K - K0)) <= 5e-10 * np.max(np.abs(K0))
    # the mass is still positive definite, unchanged to 1e-6 in its smallest eigenvalue
    em, em0 = la.eigvalsh(M), la.eigvalsh(M0)
    assert em[0] > 0 and abs(em[0] / em0[0] - 1) < 1e-6             # λ_min(M) = 1.749e-3, ‖M‖ = 6.6e4
    np.linalg.cholesky(M)
    w2, phi = la.eigh(K, M)                                           # the direct problem works
    rigid, elastic = split(w2)
    ex_rigid, ex_elastic = split(mp_eigenvalues(str(N2C), "MAA", "KAA"))
    rel = np.abs(elastic / ex_elastic - 1)
    noise = rigid_noise(K, M, phi, w2, PUNCH_DIGITS)
    # every ω² within the first-order bound of 10-digit rounding; all but mode 10 within 1e-6
    assert np.all(np.abs(elastic - ex_elastic) <= noise[N_RIGID:])
    assert np.max(np.delete(rel, 3)) < ELASTIC_RTOL_PUNCH                      # measured 8.6e-7 (mode 8)
    assert 5e-6 < rel[3] < 2e-5                                                # mode 10: 9.1e-6 (461.65)
    scale = la.norm(K, 2) / la.norm(M, 2)
    assert np.all(np.abs(rigid) < 1e-7 * scale)                       # measured 3.5e-8 · ‖K‖/‖M‖ (2.2e-3)
    assert np.all(np.abs(rigid) > 1e-3 * 10.0 ** -PUNCH_DIGITS * scale)  # far above ε·‖K‖/‖M‖: not removable
    assert np.min(rigid) < 0                                          # of either sign
    assert np.max(np.abs(rigid)) <= np.max(noise[:N_RIGID])                   # within the first-order rounding bound
    assert np.all(noise[:N_RIGID] < 1e-2 * elastic[0])                # which still separates them from mode 7
    # the failure: shift-invert puts K − σM in LAPACK's B slot; with |σ| below the most negative
    # rigid ω² (−2.2e-3) it is indefinite; in the punch's grid-first order pivot 20 (grid 27 uy) goes negative
    # (after grids 3, 11, 19 the Schur complement of grid 27 of a free-free K is zero up to rounding)
    for sigma in (0.0, -1e-4, -1e-3):
        with pytest.raises(la.LinAlgError, match="leading minor of order 20 of B is not positive definite"):
            la.eigh(M, K - sigma * M, eigvals_only=True)
    la.eigh(M, K - (-10 * abs(rigid.min())) * M, eigvals_only=True)  # a shift below the rounded rigid ω² works
    la.eigh(m.mass.toarray(), m.stiffness.toarray() + 1e-6 * m.mass.toarray(), eigvals_only=True)   # op4: fine


# -- 3. nastran_drm12 ------------------------------------------------------------
@needs_drm12
def test_drm12_op4_has_no_mass_or_stiffness():
    with pytest.raises(InputError) as err:
        read_nastran_matrices(DRM12 / "drm12.op4", uset=DRM12 / "inboard_nas2cam.op2")
    assert err.value.field == FIELD
    assert "no matrix MAA" in err.value.message and "MOUGV1" in err.value.message and "URBT" in err.value.message


@needs_drm12
def test_drm12_inboard_se102_against_f06():
    m = read_nastran_matrices(DRM12 / "inboard_nas2cam.op4")
    assert m.size == 84 and "superelement 102" in m.source
    grids = [g for g, d in m.dofs[:24]]
    assert sorted(set(grids), key=int) == ["3", "11", "19", "27"] and all(d != "s" for _, d in m.dofs[:24])
    assert m.dofs[24:] == tuple((str(2995001 + i), "s") for i in range(60))
    K, M = m.stiffness.toarray(), m.mass.toarray()
    # the q-set block of a CB system: M_qq = I, K_qq = diag(fixed-interface λ) = the f06 table (after
    # augmentation by the 6 residual vectors: 54 + 6 = 60)
    assert np.allclose(M[24:, 24:], np.eye(60), rtol=0, atol=1e-12)
    kqq = K[24:, 24:]
    assert np.max(np.abs(kqq - np.diag(np.diag(kqq)))) <= 1e-9 * np.max(np.abs(kqq))
    table = f06_eigenvalues(DRM12 / "inboard.out", after_augmentation=True)
    assert len(table) == 60
    for k in range(60):
        want = table[k + 1]
        assert abs(kqq[k, k] - want) <= printed_tolerance(want) + SOLVER_RTOL * abs(want)
    lam = op4.load(str(DRM12 / "inboard_nas2cam.op4"), "lambda", justmatrix=True)["lambda"].ravel()
    assert np.allclose(lam, np.diag(kqq), rtol=1e-12, atol=0)
    # the CB mass of SE 102 is singular (as written, in double precision): a pattern of boundary rotations
    # (rx, ry, rz of grids 3, 11, 19, 27) carries no mass; λ_min(M) = −2.2e-11 against ‖M‖ = 6.6e4
    em, ev = la.eigh(M)
    assert em[0] < 1e-14 * em[-1] and em[1] > 1e-6
    null = ev[:, 0]
    assert np.max(np.abs(null[24:])) < 1e-6
    assert all(m.dofs[i][1] in ("rx", "ry", "rz") for i in np.flatnonzero(np.abs(null) > 1e-3))
    with pytest.raises(la.LinAlgError, match="leading minor of order 24 of B"):
        la.eigh(K, M)                                  # the direct problem needs M > 0
    # the inverse problem M φ = μ (K − σM) φ (σ < 0) has K − σM > 0: 6 rigid modes, one mode of μ = 0
    sigma = -1.0
    mu = la.eigh(M, K - sigma * M, eigvals_only=True)[::-1]
    assert np.sum(np.abs(mu) < 1e-12 * mu[0]) == 1
    w2 = sigma + 1.0 / mu[mu > 1e-12 * mu[0]]
    assert np.sum(np.abs(w2) < 1e-6) == N_RIGID and w2[N_RIGID] > 9e4


# -- 4. bad input ----------------------------------------------------------------
def expect_error(match: list[str], *args, **kw) -> InputError:
    with pytest.raises(InputError) as err:
        read_nastran_matrices(*args, **kw)
    assert err.value.field == kw.get("field", FIELD)
    for words in match:
        assert words in err.value.message, err.value.message
    assert "Traceback" not in err.value.message
    return err.value


@needs_extseout
def test_missing_matrix_lists_the_names():
    e = expect_error(["nas2cam.op4", "no matrix MGG", "KAA", "LAMBDA", "MAA", "PHG"], N2C, mass="MGG",
                     field="model.x")
    assert e.field == "model.x" and "SE_START" not in e.message


@needs_extseout
def test_missing_matrix_in_op2_lists_the_names():
    expect_error(["assemble.op2", "no matrix MHH", "KHH", "LAMA"], EXTSEOUT / "assemble.op2", mass="MHH",
                 stiffness="KHH")


@needs_extseout
def test_uset_size_differs_from_matrices(tmp_path):
    f = tmp_path / "small.op4"
    op4.write(str(f), {"maa": np.eye(10), "kaa": np.eye(10)})
    expect_error(["nas2cam.op2", "a-set", "54 DOFs", "10×10"], f, uset=EXTSEOUT / "nas2cam.op2")


@needs_extseout
def test_dof_map_size_differs_from_matrices(tmp_path):
    dmap = tmp_path / "dofs.csv"
    dmap.write_text("3,ux\n3,uy\n1995001,s\n")
    expect_error(["dofs.csv", "3 DOFs", "54×54", "nas2cam.op4"], N2C, dofs=dmap)


def test_dof_map_of_plain_labels_is_refused(tmp_path):
    f = tmp_path / "m.op4"
    op4.write(str(f), {"maa": np.eye(2), "kaa": np.eye(2)})
    dmap = tmp_path / "dofs.csv"
    dmap.write_text("a\nb\n")
    expect_error(["dofs.csv", "node,dof"], f, dofs=dmap)


def test_dof_map_gives_the_order(tmp_path):
    f = tmp_path / "m.op4"
    op4.write(str(f), {"maa": np.diag([2.0, 3.0]), "kaa": np.diag([4.0, 5.0])}, binary=False)
    dmap = tmp_path / "dofs.csv"
    dmap.write_text("node,dof\n7,3\n100,0\n")
    m = read_nastran_matrices(f, dofs=dmap)
    assert m.dofs == (("7", "uz"), ("100", "s"))
    assert m.digits == nm.BINARY_DIGITS[2]         # ascii 1P,3E23.16 (17 digits) of a double: 15.95
    assert m.mass.toarray().tolist() == [[2.0, 0.0], [0.0, 3.0]]


def test_ascii_digits_follow_the_format(tmp_path):
    f = tmp_path / "m.op4"
    op4.write(str(f), {"maa": np.eye(2) * np.pi, "kaa": np.eye(2)}, binary=False, digits=9)
    dmap = tmp_path / "dofs.csv"
    dmap.write_text("1,ux\n1,uy\n")
    m = read_nastran_matrices(f, dofs=dmap)
    head = f.read_text().splitlines()[0]
    e = re.search(r"E(\d+)\.(\d+)", head)
    assert m.digits == int(e.group(2)) + 1 == 10
    assert 7.2 < nm.BINARY_DIGITS[1] < 7.3 and 15.9 < nm.BINARY_DIGITS[2] < 16.0  # OP4 types 1, 2


def test_no_dof_order(tmp_path):
    f = tmp_path / "alone.op4"
    op4.write(str(f), {"maa": np.eye(2), "kaa": np.eye(2)})
    expect_error(["alone.op4", "no DOF order", "alone.op2 not found"], f)


def test_non_square(tmp_path):
    f = tmp_path / "rect.op4"
    op4.write(str(f), {"maa": np.ones((3, 4)), "kaa": np.eye(3)})
    expect_error(["rect.op4", "MAA is not square", "3 × 4"], f, dofs=tmp_path / "unused.csv")


def test_non_symmetric(tmp_path):
    f = tmp_path / "asym.op4"
    k = np.array([[2.0, -1.0], [-0.5, 2.0]])
    op4.write(str(f), {"maa": np.eye(2), "kaa": k})
    dmap = tmp_path / "d.csv"
    dmap.write_text("1,ux\n1,uy\n")
    expect_error(["asym.op4", "KAA is not symmetric"], f, dofs=dmap)


def test_complex(tmp_path):
    f = tmp_path / "cplx.op4"
    op4.write(str(f), {"maa": np.eye(2), "kaa": np.eye(2) * (1 + 0.02j)})
    expect_error(["cplx.op4", "KAA is complex"], f, dofs=tmp_path / "unused.csv")


def test_mass_and_stiffness_of_different_size(tmp_path):
    f = tmp_path / "mixed.op4"
    op4.write(str(f), {"maa": np.eye(2), "kaa": np.eye(3)})
    expect_error(["mixed.op4", "MAA is 2×2 but KAA is 3×3"], f, dofs=tmp_path / "unused.csv")


def test_non_finite(tmp_path):
    f = tmp_path / "nan.op4"
    op4.write(str(f), {"maa": np.eye(2), "kaa": np.array([[1.0, np.nan], [np.nan, 1.0]])})
    expect_error(["nan.op4", "KAA", "not finite"], f, dofs=tmp_path / "unused.csv")


def test_above_max_dofs_refused_from_the_header(tmp_path, monkeypatch):
    f = tmp_path / "big.op4"
    op4.write(str(f), {"maa": np.eye(12), "kaa": np.eye(12)})
    monkeypatch.setattr(nm, "MAX_DOFS", 10)
    loads = []
    monkeypatch.setattr(op4, "load", lambda *a, **k: loads.append(a))
    expect_error(["big.op4", "MAA is 12 × 12", "above the limit of 10 DOFs"], f)
    assert loads == []                               # refused before any matrix was loaded


@pytest.mark.parametrize("suffix, kind", [(".op4", "OP4"), (".op2", "OP2")])
def test_unreadable_file(tmp_path, suffix, kind):
    f = tmp_path / f"junk{suffix}"
    f.write_bytes(b"\x00\x01garbage" * 40)
    e = expect_error([f"junk{suffix}", f"cannot read as an {kind} file ("], f, dofs=tmp_path / "d.csv")
    assert "\n" not in e.message


def test_empty_file(tmp_path):
    f = tmp_path / "empty.op4"
    f.write_bytes(b"")
    expect_error(["empty.op4", "cannot read as an OP4 file"], f)


def test_missing_file(tmp_path):
    expect_error(["file not found", "nothere.op4"], tmp_path / "nothere.op4")


@needs_extseout
def test_unknown_superelement():
    expect_error(["nas2cam.op4", "superelement 7", "0"], N2C, superelement=7)
