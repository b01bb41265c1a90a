"""Write a small RhinoVAULT session file, ``rv_session.json``, made with compas_tna.

Run from anywhere:  python data/make_rv_session.py     (needs the "data" extra: compas_tna)

The session has the layout RhinoVAULT (compas-RV) saves: top-level ``data``, ``scene`` and
``settings``; the scene (dtype ``compas.scene/Scene``) lists its items, one mesh each: the flat
``Pattern``, the flat ``FormDiagram``, the 3D ``ThrustDiagram`` and the ``ForceDiagram``, each
with the dtype ``compas_rv.datastructures/<Name>``. :func:`compas_pneuform.io.read_mesh` reads
the ThrustDiagram of such a file.

The vault: a dome on a circle of radius 3 m (a radial pattern of 5 hoops and 16 spokes: quads,
triangles at the centre), every rim vertex a support, horizontal
equilibrium by ``compas_tna.equilibrium.horizontal_nodal`` (form and force diagram parallel),
vertical equilibrium by ``vertical_from_zmax`` with a rise of 1.5 m. Units: metres.
"""

import json
import os
import uuid

import compas
import numpy as np
from compas_tna.diagrams import ForceDiagram
from compas_tna.diagrams import FormDiagram
from compas_tna.equilibrium import horizontal_nodal
from compas_tna.equilibrium import vertical_from_zmax

HERE = os.path.dirname(os.path.abspath(__file__))
PATH = os.path.join(HERE, "rv_session.json")
RADIUS, HOOPS, SPOKES, RISE = 3.0, 5, 16, 1.5  # m, rings, spokes, m


def guid(name):
    """A fixed guid per item, so that the file is the same on every run."""
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "compas_pneuform/data/rv_session/" + name))


def diagrams():
    """Pattern, form, thrust and force diagram of the vault (compas_tna objects)."""
    form = FormDiagram.create_circular_radial(center=(RADIUS, RADIUS), radius=RADIUS, n_hoops=HOOPS, n_parallels=SPOKES)
    rim = {k for k in form.vertices() if abs(np.hypot(*np.subtract(form.vertex_coordinates(k)[:2], RADIUS)) - RADIUS) < 1e-9}
    for key in form.vertices():
        form.vertex_attribute(key, "is_support", key in rim)
    for u, v in form.edges_on_boundary():  # as RhinoVAULT: no force in edges between two supports
        form.edge_attribute((u, v), "_is_edge", False)
    pattern = form.copy()
    force = ForceDiagram.from_formdiagram(form)
    horizontal_nodal(form, force, kmax=100)
    thrust = form.copy()
    vertical_from_zmax(thrust, RISE, kmax=200)
    return pattern, form, thrust, force


def item(name, mesh):
    data = json.loads(compas.json_dumps(mesh))["data"]
    return {"dtype": "compas_rv.datastructures/" + name, "data": data, "name": name, "guid": guid(name)}


def session():
    pattern, form, thrust, force = diagrams()
    items = [item("Pattern", pattern), item("FormDiagram", form), item("ThrustDiagram", thrust),
             item("ForceDiagram", force)]
    children = [{"item": i["guid"], "settings": {"name": i["name"], "show": True}, "children": []} for i in items]
    return {
        "data": {},
        "scene": {
            "dtype": "compas.scene/Scene",
            "data": {"name": "Scene", "root": {"name": "ROOT", "children": children}, "items": items},
            "name": "Scene",
            "guid": guid("Scene"),
        },
        "settings": {"autosave": True, "autoupdate": False,
                     "tna": {"horizontal_kmax": 100, "vertical_kmax": 200, "vertical_zmax": RISE}},
    }


def main():
    with open(PATH, "w") as f:
        json.dump(session(), f, separators=(",", ":"), sort_keys=True)
        f.write("\n")
    thrust = FormDiagram.__from_data__(session()["scene"]["data"]["items"][2]["data"])
    z = [thrust.vertex_attribute(k, "z") for k in thrust.vertices()]
    print("{}: {} vertices, {} faces, {} supports, rise {:.3f} m".format(
        os.path.relpath(PATH), thrust.number_of_vertices(), thrust.number_of_faces(),
        len(list(thrust.vertices_where(is_support=True))), max(z) - min(z)))


if __name__ == "__main__":
    main()
