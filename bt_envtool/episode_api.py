"""The documented Python entry point: one episode in SAPIEN, its run report as a dict.

This is what ``bt-envtool batch`` calls in each Ray worker, and what a script or a
notebook calls directly::

    import bt_envtool

    report = bt_envtool.run_episode("open_corridor", out_dir="out/open_corridor")
    print(report["outcome"], report["sim_time_s"], report["failure"])

Importing this module is cheap: the runner (and with it SAPIEN) is imported when an
episode runs, not before.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from bt_envtool.app.defaults import DEFAULT_TIME_LIMIT_S

if TYPE_CHECKING:
    from bt_envtool.scenario import Scenario


def load_any_scenario(scenario: Scenario | str | Path) -> Scenario:
    """A :class:`~bt_envtool.scenario.Scenario` as given, loaded from a file path, or the
    shipped scenario of that name; a bad file or name raises
    :class:`~bt_envtool.errors.ScenarioError` (one sentence)."""
    from bt_envtool.scenario import Scenario
    from bt_envtool.scenario_loader import load_scenario, resolve_scenario

    if isinstance(scenario, Scenario):
        return scenario
    return load_scenario(resolve_scenario(str(scenario)))


def run_episode(
    scenario: Scenario | str | Path,
    *,
    seed: int | None = None,
    out_dir: str | Path | None = None,
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
    stdout: TextIO | None = None,
    **options: Any,
) -> dict[str, Any]:
    """Run one episode of the escape tree (or ``tree=``) in SAPIEN and return its run report.

    Args:
        scenario: a loaded :class:`~bt_envtool.scenario.Scenario`, a path to a scenario
            YAML file, or the name of a shipped scenario (``"damaged_building"``).
        seed: overrides the scenario's own ``seed`` (None: the scenario's).
        out_dir: where ``report.json`` and the pictures go (None: nothing is written).
        time_limit_s: simulated time [s] after which the run ends with outcome ``timeout``.
        stdout: where the live tree view and the closing summary go (None: discarded;
            pass ``sys.stdout`` and ``view="unicode"`` to watch a run).
        **options: any other field of :class:`bt_envtool.app.run.RunOptions`: ``tree``
            (``MODULE:FUNCTION``), ``view`` (default ``"none"``), ``progress`` (default
            False: the progress line on stderr), ``video``, ``deterministic`` (default
            True: the same seed gives the same run), ``pictures``, ``tree_params``,
            ``stop_when``.

    Returns:
        The run report (the README's "Run report" table): ``outcome``, ``reason``,
        ``failure``, ``sim_time_s``, ``wall_time_s``, ``rtf``, ``ground_truth``, ...

    Raises:
        bt_envtool.errors.UserInputError: a bad scenario, tree or option, in one sentence.
    """
    from bt_envtool.app.run import RunOptions
    from bt_envtool.app.run import run_episode as run_with_options
    from bt_envtool.errors import UserInputError

    loaded = load_any_scenario(scenario)
    fields = {"view": "none", "progress": False, **options}
    try:
        run_options = RunOptions(
            seed=seed,
            out_dir=None if out_dir is None else Path(out_dir),
            time_limit_s=float(time_limit_s),
            **fields,
        )
    except TypeError as exc:
        raise UserInputError(f"run_episode: {exc}") from None
    result = run_with_options(loaded, run_options, stdout=stdout if stdout is not None else io.StringIO())
    return result.report
