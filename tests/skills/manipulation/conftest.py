"""The ``kin`` fixture: a fresh toy robot (:class:`PlanarArms`) per test."""

from __future__ import annotations

import pytest

from tests.skills.manipulation.planar_arms import PlanarArms


@pytest.fixture
def kin() -> PlanarArms:
    return PlanarArms()
