"""Nothing a run read is ever overwritten: ``export --out`` naming the folder of the model's own files
(``''``, ``.``, the config's folder) is refused, exit 2, and every input keeps its bytes."""

import hashlib

import pytest

from cmsoc.cli import main

from helpers import CONFIGS


def _digest(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir()) if p.is_file()}


@pytest.fixture
def imported(tmp_path, capsys):
    """The frame exported once, and a config that imports it from the same folder (model.toml beside M.mtx)."""
    src = tmp_path / "model"
    assert main(["export", str(CONFIGS / "frame.toml"), "--out", str(src)]) == 0
    (src / "cfg.toml").write_text('title = "imported frame"\n' + (src / "model.toml").read_text(), encoding="utf-8")
    capsys.readouterr()
    return src


@pytest.mark.parametrize("where", ["same", "dot", "empty"])
def test_export_never_overwrites_its_inputs(imported, capsys, monkeypatch, where):
    before = _digest(imported)
    if where == "same":
        argv = ["export", str(imported / "cfg.toml"), "--out", str(imported)]
    else:
        monkeypatch.chdir(imported)
        argv = ["export", "cfg.toml", "--out", "." if where == "dot" else ""]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and "--out" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert _digest(imported) == before


def test_export_elsewhere_round_trips(imported, tmp_path, capsys):
    """The same export into a new folder works and writes the same matrices."""
    assert main(["export", str(imported / "cfg.toml"), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "K.mtx").read_bytes() == (imported / "K.mtx").read_bytes()
