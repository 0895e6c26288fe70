"""The public API: version, lazy imports, a study built in Python, DataFrames, doctests."""

import doctest
import subprocess
import sys

import numpy as np
import pytest

import cmsoc
from cmsoc.analysis import analysis


def test_version_and_all():
    assert cmsoc.__version__.count(".") == 2
    for name in cmsoc.__all__:
        assert getattr(cmsoc, name) is not None, name
    with pytest.raises(AttributeError):
        cmsoc.no_such_thing


def test_import_is_light():
    """`import cmsoc` and the CLI module load neither numpy, matplotlib nor the stages."""
    code = ("import sys, cmsoc, cmsoc.cli; heavy = [m for m in ('numpy', 'scipy', 'matplotlib', 'cvxpy', "
            "'casadi', 'pandas', 'cmsoc.config') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_help_loads_no_numerics():
    """`cmsoc-place --help` runs the CLI's main (its warning filters included) without numpy or scipy: the
    start-up the README quotes (a LinAlgWarning filter imported scipy.linalg there: 0.3 s of a 0.35 s start)."""
    code = ("import sys\nfrom cmsoc.cli import main\nmain(['--help'])\n"
            "print([m for m in ('numpy', 'scipy', 'matplotlib') if m in sys.modules], file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr.strip().splitlines()[-1] == "[]", proc.stderr[-500:]


@pytest.mark.slow
def test_no_backend_switch_on_import():
    """Importing the plotting module does not switch a notebook user's matplotlib backend."""
    code = ("import matplotlib; matplotlib.use('svg'); import cmsoc.report.plots, cmsoc.report.search_report; "
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "svg"


def test_study_built_in_python_gives_dataframes():
    """The README's notebook example: the gantry as tables in Python, structural and control stages."""
    study = cmsoc.study_from_dict({
        "model": {"type": "lumped", "dofs": ["x", "Ltheta"], "mass": [[2.0, -1.0], [-1.0, 1.0]],
                  "stiffness": [[0.0, 0.0], [0.0, 9.8]]},
        "actuators": {"Fa": {"vector": {"x": 1.0}}},
        "cases": [{"name": "B", "actuators": ["Fa"], "modes": 2, "initial_displacement": {"x": -5.0},
                   "Qd": [4.5, 42.0], "Qv": [4.5, 0.0], "R": [1.0, 1.0]}],
    }, "gantry-in-python")
    case = study.case("B")
    s = cmsoc.structural_case(study, case)
    np.testing.assert_allclose(s.A_bar, [[1.0, -1.0]])
    c = cmsoc.control_case(study, case)
    df = c.to_frame()
    assert list(df["mode"]) == [1, 2] and (df["alpha"] > 0).all()
    assert c.to_dict()["poles"][0]["alpha"] == pytest.approx(df["alpha"][0])
    assert analysis(study).modes.to_frame()["omega"][1] == pytest.approx(np.sqrt(2 * 9.8), rel=1e-9)   # ω² = 2g/L


def test_settings_objects_are_frozen(gantry):
    import dataclasses
    with pytest.raises(dataclasses.FrozenInstanceError):
        gantry.maneuver.horizon = 1.0
    assert dataclasses.replace(gantry.maneuver, horizon=6.0).horizon == 6.0


def test_doctests_of_the_public_numerics():
    import cmsoc.structural
    failed, attempted = doctest.testmod(cmsoc.structural)
    assert attempted >= 3 and failed == 0


def test_cli_version(capsys):
    from cmsoc.cli import main
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"cmsoc-place {cmsoc.__version__}"
