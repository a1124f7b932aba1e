"""``generate``: N fair scenarios from a seed; ``write_suite``: their files and manifest.

Scenario ``i`` (from 0) of a suite belongs to family ``families[i % len(families)]``:
the requested families are dealt *round-robin* in the order given (duplicates dropped),
so any N consecutive scenarios cover the families as evenly as N allows. Each scenario
draws from its own stream, keyed by the seed, its number and its family, so that adding
scenarios to a suite leaves the earlier ones unchanged.

A draw is checked by loading its text with the project's loader and by
:func:`~bt_envtool.generation.fairness.fairness_problems`; a draw that fails either is
drawn again, at most ``MAX_ATTEMPTS`` times, after which :class:`GenerationError` says
what failed last.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from bt_envtool.errors import ScenarioError
from bt_envtool.generation.assemble import assemble
from bt_envtool.generation.drawing import Draw
from bt_envtool.generation.fairness import fairness_problems
from bt_envtool.generation.families import FAMILY_DRAWS, Redraw
from bt_envtool.generation.floor import Floor
from bt_envtool.generation.layout import EXITS
from bt_envtool.generation.writer import scenario_yaml
from bt_envtool.scenario_loader import parse_scenario

_log = logging.getLogger(__name__)

FAMILIES: tuple[str, ...] = tuple(FAMILY_DRAWS)
MAX_ATTEMPTS = 200
MANIFEST = "manifest.jsonl"


class GenerationError(RuntimeError):
    """No fair scenario was drawn within the bounded number of attempts."""


@dataclass(frozen=True)
class GeneratedScenario:
    """One generated scenario.

    Attributes:
        name: ``gen_s<seed>_<number>`` ([a-z0-9_]+), also the file's stem (no family: the
            label lives only in the manifest).
        family: one of :data:`FAMILIES`.
        intended_outcome: ``"reached_goal"`` or ``"infeasible_no_object"`` (manifest only).
        params: every parameter drawn, the layout and the intended solution (JSON-ready).
        yaml_text: the scenario file, format 1.
    """

    name: str
    family: str
    intended_outcome: str
    params: dict[str, Any]
    yaml_text: str


def _check_request(seed: int, count: int, families: Sequence[str] | None) -> tuple[str, ...]:
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    if isinstance(count, bool) or not isinstance(count, int) or count <= 0:
        raise ValueError(f"count must be a positive integer, got {count!r}")
    chosen = tuple(dict.fromkeys(families)) if families else FAMILIES
    unknown = [f for f in chosen if f not in FAMILY_DRAWS]
    if unknown:
        raise ValueError(
            f"unknown famil{'ies' if len(unknown) > 1 else 'y'} {', '.join(unknown)} (known: {', '.join(FAMILIES)})"
        )
    return chosen


def generate(seed: int, count: int, families: Sequence[str] | None = None) -> list[GeneratedScenario]:
    """``count`` fair scenarios for ``seed`` >= 0, families dealt round-robin (all by default).

    Raises:
        ValueError: a negative seed, a count <= 0 or an unknown family.
        GenerationError: a scenario could not be drawn fair in ``MAX_ATTEMPTS`` tries.
    """
    chosen = _check_request(seed, count, families)
    return [generate_one(seed, i, chosen[i % len(chosen)]) for i in range(count)]


def generate_one(seed: int, index: int, family: str) -> GeneratedScenario:
    """Scenario number ``index`` of the suite of ``seed``, of ``family``."""
    draw_family, outcome = FAMILY_DRAWS[family]
    draw = Draw(f"bt-envtool/generate/{seed}/{index}/{family}")
    name = f"gen_s{seed}_{index:04d}"  # no family in the name: the label lives only in the manifest
    last = "nothing drawn"
    for attempt in range(MAX_ATTEMPTS):
        try:
            draft = draw_family(draw)
        except Redraw as exc:
            last = str(exc)
            continue
        scenario, intent, params = assemble(draw, draft, draw.choice(EXITS), name, outcome)
        text = scenario_yaml(scenario)
        try:
            loaded = parse_scenario(yaml.safe_load(text), f"{name}.yaml")
        except ScenarioError as exc:
            last = f"the loader refused it: {exc}"
            _log.warning("%s: generated text refused by the loader: %s", name, exc)
            continue
        problems = fairness_problems(Floor(loaded), intent, first_only=True)
        if problems:
            last = problems[0]
            continue
        _log.debug("%s: fair after %d attempt(s)", name, attempt + 1)
        return GeneratedScenario(name, family, outcome, {"family": family, "attempt": attempt + 1, **params}, text)
    raise GenerationError(
        f"could not draw a fair {family} scenario (seed {seed}, number {index}) in {MAX_ATTEMPTS} attempts; "
        f"the last draw failed because: {last}"
    )


def manifest_line(scenario: GeneratedScenario) -> str:
    """The scenario's manifest line (JSON, sorted keys, no newline)."""
    entry = {
        "file": f"{scenario.name}.yaml",
        "name": scenario.name,
        "family": scenario.family,
        "intended_outcome": scenario.intended_outcome,
        "params": scenario.params,
    }
    return json.dumps(entry, sort_keys=True)


def write_suite(out_dir: Path, scenarios: Sequence[GeneratedScenario]) -> Path:
    """Write ``NAME.yaml`` for each scenario and ``manifest.jsonl`` (one line each, in
    order) into ``out_dir`` (created if needed); returns the manifest's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for s in scenarios:
        (out_dir / f"{s.name}.yaml").write_text(s.yaml_text, encoding="utf-8")
    manifest = out_dir / MANIFEST
    manifest.write_text("".join(manifest_line(s) + "\n" for s in scenarios), encoding="utf-8")
    return manifest
