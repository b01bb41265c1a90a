"""The grouped stage's exponent ladder runs only when the direct stage needs it."""

from types import SimpleNamespace

from compas_pneuform.workflow.grouped import needs_ladder


def result(max_deviation):
    return SimpleNamespace(max_deviation=max_deviation)


def test_no_direct_result_climbs_the_ladder():
    assert needs_ladder(None, result(0.04))


def test_direct_result_above_the_per_face_optimum_climbs_the_ladder():
    assert needs_ladder(result(0.0401), result(0.04))


def test_direct_result_at_or_below_the_per_face_optimum_skips_the_ladder():
    assert not needs_ladder(result(0.04), result(0.04))
    assert not needs_ladder(result(0.03), result(0.04))


def test_nan_deviation_climbs_the_ladder():
    assert needs_ladder(result(float("nan")), result(0.04))
