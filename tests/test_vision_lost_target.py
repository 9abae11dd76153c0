"""The vision's lost target on rendered scenes (the env's vision mode, its odometry passed to the
pipeline): carried on the floor through a full turn each way and through a drive past it, taken
back where it re-enters, and an obstacle at the image's edge not taken for it."""

from __future__ import annotations

import math

import pytest

from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose, box, regular_prism
from stereo_sketch.states import ImageStatus

FORWARD, SPIN_RIGHT, STOP, SPIN_LEFT = 0, 2, 4, 6
# One spin primitive turns 0.2 rad (wheels ±0.3 m/s on a 0.3 m track for 0.1 s).
FULL_TURN = math.ceil(math.tau / 0.2)


def drive(layout: Layout, actions: list[int]) -> list[tuple[ImageStatus, ImageStatus]]:
    """(oracle, vision) status of each image (left and right in turn) over the actions."""
    env = StereoSketchEnv(obs_mode="vision")
    _, info = env.reset(seed=0, options={"layout": layout})
    frames = [info]
    for a in actions:
        _, _, terminated, truncated, info = env.step(a)
        assert not (terminated or truncated), info["hit"]
        frames.append(info)
    out: list[tuple[ImageStatus, ImageStatus]] = []
    for camera in ("left", "right"):
        out.extend(
            (getattr(f["state"], camera), getattr(f["vision_state"], camera)) for f in frames
        )
    return out


def check_lost_and_taken_back(statuses: list[tuple[ImageStatus, ImageStatus]]) -> int:
    """Asserts the lost side at every image the oracle calls lost and a take-back within 3
    frames of every re-entry; returns the number of re-entries. Not checked: the first lost
    frame (the vision may still carry the target as hidden at the edge) and the two frames
    around a flip of the side behind the robot (the target there is a few cm either side of
    straight behind: the measured depth decides it)."""
    half = len(statuses) // 2
    reentries = 0
    for camera in (statuses[:half], statuses[half:]):
        sides = [t.lost for t, _ in camera]
        for n, (truth, seen) in enumerate(camera):
            flip = any(
                sides[m] not in (None, truth.lost) for m in (n - 1, n + 1) if 0 <= m < len(camera)
            )
            if truth.lost is not None and n > 0 and sides[n - 1] is not None and not flip:
                assert seen.lost == truth.lost, (n, truth.short, seen.short)
            if n > 0 and truth.lost is None and camera[n - 1][0].lost is not None:
                reentries += 1
                window = [s for _, s in camera[n : n + 4]]
                assert any(s.lost is None for s in window), (n, [s.short for s in window])
    return reentries


def open_layout() -> Layout:
    """A 0.24 m pole 2.2 m ahead, a little to the right; nothing else in the room."""
    return Layout(Pose(2.0, 4.0, 0.0), regular_prism((4.2, 3.8), 0.12, 8, 1.2, 1))


@pytest.mark.parametrize("spin", [SPIN_LEFT, SPIN_RIGHT])
def test_a_full_turn_each_way_names_the_shorter_way_back_and_takes_it_back(spin: int) -> None:
    statuses = drive(open_layout(), [spin] * (FULL_TURN + 6))
    lost = [t for t, _ in statuses if t.lost is not None]
    assert len(lost) > FULL_TURN  # out of view most of the turn, in both images
    assert {t.lost for t in lost} == {0, 1}  # the side flipped behind the robot
    assert check_lost_and_taken_back(statuses) == 2


def test_a_target_passed_while_lost_is_carried_through_the_drive() -> None:
    # The pole 1.4 m ahead, 0.45 m right: spin left until it is well out on the right, drive
    # on 0.9 m (it ends beside and behind the robot, still on the right), spin back right.
    layout = Layout(Pose(2.0, 4.0, 0.0), regular_prism((3.4, 3.55), 0.12, 8, 1.2, 1))
    statuses = drive(layout, [SPIN_LEFT] * 6 + [FORWARD] * 30 + [SPIN_RIGHT] * 10)
    assert check_lost_and_taken_back(statuses) == 2
    lost = [t.lost for t, _ in statuses if t.lost is not None]
    assert len(lost) > 70 and set(lost) == {1}  # on the right all the time


def test_an_obstacle_at_the_edge_is_not_taken_for_the_target() -> None:
    # A low, wide box as far away as the pole, beside it: turning away and back, the box comes
    # into view first at the edge where the pole will come back. While the oracle has the
    # pole lost, the vision must not say it is in view.
    target = regular_prism((4.2, 4.1), 0.12, 8, 1.2, 1)
    blocker = box((4.1, 3.3), (0.3, 0.6), 0.0, 0.45, 7)
    layout = Layout(Pose(2.0, 4.0, 0.0), target, (blocker,))
    statuses = drive(layout, [SPIN_LEFT] * 8 + [SPIN_RIGHT] * 12)
    wrong = [
        (n, seen.short)
        for n, (truth, seen) in enumerate(statuses)
        if truth.lost is not None and seen.lost is None
    ]
    assert wrong == []
    assert check_lost_and_taken_back(statuses) == 2


def test_an_obstacle_a_fifth_nearer_than_the_lost_target_is_not_taken_back_for_it() -> None:
    # paper-28, the primitives of R = -0.2 seed 0's vision-driven episode (`train --seed 0
    # --collision-reward -0.2` on 0507965, played with the way out of limit cycles): the
    # target is lost to the left while the robot backs up (primitives 32-41) and shows again
    # behind the box, 30 % visible at the far distance. With a depth slack of 20 % the box's
    # edge at 1.2-1.4 times the carried point's disparity was taken back at primitive 41,
    # read (NO,L,M), and tracked into a false goal at primitive 92.
    from tests.test_vision_near_target import replay

    runs = [(1, 1), (8, 12), (2, 1), (8, 4), (2, 1), (8, 6), (3, 1), (0, 4), (8, 1), (2, 1)]
    runs += [(8, 9), (6, 1), (8, 4), (0, 1), (6, 1), (3, 1), (0, 1)]
    frames = replay(28, runs)
    seen = [(k, t.left.short, s.left.short) for k, (t, s) in enumerate(frames, start=1)]
    window = seen[40:47]  # primitives 41-47
    assert all(not s.startswith("(NO") for _, _, s in window), window
    # Where the target shows again the vision reads its distance, not the box's.
    assert all(t == s for _, t, s in window[1:]), window
