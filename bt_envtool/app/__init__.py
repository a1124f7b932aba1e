"""Application layer: the CLI's jobs (composition root: wires skills, trees and the simulator).

* ``scene``: :mod:`~bt_envtool.app.scene` (its pictures: :mod:`~bt_envtool.app.scene_pictures`);
* ``run``: :mod:`~bt_envtool.app.supervise` (the episode in a child process, watched),
  :mod:`~bt_envtool.app.run` (the episode loop), :mod:`~bt_envtool.app.tree_loading`
  (``--tree MODULE:FUNCTION``), :mod:`~bt_envtool.app.views` (live views),
  :mod:`~bt_envtool.app.report` (the recorder and report.json),
  :mod:`~bt_envtool.app.ground_truth` (scoring from the simulator),
  :mod:`~bt_envtool.app.run_pictures` (over :mod:`~bt_envtool.app.map_figures`,
  :mod:`~bt_envtool.app.detection_figure`, :mod:`~bt_envtool.app.candidate_verdicts`),
  :mod:`~bt_envtool.app.video` (``--video``) and :mod:`~bt_envtool.app.recording`
  (``--record``: over :mod:`~bt_envtool.app.recording_robot` and
  :mod:`~bt_envtool.app.recording_scene`; the simulator's link poses for display only);
* ``tree``: :func:`bt_envtool.app.views.draw_tree`.

Above ``sim_sapien`` only this layer touches the simulator; it reads ground truth to end a
run (a fall, the base in a wall) and to score it (``ground_truth``), never to decide.
"""
