"""Wilson score intervals and percentiles (pure)."""

from __future__ import annotations

import numpy as np
import pytest

from bt_envtool.batch.stats import percentile, proportion, wilson_interval


@pytest.mark.parametrize(
    ("successes", "trials", "low", "high"),
    [
        (5, 10, 0.2366, 0.7634),  # textbook values (Newcombe 1998, method 3)
        (0, 10, 0.0, 0.2775),  # not empty at zero successes, unlike the normal approximation
        (10, 10, 0.7225, 1.0),
        (81, 263, 0.2553, 0.3662),
        (1, 1, 0.2065, 1.0),
    ],
)
def test_wilson_interval_matches_reference_values(successes: int, trials: int, low: float, high: float) -> None:
    got = wilson_interval(successes, trials)
    assert got == pytest.approx((low, high), abs=1e-4)


def test_wilson_interval_contains_the_rate_and_narrows_with_more_trials() -> None:
    narrow, wide = wilson_interval(60, 100), wilson_interval(6, 10)
    assert narrow[0] <= 0.6 <= narrow[1] and wide[0] <= 0.6 <= wide[1]
    assert narrow[1] - narrow[0] < wide[1] - wide[0]


def test_wilson_interval_refuses_impossible_counts() -> None:
    with pytest.raises(ValueError, match="at least one trial"):
        wilson_interval(0, 0)
    with pytest.raises(ValueError, match="must lie in"):
        wilson_interval(4, 3)


def test_proportion_of_no_trials_is_all_none() -> None:
    share = proportion(0, 0).as_dict()
    assert share == {"successes": 0, "trials": 0, "rate": None, "wilson95_low": None, "wilson95_high": None}
    assert proportion(3, 4).as_dict()["rate"] == 0.75


def test_percentile_agrees_with_numpy() -> None:
    values = [3.0, 1.0, 7.5, 2.25, 9.0, 4.0, 4.0]
    for q in (0, 10, 50, 90, 100):
        assert percentile(values, q) == pytest.approx(float(np.percentile(values, q)))
    assert percentile([], 50) is None
