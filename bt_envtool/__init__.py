"""bt-envtool: a behaviour-tree executive that lets a PR2 use environment objects as tools.

Layers (arrows point one way):

* ``trees/`` composes behaviours into trees;
* ``bt_envtool.behaviours`` are thin py_trees adapters between the blackboard and skills;
* ``bt_envtool.skills`` are the algorithms, pure and testable (no py_trees, no sapien);
* ``sim_sapien`` is the world (SAPIEN) and implements :class:`bt_envtool.robot.Robot`.
"""

__version__ = "0.1.0"
