"""Studies survive failures: a failed run is a row with its error, drawn as such; the others go on."""

import time

from compas_pneuform import cli
from compas_pneuform import plotting
from compas_pneuform.study import COLUMNS, read_csv
from compas_pneuform.study_pool import run_local

from test_units import scene


def test_error_is_a_column():
    assert "error" in COLUMNS


def test_a_run_over_its_time_limit_is_stopped_and_the_others_go_on():
    """time.sleep as the run: the 30 s run is stopped at the 3 s limit, the short one finishes first."""
    ended = []
    start = time.perf_counter()
    run_local(time.sleep, [30.0, 0.0], workers=2, timeout=3.0,
              failed_row=lambda task, error, t: {"error": error, "t": t},
              done=lambda i, row: ended.append((i, row, time.perf_counter() - start)))
    assert [i for i, _, _ in ended] == [1, 0]
    assert ended[1][1]["error"].startswith("timeout") and 3.0 <= ended[1][1]["t"] < 30.0
    assert ended[1][2] < 25.0  # the pool did not wait for the 30 s run


def test_a_failing_run_surfaces_at_once():
    ended = []
    run_local(int, ["not a number", "7"], workers=1, timeout=None,
              failed_row=lambda task, error, t: {"error": error}, done=lambda i, row: ended.append((i, row)))
    assert ended[0][0] == 0 and ended[0][1]["error"].startswith("ValueError: invalid literal")
    assert ended[1] == (1, 7)


def test_plot_marks_failed_rows(tmp_path):
    rows = [{"run": 0, "sweep": "baseline", "level": 0, "fit_method": "lm", "total_time_s": 1.5, "max_deviation": None, "error": "X: boom"},
            {"run": 1, "sweep": "fit", "level": 0, "fit_method": "gd", "total_time_s": 3.0, "max_deviation": 0.01,
             "error": None}]
    plotted = plotting.plot_study(rows, str(tmp_path / "s.png"), known={"fit": ("fit_method", ["gd"])})
    assert plotted["fit"] == [(0, 1.5, None), (1, 3.0, 0.01)]


def test_pneuform_study_where_the_baseline_fails(tmp_path, capsys):
    """The baseline's fit method does not exist (it fails at once); the swept lbfgsb run goes through."""
    s = scene()
    s.settings["study"] = {"sweeps": {"fit": ["fit_method", ["lbfgsb"]]}, "baseline": {"fit_method": "nope"}}
    path = tmp_path / "scene.json"
    s.to_json(str(path))
    out = tmp_path / "study"
    assert cli.main(["study", str(path), "-o", str(out), "--quick", "--workers", "2", "--run-timeout", "600"]) == 0
    assert "1 of 2 runs failed" in capsys.readouterr().err
    rows = read_csv(str(out / "study.csv"))
    assert len(rows) == 2
    assert rows[0]["error"] and "method" in rows[0]["error"]
    assert not rows[1]["error"] and rows[1]["max_deviation"] > 0
    md = (out / "study.md").read_text()
    assert "**failed**" in md and rows[0]["error"] in md
    assert (out / "study.png").stat().st_size > 0
