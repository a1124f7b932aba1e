"""What the head camera shows, turned into facts: its depth cleaned of sensor noise,
obstructions (holes, spills) detected per frame and tracked across frames, the scanned
free floor and seen obstacles, the robot's own body filtered out, candidate objects
clustered, measured, scored and fused across views, a dropped object's placement checked,
and a held object watched for slip.

Modules:

* ``depth_filter``: a noisy depth frame cleaned (median, bilateral in inverse depth) first.
* ``obstruction_detection``: holes and spills in one frame.
* ``obstruction_tracking``: obstructions tracked across frames, and when to report them.
* ``scanned_space``: scanned free floor and seen obstacles on the costmap.
* ``clusters``: objects the map does not explain in one frame, found and measured.
* ``candidate_evaluation``: objects judged against a query: reasons to reject, cost to rank.
* ``candidate_fusion``: clusters fused across views into persistent candidates.
* ``placement_check``: where a dropped object lies, and whether it bridges the obstruction.
* ``slip_monitor``: a carried object watched for slip.
* ``self_filter``: boxes around the robot's own body (base, carried object, arms).
* ``observations``: what perception reports (obstruction observations, clusters,
  candidates, the query protocols) and whether a frame can be used.
* ``boxes``: oriented boxes and the top-face geometry of flat objects.
* ``polygons``: convex hulls, minimum-area rectangles, polygon extents and distances.

May import: ``skills.map`` and ``bt_envtool`` top-level modules; numpy, scipy, opencv.
Never navigation, manipulation or affordance.
"""
