"""The native span of a prism (``PrismProjector``) against the numpy reference, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo_sketch._native import PrismProjector, VisionError
from stereo_sketch.sim.camera import SceneRenderer
from stereo_sketch.sim.layout import Pose
from stereo_sketch.sim.scenarios import generate


def _poses(renderer: SceneRenderer, rng: np.random.Generator, count: int) -> list[Pose]:
    """Half uniform in the arena, half near the target and roughly facing it (cut cases)."""
    w, h = renderer.layout.arena
    tx, ty = renderer.layout.target.centre
    poses = []
    for i in range(count):
        if i % 2:
            x, y = rng.uniform(0.0, w), rng.uniform(0.0, h)
            theta = rng.uniform(-math.pi, math.pi)
        else:
            d, a = rng.uniform(0.05, 3.0), rng.uniform(-math.pi, math.pi)
            x, y = tx + d * math.cos(a), ty + d * math.sin(a)
            theta = math.atan2(ty - y, tx - x) + rng.normal(0.0, 0.6)
        poses.append(Pose(float(x), float(y), float(theta)))
    return poses


def test_the_native_span_equals_the_numpy_reference_for_the_target_and_every_obstacle() -> None:
    rng = np.random.default_rng(3)
    seen = cut = 0
    for _ in range(8):
        renderer = SceneRenderer(generate("paper", rng))
        corners, heights = renderer._obstacle_corners
        prisms = [(renderer._target_verts, renderer.prisms[0].height)]
        prisms += [(corners[j], float(heights[j])) for j in range(len(corners))]
        for pose in _poses(renderer, rng, 60):
            for camera in (0, 1):
                for verts, height in prisms:
                    native = renderer._prism_columns(pose, camera, verts, height)
                    reference = renderer._prism_columns_numpy(pose, camera, verts, height)
                    assert (native is None) == (reference is None), (pose, camera)
                    if native is None or reference is None:
                        continue
                    seen += 1
                    cut += native[0] == 0.0 or native[1] == 256.0
                    assert native == pytest.approx(reference, abs=1e-9)
    # The cases include spans in view and spans cut by the image's edges.
    assert seen > 200 and cut > 20


def test_a_renderer_without_native_code_uses_the_numpy_span() -> None:
    layout = generate("paper", np.random.default_rng(5))
    native, plain = SceneRenderer(layout), SceneRenderer(layout, native=False)
    pose = layout.robot
    for camera in (0, 1):
        assert native.target_columns(pose, camera) == pytest.approx(
            plain.target_columns(pose, camera), abs=1e-9
        )


def _projector() -> PrismProjector:
    return PrismProjector(221.7, ((128.0, 120.0), (128.0, 120.0)), 256.0, 240.0, 0.17, 0.6, 0.01)


def test_a_box_ahead_is_seen_and_one_behind_is_not() -> None:
    box = np.array([[1.9, -0.1], [2.1, -0.1], [2.1, 0.1], [1.9, 0.1]])
    span = _projector().columns(0, box, 1.0, (0.0, 0.0), (1.0, 0.0))
    assert span is not None and span[0] < 128.0 < span[1]
    assert _projector().columns(1, -box, 1.0, (0.0, 0.0), (1.0, 0.0)) is None


@pytest.mark.parametrize(
    ("corners", "camera", "match"),
    [
        (np.zeros((4, 2), np.float32), 0, "dtype float64"),
        (np.zeros((4, 3)), 0, r"shape \(n, 2\)"),
        (np.zeros(8), 0, r"shape \(n, 2\)"),
        (np.asfortranarray(np.zeros((4, 2))), 0, "C-contiguous"),
        (np.full((4, 2), np.nan), 0, "finite"),
        (np.zeros((4, 2)), 2, "0 \\(left\\) or 1 \\(right\\)"),
        ([[0.0, 0.0]] * 4, 0, "numpy.ndarray"),
    ],
)
def test_bad_corners_or_camera_are_a_clear_error(corners: object, camera: int, match: str) -> None:
    with pytest.raises(VisionError, match=match):
        _projector().columns(camera, corners, 1.0, (0.0, 0.0), (1.0, 0.0))  # type: ignore[arg-type]


def test_a_bad_camera_description_is_a_clear_error() -> None:
    with pytest.raises(VisionError, match="focal: expected a finite number > 0"):
        PrismProjector(0.0, ((128.0, 120.0), (128.0, 120.0)), 256.0, 240.0, 0.17, 0.6, 0.01)
    with pytest.raises(VisionError, match="near"):
        PrismProjector(221.7, ((128.0, 120.0), (128.0, 120.0)), 256.0, 240.0, 0.17, 0.6, math.inf)
