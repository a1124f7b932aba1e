"""What the head camera shows, turned into facts: obstructions (holes, spills) detected
per frame and tracked across frames, the scanned free floor and seen obstacles, the
robot's own body filtered out, candidate objects clustered, measured, scored and fused
across views, a dropped object's placement checked, and a held object watched for slip.

May import: ``skills.map`` and ``bt_envtool`` top-level modules; numpy, scipy, opencv.
Never navigation, manipulation or affordance.
"""
