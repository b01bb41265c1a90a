"""Files that ship inside the package: the example scenes with their target vaults, and the
Grasshopper component sources.

Everything is read with :mod:`importlib.resources`, so it works from an installed wheel (no
clone): ``pneuform example`` lists the scenes, ``pneuform example NAME -o DIR`` copies one with
its target, ``pneuform demo -o DIR`` copies the demo scene and runs the whole pipeline on it.

Examples
--------
>>> from compas_pneuform import bundled
>>> "barrel_vault" in bundled.example_names()
True
>>> sorted(bundled.example_files("barrel_vault"))
['barrel_vault.json', 'barrel_vault.scene.json']
>>> "Pf_Materialise" in bundled.component_names()
True
"""

import json
import os
from importlib import resources

from .errors import InputError

__all__ = ["DEMO", "QUICK", "example_names", "example_files", "describe", "copy_example", "component_names", "component_dir"]

#: The scene ``pneuform demo`` runs: the smallest bundled vault.
DEMO = "barrel_vault"

#: Scene settings of ``pneuform demo --quick``: few iterations, a smoke test of the whole pipeline
#: (the deviations are those of an unfinished optimisation, not of the method).
QUICK = {"fit": {"maxiter": 30},
         "materialise": {"maxiter": 10, "grouped_maxiter": 5, "norm_maxiter": 5, "norm_continuation": False}}

_SCENE_SUFFIX = ".scene.json"


def _data():
    return resources.files("compas_pneuform") / "data"


def example_names():
    """Names of the bundled example scenes (``NAME.scene.json`` in the package's data).

    Returns
    -------
    list of str
    """
    return sorted(p.name[: -len(_SCENE_SUFFIX)] for p in _data().iterdir() if p.name.endswith(_SCENE_SUFFIX))


def _scene_data(name):
    names = example_names()
    if name not in names:
        raise InputError("example {!r}: no such bundled scene (available: {})".format(name, ", ".join(names)))
    return json.loads((_data() / (name + _SCENE_SUFFIX)).read_text(encoding="utf-8"))


def example_files(name):
    """The files of one example: its scene and the target file the scene names.

    Parameters
    ----------
    name : str
        One of :func:`example_names`.

    Returns
    -------
    dict
        ``{file name: text}``; the scene names its target relative to itself, so the files
        work when copied together into one folder.
    """
    scene = _scene_data(name)
    target = scene.get("target")
    files = {name + _SCENE_SUFFIX: (_data() / (name + _SCENE_SUFFIX)).read_text(encoding="utf-8")}
    if isinstance(target, str):
        if os.path.basename(target) != target:
            raise InputError("example {!r}: target {!r} is not a file next to the scene".format(name, target))
        files[target] = (_data() / target).read_text(encoding="utf-8")
    return files


def describe(name):
    """One line about an example: its name, target file, supports and effects (SI units).

    Parameters
    ----------
    name : str

    Returns
    -------
    str
    """
    scene = _scene_data(name)
    effects = []
    for effect in scene.get("effects", []):
        kind = effect.get("type")
        if kind == "pressure":
            effects.append("pressure {:g} Pa".format(effect["pressure"]))
        elif kind == "concrete":
            effects.append("concrete {:g} m at {:g} kg/m^3".format(effect["thickness"], effect.get("density", 0)))
        else:
            effects.append(str(kind))
    return "{}: target {}, supports {}, {}, {} materials".format(
        name, scene.get("target"), scene.get("supports"), ", ".join(effects) or "no effects", scene.get("materials", 3))


def copy_example(name, outdir, *, force=False, settings=None):
    """Copy a bundled scene and its target into ``outdir`` (created if missing).

    Parameters
    ----------
    name : str
        One of :func:`example_names`.
    outdir : str
        Destination folder.
    force : bool, optional
        Overwrite files that exist; without it an existing file is an :class:`InputError`
        and nothing is written.
    settings : dict, optional
        Sections merged into the copied scene's ``settings`` (e.g. :data:`QUICK`), so the copy
        says how it is run.

    Returns
    -------
    list of str
        The paths written, the scene first.
    """
    files = example_files(name)
    if settings:
        scene = json.loads(files[name + _SCENE_SUFFIX])
        merged = dict(scene.get("settings") or {})
        for section, values in settings.items():
            merged[section] = dict(merged.get(section) or {}, **values)
        scene["settings"] = merged
        files[name + _SCENE_SUFFIX] = json.dumps(scene, indent=2) + "\n"
    outdir = os.fspath(outdir)
    paths = [os.path.join(outdir, fname) for fname in files]
    if not force:
        for path in paths:
            if os.path.exists(path):
                raise InputError("{}: exists; not overwriting it (pass --force to replace it)".format(path))
    os.makedirs(outdir, exist_ok=True)
    for path, text in zip(paths, files.values()):
        tmp = path + ".tmp"
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    return paths


def _components():
    return resources.files("compas_pneuform") / "interop" / "components"


def component_names():
    """Folders of the Grasshopper component sources shipped in the package (``Pf_*``).

    Returns
    -------
    list of str
    """
    return sorted(p.name for p in _components().iterdir() if p.is_dir() and (p / "code.py").is_file())


def component_dir():
    """Path of the folder holding the component sources (input of the componentizer).

    Returns
    -------
    str
    """
    return str(_components())
