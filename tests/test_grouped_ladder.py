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


def converged(max_deviation):
    return SimpleNamespace(max_deviation=max_deviation, converged=True)


def test_converged_direct_result_skips_the_ladder_unless_it_misses_the_target_the_per_face_optimum_meets():
    assert not needs_ladder(converged(0.05), result(0.04))  # converged, no target given
    assert not needs_ladder(converged(0.05), result(0.04), target=0.06)  # converged and within the target
    assert needs_ladder(converged(0.07), result(0.04), target=0.06)  # misses what the per-face design met
    assert not needs_ladder(converged(0.08), result(0.07), target=0.06)  # the per-face design misses it too
    assert not needs_ladder(converged(0.03), result(0.04), target=0.02)  # not above the per-face optimum
