"""Small statistics for batch summaries: Wilson score intervals and percentiles."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

Z_95 = 1.959963984540054  # the standard normal's 97.5 % quantile: a two-sided 95 % interval


@dataclass(frozen=True)
class Proportion:
    """A share of successes with its Wilson score interval.

    Attributes:
        successes: how many succeeded.
        trials: how many were tried.
        rate: successes / trials (None when there were no trials).
        low, high: the interval's bounds in [0, 1] (None when there were no trials).
    """

    successes: int
    trials: int
    rate: float | None
    low: float | None
    high: float | None

    def as_dict(self) -> dict[str, float | int | None]:
        return {
            "successes": self.successes,
            "trials": self.trials,
            "rate": _round(self.rate),
            "wilson95_low": _round(self.low),
            "wilson95_high": _round(self.high),
        }


def _round(value: float | None, digits: int = 4) -> float | None:
    return None if value is None else round(value, digits)


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927).

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or
    ``trials`` successes, which matters for the small per-family counts of a batch.

    Args:
        successes: successes, 0 <= successes <= trials.
        trials: trials, > 0.
        z: the normal quantile (1.96 for 95 %).
    """
    if trials <= 0:
        raise ValueError(f"wilson_interval needs at least one trial, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must lie in [0, {trials}], got {successes}")
    p = successes / trials
    z2 = z * z
    denominator = 1.0 + z2 / trials
    centre = (p + z2 / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


def proportion(successes: int, trials: int) -> Proportion:
    """The share with its 95 % Wilson interval; all None when there were no trials."""
    if trials == 0:
        return Proportion(0, 0, None, None, None)
    low, high = wilson_interval(successes, trials)
    return Proportion(successes, trials, successes / trials, low, high)


def percentile(values: Iterable[float], q: float) -> float | None:
    """The ``q``-th percentile (0..100) by linear interpolation between order statistics
    (numpy's default), or None for no values."""
    ordered = sorted(values)
    if not ordered:
        return None
    rank = (len(ordered) - 1) * q / 100.0
    below = math.floor(rank)
    above = min(below + 1, len(ordered) - 1)
    return ordered[below] + (ordered[above] - ordered[below]) * (rank - below)
