"""Survey a building: sense and explore until the reachable floor is covered.

::

    Survey [Sequence]
    ├── Sense        (as in trees.escape)
    └── Explore      [Repeat] next waypoint, drive there, look around; ends when nothing
                     reachable is left unseen (FAILURE with code exploration_exhausted)

``bt-envtool run SCENARIO --tree trees.survey:create_root`` maps a building's scanned
floor, obstacles and candidate objects without a task; the tests measure exploration's
coverage with it (paper IV-C: waypoints "that cover the entire reachable space").
"""

from __future__ import annotations

from py_trees.behaviour import Behaviour
from py_trees.composites import Sequence

from trees.escape import EscapeParams, explore_subtree, sense_subtree


def create_root(**params: object) -> Behaviour:
    """The survey tree; keyword parameters are :class:`trees.escape.EscapeParams` fields."""
    p = EscapeParams(**params)  # type: ignore[arg-type]
    root = Sequence("Survey", memory=False)
    root.add_children([sense_subtree(p), explore_subtree(p)])
    return root
