"""Every stage says whether it met the target (max deviation within target_ratio of the span), and
a stage stopped at an iteration limit says so in words."""

import json

import numpy as np
import pytest
import scipy.optimize

from compas_pneuform import cli
from compas_pneuform.errors import SceneError
from compas_pneuform.pipeline import run
from compas_pneuform.workflow.compute import fit_stage
from compas_pneuform.workflow.deadends import StageFailure
from compas_pneuform.workflow.export import write_failure
from compas_pneuform.workflow.report import stage_message
from compas_pneuform.workflow.settings import MaterialiseSettings

from test_units import scene


def test_default_target_ratio():
    assert MaterialiseSettings().target_ratio == 0.005


def test_target_ratio_must_be_positive():
    with pytest.raises(SceneError, match="settings.materialise.target_ratio"):
        MaterialiseSettings.from_scene(scene(target_ratio=0.0))


def test_lbfgsb_iteration_limit_in_words():
    """scipy's own message at its iteration limit (success False) becomes "not converged: iteration limit (N)"."""
    r = scipy.optimize.minimize(scipy.optimize.rosen, np.zeros(5), method="L-BFGS-B", options={"maxiter": 3})
    assert not r.success and r.nit == 3
    assert stage_message(r.success, r.message, r.nit) == "not converged: iteration limit (3)"
    ok = scipy.optimize.minimize(scipy.optimize.rosen, np.zeros(2), method="L-BFGS-B")
    assert ok.success and stage_message(ok.success, ok.message, ok.nit) == str(ok.message)


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    return run(scene(grouped_maxiter=1), str(tmp_path_factory.mktemp("met")))


def test_every_stage_says_met(report):
    for section in ("fit", "initial", "materialise", "grouped"):
        sec = report[section]
        assert sec["met"] == (sec["max_deviation_ratio"] <= 0.005), section
        assert sec["target_ratio"] == 0.005
        if section != "initial":
            assert "converged" in sec and "message" in sec
    assert report["met"] == report["grouped"]["met"]


def test_grouped_iteration_limit_in_its_own_words(report):
    g = report["grouped"]
    if not g["converged"]:
        assert g["message"].startswith("not converged:"), g["message"]
        if "LIMIT" in g["optimiser_message"].upper():
            assert g["message"].startswith("not converged: iteration limit ("), g["message"]


def test_cli_warns_and_strict_exits_3_when_the_target_is_missed(tmp_path, capsys):
    s = scene(target_ratio=1e-9)  # no membrane meets 1e-9 of the span
    path = tmp_path / "scene.json"
    s.to_json(str(path))
    assert cli.main(["run", str(path), "-o", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    assert "misses the target" in err
    assert cli.main(["run", str(path), "-o", str(tmp_path / "out2"), "--strict"]) == 3


def test_a_failed_stage_still_writes_the_fit_and_a_report(tmp_path):
    """What a failed pipeline writes (the failure here is raised by hand after a real fit)."""
    fit = fit_stage(scene(scale=1000.0, units="mm"))
    failure = StageFailure("initial: no equilibrium at vertices [6, 7]", stage="initial", partial={"fit": fit},
                           vertices=[6, 7])
    rep = write_failure(failure, str(tmp_path))
    on_disk = json.load(open(tmp_path / "report.json"))
    assert on_disk == rep
    assert rep["failed"] == {"stage": "initial", "error": "initial: no equilibrium at vertices [6, 7]", "vertices": [6, 7]}
    assert rep["converged"] is False and rep["met"] is False and rep["units"] == "mm"
    assert rep["fit"]["span"] == pytest.approx(1000.0 * fit.span)
    assert (tmp_path / "fit.json").exists() and (tmp_path / "fig_forcedensities.png").exists()
