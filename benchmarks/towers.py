"""Generated lattice towers for benchmarks: square bays of 4 chords, battens and face diagonals."""

from __future__ import annotations

import numpy as np

from cmsoc.model.frame import Section, Support, build_frame
from cmsoc.model.mesh import LineSpec, mesh_lines


def lattice_tower(n_bays: int, divisions: int = 4, width: float = 1.0, bay: float = 1.0, d: float = 0.03):
    steel = Section(E=200e9, density=7800.0, area=np.pi * d**2 / 4, Iz=np.pi * d**4 / 64, Iy=np.pi * d**4 / 64,
                    J=np.pi * d**4 / 32, G=200e9 / 2.6)
    corners = np.array([[0, 0], [width, 0], [width, width], [0, width]], float)
    kp = {f"c{j}_{i}": np.array([*corners[j], i * bay]) for i in range(n_bays + 1) for j in range(4)}
    lines = []
    for i in range(n_bays):
        for j in range(4):
            a, b = f"c{j}_{i}", f"c{(j + 1) % 4}_{i + 1}"
            lines.append(LineSpec(f"c{j}_{i}", f"c{j}_{i + 1}", "s", divisions))        # chord
            lines.append(LineSpec(f"c{j}_{i + 1}", f"c{(j + 1) % 4}_{i + 1}", "s", divisions))  # batten
            lines.append(LineSpec(a, b, "s", divisions))                                # diagonal
    mesh = mesh_lines(kp, lines)
    supports = [Support(mesh.keypoint_nodes[f"c{j}_0"], ("ux", "uy", "uz", "rx", "ry", "rz")) for j in range(4)]
    return build_frame("frame3d", mesh, {"s": steel}, supports)
