"""What a scene is made of: the robot's start pose, the target and the obstacles (top view, m).

A layout is plain data; the physics (:mod:`.world`), the renderer (:mod:`.camera`) and the
scenario generator (:mod:`.scenarios`) all read it. It round-trips through JSON so that the
held-out evaluation set can ship with the package.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

DEFAULT_ARENA = (8.0, 8.0)
"""The walled arena's width and height (m) unless a layout or a scenario config says otherwise:
room enough that, with every shape 2 m from the walls, no wall lies near the robot's way."""


@dataclass(frozen=True, slots=True)
class Pose:
    """A planar pose: position (m) and heading (rad, counter-clockwise from +x)."""

    x: float
    y: float
    theta: float

    @property
    def forward(self) -> tuple[float, float]:
        """Unit vector of the heading."""
        return math.cos(self.theta), math.sin(self.theta)

    @property
    def left(self) -> tuple[float, float]:
        """Unit vector 90° counter-clockwise of the heading."""
        return -math.sin(self.theta), math.cos(self.theta)


@dataclass(frozen=True, slots=True)
class Prism:
    """A vertical prism standing on the floor: a convex polygon (counter-clockwise) and a height.

    ``texture_seed`` picks its surface texture, so the same layout always looks the same.
    """

    vertices: tuple[tuple[float, float], ...]
    height: float
    texture_seed: int = 0

    def __post_init__(self) -> None:
        if len(self.vertices) < 3:
            raise ValueError("a prism needs at least 3 vertices")
        if self.height <= 0.0:
            raise ValueError(f"a prism needs a positive height, got {self.height}")
        if signed_area(self.vertices) <= 0.0:
            raise ValueError("prism vertices must be counter-clockwise")
        if not is_convex(self.vertices):
            raise ValueError("prism polygon must be convex")

    @property
    def array(self) -> NDArray[np.float64]:
        """The vertices as an (n, 2) array."""
        return np.asarray(self.vertices, dtype=np.float64)

    @property
    def centre(self) -> tuple[float, float]:
        """The mean of the vertices (inside, since the polygon is convex)."""
        c = self.array.mean(axis=0)
        return float(c[0]), float(c[1])


@dataclass(frozen=True, slots=True)
class Layout:
    """One episode's scene: robot start pose, target, obstacles and arena size."""

    robot: Pose
    target: Prism
    obstacles: tuple[Prism, ...] = ()
    arena: tuple[float, float] = DEFAULT_ARENA
    scenario: str = "custom"
    name: str = ""
    meta: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict; :meth:`from_json` reads it back."""
        return {
            "name": self.name,
            "scenario": self.scenario,
            "arena": list(self.arena),
            "robot": [self.robot.x, self.robot.y, self.robot.theta],
            "target": _prism_json(self.target),
            "obstacles": [_prism_json(o) for o in self.obstacles],
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Layout:
        """Parse the dict written by :meth:`to_json`."""
        x, y, theta = (float(v) for v in data["robot"])
        arena = tuple(float(v) for v in data.get("arena", DEFAULT_ARENA))
        if len(arena) != 2:
            raise ValueError("arena must be [width, height]")
        return cls(
            robot=Pose(x, y, theta),
            target=_prism_from_json(data["target"]),
            obstacles=tuple(_prism_from_json(o) for o in data.get("obstacles", ())),
            arena=(arena[0], arena[1]),
            scenario=str(data.get("scenario", "custom")),
            name=str(data.get("name", "")),
        )


def _prism_json(p: Prism) -> dict[str, Any]:
    return {
        "vertices": [list(v) for v in p.vertices],
        "height": p.height,
        "texture_seed": p.texture_seed,
    }


def _prism_from_json(data: Mapping[str, Any]) -> Prism:
    verts = tuple((float(v[0]), float(v[1])) for v in data["vertices"])
    return Prism(verts, float(data["height"]), int(data.get("texture_seed", 0)))


def signed_area(vertices: Sequence[tuple[float, float]]) -> float:
    """The shoelace area: positive for counter-clockwise vertices."""
    a = np.asarray(vertices, dtype=np.float64)
    x, y = a[:, 0], a[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def is_convex(vertices: Sequence[tuple[float, float]]) -> bool:
    """True when every turn of a counter-clockwise polygon is a left turn (or straight)."""
    a = np.asarray(vertices, dtype=np.float64)
    e = np.roll(a, -1, axis=0) - a
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    return bool(np.all(cross >= -1e-12))


def box(
    centre: tuple[float, float], size: tuple[float, float], angle: float, height: float, seed: int
) -> Prism:
    """A rectangular prism of ``size`` (along, across) rotated by ``angle`` about its centre."""
    cx, cy = centre
    hw, hd = size[0] / 2.0, size[1] / 2.0
    c, s = math.cos(angle), math.sin(angle)
    corners = ((-hw, -hd), (hw, -hd), (hw, hd), (-hw, hd))
    return Prism(tuple((cx + c * u - s * v, cy + s * u + c * v) for u, v in corners), height, seed)


def regular_prism(
    centre: tuple[float, float], radius: float, sides: int, height: float, seed: int
) -> Prism:
    """A regular ``sides``-gon prism of circumradius ``radius`` (the target is an octagon)."""
    cx, cy = centre
    step = 2.0 * math.pi / sides
    verts = tuple(
        (cx + radius * math.cos(step * (i + 0.5)), cy + radius * math.sin(step * (i + 0.5)))
        for i in range(sides)
    )
    return Prism(verts, height, seed)


def separation(a: Prism, b: Prism) -> float:
    """A lower bound of the distance between two convex polygons (negative when they overlap).

    The largest gap between the polygons' projections onto any edge normal of either: exact for
    face-to-face gaps, smaller than the true distance near corners, so it is safe for clearance
    checks.
    """
    pa, pb = a.array, b.array
    best = -math.inf
    for poly in (pa, pb):
        e = np.roll(poly, -1, axis=0) - poly
        n = np.stack([e[:, 1], -e[:, 0]], axis=1)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        proj_a = pa @ n.T
        proj_b = pb @ n.T
        gap = np.maximum(
            proj_b.min(axis=0) - proj_a.max(axis=0), proj_a.min(axis=0) - proj_b.max(axis=0)
        )
        best = max(best, float(gap.max()))
    return best
