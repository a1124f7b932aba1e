"""Moving the base: the constraint-relaxed planner (configuration space, search, API),
path following and its look-ahead checks, exploration waypoints, carry routes for the
loaded base, head scans, and short straight base moves next to objects.

May import: ``skills.map``, ``skills.perception`` and ``bt_envtool`` top-level modules.
Never manipulation or affordance.
"""
