"""Generate the bundled target vaults with compas_tna (thrust network analysis).

Run from anywhere:  python data/make_vaults.py     (needs the "data" extra: compas_tna)

Each vault is a compas_tna FormDiagram whose z-coordinates are the thrust network found by
``compas_tna.equilibrium.vertical_from_zmax`` (vertical equilibrium under self-weight on current
tributary areas, force densities scaled so that the highest vertex reaches ``zmax``). The
force-density pattern is chosen per vault (uniform, ribs with higher q along creases and free
edges); horizontal equilibrium is not imposed, the diagrams are targets, not structural designs.
Next to each ``<name>.json`` a ``<name>.scene.json`` is written (pressure + 2 cm concrete at
1600 kg/m^3, membrane nu = 0.38, boundary fixed as in section 4.1 of the paper).
Units: metres.
"""

import json
import os

import compas
from compas_tna.diagrams import FormDiagram
from compas_tna.equilibrium import vertical_from_zmax

HERE = os.path.dirname(os.path.abspath(__file__))
TOL = 1e-6


def _on(value, target):
    return abs(value - target) < TOL


def _set_q(form, factor, where):
    """Multiply q of the edges whose end points (x0, y0, x1, y1) satisfy ``where``."""
    for u, v in form.edges():
        (x0, y0, _), (x1, y1, _) = form.vertex_coordinates(u), form.vertex_coordinates(v)
        if where(x0, y0, x1, y1):
            form.edge_attribute((u, v), "q", form.edge_attribute((u, v), "q") * factor)


def _add_opening(form, keys):
    """Close an open (free) boundary edge with an unloaded face, as RhinoVAULT marks openings."""
    form.add_face(keys, _is_loaded=False)


def barrel_vault(length=10.0, span=6.0, rise=2.5, nx=20, ny=14):
    """Barrel: supported along both long sides (y = 0 and y = span), open at both ends."""
    form = FormDiagram.create_ortho(x_span=(0.0, length), y_span=(0.0, span), nx=nx, ny=ny, supports="corners")
    for key in form.vertices():
        y = form.vertex_attribute(key, "y")
        form.vertex_attribute(key, "is_support", _on(y, 0.0) or _on(y, span))
    # arches across the span; weak longitudinal coupling; end arches carry half the load
    _set_q(form, 0.05, lambda x0, y0, x1, y1: _on(y0, y1))
    _set_q(form, 0.5, lambda x0, y0, x1, y1: _on(x0, x1) and (_on(x0, 0.0) or _on(x0, length)))
    vertical_from_zmax(form, rise, kmax=200)
    for x in (0.0, length):
        end = sorted((k for k in form.vertices() if _on(form.vertex_attribute(k, "x"), x)), key=lambda k: form.vertex_attribute(k, "y"))
        _add_opening(form, end if x > 0 else end[::-1])
    return form


def cross_vault(side=10.0, rise=3.0, n=20):
    """Cross (groin) vault on a square: four corner supports, stiff edge arches and diagonal groins."""
    form = FormDiagram.create_cross(x_span=(0.0, side), y_span=(0.0, side), n=n, supports="corners")
    edge = lambda x0, y0, x1, y1: (_on(x0, x1) and (_on(x0, 0) or _on(x0, side))) or (_on(y0, y1) and (_on(y0, 0) or _on(y0, side)))  # noqa: E731
    diagonal = lambda x0, y0, x1, y1: (_on(x0, y0) and _on(x1, y1)) or (_on(x0 + y0, side) and _on(x1 + y1, side))  # noqa: E731
    _set_q(form, 4.0, edge)
    _set_q(form, 10.0, diagonal)
    vertical_from_zmax(form, rise, kmax=200)
    return form


def creased_vault(length=12.0, width=8.0, rise=3.0, nx=24, ny=16):
    """Creased vault: supported on three sides (y = 0, y = width, x = length), open at x = 0.

    Two transverse creases (x = length/3 and 2 length/3: lines of higher force density) make
    valleys between bulging bays, so the surface is anticlastic along the creases; the open
    side is a stiff free-edge arch.
    """
    form = FormDiagram.create_ortho(x_span=(0.0, length), y_span=(0.0, width), nx=nx, ny=ny, supports="corners")
    for key in form.vertices():
        x, y = form.vertex_attributes(key, "xy")
        form.vertex_attribute(key, "is_support", _on(y, 0.0) or _on(y, width) or _on(x, length))
    creases = (length / 3.0, 2.0 * length / 3.0)
    _set_q(form, 10.0, lambda x0, y0, x1, y1: _on(x0, x1) and any(_on(x0, c) for c in creases))
    _set_q(form, 3.0, lambda x0, y0, x1, y1: _on(x0, x1) and _on(x0, 0.0))
    vertical_from_zmax(form, rise, kmax=200)
    front = sorted((k for k in form.vertices() if _on(form.vertex_attribute(k, "x"), 0.0)), key=lambda k: form.vertex_attribute(k, "y"))
    _add_opening(form, front[::-1])
    return form


def scene(target, pressure):
    """The scene that goes with a target: pressure, 2 cm concrete (1600 kg/m^3), boundary fixed."""
    return {
        "target": target,
        "supports": "boundary",
        "effects": [
            {"type": "pressure", "pressure": pressure},
            {"type": "concrete", "thickness": 0.02, "density": 1600.0},
        ],
        "material": {"E": 5.0e7, "nu": 0.38, "thickness": 0.002},
        "materials": 3,
        "settings": {},
    }


def summary(name, form):
    xyz = [form.vertex_coordinates(k) for k in form.vertices()]
    xs, ys, zs = zip(*xyz)
    loaded = [f for f in form.faces() if form.face_attribute(f, "_is_loaded")]
    return "{}: {} vertices, {} loaded faces, {} supports, plan {:.1f} x {:.1f} m, rise {:.2f} m".format(
        name, len(xyz), len(loaded), len(list(form.supports())), max(xs) - min(xs), max(ys) - min(ys), max(zs) - min(zs)
    )


def main():
    vaults = {
        "barrel_vault": (barrel_vault(), 800.0),
        "cross_vault": (cross_vault(), 800.0),
        "creased_vault": (creased_vault(), 800.0),
    }
    for name, (form, pressure) in vaults.items():
        compas.json_dump(form, os.path.join(HERE, name + ".json"), pretty=True)
        with open(os.path.join(HERE, name + ".scene.json"), "w") as f:
            json.dump(scene(name + ".json", pressure), f, indent=2)
            f.write("\n")
        print(summary(name, form))


if __name__ == "__main__":
    main()
