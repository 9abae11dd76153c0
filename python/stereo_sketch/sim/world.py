"""The pymunk world: a power-wheeled-steering robot among static prisms, seen from the top.

Units are metres, seconds and radians. The robot is driven the "tank" way: a kinematic control
body carries the commanded velocity and a pivot and a gear joint with bounded force tie the
robot body to it, so the robot has no lateral slip and pushes against an obstacle with bounded
force. Chipmunk integrates positions before it solves the joints, so the robot body's own
velocity is set to the command as well before each substep; without that the pose would lag one
substep behind the differential-drive model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import pymunk

from stereo_sketch.actions import PRIMITIVE_PERIOD, wheel_speeds
from stereo_sketch.config_types import check_types
from stereo_sketch.sim.layout import Layout, Pose, Prism


class CollisionType(IntEnum):
    """Collision types of the world's shapes."""

    ROBOT = 1
    OBSTACLE = 2
    BOUNDARY = 3
    TARGET = 4


@dataclass(frozen=True, slots=True)
class RobotConfig:
    """The simulated robot's body and drive (the runtime's config file is
    ``stereo_sketch.robot.config.RunConfig``).

    Attributes:
        track: distance between the wheels (m); a wider track turns more slowly.
        footprint: side of the square footprint, or diameter when ``round`` (m).
        round: a round footprint instead of a square one.
        wheel_speed: the surface speed of a wheel driven forward or backward (m/s).
        max_speed: the cap on ``wheel_speed`` (m/s), the paper's 60 cm/s.
        mass: body mass (kg); only matters for contact response.
        max_force: the bound on the drive joints' force (N).
    """

    track: float = 0.30
    footprint: float = 0.40
    round: bool = False
    wheel_speed: float = 0.3
    max_speed: float = 0.6
    mass: float = 10.0
    max_force: float = 2000.0

    def __post_init__(self) -> None:
        check_types(self)
        if not 0.0 < self.wheel_speed <= self.max_speed:
            raise ValueError(
                f"wheel_speed must be in (0, max_speed={self.max_speed}], got {self.wheel_speed}"
            )
        if self.track <= 0.0:
            raise ValueError(f"RobotConfig.track must be > 0, got {self.track}")
        if self.footprint <= 0.0:
            raise ValueError(f"RobotConfig.footprint must be > 0, got {self.footprint}")

    @property
    def circumradius(self) -> float:
        """The radius of the smallest circle around the footprint (m)."""
        return self.footprint / 2.0 * (1.0 if self.round else math.sqrt(2.0))


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """Stepping of the world.

    Attributes:
        dt: physics substep (s); smaller tracks arcs more closely and costs more.
        control_period: how long one action primitive lasts (s); ``actions.PRIMITIVE_PERIOD``.
        robot: the robot's body and drive.
    """

    dt: float = 0.01
    control_period: float = PRIMITIVE_PERIOD
    robot: RobotConfig = field(default_factory=RobotConfig)

    def __post_init__(self) -> None:
        check_types(self)
        if self.dt <= 0.0 or self.control_period < self.dt:
            raise ValueError(
                f"WorldConfig needs 0 < dt <= control_period, got dt={self.dt}, "
                f"control_period={self.control_period}"
            )

    @property
    def substeps(self) -> int:
        """Physics substeps per control period."""
        return max(1, round(self.control_period / self.dt))


@dataclass(frozen=True, slots=True)
class StepOutcome:
    """What happened during one primitive: the first body hit, if any."""

    hit: CollisionType | None

    @property
    def collision(self) -> bool:
        """True when the robot touched anything."""
        return self.hit is not None


class World:
    """The physics of one episode, built from a :class:`Layout`.

    A fresh pymunk space per world keeps episodes independent, so the same layout and the same
    actions give bit-identical poses.
    """

    def __init__(self, layout: Layout, config: WorldConfig | None = None) -> None:
        self.layout = layout
        self.config = config or WorldConfig()
        rc = self.config.robot
        self.space = pymunk.Space()
        self.space.iterations = 10
        self._hit: CollisionType | None = None

        self.control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self.robot = pymunk.Body(rc.mass, 1.0)
        if rc.round:
            shape: pymunk.Shape = pymunk.Circle(self.robot, rc.footprint / 2.0)
        else:
            shape = pymunk.Poly.create_box(self.robot, (rc.footprint, rc.footprint))
        shape.mass = rc.mass
        shape.collision_type = CollisionType.ROBOT
        start = layout.robot
        self.robot.position = (start.x, start.y)
        self.robot.angle = start.theta
        self.control.position = self.robot.position
        self.control.angle = start.theta
        pivot = pymunk.PivotJoint(self.control, self.robot, (0.0, 0.0), (0.0, 0.0))
        pivot.max_bias = 0.0
        pivot.max_force = rc.max_force
        gear = pymunk.GearJoint(self.control, self.robot, 0.0, 1.0)
        gear.max_bias = 0.0
        gear.max_force = rc.max_force
        self.space.add(self.control, self.robot, shape, pivot, gear)

        for prism, kind in [(o, CollisionType.OBSTACLE) for o in layout.obstacles] + [
            (layout.target, CollisionType.TARGET)
        ]:
            self.space.add(_static_poly(self.space, prism, kind))
        w, h = layout.arena
        corners = [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
        for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
            seg = pymunk.Segment(self.space.static_body, a, b, 0.01)
            seg.collision_type = CollisionType.BOUNDARY
            self.space.add(seg)
        for kind in (CollisionType.OBSTACLE, CollisionType.BOUNDARY, CollisionType.TARGET):
            self.space.on_collision(CollisionType.ROBOT, int(kind), begin=self._on_begin, data=kind)

    def _on_begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        if self._hit is None:
            self._hit = CollisionType(data)

    @property
    def pose(self) -> Pose:
        """The robot's current pose."""
        p = self.robot.position
        return Pose(float(p.x), float(p.y), float(self.robot.angle))

    def step(self, action: int) -> StepOutcome:
        """Run one primitive for one control period; stop at the first contact."""
        rc = self.config.robot
        vl, vr = wheel_speeds(action, rc.wheel_speed)
        v = 0.5 * (vl + vr)
        omega = (vr - vl) / rc.track
        dt = self.config.dt
        self._hit = None
        self.control.angular_velocity = omega
        self.robot.angular_velocity = omega
        for _ in range(self.config.substeps):
            # The heading at mid-substep makes the chord follow the arc to second order.
            heading = self.robot.angle + 0.5 * omega * dt
            vel = (v * math.cos(heading), v * math.sin(heading))
            # pymunk's Python-level ``__setattr__`` (a typing shim) only calls object's: call that.
            object.__setattr__(self.control, "velocity", vel)
            object.__setattr__(self.robot, "velocity", vel)
            self.space.step(dt)
            if self._hit is not None:
                break
        return StepOutcome(self._hit)


def _static_poly(space: pymunk.Space, prism: Prism, kind: CollisionType) -> pymunk.Poly:
    shape = pymunk.Poly(space.static_body, list(prism.vertices))
    shape.collision_type = kind
    return shape


def drive_model(pose: Pose, action: int, duration: float, config: RobotConfig) -> Pose:
    """The exact differential-drive pose after holding ``action`` for ``duration`` seconds."""
    vl, vr = wheel_speeds(action, config.wheel_speed)
    v = 0.5 * (vl + vr)
    omega = (vr - vl) / config.track
    if abs(omega) < 1e-12:
        return Pose(
            pose.x + v * duration * math.cos(pose.theta),
            pose.y + v * duration * math.sin(pose.theta),
            pose.theta,
        )
    theta = pose.theta + omega * duration
    radius = v / omega
    return Pose(
        pose.x + radius * (math.sin(theta) - math.sin(pose.theta)),
        pose.y - radius * (math.cos(theta) - math.cos(pose.theta)),
        theta,
    )
