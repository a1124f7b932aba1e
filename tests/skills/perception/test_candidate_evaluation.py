"""Candidate evaluation: a query rejects objects with every reason and ranks the rest, by
smoothness, distance and support."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import pytest

from bt_envtool.skills.perception.candidate_evaluation import EvaluationConfig, evaluate_candidates
from bt_envtool.skills.perception.clusters import find_object_clusters
from bt_envtool.skills.perception.observations import CandidateQuery
from tests.skills.perception.board_scene import BOARD_CENTER, GRID, SCENE, STATIC, Query, board_view, near
from tests.skills.synthetic_frames import head_view


def test_query_rejects_with_reasons_and_ranks_the_rest() -> None:
    board = near(find_object_clusters(board_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER)[0]
    crate = near(find_object_clusters(head_view(SCENE, (7.0, 4.5), (8.5, 5.5, 0.2)), GRID, STATIC), (8.5, 5.5))[0]
    assert isinstance(Query(), CandidateQuery)

    fits = evaluate_candidates([board, crate], Query(min_length=0.3, min_width=0.3), robot_xy=(4.0, 4.0))
    assert fits.best is board
    (rejected,) = fits.rejected
    # Every failed check is named: 0.35 m thick, and 0.35^3 m^3 * 300 kg/m^3 = 12.9 kg.
    assert rejected.item is crate and rejected.codes == ("too_thick", "too_heavy")
    assert "at most 0.100 m thick to drive onto, measures 0.350 m" in rejected.reason

    too_short = evaluate_candidates([board], Query(min_length=1.2))
    assert too_short.accepted == () and too_short.rejected[0].codes == ("too_short",)
    assert "needs 1.20 m along the crossing, measures 1.00 m" in too_short.rejected[0].reason

    heavy = evaluate_candidates([board], Query(max_mass=5.0))
    assert heavy.rejected[0].codes == ("too_heavy",)  # 1.0 * 0.8 * 0.03 m^3 * 300 kg/m^3 = 7.2 kg


def test_an_object_that_fits_only_turned_round_is_accepted_turned() -> None:
    board = near(find_object_clusters(board_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER)[0]
    result = evaluate_candidates([board], Query(min_length=0.75, min_width=0.9, max_width=1.2))
    (scored,) = result.accepted
    assert scored.turned


def test_cost_prefers_smooth_near_supported_objects() -> None:
    base = near(find_object_clusters(board_view(0.0, 2.0), GRID, STATIC), BOARD_CENTER)[0]
    rough = replace(base, flatness_rms=0.008, center_xy=(6.0, 4.5))
    far = replace(base, center_xy=(11.0, 7.0))
    on_floor = replace(base, rests_on="floor", center_xy=(6.0, 3.5))
    ranked = evaluate_candidates([rough, far, on_floor, base], Query(), robot_xy=(4.0, 4.0), config=EvaluationConfig())
    assert ranked.best is base
    costs = {id(c.item): c.cost for c in ranked.accepted}
    assert costs[id(base)] < min(costs[id(rough)], costs[id(far)], costs[id(on_floor)])
    rejected = evaluate_candidates([replace(base, flatness_rms=0.02)], Query())
    assert rejected.rejected[0].codes == ("not_flat",)


@pytest.mark.parametrize("make", [lambda: EvaluationConfig(density=0.0), lambda: EvaluationConfig(w_width=-1.0)])
def test_invalid_config_is_refused(make: Callable[[], object]) -> None:
    with pytest.raises(ValueError):
        make()
