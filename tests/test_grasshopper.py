"""Every Grasshopper component folder: metadata, icon, and its code.py run headless.

The Grasshopper runtime is replaced by stand-ins: ``ghenv.Component`` records the runtime
messages, inputs are globals of the script, outputs are read back from its globals, and a fake
``scriptcontext`` module provides the ``sticky`` dict.
"""

import ast
import json
import os
import runpy
import subprocess
import sys
import types

import numpy as np
import pytest
from compas.datastructures import Mesh
from PIL import Image

from compas_pneuform.interop import ghpython
from compas_pneuform.interop import rpc
from compas_pneuform.scene import FormworkScene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GH = os.path.join(ROOT, "src", "compas_pneuform", "interop", "components")
DATA = os.path.join(ROOT, "data")
FOLDERS = sorted(d for d in os.listdir(GH) if os.path.isfile(os.path.join(GH, d, "code.py")))
REQUIRED = {"Scene", "Fit", "Simulate", "Materialise", "Group", "Deviation"}
#: Few iterations: these tests check the components' plumbing, not the optimum.
QUICK = {"fit": {"maxiter": 40}, "materialise": {"maxiter": 10, "grouped_maxiter": 5}}

# typeHintID names understood by compas' componentizer (componentize_cpy.py / componentize_ipy.py)
TYPE_HINTS = {
    "none", "ghdoc", "float", "bool", "int", "complex", "str", "datetime", "guid", "color", "point", "vector",
    "plane", "interval", "uvinterval", "box", "transform", "line", "circle", "arc", "polyline", "rectangle",
    "curve", "mesh", "surface", "subd", "brep", "pointcloud", "geometrybase",
}
ACCESS = {"item", "list", "tree", 0, 1, 2}
EXPOSURE = {-1, 2, 4, 8, 16, 32, 64, 128}


def metadata(folder):
    with open(os.path.join(GH, folder, "metadata.json"), encoding="utf-8") as f:
        return json.load(f)


def source(folder):
    with open(os.path.join(GH, folder, "code.py"), encoding="utf-8") as f:
        return f.read()


class Component:
    def __init__(self):
        self.messages = []
        self.Message = ""

    def AddRuntimeMessage(self, level, text):
        self.messages.append((str(level), text))


class GhEnv:
    def __init__(self):
        self.Component = Component()


@pytest.fixture
def sticky(monkeypatch):
    store = {}
    monkeypatch.setitem(sys.modules, "scriptcontext", types.SimpleNamespace(sticky=store))
    yield store
    server = store.pop(ghpython.STICKY_KEY, None)
    if server is not None:
        server.stop()


def run(folder, **inputs):
    """Execute ``folder/code.py`` as Grasshopper would; return (outputs, messages)."""
    meta = metadata(folder)
    names = [p["name"] for p in meta["ghpython"]["inputParameters"]]
    unknown = set(inputs) - set(names)
    assert not unknown, "not inputs of {}: {}".format(folder, unknown)
    ghenv = GhEnv()
    scope = {"__name__": "__main__", "ghenv": ghenv}
    scope.update({name: inputs.get(name) for name in names})  # unset inputs are None in Grasshopper
    exec(compile(source(folder), os.path.join(GH, folder, "code.py"), "exec"), scope)
    outputs = {p["name"]: scope[p["name"]] for p in meta["ghpython"]["outputParameters"]}
    return outputs, ghenv.Component.messages


def errors(messages):
    return [text for level, text in messages if level == "Error"]


# ------------------------------------------------------------------------------
# static checks
# ------------------------------------------------------------------------------


def test_required_components_exist():
    assert REQUIRED <= {metadata(f)["nickname"] for f in FOLDERS}


@pytest.mark.parametrize("folder", FOLDERS)
def test_metadata(folder):
    meta = metadata(folder)
    for key in ("name", "nickname", "category", "subcategory", "description", "ghpython"):
        assert isinstance(meta.get(key), str if key != "ghpython" else dict) and meta[key], key
    assert meta.get("exposure", 2) in EXPOSURE
    gh = meta["ghpython"]
    assert gh["inputParameters"] and gh["outputParameters"]
    for p in gh["inputParameters"]:
        assert p["name"].isidentifier() and p["description"]
        assert p["typeHintID"] in TYPE_HINTS, (folder, p["name"], p["typeHintID"])
        assert p.get("scriptParamAccess", "item") in ACCESS
    for p in gh["outputParameters"]:
        assert p["name"].isidentifier() and p["description"]
    names = [p["name"] for p in gh["inputParameters"] + gh["outputParameters"]]
    assert len(names) == len(set(names)) and "ghenv" not in names


@pytest.mark.parametrize("folder", FOLDERS)
def test_code_uses_every_input_and_sets_every_output(folder):
    gh = metadata(folder)["ghpython"]
    tree = ast.parse(source(folder))
    assert ast.get_docstring(tree), "code.py needs a docstring (the component's help)"
    loaded = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
    stored = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
    for p in gh["inputParameters"]:
        assert p["name"] in loaded, "input {} unused".format(p["name"])
        assert p["name"] not in stored, "input {} overwritten".format(p["name"])
    for p in gh["outputParameters"]:
        assert p["name"] in stored, "output {} never set".format(p["name"])
    assert len(source(folder).splitlines()) < 40, "keep code.py short: logic belongs in compas_pneuform.ghpython"


@pytest.mark.parametrize("folder", FOLDERS)
def test_icon(folder):
    with Image.open(os.path.join(GH, folder, "icon.png")) as im:
        assert im.size == (24, 24)
        assert len(im.convert("RGBA").getcolors(24 * 24)) > 2  # not blank


def test_icon_script_covers_every_folder():
    make_icons = runpy.run_path(os.path.join(GH, "make_icons.py"), run_name="make_icons")
    assert set(make_icons["ICONS"]) == set(FOLDERS)


# ------------------------------------------------------------------------------
# running the components
# ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def barrel():
    return FormworkScene.from_json(os.path.join(DATA, "barrel_vault.scene.json"))


@pytest.fixture(scope="module")
def fitted(barrel):
    quick = FormworkScene.from_json(os.path.join(DATA, "barrel_vault.scene.json"))
    quick.settings = QUICK
    outputs, messages = run("Pf_Fit", scene=quick, run=True)
    assert messages == []
    return outputs


def test_scene_component(barrel, tmp_path):
    saved = tmp_path / "barrel.scene.json"
    outputs, messages = run("Pf_Scene", target=os.path.join(DATA, "barrel_vault.json"), supports=["boundary"],
                            pressure=800.0, concrete_thickness=0.02, concrete_density=1600.0,
                            E=5.0e7, nu=0.38, thickness=0.002, materials=3, save=str(saved))
    assert messages == []
    scene = outputs["scene"]
    assert isinstance(scene, FormworkScene) and outputs["saved"] == str(saved)
    for key in ("supports", "effects", "material", "materials"):
        assert scene.__data__[key] == barrel.__data__[key], key
    assert scene.fixed_keys(scene.target) == barrel.fixed_keys(barrel.target)
    again = FormworkScene.from_json(str(saved))
    assert again.effects == scene.effects and again.target.number_of_vertices() == 315


def test_scene_component_supports_from_points(barrel):
    keys = sorted(set(barrel.target.vertices_on_boundary()))[:3]
    points = [barrel.target.vertex_coordinates(k) for k in keys]
    outputs, messages = run("Pf_Scene", target=barrel.target, supports=points, pressure=500.0)
    assert messages == [] and outputs["scene"].supports == keys
    assert outputs["scene"].effect_types == ["pressure"]  # no concrete asked, none added


def test_scene_component_takes_inputs_typed_in_panels(barrel):
    outputs, messages = run("Pf_Scene", target=barrel.target, supports=["0", "1", "2"], settings='{"fit": {"maxiter": 3}}')
    assert messages == []
    assert outputs["scene"].supports == [0, 1, 2] and outputs["scene"].settings == {"fit": {"maxiter": 3}}
    outputs, messages = run("Pf_Scene", target=barrel.target, supports=[3.0, 4.0])  # Grasshopper numbers
    assert messages == [] and outputs["scene"].supports == [3, 4]
    outputs, messages = run("Pf_Scene", target=barrel.target, settings="{fit: 3}")
    assert outputs["scene"] is None and errors(messages)[0].startswith("SceneError: settings: not valid JSON")


def test_scene_component_reports_bad_input():
    outputs, messages = run("Pf_Scene", target=os.path.join(DATA, "no_such_vault.json"))
    assert outputs["scene"] is None
    assert len(errors(messages)) == 1 and "no_such_vault.json" in errors(messages)[0]
    outputs, messages = run("Pf_Scene")
    assert outputs["scene"] is None and messages == [("Warning", "Input 'target' is missing")]


def test_fit_component(fitted, barrel):
    mesh = fitted["mesh"]
    assert isinstance(mesh, Mesh) and isinstance(fitted["geometry"], Mesh)  # headless: COMPAS mesh for display
    report = json.loads(fitted["report"])
    assert isinstance(report["converged"], bool) and 0 < report["iterations"] <= 40
    assert len(fitted["q"]) == mesh.number_of_edges() and min(fitted["q"]) > 0
    deviation = [mesh.vertex_attribute(k, "deviation") for k in mesh.vertices()]
    assert fitted["max_deviation"] == report["max_deviation"] == max(deviation)


def test_fit_component_waits_for_run(barrel):
    outputs, messages = run("Pf_Fit", scene=barrel, run=False)
    assert messages == [] and all(v is None for v in outputs.values())


def test_fit_component_reports_errors(tmp_path):
    outputs, messages = run("Pf_Fit", scene=str(tmp_path / "missing.json"), run=True)
    assert all(v is None for v in outputs.values())
    assert len(errors(messages)) == 1 and errors(messages)[0].startswith("InputError:")


def test_deviation_component(fitted, barrel):
    outputs, messages = run("Pf_Deviation", mesh=fitted["mesh"])
    assert messages == []
    mesh = fitted["mesh"]
    assert outputs["deviation"] == [mesh.vertex_attribute(k, "deviation") for k in mesh.vertices()]
    assert len(outputs["colors"]) == mesh.number_of_vertices()
    top = int(np.argmax(outputs["deviation"]))
    assert outputs["colors"][top].hex == "#ff0000"
    # with a target: distances computed anew agree with the fit's own deviation
    computed, messages = run("Pf_Deviation", mesh=mesh, target=barrel.target, vmax=0.01)
    assert messages == []
    assert np.allclose(computed["deviation"], outputs["deviation"], rtol=1e-9, atol=1e-12)


def test_group_component():
    values = [0.2, 0.21, 0.6, 0.62, 1.1, 1.0, 0.19]
    outputs, messages = run("Pf_Group", values=values, materials=3)
    assert messages == []
    assert outputs["labels"] == [0, 0, 1, 1, 2, 2, 0]
    assert np.allclose(outputs["centres"], [np.mean([0.2, 0.21, 0.19]), 0.61, 1.05])
    assert np.allclose(outputs["thickness"], np.array(outputs["centres"])[outputs["labels"]])
    outputs, messages = run("Pf_Group")
    assert all(v is None for v in outputs.values()) and [lvl for lvl, _ in messages] == ["Warning"]


def test_group_component_through_rpc(sticky, monkeypatch):
    """The proxy path: backend forced to rpc, server started with this interpreter, kept in sticky."""
    monkeypatch.setenv("PNEUFORM_BACKEND", "rpc")
    outputs, messages = run("Pf_Group", values=[1.0, 1.5, 3.0, 3.5], materials=2, python=sys.executable)
    assert messages == [] and outputs["labels"] == [0, 0, 1, 1] and outputs["centres"] == [1.25, 3.25]
    server = sticky[ghpython.STICKY_KEY]
    assert server.alive()
    if sys.platform.startswith("linux"):
        assert str(server.pid) in _rpc_servers()
    outputs, messages = run("Pf_Group", values=[1.0, 2.0], materials=7, python=sys.executable)
    assert sticky[ghpython.STICKY_KEY] is server  # reused, not restarted
    outputs, messages = run("Pf_Group", values=[1.0, 2.0], materials=-2, python=sys.executable)
    assert outputs["labels"] is None and errors(messages) == ["InputError: group: materials must be a positive integer, got -2"]


def test_rpc_backend_without_python_says_what_to_do(sticky, monkeypatch, tmp_path):
    monkeypatch.setenv("PNEUFORM_BACKEND", "rpc")
    monkeypatch.delenv("PNEUFORM_PYTHON", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))  # no default environment there
    outputs, messages = run("Pf_Group", values=[1.0, 2.0], materials=1)
    assert outputs["labels"] is None
    assert "PNEUFORM_PYTHON" in errors(messages)[0] and str(tmp_path / "pneuform-env") in errors(messages)[0]


@pytest.mark.skipif(os.name == "nt", reason="the test's environment is a POSIX venv")
def test_rpc_backend_finds_the_default_environment(sticky, monkeypatch, tmp_path):
    """No python input, no PNEUFORM_PYTHON: the server runs ~/pneuform-env's interpreter, a real
    virtual environment (here one that sees this environment's packages through a .pth file)."""
    import site
    import venv

    env = tmp_path / "pneuform-env"
    venv.EnvBuilder(with_pip=False, symlinks=True).create(str(env))
    pure = subprocess.run([str(env / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    with open(os.path.join(pure, "outer.pth"), "w") as f:
        f.write("\n".join(site.getsitepackages()) + "\n")
    monkeypatch.setenv("PNEUFORM_BACKEND", "rpc")
    monkeypatch.delenv("PNEUFORM_PYTHON", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert ghpython.find_interpreter() == str(env / "bin" / "python")
    outputs, messages = run("Pf_Group", values=[1.0, 1.5, 3.0, 3.5], materials=2)
    assert messages == [] and outputs["labels"] == [0, 0, 1, 1]
    server = sticky[ghpython.STICKY_KEY]
    assert server.python == str(env / "bin" / "python")
    assert server.proxy().version()["executable"] == str(env / "bin" / "python")


def test_simulate_component(barrel):
    membrane = barrel.target.copy()
    scene = FormworkScene(target=barrel.target, membrane=membrane, supports="boundary",
                  effects=[{"type": "pressure", "pressure": 200.0}], material={"E": 5.0e7, "nu": 0.38, "thickness": 0.002})
    outputs, messages = run("Pf_Simulate", scene=scene, run=True)
    assert messages == []
    assert outputs["converged"] is True and json.loads(outputs["report"])["effects"] == ["pressure"]
    mesh = outputs["mesh"]
    assert sorted(mesh.vertices()) == sorted(membrane.vertices())
    moved = [np.linalg.norm(np.subtract(mesh.vertex_coordinates(k), membrane.vertex_coordinates(k))) for k in mesh.vertices()]
    fixed = set(barrel.fixed_keys(membrane))
    assert max(d for k, d in zip(mesh.vertices(), moved) if k in fixed) == 0.0
    assert max(moved) > 0.0


def test_materialise_component(barrel):
    scene = FormworkScene.from_json(os.path.join(DATA, "barrel_vault.scene.json"))
    scene.settings = QUICK
    outputs, messages = run("Pf_Materialise", scene=scene, run=True)
    assert messages == []
    report = json.loads(outputs["report"])
    assert outputs["max_deviation"] == report["grouped"]["max_deviation"]
    assert outputs["labels"] is not None and len(set(outputs["labels"])) <= 3
    assert len(outputs["thickness"]) == len(outputs["labels"])
    assert outputs["geometry"] is outputs["meshes"]["grouped_inflated"]
    mesh = outputs["geometry"]
    assert outputs["labels"] == [mesh.face_attribute(f, "group") for f in mesh.faces()]
    # the grouped thickness takes exactly as many values as there are materials in use
    assert len(set(outputs["thickness"])) == len(set(outputs["labels"]))


def _rpc_servers():
    """Process ids of compas_pneuform RPC servers that are children of this process (Linux /proc)."""
    found = set()
    for pid in os.listdir("/proc"):
        try:
            with open("/proc/{}/cmdline".format(pid), "rb") as f:
                cmdline = f.read()
            with open("/proc/{}/stat".format(pid)) as f:
                ppid = int(f.read().rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
        if b"compas_pneuform.rpc_server" in cmdline and ppid == os.getpid():
            found.add(pid)
    return found


def test_call_without_sticky_starts_and_stops_its_own_server(monkeypatch):
    monkeypatch.setenv("PNEUFORM_BACKEND", "rpc")
    monkeypatch.setenv("PNEUFORM_PYTHON", sys.executable)
    monkeypatch.delitem(sys.modules, "scriptcontext", raising=False)
    linux = sys.platform.startswith("linux")
    before = _rpc_servers() if linux else set()
    out = ghpython.call("group", values=[1.0, 1.5, 3.5, 3.0], materials=2)
    assert out["labels"] == [0, 0, 1, 1]
    if linux:
        assert _rpc_servers() == before  # no server process left behind


def test_rhino_side_imports_without_the_numerics():
    """As in Rhino's own Python: the compiled FEM and the Scene module do not import there."""
    script = (
        "import sys\n"
        "for name in ('compas_pneuform._core', 'compas_pneuform.scene', 'compas_pneuform.api'):\n"
        "    sys.modules[name] = None\n"
        "from compas_pneuform.interop import ghpython, rpc\n"
        "assert not ghpython.local_available()\n"
        "scene = ghpython.make_scene(target={!r}, supports='boundary', pressure=800.0, concrete_thickness=0.02)\n"
        "assert isinstance(scene, dict) and scene['effects'][1] == {{'type': 'concrete', 'thickness': 0.02, 'density': 1600.0}}\n"
        "import compas\n"
        "print(compas.json_dumps(scene))\n"
    ).format(os.path.join(DATA, "barrel_vault.json"))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    # what such a client sends decodes into the same scene on the server side
    import compas

    sent = compas.json_loads(done.stdout)
    scene = rpc._as_scene(sent)
    assert scene.effect_types == ["pressure", "concrete"] and scene.target.number_of_vertices() == 315
