"""``[model] type = "matrices"``, ``format = "text"``: dense matrices as whitespace-separated text
(numpy.loadtxt's layout).  Read only by the explicit format (``auto`` never guesses it), whatever the
extension; the size is estimated from the first row before the file is read; every malformed entry
is refused with its file and line."""

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

import cmsoc
from cmsoc.errors import InputError
from cmsoc.model import readers
from cmsoc.tolerances import MAX_DOFS
from helpers import shared_data

K3 = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]]) * 100.0


def write(tmp_path, name: str, text: str):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def read(path, fmt="text"):
    return readers.read_matrix_file(path, fmt, "model.stiffness", "stiffness")


def study(tmp_path, mass: str, stiffness: str, fmt: str | None = "text"):
    model = {"type": "matrices", "mass": str(tmp_path / mass), "stiffness": str(tmp_path / stiffness)}
    if fmt is not None:
        model["format"] = fmt
    return cmsoc.study_from_dict({"model": model, "modes": {"count": 3}})


def test_text_is_a_format():
    assert "text" in readers.FORMATS


def test_savetxt_round_trip_comments_and_blank_lines(tmp_path):
    path = tmp_path / "K.txt"
    np.savetxt(path, K3, header="stiffness, N/m")            # '# stiffness, N/m' first
    with open(path, "a", encoding="utf-8") as fh:
        fh.write("\n   \n# trailing comment\n")
    got = read(path)
    assert got.format == "text" and got.dofs is None
    assert isinstance(got.matrix, sp.csr_matrix)
    np.testing.assert_array_equal(got.matrix.toarray(), K3)
    inline = write(tmp_path, "inline.txt", "1 2   # row one\n\t2  5\r\n")
    np.testing.assert_array_equal(read(inline).matrix.toarray(), [[1.0, 2.0], [2.0, 5.0]])


@pytest.mark.parametrize("suffix", [".txt", ".dat", ".mtx", ""])
def test_any_extension_through_the_config(tmp_path, suffix):
    """format = "text" reaches the text reader whatever the extension (matrices._load sends .mtx/.npz to
    the Matrix Market / npz reader only when the named format is theirs)."""
    np.savetxt(tmp_path / f"K{suffix}", K3)
    np.savetxt(tmp_path / f"M{suffix}", np.eye(3))
    s = study(tmp_path, f"M{suffix}", f"K{suffix}")
    np.testing.assert_allclose(s.modes.omega ** 2, np.linalg.eigvalsh(K3), rtol=1e-12)


def test_auto_never_detects_text(tmp_path):
    """A file of numbers is also a headerless coordinate list (a 3-column text file could be a 3x3
    matrix or 'i j value' lines): auto refuses and names format = "text"."""
    np.savetxt(tmp_path / "K.txt", K3)
    np.savetxt(tmp_path / "M.txt", np.eye(3))
    assert readers.detect_format_quiet(tmp_path / "K.txt") is None
    with pytest.raises(InputError, match=r'model\.mass: M\.txt: unrecognised matrix format .*format = "text"'):
        study(tmp_path, "M.txt", "K.txt", fmt=None)


def test_another_format_named_text_is_refused(tmp_path):
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), sp.csr_matrix(K3))
    with pytest.raises(InputError, match=r"K\.mtx: is a matrix_market file, not text"):
        read(tmp_path / "K.mtx")
    np.savetxt(tmp_path / "M.txt", np.eye(3))
    with pytest.raises(InputError, match=r"model\.stiffness: K\.mtx: is a matrix_market file, not text"):
        study(tmp_path, "M.txt", "K.mtx")


@pytest.mark.parametrize("text, needle", [
    ("1 2 3\n4 5\n7 8 9\n", r"bad\.txt, line 2: 2 entries, but the first row has 3 \(ragged rows\)"),
    ("# header\n1 2\n\n3 4 5\n", r"bad\.txt, line 4: 3 entries, but the first row has 2 \(ragged rows\)"),
    ("1 2\n3 x\n", r"bad\.txt, line 2: entry 2 is not a number: 'x'"),
    ("1 2\n3 1.0D+00\n", r"bad\.txt, line 2: entry 2 is not a number: '1\.0D\+00'"),
    ("1,2\n3,4\n", r"bad\.txt, line 1: entry 1 is not a number: '1,2' \(entries are separated by blanks"),
    ("1 2\n3 nan\n", r"bad\.txt, line 2: entry 2 is not finite \(nan\)"),
    ("1 -inf\n3 4\n", r"bad\.txt, line 1: entry 2 is not finite \(-inf\)"),
    ("1 2\n3 4\n5 6\n", r"bad\.txt, line 3: more than 2 rows, but the first row has 2 entries: a dense matrix "
                        r"must be square"),
    ("1 2 3\n4 5 6\n", r"bad\.txt: 2 rows of 3 entries: a dense matrix must be square"),
    ("1\n2\n", r"bad\.txt, line 2: more than 1 row, but the first row has 1 entry"),
    ("# nothing\n\n", r"bad\.txt: no matrix entries"),
    ("", r"bad\.txt: no matrix entries"),
])
def test_malformed_text_names_file_and_line(tmp_path, text, needle):
    path = write(tmp_path, "bad.txt", text)
    with pytest.raises(InputError, match=needle) as info:
        read(path)
    assert info.value.field == "model.stiffness"


def test_malformed_entry_through_the_config(tmp_path):
    write(tmp_path, "M.txt", "1 0\n0 1\n")
    write(tmp_path, "K.txt", "2 -1\n-1 two\n")
    with pytest.raises(InputError, match=r"model\.stiffness: K\.txt, line 2: entry 2 is not a number: 'two'"):
        study(tmp_path, "M.txt", "K.txt")


def test_not_utf8(tmp_path):
    path = tmp_path / "K.txt"
    path.write_bytes("1 2\n2 1\n".encode("utf-16"))
    with pytest.raises(InputError, match=r"K\.txt.*(not a UTF-8 text file|not a number)"):
        read(path)


def test_size_refused_from_the_first_row_before_reading(tmp_path):
    """40,000 entries in the first row: a 40,000² float64 matrix needs 11.9 GiB, refused with the numbers
    before the (one-line) file is parsed; beyond MAX_DOFS entries the DOF limit is named."""
    path = write(tmp_path, "big.txt", " ".join(["1"] * 40_000) + "\n")
    with pytest.raises(InputError, match=r"big\.txt, line 1: the first row has 40,000 entries: a dense 40,000 × "
                                         r"40,000 matrix needs 11\.9 GiB \(limit 8 GiB\)"):
        read(path)
    n = MAX_DOFS + 1
    path = write(tmp_path, "huge.txt", "# a comment line first\n" + "0 " * n + "\n")
    with pytest.raises(InputError, match=rf"huge\.txt, line 2: the first row has {n:,} entries: a {n:,} × {n:,} "
                                         rf"matrix is above the limit of {MAX_DOFS:,} DOFs"):
        read(path)


def test_first_row_width_across_chunks(tmp_path):
    """The first row is counted in 1 MiB chunks: a word cut at a chunk boundary counts once, and a
    comment after the row does not count."""
    for width in (1, 5, 150_001, 300_000):
        row = " ".join(f"{i}.25" for i in range(width))
        path = write(tmp_path, "w.txt", "# 1 2 3\n\n" + row + "  # 4 5\n1 2\n")
        assert readers._first_row_width(path, "model.mass") == (3, width)


def test_ohtori_matrices_read_as_numpy_does():
    for name in ("PyM.txt", "PyK.txt"):
        path = shared_data("benchmarks", "ohtori20", name)
        got = read(path)
        ref = np.loadtxt(path)
        assert got.matrix.shape == (296, 296)
        np.testing.assert_array_equal(got.matrix.toarray(), ref)         # bit for bit
        assert abs(got.matrix - got.matrix.T).max() <= 1e-15 * abs(got.matrix).max()
