"""Generated buildings: varied, fair scenarios for measuring how general the robot is.

``generate(seed, count, families)`` draws scenario files (format 1) of the families of
issue 11; ``write_suite`` writes them and ``manifest.jsonl`` (each file's family, intended
outcome and drawn parameters: the label the robot never sees). Every scenario is fair
by construction, judged with shapely against the robot's physical size
(:mod:`~bt_envtool.generation.fairness`).

Modules: ``layout`` (room, corridor, side room, walls, exit direction), ``placement``
(furniture, boards, crates, start, goal), ``families`` (one draw per family),
``assemble`` (world frame, names, description), ``writer`` (YAML text), ``footprints``,
``floor``, ``carry``, ``tools`` and ``fairness`` (the checks), ``intent`` (what the
manifest records of the layout and the intended solution), ``generator`` (the entry
points). Imports: numpy, shapely, PyYAML and the project's scenario model, robot
geometry and skills' rules; never py_trees or sapien.
"""

from bt_envtool.generation.generator import (
    FAMILIES,
    MANIFEST,
    GeneratedScenario,
    GenerationError,
    generate,
    write_suite,
)

__all__ = ["FAMILIES", "MANIFEST", "GeneratedScenario", "GenerationError", "generate", "write_suite"]
