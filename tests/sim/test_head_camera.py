"""The head camera's ``minimal`` shader gives the frames the ``default`` one gives.

On the same frames of ``damaged_building`` (the corridor's hole, the board on its pedestal,
a wall close up, open sky over the walls), two noise-free head cameras on the same mount,
one per shader, must agree: the same pixels with a depth return, depth within 0.5 mm (the
``minimal`` shader's millimetre bins, centred), world points within 1.2 mm, colour within
one level of 255 on all but a few pixels (rounding), and the same colour where nothing was
hit. The world's own head camera uses ``minimal``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from bt_envtool.geometry import Pose2D
from bt_envtool.robot import CameraFrame, JointGroup
from sim_sapien.camera import CameraConfig, HeadCamera
from sim_sapien.robot import SapienRobot
from sim_sapien.world import SapienWorld

WorldFactory = Callable[[str], SapienWorld]

# (base pose, head pan and tilt [rad]); the last two look over the walls at the sky.
VIEWS: list[tuple[Pose2D, tuple[float, float]]] = [
    (Pose2D(8.0, 6.0, 0.0), (0.0, 0.5)),  # the corridor's hole, close
    (Pose2D(2.2, 5.5, 0.0), (0.0, 0.45)),  # the board on its pedestal
    (Pose2D(6.4, 3.0, 0.0), (0.0, 0.0)),  # the partition wall, 0.6 m away
    (Pose2D(1.5, 2.0, 0.0), (0.0, -0.3)),  # the room and the sky over its far wall
    (Pose2D(8.0, 6.0, 0.0), (0.0, -0.2)),  # down the corridor, sky over it
]


@pytest.fixture
def camera_pair(world_factory: WorldFactory) -> Iterator[tuple[SapienWorld, dict[str, HeadCamera]]]:
    """damaged_building with a noise-free head camera per shader, removed afterwards."""
    world = world_factory("damaged_building")
    mount = world.pr2.links[world.config.head_camera.mount_link].entity
    cameras = {
        shader: HeadCamera(mount, dataclasses.replace(world.config.head_camera, shader=shader))
        for shader in ("default", "minimal")
    }
    yield world, cameras
    for camera in cameras.values():
        mount.remove_component(camera.component)


def _frames(
    world: SapienWorld, cameras: dict[str, HeadCamera], base: Pose2D, head: tuple[float, float]
) -> dict[str, CameraFrame]:
    world.pr2.reset(base)
    robot = SapienRobot(world)
    robot.set_joint_targets(JointGroup.HEAD, np.array(head))
    robot.step(1.0)
    return {shader: cam.capture(world.scene, world.time, base) for shader, cam in cameras.items()}


@pytest.mark.parametrize("view", range(len(VIEWS)))
def test_minimal_shader_frame_matches_the_default_one(
    camera_pair: tuple[SapienWorld, dict[str, HeadCamera]], view: int
) -> None:
    world, cameras = camera_pair
    frames = _frames(world, cameras, *VIEWS[view])
    ref, fast = frames["default"], frames["minimal"]
    valid = ref.valid_mask()
    assert valid.sum() > 0
    np.testing.assert_array_equal(fast.valid_mask(), valid)
    np.testing.assert_array_equal(fast.depth == 0, ref.depth == 0)
    assert np.abs(fast.depth - ref.depth).max() <= 0.0005 + 1e-6  # [m]
    gap = np.linalg.norm(fast.points_world[valid] - ref.points_world[valid], axis=-1)
    assert gap.max() <= 0.0012  # [m]
    assert np.isnan(fast.points_world[~valid]).all()
    np.testing.assert_allclose(fast.camera_to_world, ref.camera_to_world)
    assert fast.rgb.shape == ref.rgb.shape and fast.rgb.dtype == np.uint8
    levels = np.abs(fast.rgb.astype(int) - ref.rgb.astype(int)).max(axis=-1)
    assert levels.max() <= 1
    assert (levels > 0).mean() < 1e-3
    if view >= 3:  # sky in view: the background's colour is the default shader's
        assert (~valid).sum() > 10_000
        np.testing.assert_array_equal(fast.rgb[~valid], ref.rgb[~valid])


def test_the_world_head_camera_renders_with_the_minimal_shader(world_factory: WorldFactory) -> None:
    world = world_factory("damaged_building")
    assert world.head_camera.config.shader == CameraConfig().shader == "minimal"
    frame = world.head_camera.capture(world.scene, world.time, world.pr2.base_pose())
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (480, 640, 3)
    assert frame.depth.dtype == np.float32 and frame.points_world.dtype == np.float32
    assert frame.valid_mask().mean() > 0.5


def test_an_unknown_shader_is_refused(world_factory: WorldFactory) -> None:
    world = world_factory("damaged_building")
    mount = world.pr2.links[world.config.head_camera.mount_link].entity
    with pytest.raises(ValueError, match="shader"):
        HeadCamera(mount, dataclasses.replace(CameraConfig(), shader="rt"))  # type: ignore[arg-type]
