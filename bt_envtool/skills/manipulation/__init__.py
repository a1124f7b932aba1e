"""Using the arms: dual-arm grasp geometry and stances, IK within joint limits, arm
collision checking, RRT-Connect arm planning (OMPL), grasp/drop motion planning, and
the motion scripts that execute them tick by tick.

May import: ``skills.map``, ``skills.perception`` and ``bt_envtool`` top-level modules;
numpy, scipy, ompl. Never navigation or affordance.
"""
