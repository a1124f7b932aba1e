"""Inverse affordance mapping (paper III-B): from an obstruction the relaxed plan must
cross to the properties any object that resolves it must have.

May import: ``skills.map``, ``skills.perception``, ``skills.navigation`` and
``bt_envtool`` top-level modules.
"""
