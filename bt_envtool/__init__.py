"""bt-envtool: a behaviour-tree executive that lets a PR2 use environment objects as tools.

Layers (arrows point one way):

* ``trees/`` composes behaviours into trees;
* ``bt_envtool.behaviours`` are thin py_trees adapters between the blackboard and skills;
* ``bt_envtool.skills`` are the algorithms, pure and testable (no py_trees, no sapien);
* ``sim_sapien`` is the world (SAPIEN) and implements :class:`bt_envtool.robot.Robot`.

The Python entry point is :func:`bt_envtool.run_episode` (one episode, its report as a
dict); it is imported on first use, so ``import bt_envtool`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bt_envtool.episode_api import run_episode

__version__ = "0.1.0"
__all__ = ["__version__", "run_episode"]


def __getattr__(name: str) -> Any:
    """Lazy attributes (PEP 562): ``run_episode`` without importing the runner up front."""
    if name == "run_episode":
        from bt_envtool.episode_api import run_episode

        return run_episode
    raise AttributeError(f"module 'bt_envtool' has no attribute {name!r}")
