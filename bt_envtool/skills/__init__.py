"""Skills: the algorithms, pure and testable. Never import py_trees or sapien here."""
