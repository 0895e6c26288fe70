"""Features exercised through configuration files: frame3d input, orientation, rotary
inertia, coordinate references, point forces, damping forms, sensors, member strain energy."""

import json

import numpy as np
import pytest

from cmsoc.cases import control_case, modal_problem
from cmsoc.cli import main
from cmsoc.config import load_study
from cmsoc.analysis import analysis

SHAFT = """
title = "shaft with a tip disc"
[model]
type = "frame3d"
[materials.steel]
E = 210e9
density = 7850.0
nu = 0.3
[sections.rod]
material = "steel"
diameter = 0.02
orientation = [0.0, 1.0, 0.0]
[keypoints]
a = [0.0, 0.0, 0.0]
b = [0.0, 0.0, 1.0]
[[lines]]
from = "a"
to = "b"
section = "rod"
divisions = 20
[[supports]]
nodes = ["a"]
[[point_masses]]
node = [0.0, 0.0, 1.0]          # by coordinates
mass = 2.0
inertia = [0.01, 0.01, 0.5]
[actuators]
T = { vector = { "b.rz" = 1.0 } }
P = { node = "b", direction = [3.0, 4.0, 0.0] }
M = { between = ["a", "b"] }
[control]
damping_ratio = [0.01, 0.02, 0.03]
outputs = ["b.ux", "b.uy"]
[[cases]]
name = "twist"
actuators = ["P", "T"]
modes = 3
sensors = { position = ["b.ux", "b.uy", "b.uz"], velocity = ["b.ux", "b.uy", "b.uz"] }
"""


@pytest.fixture()
def shaft(tmp_path):
    p = tmp_path / "shaft.toml"
    p.write_text(SHAFT)
    return load_study(p)


def test_tip_disc_torsion_and_rotary_inertia(shaft):
    """A massive disc (I_zz = 0.5 kg m² ≫ the shaft's) on a torsion spring GJ/L: ω ≈ sqrt(GJ/(L I_zz))."""
    G = 210e9 / 2.6
    J = np.pi * 0.02**4 / 32
    target = np.sqrt(G * J / (1.0 * 0.5))
    omega = analysis(shaft).compute_modes(12).omega
    assert omega[np.argmin(abs(omega - target))] == pytest.approx(target, rel=2e-3)


def test_orientation_and_circular_shortcut(shaft):
    """A circular section is the same in both planes: the first two bending modes coincide."""
    w = shaft.modes.omega
    assert w[0] == pytest.approx(w[1], rel=1e-8)
    assert shaft.model.mesh.node_id([0.0, 0.0, 1.0], "x") == shaft.model.mesh.keypoint_nodes["b"]


def test_point_force_and_vector_columns(shaft):
    from cmsoc.actuators import input_matrix
    B = input_matrix(shaft.model, [shaft.actuators["P"], shaft.actuators["T"]])
    m = shaft.model
    ux, uy, rz = (m.dof_labels.index(f"2.{d}") for d in ("ux", "uy", "rz"))
    np.testing.assert_allclose(B[[ux, uy], 0], [0.6, 0.8])
    assert B[rz, 1] == 1.0 and np.count_nonzero(B) == 3


def test_damping_forms(shaft):
    case = shaft.case("twist")
    p = modal_problem(shaft, case)
    np.testing.assert_allclose(np.diag(p.Delta), 2 * np.array([0.01, 0.02, 0.03]) * shaft.modes.omega[:3])
    import dataclasses

    from cmsoc.settings import Rayleigh
    control = dataclasses.replace(case.control, rayleigh=Rayleigh(alpha=0.5, beta=1e-4), damping_ratio=None)
    p2 = modal_problem(shaft, dataclasses.replace(case, control=control))
    np.testing.assert_allclose(np.diag(p2.Delta), 0.5 + 1e-4 * shaft.modes.omega[:3] ** 2)


def test_rank_deficient_sensors_diagnostic(shaft):
    r = control_case(shaft, shaft.case("twist"))
    assert r.sensor_gains is None and r.observability_rank < 6
    assert "sensors observe rank" in r.diagnostic


def test_member_actuator_strain_energy(tmp_path, capsys):
    """`modes` reports strain-energy shares for an actuator that replaces a member (here the
    whole shaft: 100 % of every elastic mode)."""
    p = tmp_path / "shaft.toml"
    p.write_text(SHAFT)
    assert main(["modes", str(p), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["strain_energy"]["M"], 100.0, rtol=1e-9)
    assert "P" in out["diagnostic"] and "T" in out["diagnostic"]


@pytest.mark.slow
def test_xy_path_plot(tmp_path, capsys):
    """`control --plots` (end to end) writes the xy path of a point's two outputs."""
    p = tmp_path / "shaft.toml"
    p.write_text(SHAFT.replace('sensors = { position = ["b.ux", "b.uy", "b.uz"], velocity = ["b.ux", "b.uy", "b.uz"] }', ""))
    assert main(["control", str(p), "--plots", str(tmp_path / "plots"), "--t-end", "0.5"]) == 0
    assert (tmp_path / "plots" / "twist_path_b.png").stat().st_size > 1000
