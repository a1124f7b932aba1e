"""Seeded draws, rounded to the precision the scenario files are written with.

Every number the generator draws is rounded when it is drawn (lengths to the millimetre,
angles to 1e-4 rad), so the file, the fairness checks and the manifest all see the same
values and the same seed gives byte-identical output. The random stream is Python's
Mersenne Twister seeded with a string (hashed with SHA-512 by :mod:`random`, independent
of ``PYTHONHASHSEED``), one stream per generated scenario.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from typing import TypeVar

from bt_envtool.geometry import wrap_angle

T = TypeVar("T")

LENGTH_DECIMALS = 3  # [m]: millimetres
ANGLE_DECIMALS = 4  # [rad]


def mm(value: float) -> float:
    """``value`` [m] rounded to the millimetre (never ``-0.0``)."""
    out = round(float(value), LENGTH_DECIMALS)
    return 0.0 if out == 0.0 else out


def rad(value: float) -> float:
    """``value`` [rad] wrapped into [-pi, pi) and rounded to 1e-4 rad (never ``-0.0``)."""
    out = round(wrap_angle(float(value)), ANGLE_DECIMALS)
    if out >= round(math.pi, ANGLE_DECIMALS):
        out = round(out - 2 * math.pi, ANGLE_DECIMALS)
    return 0.0 if out == 0.0 else out


class Draw:
    """A seeded stream of rounded draws for one scenario.

    Args:
        key: the stream's seed text, e.g. ``"bt-envtool/generate/1/7"``.
    """

    def __init__(self, key: str) -> None:
        self._rng = random.Random(key)

    def uniform(self, low: float, high: float) -> float:
        """A length [m] uniform in [low, high], rounded to the millimetre. Raises
        :class:`ValueError` when the interval is empty (a bug in the caller's bounds)."""
        if high < low - 1e-9:
            raise ValueError(f"empty interval [{low:.3f}, {high:.3f}]")
        return mm(self._rng.uniform(low, max(low, high)))

    def angle(self, low: float = -math.pi, high: float = math.pi) -> float:
        """An angle [rad] uniform in [low, high), wrapped and rounded to 1e-4 rad."""
        return rad(self._rng.uniform(low, high))

    def chance(self, probability: float) -> bool:
        """True with the given probability."""
        return self._rng.random() < probability

    def integer(self, low: int, high: int) -> int:
        """An integer uniform in [low, high] (both included)."""
        return self._rng.randint(low, high)

    def choice(self, options: Sequence[T]) -> T:
        """One of ``options``, uniformly."""
        return options[self._rng.randrange(len(options))]

    def shuffled(self, items: Sequence[T]) -> list[T]:
        """A shuffled copy of ``items``."""
        out = list(items)
        self._rng.shuffle(out)
        return out
