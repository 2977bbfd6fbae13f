"""The tables' statistics (bench/stats.py): the IQM, and the bootstrap's vectorised statistics, which must give
the intervals of the resample-by-resample path to the bit (the committed tables were written with that path)."""

from __future__ import annotations

import numpy as np
import pytest

from videodrive.bench import stats


def test_iqm_is_the_mean_of_the_middle_half():
    assert stats.iqm([8, 1, 7, 2, 6, 3, 5, 4]) == pytest.approx(4.5)  # 3, 4, 5, 6
    assert stats.iqm([0.0, 10.0, 10.0, 10.0, 1000.0]) == 10.0  # 5 seeds: the lowest and the highest are cut


@pytest.mark.parametrize("seeds", [2, 3, 5, 10])
@pytest.mark.parametrize("statistic, along", [(stats.iqm, stats.iqm_along), (stats.mean, stats.mean_along)])
def test_a_vectorised_statistic_gives_each_slice_the_floats_of_the_plain_one(statistic, along, seeds):
    resamples = np.random.default_rng(seeds).normal(10.0, 7.0, size=(2000, seeds))
    row_by_row = np.array([statistic(row) for row in resamples])
    assert np.array_equal(along(resamples, axis=-1), row_by_row)


@pytest.mark.parametrize("statistic", [stats.iqm, stats.mean])
def test_the_vectorised_bootstrap_gives_the_interval_of_the_resample_by_resample_one(statistic):
    per_seed = [14.2, 21.7, 9.8, 30.1, 17.5]
    plain = lambda values: statistic(values)  # noqa: E731 — not in VECTORISED: the bootstrap calls it per resample
    assert plain not in stats.VECTORISED and statistic in stats.VECTORISED
    low, high = stats.seed_interval(per_seed, statistic)
    assert (low, high) == stats.seed_interval(per_seed, plain)
    assert low < statistic(per_seed) < high


def test_no_interval_below_two_seeds_and_a_point_without_spread():
    assert stats.seed_interval([3.0]) == (None, None)
    assert stats.seed_interval([3.0, 3.0, 3.0]) == (3.0, 3.0)
