"""Explicit nodes/elements, imported models with geometry, readers, export (issue 14).

The references are the thesis frame of configs/frame.toml: the same structure
entered another way must give the same numbers.  Tolerances: the same element
matrices assembled in another order (or read back from 17-digit text) differ
by rounding only, so ω, λ and κ agree to 1e-10 relative (observed ~1e-14).
"""

from pathlib import Path

import numpy as np
import pytest

from cmsoc.config import load_study
from cmsoc.errors import InputError
from cmsoc.structural import actuator_set

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "import"
TABLE_CASES = ("case1", "case2", "case3", "case4", "case6", "case7")
RTOL = 1e-10


def explicit_frame_toml(frame) -> str:
    """configs/frame.toml with its keypoints and lines replaced by the meshed nodes and elements
    (ANSYS numbering kept, so 7, 13, 27 ... mean the same nodes)."""
    text = (ROOT / "configs" / "frame.toml").read_text()
    head, rest = text.split("[keypoints]", 1)
    rest = rest[rest.index("[[supports]]"):]
    mesh = frame.model.mesh
    kp = mesh.keypoint_nodes
    rest = rest.replace('nodes = ["k1", "k2"]', f'nodes = [{kp["k1"]}, {kp["k2"]}]')
    lines = ["[nodes]"] + [f"{k + 1} = [{float(x)!r}, {float(y)!r}]" for k, (x, y) in enumerate(mesh.coords)]
    for e, (i, j) in enumerate(mesh.elements):
        lines += ["[[elements]]", f"nodes = [{i}, {j}]", f'section = "{mesh.element_section[e]}"']
    return head + "\n".join(lines) + "\n\n" + rest


def structural(study, name):
    c = study.case(name)
    return actuator_set(study.model, study.modes, study.actuator_list(c.actuators), c.modes)


def assert_same_cases(a, b, cases=TABLE_CASES):
    for name in cases:
        ra, rb = structural(a, name), structural(b, name)
        for what in ("rate_parameter", "effort_parameter"):
            x, y = getattr(ra, what), getattr(rb, what)
            if x is None or y is None:       # case 6: F2, F5 dependent on the retained modes
                assert x is y and ra.diagnostic and rb.diagnostic, (name, what)
            else:
                assert x == pytest.approx(y, rel=RTOL), (name, what)


def test_explicit_nodes_elements_equal_keypoint_lines(frame, tmp_path):
    cfg = tmp_path / "frame_explicit.toml"
    cfg.write_text(explicit_frame_toml(frame))
    study = load_study(cfg)
    assert study.model.mesh.n_nodes == 40 and len(study.model.mesh.lines) == 41
    np.testing.assert_allclose(study.modes.omega, frame.modes.omega, rtol=RTOL)
    assert_same_cases(study, frame)
    assert study.model.dof_labels == frame.model.dof_labels


def test_explicit_nodes_keep_user_ids(tmp_path):
    """Non-contiguous ids and names: references use the user's ids, members are named."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('''
[model]
type = "frame2d"
[materials.s]
E = 210e9
density = 7850.0
[sections.b]
material = "s"
area = 1e-4
Iz = 2e-8
[nodes]
100 = [0.0, 0.0]
7 = [1.0, 0.0]
tip = [1.0, 1.0]
[[elements]]
nodes = [100, 7]
section = "b"
[[elements]]
nodes = [7, "tip"]
section = "b"
name = "post"
[[supports]]
nodes = [100]
[actuators]
A = { between = [100, "tip"] }
P = { node = 7, direction = [0.0, 1.0] }
[search]
modes = 2
actuators = 1
candidates = "members"
''')
    s = load_study(cfg)
    m = s.model
    assert m.full_dof("7.uy", "x") == 4 and m.full_dof("tip.rz", "x") == 8
    assert m.dof_labels[0] == "7.ux"
    assert s.actuators["A"].nodes == (1, 3)
    from cmsoc.placement.candidates import build_candidates
    c = build_candidates(m, s.modes, "members", s.actuators, 2)
    assert c.names == ("100-7", "post")
    with pytest.raises(InputError, match="unknown node"):
        m.full_dof("3.ux", "f")


def test_explicit_and_keypoints_is_an_error(frame, tmp_path):
    cfg = tmp_path / "both.toml"
    text = explicit_frame_toml(frame).replace("[nodes]", '[keypoints]\nk1 = [0.0, 0.0]\n\n[nodes]')
    cfg.write_text(text)
    with pytest.raises(InputError, match="not both") as err:
        load_study(cfg)
    assert "both.toml" in str(err.value)
