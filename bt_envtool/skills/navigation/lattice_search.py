"""A* over (cell, heading) for the footprint planner (issue 12).

States are flat indices ``s = k * N + cell`` (``N`` cells per heading layer, ``K``
headings). Moves from ``(cell, k)``:

* 8 translations to the neighbouring cells at heading ``k`` (the base is holonomic: it
  moves in any direction whatever its heading); a diagonal needs both orthogonal
  neighbours free at that heading. Cost ``length x (1 + sideways x (1 - cos d) / 2)``
  [cells], ``d`` the angle between the motion and the heading;
* turns to ``k +- 1`` in place, where the footprint's sweep between the two is free; cost
  ``turn`` [cells] each;
* for a loaded footprint, pivot turns to ``(cell + offset, k +- 1)`` where their sweep is
  free (:mod:`~bt_envtool.skills.navigation.pivot_turns`); cost the offset's octile length
  and a turn.

Leaving a *tight* configuration costs ``tight`` [cells] more (every move out of it);
entering a configuration in obstruction ``j`` from one not in ``j`` costs ``penalty``
(the relaxed planner's entries). Goal states carry a terminal cost; the search ends when the cheapest
goal-plus-terminal is popped, so the result is exact for an admissible, consistent
heuristic (:mod:`~bt_envtool.skills.navigation.lattice_heuristic`).

Priorities are quantised to 1e-7 cell, ties broken towards the smaller heuristic, and an
improvement below 1e-9 cell is rounding (as in
:mod:`~bt_envtool.skills.navigation.relaxed_search`). Budgets: ``max_expansions``
(deterministic) and a wall-clock deadline checked every 256 expansions; either raises
:class:`~bt_envtool.errors.PlanningTimeout`.
"""

from __future__ import annotations

import heapq
import logging
import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from bt_envtool.errors import PlanningTimeout
from bt_envtool.skills.navigation.configuration_space import MOVES
from bt_envtool.skills.navigation.lattice_heuristic import octile
from bt_envtool.skills.navigation.pivot_turns import PivotLayers

logger = logging.getLogger(__name__)

# The disc planner's eight moves (d_row, d_col, length [cells]); bit m of a move mask
# allows translation m, bit 8 the turn to k + 1, bit 9 the turn to k - 1.
TRANSLATIONS = MOVES
PivotMoves = tuple[tuple[tuple[int, int], ...], tuple[tuple[int, int], ...]]  # PivotLayers.moves
_QUANTUM = 1e7
_IMPROVE_EPS = 1e-9
_CHECK_EVERY = 256


@dataclass(frozen=True)
class MoveCosts:
    """Move costs [cells]: ``turn`` per heading step, ``sideways`` weight, ``tight`` extra."""

    turn: float
    sideways: float
    tight: float


def translation_cost(m: int, k: int, headings: int, sideways: float) -> float:
    """Cost [cells] of translation ``m`` at heading ``k``: its length, times
    ``1 + sideways x max(cos(b) - cos(d), 0) / (1 + cos(b))`` for the angle ``d`` between
    motion and heading and ``b`` one heading step (free within a step of the heading, 0.48
    of ``sideways`` more at 90 degrees, all of it backwards)."""
    dr, dc, length = TRANSLATIONS[m]
    d = math.atan2(dr, dc) - 2.0 * math.pi * k / headings
    cb = math.cos(2.0 * math.pi / headings)
    return length * (1.0 + sideways * max(cb - math.cos(d), 0.0) / (1.0 + cb))


@lru_cache(maxsize=16)
def _move_tables(
    width: int, cells: int, headings: int, costs: MoveCosts, pivots: PivotMoves | None = None
) -> tuple[tuple[tuple[tuple[int, float], ...], ...], ...]:
    """Per heading, per move mask (10 bits, 12 with ``pivots``): the (state offset, cost)
    of each allowed move. A pivot costs its octile length and a turn."""
    bits = 10 if pivots is None else 12
    tables = []
    for k in range(headings):
        moves = [
            (dr * width + dc, translation_cost(m, k, headings, costs.sideways))
            for m, (dr, dc, _) in enumerate(TRANSLATIONS)
        ]
        up = cells if k + 1 < headings else -(headings - 1) * cells
        down = -cells if k > 0 else (headings - 1) * cells
        moves += [(up, costs.turn), (down, costs.turn)]
        if pivots is not None:
            for layer, (dr, dc) in ((up, pivots[0][k]), (down, pivots[1][k])):
                moves.append((layer + dr * width + dc, octile(dr, dc) + costs.turn))
        tables.append(tuple(tuple(moves[b] for b in range(bits) if mask >> b & 1) for mask in range(1 << bits)))
    return tuple(tables)


def shifted(a: NDArray[np.bool_], dr: int, dc: int) -> NDArray[np.bool_]:
    """``out[r, c] = a[r + dr, c + dc]``, False outside ``a`` (2-D)."""
    h, w = a.shape
    out = np.zeros_like(a)
    rs, re = max(0, -dr), min(h, h - dr)
    cs, ce = max(0, -dc), min(w, w - dc)
    if rs < re and cs < ce:
        out[rs:re, cs:ce] = a[rs + dr : re + dr, cs + dc : ce + dc]
    return out


def _period(*layers: NDArray[np.bool_]) -> int:
    """The smallest of K/4, K/2, K headings after which every layer repeats."""
    kk = layers[0].shape[0]
    for p in (kk // 4, kk // 2):
        if p and kk % p == 0 and all(np.array_equal(a[: kk - p], a[p:]) for a in layers):
            return p
    return kk


def move_masks(
    allowed: NDArray[np.bool_],
    free: NDArray[np.bool_],
    sweep_free: NDArray[np.bool_],
    pivots: PivotLayers | None = None,
) -> NDArray[np.uint16]:
    """(K, H, W) masks: translations into ``allowed`` states (a diagonal also needs both
    orthogonal neighbours ``free`` at that heading), turns to ``allowed`` states where the
    sweep is free (``sweep_free[k]``: between k and k+1), and with ``pivots`` pivot turns
    (bits 10 and 11: to k + 1 and k - 1) to ``allowed`` states where their sweep is free.
    Layers that repeat (a symmetric footprint) are computed once."""
    kk, h, w = allowed.shape
    if pivots is not None:
        masks = move_masks(allowed, free, sweep_free)
        for di, d in enumerate((1, -1)):
            for k in range(kk):
                dr, dc = pivots.moves[di][k]
                ok = ~pivots.blocked[di, k] & shifted(allowed[(k + d) % kk], dr, dc)
                masks[k] |= ok.astype(np.uint16) << (10 + di)
        return masks
    period = _period(allowed, free, sweep_free)
    masks = np.zeros((period, h, w), dtype=np.uint16)
    pa = np.pad(allowed[:period], ((0, 0), (1, 1), (1, 1)))
    pf = np.pad(free[:period], ((0, 0), (1, 1), (1, 1)))
    for bit, (dr, dc, _) in enumerate(TRANSLATIONS):
        ok = pa[:, 1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]
        if dr and dc:
            ok = ok & pf[:, 1 + dr : 1 + dr + h, 1 : 1 + w] & pf[:, 1 : 1 + h, 1 + dc : 1 + dc + w]
        masks |= ok.astype(np.uint16) << bit
    up = np.arange(period) + 1
    down = np.arange(period) - 1
    masks |= (sweep_free[:period] & allowed[up % kk]).astype(np.uint16) << 8
    masks |= (sweep_free[down % kk] & allowed[down % kk]).astype(np.uint16) << 9
    return masks[np.arange(kk) % period] if period < kk else masks


@dataclass(frozen=True)
class SearchResult:
    """States from start to goal, the objective [cells] (terminal cost included), expansions."""

    states: list[int]
    cost: float
    expansions: int


def lattice_astar(
    masks: NDArray[np.uint16],
    heuristic: NDArray[np.float64],
    extra: NDArray[np.float64],
    obstruction: NDArray[np.int32] | None,
    starts: dict[int, float],
    terminal: dict[int, float],
    costs: MoveCosts,
    penalty: float,
    max_expansions: int,
    deadline: float,
    pivots: PivotMoves | None = None,
) -> SearchResult | None:
    """A* from ``starts`` (state -> initial cost [cells]) to the ``terminal`` states (state
    -> terminal cost); None when no goal is reachable. ``extra`` (per state, [cells]) is
    added to every move out of a state; ``heuristic`` (per state) must be admissible and
    consistent, inf where no goal can be reached (such states must not be allowed by
    ``masks``). With ``obstruction``, a move into a state of another non-zero id costs
    ``penalty`` [cells] more. ``pivots``: the pivot moves ``masks`` allow (bits 10, 11).

    The loop is one piece for speed: helper calls per expansion or per move would cost a
    good part of its few microseconds per expansion.
    """
    kk, h, w = masks.shape
    n = h * w
    tables = _move_tables(w, n, kk, costs, pivots)
    mask_v = masks.ravel().data
    h_v = np.ascontiguousarray(heuristic, dtype=np.float64).ravel().data
    x_v = np.ascontiguousarray(extra, dtype=np.float64).ravel().data
    ids = np.ascontiguousarray(obstruction, dtype=np.int32).ravel().data if obstruction is not None else None
    inf = math.inf
    g = [inf] * (kk * n)  # a list indexes faster than a dict in the loop
    parent: dict[int, int] = {}
    heap: list[tuple[int, float, float, int]] = []
    push, pop = heapq.heappush, heapq.heappop
    for s, g0 in starts.items():
        g[s] = g0
        parent[s] = -1
        push(heap, (int((g0 + h_v[s]) * _QUANTUM), h_v[s], g0, s))
    expansions = 0
    eps = _IMPROVE_EPS
    while heap:
        _, hc, gc, cur = pop(heap)
        if hc < 0.0:  # a finish entry (see below): the cheapest goal plus terminal cost
            return SearchResult(_trace(parent, cur), gc, expansions)
        if gc > g[cur]:
            continue
        t = terminal.get(cur)
        if t is not None:
            push(heap, (int((gc + t) * _QUANTUM), -1.0, gc + t, cur))
        expansions += 1
        if expansions > max_expansions or (expansions % _CHECK_EVERY == 0 and time.perf_counter() > deadline):
            raise PlanningTimeout(
                f"the footprint search ran out of its budget after {expansions - 1} expansions",
                expansions=expansions - 1,
            )
        base = gc + x_v[cur]
        if ids is None:
            for off, cost in tables[cur // n][mask_v[cur]]:
                nb = cur + off
                ng = base + cost
                if ng < g[nb] - eps:
                    g[nb] = ng
                    parent[nb] = cur
                    hn = h_v[nb]
                    push(heap, (int((ng + hn) * _QUANTUM), hn, ng, nb))
            continue
        cur_id = ids[cur]
        for off, cost in tables[cur // n][mask_v[cur]]:
            nb = cur + off
            ng = base + cost
            nb_id = ids[nb]
            if nb_id and nb_id != cur_id:
                ng += penalty
            if ng < g[nb] - eps:
                g[nb] = ng
                parent[nb] = cur
                hn = h_v[nb]
                push(heap, (int((ng + hn) * _QUANTUM), hn, ng, nb))
    logger.debug("lattice A* exhausted the space after %d expansions", expansions)
    return None


def _trace(parent: dict[int, int], state: int) -> list[int]:
    out = []
    while state >= 0:
        out.append(state)
        state = parent[state]
    out.reverse()
    return out
