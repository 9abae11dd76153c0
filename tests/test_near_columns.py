"""The target's position near the goal: the oracle's centre column is the midpoint of the
columns its projection spans, exact (``sim/oracle.py``, ``SceneRenderer.target_columns``), the
quantity the vision measures; the vision's columns reach the target's silhouette at near range
(``occlusion/near.rs``), so that its column is neither biased nor scattered against the oracle's
where the goal is decided."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stereo_sketch.sim.camera import CameraConfig, SceneRenderer
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose, regular_prism
from stereo_sketch.sim.oracle import stereo_status
from stereo_sketch.status_config import StatusConfig

STOP = 4  # both wheels stop


def _layout(distance: float, bearing_deg: float) -> Layout:
    """The 0.12 m target ``distance`` m ahead of the rig, ``bearing_deg`` to its left (the robot
    0.2 m behind the rig)."""
    b = math.radians(bearing_deg)
    centre = (2.2 + distance * math.cos(b), 2.0 + distance * math.sin(b))
    return Layout(Pose(2.0, 2.0, 0.0), regular_prism(centre, 0.12, 8, 1.2, 1), ())


def _columns(
    distances: tuple[float, ...], bearings: tuple[float, ...]
) -> list[tuple[float, float]]:
    """(oracle's centre column, vision's column) in px of each image, at the third frame of a
    standing robot before the target of :func:`_layout` at each distance and bearing."""
    env = StereoSketchEnv(obs_mode="vision")
    out = []
    for distance in distances:
        for bearing in bearings:
            _, info = env.reset(seed=0, options={"layout": _layout(distance, bearing)})
            for _ in range(2):
                _, _, _, _, info = env.step(STOP)
            vision = env.last_vision
            assert vision is not None
            for side in ("left", "right"):
                measure = info[side].measure
                fraction = getattr(vision, side).position_fraction
                assert measure is not None and fraction is not None, (distance, bearing, side)
                out.append((measure.centre_column, fraction * 256.0))
    return out


def test_the_oracle_centre_is_the_midpoint_of_the_projected_columns() -> None:
    layout = _layout(0.7, 0.0)
    camera = CameraConfig()
    renderer = SceneRenderer(layout, camera)
    geometry = renderer.geometry(layout.robot)
    full = renderer.render(layout.robot, np.random.default_rng(0))
    _, *statuses = stereo_status(*geometry, camera, StatusConfig())
    for side, g, image, status in zip(
        ("left", "right"), geometry, (full.left, full.right), statuses, strict=True
    ):
        span = g.target_columns()
        assert span is not None
        # The exact span: what a full-resolution render's target mask covers, to a pixel.
        mask = np.isfinite(image.geometry.target_depth).any(axis=0)
        cols = np.nonzero(mask)[0]
        assert abs(span[0] - cols.min()) <= 1.0 and abs(span[1] - (cols.max() + 1)) <= 1.0, side
        # The sparse grid's midpoint is within its half stride (2 px) of it.
        sampled = g.columns[np.isfinite(g.target_depth).any(axis=0)]
        mid = 0.5 * (float(sampled.min()) - 1.5 + float(sampled.max()) + 2.5)
        measure = status.measure
        assert measure is not None
        assert measure.centre_column == pytest.approx(0.5 * (span[0] + span[1]), abs=1e-9)
        assert abs(measure.centre_column - mid) <= 2.0, side
        weighted = np.isfinite(g.target_depth).sum(axis=0) @ (g.columns + 0.5)
        weighted /= np.isfinite(g.target_depth).sum()
        # Beside the optical axis the pixel-weighted mean lies inward of the midpoint by a few
        # pixels: the bias the vision's columns showed against it.
        sign = 1.0 if measure.centre_column >= 128.0 else -1.0
        assert sign * (measure.centre_column - weighted) >= 2.0, (side, mid, weighted)


def test_near_target_columns_are_not_biased_outward() -> None:
    # Poses where the goal is decided: 0.55-1.0 m, within 12 degrees of the axis. The median
    # outward offset of the vision's column from the oracle's is within 1.5 px (against the
    # pixel-weighted mean column the same images gave +2.1 px, experiments/closed_loop_accuracy.py's
    # "outward column" row +2.6 to +6).
    outward = [
        (1.0 if truth >= 128.0 else -1.0) * (seen - truth)
        for truth, seen in _columns((0.55, 0.7, 0.85, 1.0), (-12.0, -6.0, 0.0, 6.0, 12.0))
    ]
    assert abs(float(np.median(outward))) <= 1.5, sorted(outward)


def test_near_target_columns_reach_the_silhouette() -> None:
    # 0.5-0.7 m ahead within 5 degrees (disparities 60-95 px), where the goal is decided and
    # the octagon's flanks lie 20-25 % deeper than its front: the run of columns at its
    # disparity stopped short of them unevenly (|error| median 3.3-4.9 px, p90 up to 9 px along
    # the policy's trajectories, experiments/false_goals.py). Widened to the silhouette, the
    # column is within 3 px of the oracle's in every image here. (Not yet at 10 degrees and
    # 0.45-0.55 m, the target beside the image's edge: 10-17 px there, docs/vision-accuracy.md.)
    errors = [
        abs(seen - truth) for truth, seen in _columns((0.5, 0.55, 0.6, 0.7), (-5.0, 0.0, 5.0))
    ]
    e = np.array(errors)
    assert float(np.median(e)) <= 1.5, sorted(errors)
    assert float(e.max()) <= 3.0, sorted(errors)
