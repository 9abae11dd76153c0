"""The simulator in closed loop: its frames feed the runtime and the motor commands move it.

:class:`SimulatorLink` owns one :class:`~stereo_sketch.sim.env.StereoSketchEnv` episode and
gives the runtime three views of it: a frame source (each ``read()`` after the first advances
the world one control period with the wheel command last sent, then renders), a motor base
(``drive`` sets that command; a collision in the world is a bump; its odometry is the simulated
robot's true motion over that period, as the env passes it to the vision) and an oracle
perception (the ground-truth state of the frame just read, for running the loop before or
without the vision).
"""

from __future__ import annotations

import math
from typing import Any

from stereo_sketch.actions import STOP_ACTION, Wheel, action_of
from stereo_sketch.robot.frames import Frame, FrameError
from stereo_sketch.robot.odometry import Motion
from stereo_sketch.robot.perception import Grey, Perceived, TargetSelection
from stereo_sketch.sim.camera import StereoFrame
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose


def _wheel(speed: float) -> Wheel:
    if speed > 0:
        return Wheel.FORWARD
    if speed < 0:
        return Wheel.BACKWARD
    return Wheel.STOP


class SimulatorLink:
    """One simulated episode shared by the frame source, the base and the oracle.

    Args:
        scenario: the layout level drawn at reset (``open``, ``paper``, ``cluttered``).
        seed: the episode seed (layout, sensor noise).
        layout: a fixed layout instead of a drawn one.
        config: the simulated task (defaults follow the paper).
    """

    def __init__(
        self,
        scenario: str = "paper",
        seed: int = 0,
        layout: Layout | None = None,
        config: EnvConfig | None = None,
    ) -> None:
        self.env = StereoSketchEnv(scenario=scenario, images=True, config=config)
        options: dict[str, Any] | None = None if layout is None else {"layout": layout}
        self._state, info = self.env.reset(seed=seed, options=options)
        self._pending: StereoFrame | None = info["frame"]
        self._pose: Pose = info["pose"]
        self.motion: Motion | None = None
        self.action = STOP_ACTION
        self.collided = False
        self.goal = False
        self.steps = 0
        self.period = self.env.config.world.control_period
        self.source = _SimFrames(self)
        self.base = _SimBase(self)
        self.oracle = _OraclePerception(self)

    def _read(self) -> Frame:
        if self._pending is None:
            obs, _, _, _, info = self.env.step(self.action)
            self.steps += 1
            self._state = int(obs)
            self.collided = self.collided or bool(info["collision"])
            self.goal = bool(info["goal"])
            frame: StereoFrame = info["frame"]
            before, self._pose = self._pose, info["pose"]
            dx, dy = self._pose.x - before.x, self._pose.y - before.y
            fx, fy = before.forward
            turn = math.remainder(self._pose.theta - before.theta, math.tau)
            self.motion = Motion(dx * fy - dy * fx, dx * fx + dy * fy, turn)
        else:
            frame, self._pending = self._pending, None
        return Frame(frame.left.image, frame.right.image, self.steps * self.period, self.steps)

    @property
    def pose(self) -> Pose:
        """The simulated robot's pose at the last frame read."""
        return self._pose

    @property
    def state(self) -> int:
        """The ground-truth state id of the last frame read."""
        return self._state


class _SimFrames:
    """The link as a frame source."""

    def __init__(self, link: SimulatorLink) -> None:
        self.link = link

    def read(self) -> Frame:
        if self.link.collided:
            raise FrameError("the simulated robot has collided; the episode is over")
        return self.link._read()

    def close(self) -> None:
        """The env holds nothing to release."""


class _SimBase:
    """The link as a motor base: the speeds' signs pick the primitive of the next period."""

    has_odometry = True

    def __init__(self, link: SimulatorLink) -> None:
        self.link = link
        self.commands: list[tuple[float, float]] = []

    def drive(self, left: float, right: float) -> None:
        self.commands.append((left, right))
        self.link.action = action_of(_wheel(left), _wheel(right))

    def stop(self) -> None:
        self.drive(0.0, 0.0)

    def bumped(self) -> bool:
        return self.link.collided

    def motion(self) -> Motion | None:
        """The simulated robot's motion over the last period (None before the first)."""
        motion, self.link.motion = self.link.motion, None
        return motion

    def close(self) -> None:
        """Nothing to release."""


class _OraclePerception:
    """The simulator's ground truth as a perception (the target is the layout's target)."""

    def __init__(self, link: SimulatorLink) -> None:
        self.link = link

    def reset(self, selection: TargetSelection) -> None:
        """The oracle always knows the target; the selection is not used."""

    def step(self, left: Grey, right: Grey, motion: Motion | None = None) -> Perceived:
        from stereo_sketch.robot.logs import state_name

        state = self.link.state
        return Perceived(state=state, status="oracle " + state_name(state))
