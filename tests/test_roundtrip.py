"""JSON exchange: every compas Data class of the package round-trips, and a scene saved from
Grasshopper runs headless with the CLI to the same result as the in-process call."""

import importlib
import inspect
import json
import os
import pkgutil
import subprocess
import sys

import compas
import numpy as np
import pytest
from compas.data import Data
from compas.scene import SceneObject

import compas_pneuform
from compas_pneuform import ghpython
from compas_pneuform import rpc
from compas_pneuform import scene as scene_module
from compas_pneuform.scene import FormworkScene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")


#: Modules that import only inside Rhino (scene objects on compas_rhino's); they define no Data class.
RHINO_ONLY = {"compas_pneuform.interop._rhinoscene"}


def data_classes():
    """Every compas.data.Data subclass defined in compas_pneuform (found by walking the package)."""
    found = {}
    for _, name, _ in pkgutil.walk_packages(compas_pneuform.__path__, prefix="compas_pneuform."):
        if name in RHINO_ONLY:
            continue
        module = importlib.import_module(name)
        for _, cls in inspect.getmembers(module, inspect.isclass):
            # scene objects serialise only inside a compas.scene.Scene (tests/test_colors.py)
            if issubclass(cls, Data) and not issubclass(cls, SceneObject) and cls.__module__.startswith("compas_pneuform"):
                found[cls.__module__ + "." + cls.__qualname__] = cls
    return [found[k] for k in sorted(found)]


def _barrel():
    return FormworkScene.from_json(os.path.join(DATA, "barrel_vault.scene.json"))


def _simulate_scene():
    scene = _barrel()
    membrane = scene.target.copy()
    return FormworkScene(target=scene.target, membrane=membrane, thickness=[0.002] * membrane.number_of_faces(),
                         supports=[0, 1, 2], effects=scene.effects + [{"type": "point_loads", "loads": {"5": [0.0, 0.0, -1.0]}}],
                         material=scene.material, materials=4, settings={"fit": {"maxiter": 5}})


def _deprecated_scene():
    with pytest.warns(DeprecationWarning, match="FormworkScene"):
        return scene_module.Scene.from_json(os.path.join(DATA, "barrel_vault.scene.json"))


#: Instances to round-trip, per class (a new Data class fails the test until it gets examples here
#: or can be built with no arguments).
EXAMPLES = {
    "compas_pneuform.scene.FormworkScene": [_barrel, _simulate_scene],
    scene_module.Scene.__module__ + "." + scene_module.Scene.__qualname__: [_deprecated_scene],
}

#: Classes whose JSON reads back as another class: the deprecated Scene reads back as a FormworkScene.
READS_AS = {scene_module.Scene: FormworkScene}

CLASSES = data_classes()


def test_the_package_has_data_classes():
    assert FormworkScene in CLASSES and scene_module.Scene in CLASSES


def _examples(cls):
    factories = EXAMPLES.get(cls.__module__ + "." + cls.__qualname__)
    if factories:
        return [f() for f in factories]
    try:
        return [cls()]
    except Exception as error:  # pragma: no cover - tells the author what to add
        pytest.fail("{}: add an example to EXAMPLES in tests/test_roundtrip.py ({})".format(cls.__qualname__, error))


def _strip_guids(value):
    if isinstance(value, dict):
        return {k: _strip_guids(v) for k, v in value.items() if k != "guid"}
    if isinstance(value, list):
        return [_strip_guids(v) for v in value]
    return value


def _canonical(obj):
    """The object's JSON data; guids of nested objects are identities, not data, and may be new."""
    return _strip_guids(json.loads(compas.json_dumps(obj))["data"])


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__qualname__)
def test_roundtrip(cls, tmp_path):
    for i, obj in enumerate(_examples(cls)):
        text = compas.json_dumps(obj)
        again = compas.json_loads(text)
        assert type(again) is READS_AS.get(cls, cls)
        assert _canonical(again) == _canonical(obj)
        path = str(tmp_path / "{}.json".format(i))
        compas.json_dump(obj, path)
        from_file = compas.json_load(path)
        assert type(from_file) is READS_AS.get(cls, cls) and _canonical(from_file) == _canonical(obj)


def test_scene_json_keeps_the_meaning():
    scene = _simulate_scene()
    again = compas.json_loads(compas.json_dumps(scene))
    assert again.fixed_keys(again.membrane) == [0, 1, 2]
    assert again.pressure == scene.pressure == 800.0
    assert again.area_load == pytest.approx(0.02 * 1600.0 * 9.81, rel=1e-15)
    assert np.array_equal(again.point_loads(again.membrane), scene.point_loads(scene.membrane))
    assert again.thickness == scene.thickness and again.materials == 4
    vertices = np.array([scene.target.vertex_coordinates(k) for k in scene.target.vertices()])
    assert np.array_equal(np.array([again.target.vertex_coordinates(k) for k in scene.target.vertices()]), vertices)


def test_scene_saved_in_grasshopper_runs_headless_to_the_same_result(tmp_path):
    saved = str(tmp_path / "from_rhino.scene.json")
    scene, _ = ghpython.scene_component(os.path.join(DATA, "barrel_vault.json"), "boundary", pressure=800.0,
                                        concrete_thickness=0.02, E=5.0e7, nu=0.38, thickness=0.002,
                                        settings='{"fit": {"maxiter": 40}}', save=saved)
    before = open(saved, "rb").read()
    fit_json = str(tmp_path / "fit.json")
    report_json = str(tmp_path / "report.json")
    cli = subprocess.run([sys.executable, "-m", "compas_pneuform.cli", "fit", saved, "-o", fit_json, "--report", report_json],
                         capture_output=True, text=True, timeout=300)
    assert cli.returncode == 0, cli.stderr
    assert open(saved, "rb").read() == before  # the input is never touched
    headless = compas.json_load(fit_json)
    with open(report_json) as f:
        headless_report = json.load(f)
    inside = rpc.fit(scene)  # what the Fit component computes in Rhino
    assert headless_report["max_deviation"] == pytest.approx(inside["report"]["max_deviation"], rel=1e-9, abs=1e-12)
    assert headless_report["converged"] == inside["report"]["converged"]
    keys = sorted(inside["mesh"].vertices())
    assert sorted(headless.vertices()) == keys
    a = np.array([headless.vertex_coordinates(k) for k in keys])
    b = np.array([inside["mesh"].vertex_coordinates(k) for k in keys])
    assert np.allclose(a, b, rtol=0, atol=1e-9)
