"""The simulated world: SAPIEN scene, the PR2, its cameras and the fall check.

The only package that imports ``sapien``. It implements :class:`bt_envtool.robot.Robot`
(:class:`sim_sapien.robot.SapienRobot`); ground truth (object poses, support) is for
scoring runs and tests, never for the executive's decisions.
"""
