"""How users reach the package: the stock ``compas.rpc.Proxy`` (with this package's service and with
compas' default one), the files bundled in the package, and the wheel/CI configuration."""

import os
import socket
import sys
import time

import pytest
from compas.datastructures import Mesh
from compas.rpc import Proxy
from compas.rpc import RPCServerError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")
BARREL_TARGET = os.path.join(DATA, "barrel_vault.json")


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scene_dict():
    """A scene-file dict (what a script or Grasshopper sends): the bundled barrel vault."""
    return {"target": BARREL_TARGET, "supports": "boundary",
            "effects": [{"type": "pressure", "pressure": 800.0},
                        {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
            "settings": {"fit": {"maxiter": 40}}}  # few iterations: the transport is tested, not the optimum


# ------------------------------------------------------------------------------
# stock compas.rpc.Proxy
# ------------------------------------------------------------------------------


@pytest.mark.parametrize("autoreload", [False, True])
def test_stock_proxy_starts_this_service(autoreload):
    """``Proxy(..., service="compas_pneuform.rpc_server")`` starts ``python -m SERVICE --port N
    --[no-]autoreload``; the server accepts both flags, fits, and answers a bad scene with one line."""
    port = _free_port()
    with Proxy("compas_pneuform.rpc", python=sys.executable, port=port, service="compas_pneuform.rpc_server",
               autoreload=autoreload, capture_output=False) as proxy:
        assert proxy._implicitely_started_server  # it started our service, it did not find another one
        out = proxy.fit(_scene_dict())
        assert isinstance(out["mesh"], Mesh) and out["mesh"].number_of_vertices() == 315
        report = out["report"]
        assert 0.0 <= report["max_deviation"] < 0.05 * report["span"]
        assert report["span"] == pytest.approx(11.66, abs=0.01)  # plan diagonal of the 10 m x 6 m vault
        with pytest.raises(RPCServerError) as info:
            proxy.fit(dict(_scene_dict(), supports=3.5))
        text = str(info.value).strip()
        assert len(text.splitlines()) == 1 and text.startswith("SceneError:") and "supports" in text
        # the loopback-only service's identity call answers: this is compas_pneuform's server
        assert proxy._server.identify()["service"] == "compas_pneuform"
        assert proxy.ping() == "pong"
        process = proxy._process
    process.wait(timeout=30)  # the proxy stops the server it started (it does not wait for the exit)
    deadline = time.monotonic() + 10.0  # nothing of it keeps the port: connections are refused
    with pytest.raises(OSError):
        while time.monotonic() < deadline:
            socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
            time.sleep(0.2)


def test_stock_proxy_with_the_default_compas_service():
    """Without ``service=``, compas' own server imports ``compas_pneuform.rpc``: it fits, a bad
    scene raises one readable line (compas' dispatcher sends ``traceback.format_exc()``), and an
    internal failure afterwards still carries its traceback."""
    port = _free_port()
    with Proxy("compas_pneuform.rpc", python=sys.executable, port=port, autoreload=False,
               capture_output=False) as proxy:
        assert proxy._implicitely_started_server
        out = proxy.fit(_scene_dict())
        assert isinstance(out["mesh"], Mesh) and out["mesh"].number_of_vertices() == 315
        assert 0.0 <= out["report"]["max_deviation"] < 0.05 * out["report"]["span"]
        with pytest.raises(RPCServerError) as info:
            proxy.fit(dict(_scene_dict(), supports=3.5))
        text = str(info.value).strip()
        assert len(text.splitlines()) == 1, text
        assert text.startswith("compas_pneuform.errors.SceneError: ") and "supports" in text
        assert proxy.ping() == "pong"
        with pytest.raises(RPCServerError) as info:  # not a user error: its traceback stays
            proxy.ping(1)  # TypeError: ping takes no argument
        assert str(info.value).startswith("Traceback (most recent call last):")
        out = proxy.fit(_scene_dict())  # and the server goes on serving
        assert out["mesh"].number_of_vertices() == 315


# ------------------------------------------------------------------------------
# files bundled in the package (read from the installed package, not from the clone)
# ------------------------------------------------------------------------------


def test_bundled_examples_are_the_scenes_of_data(tmp_path):
    from compas_pneuform import bundled
    from compas_pneuform.errors import InputError

    on_disk = sorted(f[: -len(".scene.json")] for f in os.listdir(DATA) if f.endswith(".scene.json"))
    assert bundled.example_names() == on_disk
    paths = bundled.copy_example("creased_vault", tmp_path)
    assert [os.path.basename(p) for p in paths] == ["creased_vault.scene.json", "creased_vault.json"]
    for path in paths:
        with open(path, "rb") as a, open(os.path.join(DATA, os.path.basename(path)), "rb") as b:
            assert a.read() == b.read()
    with open(paths[1], "w") as f:
        f.write("edited")
    with pytest.raises(InputError, match="creased_vault.scene.json: exists; not overwriting.*--force"):
        bundled.copy_example("creased_vault", tmp_path)
    with open(paths[1]) as f:
        assert f.read() == "edited"  # nothing written when one file exists
    bundled.copy_example("creased_vault", tmp_path, force=True)
    with open(paths[1], "rb") as a, open(os.path.join(DATA, "creased_vault.json"), "rb") as b:
        assert a.read() == b.read()
    with pytest.raises(InputError, match="example 'dome': no such bundled scene.*barrel_vault"):
        bundled.copy_example("dome", tmp_path)


def test_copied_example_runs_from_its_folder(tmp_path):
    """The copied scene names its target relative to itself: it loads from the copy alone."""
    from compas_pneuform import bundled
    from compas_pneuform.scene import FormworkScene

    paths = bundled.copy_example("barrel_vault", tmp_path, settings=bundled.QUICK)
    scene = FormworkScene.from_json(paths[0])
    assert scene.target.number_of_vertices() == 315
    assert os.path.realpath(scene.sources[-1]).startswith(os.path.realpath(str(tmp_path)))
    assert scene.settings["materialise"]["maxiter"] == bundled.QUICK["materialise"]["maxiter"]


def test_cli_example_lists_and_copies(tmp_path, capsys):
    from compas_pneuform.cli import main

    assert main(["example"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0] for line in lines] == ["barrel_vault", "creased_vault", "cross_vault"]
    assert "pressure 800 Pa" in lines[0] and "concrete 0.02 m at 1600 kg/m^3" in lines[0]
    assert main(["example", "cross_vault", "-o", str(tmp_path)]) == 0
    assert sorted(os.listdir(tmp_path)) == ["cross_vault.json", "cross_vault.scene.json"]
    assert main(["example", "cross_vault", "-o", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["example", "cross_vault"]) == 2  # no -o
    assert main(["example", "cross_vault", "-o", str(tmp_path), "--force"]) == 0


def test_components_ship_in_the_package_with_the_rhino_requirements():
    import compas_pneuform
    from compas_pneuform import bundled

    folder = bundled.component_dir()
    assert os.path.realpath(folder).startswith(os.path.realpath(os.path.dirname(compas_pneuform.__file__)))
    names = bundled.component_names()
    assert {"Pf_Scene", "Pf_Fit", "Pf_Simulate", "Pf_Materialise", "Pf_Group", "Pf_Deviation"} <= set(names)
    for name in names:
        with open(os.path.join(folder, name, "code.py"), encoding="utf-8") as f:
            head = f.read().splitlines()[:2]
        assert head[0].startswith("# r: compas_pneuform>=") and head[1] == "# venv: pneuform", name
        assert os.path.isfile(os.path.join(folder, name, "metadata.json"))
        assert os.path.isfile(os.path.join(folder, name, "icon.png"))
    # one source of truth: no second copy of the components at the top of the repository
    assert not os.path.exists(os.path.join(ROOT, "grasshopper"))


@pytest.mark.wheel
def test_wheel_in_a_fresh_venv_outside_the_clone():
    """SLOW (about 1-3 min: builds the wheel, installs it with its dependencies from the index):
    .ci/check_wheel.py -- auditwheel names a manylinux tag; in a fresh venv outside the clone
    ``pneuform example`` lists and copies, ``pneuform demo --quick`` runs, and the stock
    ``compas.rpc.Proxy`` on that venv's python fits (with and without service=)."""
    import subprocess

    done = subprocess.run([sys.executable, os.path.join(ROOT, ".ci", "check_wheel.py")], capture_output=True,
                          text=True, timeout=1800)
    print(done.stdout)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    assert "all checks passed" in done.stdout
    if sys.platform.startswith("linux"):
        assert "auditwheel show: consistent with manylinux_" in done.stdout


# ------------------------------------------------------------------------------
# wheel, CI and Yak configuration
# ------------------------------------------------------------------------------


def _toml(path):
    try:
        import tomllib
    except ImportError:  # Python < 3.11
        import tomli as tomllib
    with open(path, "rb") as f:
        return tomllib.load(f)


def _yaml(path):
    yaml = pytest.importorskip("yaml")
    with open(path, encoding="utf-8") as f:
        return yaml.safe_load(f)


PYTHONS = ["cp39", "cp310", "cp311", "cp312", "cp313"]


def test_cibuildwheel_configuration():
    project = _toml(os.path.join(ROOT, "pyproject.toml"))
    cibw = project["tool"]["cibuildwheel"]
    assert sorted(b.split("-")[0] for b in cibw["build"]) == sorted(PYTHONS)
    assert all(b.endswith("-*") for b in cibw["build"])
    assert project["project"]["requires-python"] == ">=3.9"
    assert cibw["linux"]["archs"] == ["x86_64", "aarch64"]
    assert cibw["linux"]["manylinux-x86_64-image"].startswith("manylinux")
    assert cibw["macos"]["archs"] == ["x86_64", "arm64"]
    assert cibw["windows"]["archs"] == ["AMD64"]
    assert "*-win32" in cibw["skip"] and "*-musllinux_*" in cibw["skip"]
    assert cibw["config-settings"] == {"cmake.define.PNEUFORM_NATIVE": "OFF"}  # portable instruction set
    assert "pytest" in cibw["test-command"] and "{project}/tests" in cibw["test-command"]
    assert "not wheel" in cibw["test-command"]  # the wheel-building test does not run inside cibuildwheel
    assert cibw["test-extras"] == ["test"]
    # the dev install opts in to native tuning; the CMake default is portable
    with open(os.path.join(ROOT, "CMakeLists.txt"), encoding="utf-8") as f:
        cmake = f.read()
    option = [line for line in cmake.splitlines() if line.startswith("option(PNEUFORM_NATIVE")]
    assert len(option) == 1 and option[0].rstrip().endswith(" OFF)")
    with open(os.path.join(ROOT, "Makefile"), encoding="utf-8") as f:
        assert "-Ccmake.define.PNEUFORM_NATIVE=ON" in f.read()
    # the package data and the components are in the wheel's file mapping
    packages = project["tool"]["scikit-build"]["wheel"]["packages"]
    assert packages == {"compas_pneuform": "src/compas_pneuform", "compas_pneuform/data": "data"}


def test_wheels_workflow():
    flow = _yaml(os.path.join(ROOT, ".github", "workflows", "wheels.yml"))
    triggers = flow.get("on", flow.get(True))  # YAML 1.1 reads the key `on` as True
    assert "pull_request" in triggers and "tags" in triggers["push"]
    jobs = flow["jobs"]
    matrix = jobs["wheels"]["strategy"]["matrix"]["include"]
    built = {(m["platform"], m["arch"]) for m in matrix}
    assert built == {("windows", "AMD64"), ("macos", "x86_64"), ("macos", "arm64"), ("linux", "x86_64"),
                     ("linux", "aarch64")}
    runners = {(m["platform"], m["arch"]): m["os"] for m in matrix}
    assert runners[("windows", "AMD64")].startswith("windows")
    assert runners[("linux", "aarch64")].endswith("-arm")  # native, not emulated: its tests run at full speed
    steps = jobs["wheels"]["steps"]
    cibw = [s for s in steps if str(s.get("uses", "")).startswith("pypa/cibuildwheel@")]
    assert len(cibw) == 1
    assert cibw[0]["env"]["CIBW_ARCHS"] == "${{ matrix.arch }}"
    assert cibw[0]["env"]["CIBW_PLATFORM"] == "${{ matrix.platform }}"
    assert "CIBW_TEST_SKIP" not in cibw[0]["env"] and "CIBW_TEST_COMMAND" not in cibw[0]["env"]
    text = open(os.path.join(ROOT, ".github", "workflows", "wheels.yml"), encoding="utf-8").read()
    assert "march=native" not in text and "PNEUFORM_NATIVE=ON" not in text
    # the Grasshopper user objects and the Yak package, on a Windows runner
    gh = jobs["ghuser"]
    assert gh["runs-on"] == "windows-latest"
    componentize = [s for s in gh["steps"] if str(s.get("uses", "")).startswith("compas-dev/compas-actions.ghpython_components@")]
    assert len(componentize) == 1
    assert componentize[0]["with"]["source"] == "src/compas_pneuform/interop/components"
    assert componentize[0]["with"]["interpreter"] == "python3"
    assert os.path.isdir(os.path.join(ROOT, componentize[0]["with"]["source"]))
    pack = " ".join(s.get("run", "") for s in gh["steps"])
    assert "yak/manifest.yml" in pack and "yak.exe build" in pack
    assert jobs["publish"]["needs"] == ["wheels", "sdist"]


def test_yak_manifest():
    manifest = _yaml(os.path.join(ROOT, "yak", "manifest.yml"))
    project = _toml(os.path.join(ROOT, "pyproject.toml"))["project"]
    assert manifest["version"] == project["version"]
    assert manifest["name"] and manifest["description"] and manifest["authors"]
    # the components' requirement is satisfied by this version
    from compas_pneuform import bundled

    minimum = None
    for name in bundled.component_names():
        with open(os.path.join(bundled.component_dir(), name, "code.py"), encoding="utf-8") as f:
            line = f.readline().strip()
        assert line.startswith("# r: compas_pneuform>=")
        minimum = line.split(">=", 1)[1]
    as_tuple = lambda v: tuple(int(x) for x in v.split("."))  # noqa: E731
    assert as_tuple(project["version"]) >= as_tuple(minimum)
