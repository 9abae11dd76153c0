"""The stereo camera rig's geometry, shared by the vision, the simulator's oracle and renderer,
and the robot (paper §5.2).

Two parallel cameras, baseline 0.17 m, 0.6 m above the floor, tilted 10° down, 60° horizontal
field of view at 256 × 240 px, so f = 128 / tan 30° ≈ 221.7 px and a point at depth Z has
disparity f·B/Z ≈ 37.7 px·m / Z. Camera frame: x right, y down, z along the optical axis; pixel
(u, v) covers [u, u+1) × [v, v+1) and its ray goes through its centre.

This module needs only numpy: importing it does not load the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.config_types import check_types

LEFT = 0
"""Camera index of the left camera."""
RIGHT = 1
"""Camera index of the right camera."""


class PlanarPose(Protocol):
    """What the rig needs of a robot pose (the simulator's ``Pose`` is one): the position (m)
    and the heading's unit vectors in the top view."""

    @property
    def x(self) -> float:
        """Position along the room's x axis (m)."""

    @property
    def y(self) -> float:
        """Position along the room's y axis (m)."""

    @property
    def forward(self) -> tuple[float, float]:
        """Unit vector of the heading."""

    @property
    def left(self) -> tuple[float, float]:
        """Unit vector 90° counter-clockwise of the heading."""


@dataclass(frozen=True, slots=True)
class CameraConfig:
    """The rig's geometry.

    Attributes:
        width, height: image size (px).
        hfov_deg: horizontal field of view (degrees).
        baseline: distance between the two optical centres (m).
        mount_height: height of the optical centres above the floor (m).
        tilt_deg: downward tilt of both optical axes (degrees).
        mount_forward: how far ahead of the wheel axle the rig sits (m); at the footprint's
            front edge by default, so the robot sees a target right in front of it.
        right_vertical_offset_px: the right camera's principal point lies this many pixels
            lower (rough calibration); 0 is a perfectly rectified pair.
    """

    width: int = 256
    height: int = 240
    hfov_deg: float = 60.0
    baseline: float = 0.17
    mount_height: float = 0.6
    tilt_deg: float = 10.0
    mount_forward: float = 0.20
    right_vertical_offset_px: float = 0.0

    def __post_init__(self) -> None:
        check_types(self)
        if self.width < 16 or self.height < 16:
            raise ValueError(
                f"CameraConfig.width and height must be >= 16, got {self.width} x {self.height}"
            )
        if not 0.0 < self.hfov_deg < 170.0:
            raise ValueError(f"hfov_deg must be in (0, 170), got {self.hfov_deg}")
        if self.baseline <= 0.0:
            raise ValueError(f"CameraConfig.baseline must be > 0, got {self.baseline}")
        if self.mount_height <= 0.0:
            raise ValueError(f"CameraConfig.mount_height must be > 0, got {self.mount_height}")

    @property
    def focal(self) -> float:
        """Focal length in pixels: (width / 2) / tan(hfov / 2)."""
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    def principal_point(self, camera: int) -> tuple[float, float]:
        """(cx, cy) of a camera in continuous pixel coordinates."""
        dy = self.right_vertical_offset_px if camera == RIGHT else 0.0
        return self.width / 2.0, self.height / 2.0 + dy

    def disparity(self, depth: float) -> float:
        """The disparity f·B/Z (px) of a point at depth ``depth`` (m)."""
        return self.focal * self.baseline / depth

    def centres(self, pose: PlanarPose) -> NDArray[np.float64]:
        """(2, 2): top-view positions of the left and right optical centres for a robot pose."""
        return np.array(self.centre_points(pose))

    def centre_points(self, pose: PlanarPose) -> tuple[tuple[float, float], tuple[float, float]]:
        """:meth:`centres` as Python floats (the same values): the per-step code that reads a
        few of them would spend more on building and indexing the array than on the sums."""
        fx, fy = pose.forward
        lx, ly = pose.left
        mx, my = pose.x + self.mount_forward * fx, pose.y + self.mount_forward * fy
        half = self.baseline / 2.0
        return (mx + half * lx, my + half * ly), (mx - half * lx, my - half * ly)

    def to_camera(
        self, pose: PlanarPose, camera: int, point: tuple[float, float, float]
    ) -> tuple[float, float, float]:
        """A world point (x, y, z) in a camera's frame (x right, y down, z optical axis)."""
        cx, cy = self.centres(pose)[camera]
        rx, ry, up = point[0] - cx, point[1] - cy, point[2] - self.mount_height
        fx, fy = pose.forward
        fwd = rx * fx + ry * fy
        right = rx * fy - ry * fx
        a = math.radians(self.tilt_deg)
        z_c = math.cos(a) * fwd - math.sin(a) * up
        y_c = -(math.sin(a) * fwd + math.cos(a) * up)
        return right, y_c, z_c

    def project(
        self, pose: PlanarPose, camera: int, point: tuple[float, float, float]
    ) -> tuple[float, float]:
        """Continuous pixel coordinates (u, v) of a world point; it lies in pixel floor(u, v)."""
        x, y, z = self.to_camera(pose, camera, point)
        if z <= 0.0:
            raise ValueError("point is behind the camera")
        cx, cy = self.principal_point(camera)
        return cx + self.focal * x / z, cy + self.focal * y / z
