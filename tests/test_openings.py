"""Vaults with openings: the fit works with a free rim, and a singular system is a named state."""

import math

import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import api
from compas_pneuform.errors import InputError
from compas_pneuform.errors import SingularSystemError
from compas_pneuform.fdm.equilibrium import FDMData
from compas_pneuform.scene import FormworkScene


def oculus_dome(n_par=12, n_hoops=3, R=4.0, r0=1.2, rise=2.0):
    """A dome on a circle of radius R with an oculus of radius r0 (its rim free); z on a sphere cap."""
    Rs = (R ** 2 + rise ** 2) / (2 * rise)  # sphere through the rim circle and the (virtual) crown
    V, index = [], {}
    for h in range(n_hoops + 1):
        rad = R - h * (R - r0) / n_hoops
        for k in range(n_par):
            a = 2 * math.pi * k / n_par
            index[h, k] = len(V)
            V.append([rad * math.cos(a), rad * math.sin(a), math.sqrt(Rs ** 2 - rad ** 2) - (Rs - rise)])
    F = [[index[h, k], index[h, (k + 1) % n_par], index[h + 1, (k + 1) % n_par], index[h + 1, k]]
         for h in range(n_hoops) for k in range(n_par)]
    mesh = Mesh.from_vertices_and_faces(V, F)
    for k in range(n_par):
        mesh.vertex_attribute(index[0, k], "is_support", True)
    return mesh, [index[n_hoops, k] for k in range(n_par)]


def test_fit_of_a_vault_with_a_free_opening():
    mesh, rim = oculus_dome()
    s = FormworkScene(target=mesh, supports="mesh", effects=[{"type": "pressure", "pressure": 1000.0},
                                                     {"type": "concrete", "thickness": 0.02, "density": 1600.0}])
    fitted, report = api.fit(s)
    assert report["converged"] and report["met"], report["message"]
    assert report["max_deviation_ratio"] < 1e-3
    # the free rim carries a ring force far above the spokes: the edge-cable force of the opening
    ring = [fitted.edge_attribute((u, v), "force") for u, v in fitted.edges() if u in rim and v in rim]
    assert len(ring) == len(rim) and min(ring) > 0


def test_singular_tangent_names_the_vertex():
    """A free vertex whose edges all have q = 0 makes the stiffness singular: the adjoint solve says where."""
    V = [[0, 0, 0], [2, 0, 0], [1, 1, 0], [1, 0.4, 0.3]]
    edges = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
    data = FDMData.from_params(vertices=V, edges=edges, fixed=[0, 1, 2], forcedensities=np.ones(6))
    res, state = data.solve(return_state=True)
    assert np.allclose(res.vertices[3], [1, 1 / 3, 0])  # the centroid of the supports: the q = 1 equilibrium
    data.update_forcedensities(np.array([1, 1, 1, 0, 0, 0], float))
    state.dlu = None
    with pytest.raises(SingularSystemError) as err:
        data.adjoint(state, np.ones((4, 3)))
    assert err.value.vertices == [3]
    assert "adjoint solve" in str(err.value) and "no force" in str(err.value)


def test_singular_force_density_matrix_names_the_vertex():
    V = [[0, 0, 0], [2, 0, 0], [1, 1, 0], [1, 0.4, 0.3]]
    edges = [(0, 1), (1, 2), (2, 0), (0, 3), (1, 3), (2, 3)]
    data = FDMData.from_params(vertices=V, edges=edges, fixed=[0, 1, 2], forcedensities=[1, 1, 1, 0, 0, 0])
    with pytest.raises(InputError, match=r"vertices \[3\]"):
        data.solve()
