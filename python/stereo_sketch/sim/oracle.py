"""Ground-truth target status of each image, read off the renderer's id and depth buffers.

The oracle measures what the vision pipeline estimates, on the same classes
(:class:`~stereo_sketch.status_config.StatusConfig`):

- the target's *unoccluded projection* is where its own depth buffer is finite, and the part of
  it that the id buffer shows as the target is *visible*; their ratio is the visible fraction;
- the *side* of a partial occlusion is the side its occluder (the obstacle that hides most of
  the hidden pixels) reaches farther past the projection's columns, in the image: an obstacle
  over the target's left half reaches past its left edge, and a low obstacle hiding a strip
  across the whole bottom is named by the way it extends, which is what the images show and
  what tells a robot the short way round. (Counting hidden pixels left and right of the
  centre column instead decides a bottom strip by a few pixels of the target's lean in the
  tilted cameras.) Without an obstacle id among the hidden pixels the counts decide;
- the *position* is the midpoint of the columns that the projection (its in-image part) spans,
  exact (the renderer's :meth:`~stereo_sketch.sim.camera.SceneRenderer.target_columns`; the
  sparse grid alone places each edge only to within half its stride, ±2 px, in a goal window
  about 18 px wide), in the classes of :class:`StatusConfig`, with the hysteresis of
  ``position_band`` against the episode's previous frame (the vision applies both too): the
  first and last column the target covers, which is what the vision measures (the run of
  columns that match at the target's disparity, widened to its silhouette). The
  pixel-weighted mean column it replaces lies 3–5 px inward of that midpoint for a near target
  beside the optical axis (where the goal is decided), and the vision's columns, right about
  the midpoint, read as an outward bias there (docs/vision-accuracy.md);
- the *disparity* is the mean of f·B/Z over the target's own surface (its unoccluded
  projection), so a completely occluded target still has one;
- when no pixel of the projection is in the image the target is *lost*, into the side where the
  camera-frame x of its centre points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.rig import CameraConfig
from stereo_sketch.sim.camera import ID_FIRST_OBSTACLE, ID_TARGET, Geometry
from stereo_sketch.states import ImageStatus, Side, StereoState
from stereo_sketch.status_config import StatusConfig


@dataclass(frozen=True, slots=True)
class TargetMeasure:
    """The numbers behind a seen status (pixel counts are on the buffers' sampling).

    Attributes:
        projected: samples of the unoccluded projection inside the image.
        visible: samples of it where the target is the nearest surface.
        hidden_left, hidden_right: hidden samples left and right of the centre column.
        occluder_reach: for a partly occluded target, how far (px) the occluder's columns
            reach past the projection's first and last column, left and right (negative when
            it stops short); None when the target is not partly occluded or no obstacle hides
            it.
        centre_column: midpoint (full-resolution px) of the columns the projection spans.
        depth: f·B / disparity_px, the harmonic mean depth of the target's surface (m).
        disparity_px: the mean disparity f·B/Z over the target's surface.
    """

    projected: int
    visible: int
    hidden_left: int
    hidden_right: int
    centre_column: float
    depth: float
    disparity_px: float
    occluder_reach: tuple[float, float] | None = None

    @property
    def visible_fraction(self) -> float:
        """visible / projected."""
        return self.visible / self.projected


@dataclass(frozen=True, slots=True)
class OracleStatus:
    """One image's true status and, when the target is in view, its measurements."""

    status: ImageStatus
    measure: TargetMeasure | None


def image_status(
    geometry: Geometry,
    camera: CameraConfig,
    config: StatusConfig,
    previous: ImageStatus | None = None,
) -> OracleStatus:
    """The true status of one image from its ground-truth buffers; ``previous`` (this image's
    status in the episode's previous frame) gives the position its hysteresis
    (:meth:`StatusConfig.position`), as the vision's previous frame does."""
    mask = np.isfinite(geometry.target_depth)
    per_column = mask.sum(axis=0)
    projected = int(per_column.sum())
    if projected == 0:
        side = Side.LEFT if geometry.target_x < 0.0 else Side.RIGHT
        return OracleStatus(ImageStatus.lost_into(side), None)
    centres = geometry.columns + 0.5
    centre = _span_midpoint(geometry, per_column)
    span = geometry.target_columns()
    if span is not None:
        centre = 0.5 * (span[0] + span[1])
    hidden = mask & (geometry.ids != ID_TARGET)
    hidden_per_column = hidden.sum(axis=0)
    hidden_left = int(hidden_per_column[centres < centre].sum())
    hidden_right = int(hidden_per_column[centres > centre].sum())
    visible = projected - int(hidden_per_column.sum())
    # Only a partial occlusion needs a side (and the occluder's columns cost a projection).
    partial = config.complete_max_visible < visible / projected < config.no_occlusion_min_visible
    reach = _occluder_reach(geometry, hidden, per_column) if partial else None
    # A camera touching the target would see depth 0; 1 mm keeps the disparity finite.
    depth_m = np.maximum(geometry.target_depth[mask], 1e-3)
    inverse = float(np.mean(1.0 / depth_m, dtype=np.float64))
    disparity = camera.focal * camera.baseline * inverse
    depth = 1.0 / inverse
    measure = TargetMeasure(
        projected, visible, hidden_left, hidden_right, centre, depth, disparity, reach
    )
    sides = reach if reach is not None else (hidden_left, hidden_right)
    status = ImageStatus.seen(
        config.appearance(measure.visible_fraction, *sides),
        config.position(centre, camera.width, None if previous is None else previous.position),
        config.disparity(disparity),
    )
    return OracleStatus(status, measure)


def _span_midpoint(geometry: Geometry, per_column: NDArray[np.int64]) -> float:
    """The midpoint (px) of the columns the projection covers; a sample stands for the pixel
    columns half a stride either side of it."""
    cols = geometry.columns[per_column > 0]
    half = _half_stride(geometry)
    return 0.5 * ((float(cols.min()) + 0.5 - half) + (float(cols.max()) + 0.5 + half))


def _half_stride(geometry: Geometry) -> float:
    """Half the spacing (px) of the buffers' sampled columns (0.5 at full resolution)."""
    c = geometry.columns
    return 0.5 * float(c[1] - c[0]) if len(c) > 1 else 0.5


def _occluder_reach(
    geometry: Geometry, hidden: NDArray[np.bool_], per_column: NDArray[np.int64]
) -> tuple[float, float] | None:
    """(left, right) reach of the main occluder past the projection's columns, or None."""
    ids = geometry.ids[hidden]
    ids = ids[ids >= ID_FIRST_OBSTACLE]
    if ids.size == 0:
        return None
    columns = geometry.obstacle_columns(int(np.bincount(ids).argmax()) - ID_FIRST_OBSTACLE)
    if columns is None:
        return None
    first, last = columns
    cols = geometry.columns[per_column > 0]
    # A sample stands for the pixel columns around it: half a stride either way.
    half = _half_stride(geometry)
    t_first, t_last = float(cols.min()) + 0.5 - half, float(cols.max()) + 0.5 + half
    return t_first - float(first), float(last) - t_last


def stereo_status(
    left: Geometry,
    right: Geometry,
    camera: CameraConfig,
    config: StatusConfig,
    previous: StereoState | None = None,
) -> tuple[StereoState, OracleStatus, OracleStatus]:
    """The true stereo state and both images' statuses (``previous``: the episode's previous
    state, for the position's hysteresis; None on its first frame)."""
    ls = image_status(left, camera, config, None if previous is None else previous.left)
    rs = image_status(right, camera, config, None if previous is None else previous.right)
    return StereoState(ls.status, rs.status), ls, rs
