"""Exact 1-D grouping of thicknesses: checked against brute force over every assignment."""

import itertools

import numpy as np
import pytest

from compas_pneuform.errors import InputError
from compas_pneuform.materialise.grouping import group_thickness, grouping_cost


def brute_force(values, weights, k):
    """Smallest weighted within-group sum of squares over all k^n assignments (no contiguity assumed)."""
    best = np.inf
    for labels in itertools.product(range(k), repeat=len(values)):
        best = min(best, grouping_cost(values, np.array(labels), weights))
    return best


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("k", [1, 2, 3])
def test_matches_brute_force(seed, k):
    rng = np.random.default_rng(seed)
    v = rng.uniform(0.12, 1.2, size=8)
    w = rng.uniform(0.1, 2.0, size=8)
    g = group_thickness(v, k, weights=w)
    exact = brute_force(v, w, k)
    assert g.cost == pytest.approx(exact, rel=1e-12, abs=1e-14)
    assert grouping_cost(v, g.labels, w) == pytest.approx(exact, rel=1e-12, abs=1e-14)
    # the centres are the weighted means of their groups and increase
    for j, c in enumerate(g.centres):
        m = g.labels == j
        assert c == pytest.approx(np.sum(w[m] * v[m]) / np.sum(w[m]), rel=1e-12)
    assert np.all(np.diff(g.centres) > 0)


def test_weights_move_the_split():
    # 0.5 sits between 0 and 1; heavy weight on 1 pulls it into the upper group and vice versa
    v = np.array([0.0, 0.45, 1.0])
    assert group_thickness(v, 2, weights=[1, 1, 1]).labels.tolist() == [0, 0, 1]
    assert group_thickness(v, 2, weights=[100.0, 1, 1]).labels.tolist() == [0, 1, 1]


def test_ties_and_fewer_distinct_values_than_groups():
    g = group_thickness([0.3, 0.3, 0.7, 0.7, 0.7], 3)
    assert g.centres.tolist() == pytest.approx([0.3, 0.7], rel=1e-15)
    assert g.labels.tolist() == [0, 0, 1, 1, 1]
    assert g.cost == pytest.approx(0.0, abs=1e-12)


def test_large_input_is_fast_and_consistent():
    rng = np.random.default_rng(1)
    v = np.concatenate([rng.normal(m, 0.02, 300) for m in (0.2, 0.6, 1.1)])
    g = group_thickness(v, 3)
    assert np.allclose(g.centres, [0.2, 0.6, 1.1], atol=0.01)
    assert np.bincount(g.labels).tolist() == [300, 300, 300]


@pytest.mark.parametrize(
    "args",
    [([], 2), ([1.0, np.nan], 2), ([1.0, 2.0], 0), ([1.0, 2.0], 1.5)],
)
def test_bad_input(args):
    with pytest.raises(InputError):
        group_thickness(*args)


def test_bad_weights():
    with pytest.raises(InputError, match="weights"):
        group_thickness([1.0, 2.0], 2, weights=[-1.0, 1.0])


def test_split_collapsed_spends_the_wasted_group_on_the_widest_one():
    from compas_pneuform.materialise.grouping import split_collapsed

    rng = np.random.default_rng(1)
    values = np.r_[rng.uniform(0.1, 0.3, 5), rng.uniform(0.5, 0.9, 6), np.full(4, 1.2)]
    weights = rng.uniform(0.5, 2.0, values.size)
    labels = np.r_[np.zeros(5, int), np.ones(6, int), np.full(4, 2)]
    lab, g = split_collapsed(labels, [0.2, 1.2, 1.2 - 5e-4], values, weights=weights)
    # groups 1 and 2 are merged into 1; group 0 (the only other one) is split by the exact 2-partition
    assert np.all(lab[5:] == 1)
    two = group_thickness(values[:5], 2, weights=weights[:5])
    assert sorted(lab[:5].tolist()) == sorted(np.where(two.labels == 1, 2, 0).tolist())
    assert np.all((lab[:5] == 2) == (two.labels == 1))
    mean = np.sum(weights[:5] * values[:5]) / np.sum(weights[:5])
    assert g[0] == pytest.approx(0.2 + two.centres[0] - mean) and g[2] == pytest.approx(0.2 + two.centres[1] - mean)
    assert g[1] == 1.2
    # nothing collapsed, or nothing left to split
    assert split_collapsed(labels, [0.2, 0.7, 1.2], values, weights=weights) is None
    assert split_collapsed([0, 1], [1.2, 1.2], [1.0, 1.2]) is None
