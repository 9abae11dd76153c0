"""The pymunk world: differential-drive kinematics, the action mapping, collisions, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo_sketch.actions import Wheel, action_name, action_of, wheel_speeds, wheels_of
from stereo_sketch.sim.layout import Layout, Pose, box, regular_prism
from stereo_sketch.sim.world import CollisionType, RobotConfig, World, WorldConfig, drive_model

FAR_TARGET = regular_prism((7.5, 7.5), 0.1, 8, 1.2, 1)


def _free_layout(pose: Pose) -> Layout:
    return Layout(pose, FAR_TARGET, (), (8.0, 8.0))


def test_action_mapping_is_three_times_left_plus_right() -> None:
    assert [action_name(a) for a in range(9)] == [
        "FF",
        "FS",
        "FB",
        "SF",
        "SS",
        "SB",
        "BF",
        "BS",
        "BB",
    ]
    for a in range(9):
        assert action_of(*wheels_of(a)) == a
    assert wheels_of(2) == (Wheel.FORWARD, Wheel.BACKWARD)
    assert wheel_speeds(2, 0.3) == (0.3, -0.3)
    with pytest.raises(ValueError):
        wheels_of(9)


@pytest.mark.parametrize(
    ("action", "what"),
    [
        (0, "straight"),
        (8, "straight back"),
        (2, "spin right"),
        (6, "spin left"),
        (1, "arc right"),
        (3, "arc left"),
        (5, "arc back"),
        (4, "stand"),
    ],
)
def test_runs_match_the_differential_drive_model(action: int, what: str) -> None:
    start = Pose(4.0, 4.0, 0.7)
    world = World(_free_layout(start))
    for _ in range(20):  # 2 s
        assert not world.step(action).collision
    expected = drive_model(start, action, 2.0, RobotConfig())
    got = world.pose
    assert math.hypot(got.x - expected.x, got.y - expected.y) < 2e-3, what
    assert abs(got.theta - expected.theta) < 1e-3, what


def test_speeds_follow_the_config() -> None:
    start = Pose(4.0, 4.0, 0.0)
    world = World(_free_layout(start), WorldConfig(robot=RobotConfig(wheel_speed=0.6)))
    for _ in range(10):
        world.step(0)
    assert world.pose.x == pytest.approx(4.6, abs=2e-3)
    spin = World(_free_layout(start), WorldConfig(robot=RobotConfig(track=0.3)))
    spin.step(6)  # (B, F): omega = 2 * 0.3 / 0.3 = 2 rad/s, for 0.1 s
    assert spin.pose.theta == pytest.approx(0.2, abs=1e-4)
    with pytest.raises(ValueError):
        RobotConfig(wheel_speed=0.7)


def test_collision_with_an_obstacle_stops_at_contact() -> None:
    obstacle = box((2.0, 1.0), (0.2, 1.0), 0.0, 0.5, 3)  # near face at x = 1.9
    world = World(Layout(Pose(1.0, 1.0, 0.0), FAR_TARGET, (obstacle,), (8.0, 8.0)))
    for _ in range(100):
        outcome = world.step(0)
        if outcome.collision:
            break
    assert outcome.hit is CollisionType.OBSTACLE
    # The footprint's front (0.2 m ahead of the centre) is at the obstacle face.
    assert world.pose.x + 0.2 == pytest.approx(1.9, abs=0.02)


def test_collisions_with_boundary_and_target_are_told_apart() -> None:
    world = World(Layout(Pose(0.5, 2.0, math.pi), FAR_TARGET, (), (8.0, 8.0)))
    hits = [world.step(0).hit for _ in range(10)]
    assert CollisionType.BOUNDARY in hits
    target = regular_prism((2.0, 2.0), 0.12, 8, 1.2, 2)
    world = World(Layout(Pose(1.0, 2.0, 0.0), target, ()))
    hits = [world.step(0).hit for _ in range(40)]
    assert CollisionType.TARGET in hits
    assert CollisionType.OBSTACLE not in hits and CollisionType.BOUNDARY not in hits


def test_same_actions_give_bit_identical_poses() -> None:
    rng = np.random.default_rng(5)
    actions = rng.integers(0, 9, size=60).tolist()
    layout = Layout(
        Pose(2.0, 2.0, 0.3), FAR_TARGET, (box((3.0, 1.0), (0.4, 0.3), 0.4, 0.5, 4),), (8.0, 8.0)
    )
    runs = []
    for _ in range(2):
        world = World(layout)
        poses = []
        for a in actions:
            outcome = world.step(a)
            poses.append((world.pose, outcome.hit))
        runs.append(poses)
    assert runs[0] == runs[1]


def test_a_round_robot_drives_and_collides_like_a_square_one() -> None:
    config = WorldConfig(robot=RobotConfig(round=True))
    start = Pose(4.0, 4.0, -0.4)
    world = World(_free_layout(start), config)
    for _ in range(10):
        world.step(3)
    expected = drive_model(start, 3, 1.0, config.robot)
    assert math.hypot(world.pose.x - expected.x, world.pose.y - expected.y) < 2e-3
    obstacle = box((2.0, 1.0), (0.2, 1.0), 0.0, 0.5, 3)
    world = World(Layout(Pose(1.0, 1.0, 0.0), FAR_TARGET, (obstacle,), (8.0, 8.0)), config)
    for _ in range(40):
        outcome = world.step(0)
        if outcome.collision:
            break
    assert outcome.hit is CollisionType.OBSTACLE
    assert world.pose.x + 0.2 == pytest.approx(1.9, abs=0.02)
