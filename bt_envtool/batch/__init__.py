"""Batch evaluation: every scenario of a folder as one episode, on Ray, and its summary.

Modules, one concept each:

* ``episodes``: the folder of scenario files and its ``manifest.jsonl`` -> episode specs;
* ``task``: what one Ray worker does for one episode (its own process and SAPIEN);
* ``ray_session``: starting a loopback-only local Ray, or joining a cluster;
* ``driver``: submitting episodes, recording them as they finish, timeouts, crashes, Ctrl-C;
* ``results``: ``OUT/results.jsonl`` (one line per episode) and ``OUT/runs/NAME/``;
* ``failures``: the failing behaviour and error code of an episode;
* ``stats``: Wilson intervals and percentiles;
* ``summary`` and ``summary_plot``: ``summary.json``, ``summary.md``, ``summary.png``.

Only ``driver``, ``ray_session`` and ``task`` touch Ray, and they import it lazily: the
summary works without Ray, and ``import bt_envtool.batch`` stays cheap.
"""
