"""The class thresholds that turn target measurements into a per-image status (paper §4.2).

One config, shared by the ground-truth oracle of the simulator and by the vision pipeline, so
that both put the same measurement into the same class. The measurements themselves differ
(the oracle counts pixels of id buffers; the vision counts matched grid cells), the cut points
do not.
"""

from __future__ import annotations

from dataclasses import dataclass

from stereo_sketch.config_types import check_types
from stereo_sketch.states import Appearance, Disparity, Position

POSITION_BAND = 0.012
"""The default :attr:`StatusConfig.position_band` (named, for the configs that set it)."""


@dataclass(frozen=True, slots=True)
class StatusConfig:
    """Cut points of the appearance, position and disparity classes.

    Attributes:
        no_occlusion_min_visible: a target with at least this visible fraction of its
            unoccluded projection is *not occluded*. Larger is stricter: small bites by an
            obstacle already count as an occlusion.
        complete_max_visible: a target with at most this visible fraction is *completely
            occluded*. Larger calls more nearly hidden targets complete.
        left_max: the target centre is in the *left* part of the image when its column is below
            this fraction of the image width. The paper names three parts without sizes; 0.4
            (a centre band of 20 %) rather than thirds, because the goal of Table 1 (right part
            of the left image, left part of the right image) needs the disparity to exceed
            ``(right_min - left_max) * width``: with thirds that is 85 px, a depth of 0.44 m and
            a heading window of about ±4°; with 0.4/0.6 it is 51 px (0.73 m), and the goal
            covers 24.6 % of a grid of poses in front of the target instead of 6.7 %
            (``experiments/goal_region.py [--left-max 0.33333]``, 2026-12-20, commit 1ef3699).
        right_min: ... and in the *right* part when it is at or above this fraction.
        far_max_px: a disparity (fine pixels) below this is *far*. With f = 221.7 px and
            B = 0.17 m, 20 px is a depth of 1.88 m.
        near_min_px: a disparity at or above this is *near*; 60 px is a depth of 0.63 m,
            where the goal becomes reachable (above), so that *near* does not lump together
            targets close enough to reach with targets a metre away (an aliasing that made
            the learned policy turn back and forth at 0.9 m instead of driving on).
            Between the two is *middle*.
        position_band: hysteresis of the position class, a fraction of the image width: a
            centre within this of a cut point that it crossed since the previous frame keeps
            the previous class (:meth:`position`; the native ``position_after`` is the same
            rule). Both the oracle and the vision apply it frame to frame within an episode, so
            it is part of the definition, not a delay: a class changes in the frame its
            measurement is clearly past the cut point. 0.012 is 3 px of a 256-px image, the
            size of the vision's column error where the goal is decided (half of the
            vision-mode false goals from easy starts were a column 1–4 px across a cut point,
            docs/vision-accuracy.md). 0 turns it off.
    """

    no_occlusion_min_visible: float = 0.95
    complete_max_visible: float = 0.05
    left_max: float = 0.4
    right_min: float = 0.6
    far_max_px: float = 20.0
    near_min_px: float = 60.0
    position_band: float = POSITION_BAND

    def __post_init__(self) -> None:
        check_types(self)
        if not 0.0 <= self.complete_max_visible < self.no_occlusion_min_visible <= 1.0:
            raise ValueError(
                "need 0 <= complete_max_visible < no_occlusion_min_visible <= 1, got "
                f"{self.complete_max_visible} and {self.no_occlusion_min_visible}"
            )
        if not 0.0 < self.left_max <= self.right_min < 1.0:
            raise ValueError(
                f"need 0 < left_max <= right_min < 1, got {self.left_max}, {self.right_min}"
            )
        if not 0.0 <= self.position_band <= min(self.left_max, 1.0 - self.right_min):
            raise ValueError(
                "need 0 <= position_band <= left_max and <= 1 - right_min, got "
                f"{self.position_band}"
            )
        if not 0.0 < self.far_max_px <= self.near_min_px:
            raise ValueError(
                f"need 0 < far_max_px <= near_min_px, got {self.far_max_px}, {self.near_min_px}"
            )

    def appearance(
        self, visible_fraction: float, hidden_left: float, hidden_right: float
    ) -> Appearance:
        """The appearance class of a target seen with ``visible_fraction`` of it unhidden.

        ``hidden_left`` and ``hidden_right`` weigh the evidence (any unit) for each side; the
        larger names a partial occlusion, and an exact tie counts as left. The oracle passes how
        far the occluder reaches past the target's columns on each side (so a low obstacle
        hiding the whole bottom is named by the way it extends), or, with no obstacle to
        measure, the hidden pixels left and right of the target's centre column.
        """
        if visible_fraction >= self.no_occlusion_min_visible:
            return Appearance.NO_OCCLUSION
        if visible_fraction <= self.complete_max_visible:
            return Appearance.COMPLETELY_OCCLUDED
        if hidden_right > hidden_left:
            return Appearance.RIGHT_OCCLUDED
        return Appearance.LEFT_OCCLUDED

    def position(
        self, centre_column: float, image_width: int, previous: Position | None = None
    ) -> Position:
        """The position class of a target whose centre lies at ``centre_column`` (pixels).

        With the ``previous`` frame's class, a centre within ``position_band`` of the width of a
        cut point it crossed keeps that class: the column is moved back towards it by the band
        and classed again (a jump of two classes that ends in the band stops in the middle).
        """
        now = self._position(centre_column / image_width)
        if previous is None or previous == now:
            return now
        back = -self.position_band if now > previous else self.position_band
        return self._position(centre_column / image_width + back)

    def _position(self, fraction: float) -> Position:
        if fraction < self.left_max:
            return Position.LEFT
        if fraction >= self.right_min:
            return Position.RIGHT
        return Position.CENTRE

    def disparity(self, disparity_px: float) -> Disparity:
        """The disparity class of a target at ``disparity_px`` fine pixels (f·B/Z)."""
        if disparity_px >= self.near_min_px:
            return Disparity.NEAR
        if disparity_px < self.far_max_px:
            return Disparity.FAR
        return Disparity.MIDDLE
