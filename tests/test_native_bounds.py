"""Regression tests of issue 16, items 2, 7 and 8 (the native part): bounds on the pipeline's
boxes, hints, odometry and image sizes in image terms, and errors that name their argument."""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
import pytest

import stereo_sketch._native as native
from stereo_sketch._native import MotionConfig, StereoConfig, VisionError, VisualPipeline
from tests.native_fuzz_worker import scene

W, H = 256, 240


def pair(w: int = W, h: int = H, pan: int = 0) -> tuple[np.ndarray, np.ndarray]:
    return scene(h, w, 0, 100, 21, pan), scene(h, w, -1, 100, 21, pan)


# --------------------------------------------------------------------------------------------
# Item 2: boxes and hints in image terms
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("d", [1e10, 1e6, 257.0, -1.0, math.nan, math.inf])
@pytest.mark.parametrize("side", ["left", "right"])
def test_a_disparity_hint_beyond_the_image_width_is_refused(side: str, d: float) -> None:
    """Before, 1e10 was accepted and every step then took time growing with it (never
    returning past ~1e12)."""
    p: Any = VisualPipeline()  # Any: the keyword arguments are built from `side`
    box = (100.0, 0.0, 170.0, 150.0)
    kw: dict[str, Any] = {side: box, f"{side}_disparity_px": d}
    with pytest.raises(VisionError, match=f"{side}_disparity_px = .*0..=256"):
        p.reset(**kw)
    p.reset(**{side: box, f"{side}_disparity_px": 256.0})  # the edge is in
    assert p.step(*pair()).frame == 1


@pytest.mark.parametrize(
    "box",
    [
        (-1e20, -1e20, 1e20, 1e20),
        (-0.5, 0.0, 100.0, 100.0),
        (0.0, -0.5, 100.0, 100.0),
        (0.0, 0.0, 256.5, 100.0),
        (0.0, 0.0, 100.0, 240.5),
        (50.0, 0.0, 50.0, 100.0),
        (50.0, 0.0, 50.5, 100.0),
        (0.0, 0.0, 5e-324, 5e-324),  # found by the fuzz test: no area left in cells
        (60.0, 0.0, 50.0, 100.0),
        (0.0, math.nan, 100.0, 100.0),
        (0.0, 0.0, math.inf, 100.0),
        (300.0, 0.0, 400.0, 100.0),
    ],
)
@pytest.mark.parametrize("side", ["left", "right"])
def test_a_box_not_within_the_image_is_refused(
    side: str, box: tuple[float, float, float, float]
) -> None:
    """Before, (-1e20, -1e20, 1e20, 1e20) was accepted and every step from the third failed with
    an internal CellBox message."""
    p: Any = VisualPipeline()
    with pytest.raises(VisionError, match=rf"invalid argument: {side} = .*within the 256x240"):
        p.reset(**{side: box})
    with pytest.raises(VisionError, match="reset"):
        p.step(*pair())  # nothing was selected


def test_the_whole_image_is_a_valid_box_and_tracks_for_many_frames() -> None:
    p = VisualPipeline()
    p.reset((0.0, 0.0, 256.0, 240.0), (0.0, 0.0, 256.0, 240.0), left_disparity_px=0.0)
    for k in range(5):
        assert p.step(*pair(pan=2 * k), ego_shift_px=2.0).frame == k + 1


# --------------------------------------------------------------------------------------------
# Item 8's bound: one constant, inclusive everywhere
# --------------------------------------------------------------------------------------------


def test_an_ego_shift_of_4096_is_taken_on_every_frame_and_beyond_it_is_refused() -> None:
    """Before, ±4096 passed the step's check, then the motion matcher refused it on frame 2
    ("beyond ±4096")."""
    p = VisualPipeline()
    p.reset()
    left, right = pair()
    for e in (4096.0, -4096.0, 4096.0):
        p.step(left, right, ego_shift_px=e)
    assert p.frame == 3
    for e in (4096.5, -4096.5, math.nan, 1e300):
        with pytest.raises(VisionError, match=r"ego_shift_px = .*±4096"):
            p.step(left, right, ego_shift_px=e)
    for m in ((10.5, 0.0), (0.0, -math.inf)):
        with pytest.raises(VisionError, match=r"ego_step_m = .*±10 m"):
            p.step(left, right, ego_step_m=m)
    p.step(left, right, ego_step_m=(10.0, -10.0))
    assert p.frame == 4
    # The motion matcher's own bound is the same, inclusive.
    mm = native.MotionMatcher()
    mm.match(left, left, predicted=np.full((10, 16, 2), 4096.0))
    with pytest.raises(VisionError, match="4096"):
        mm.match(left, left, predicted=np.full((10, 16, 2), 4096.5))


# --------------------------------------------------------------------------------------------
# Item 7: images of the configured size only
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("shape_left", "shape_right", "named", "size"),
    [
        ((480, 512), (480, 512), "left", "512x480"),
        ((1, 1), (1, 1), "left", "1x1"),
        ((H, W), (1, 1), "right", "1x1"),
        ((H, W), (H, W + 16), "right", "272x240"),
        ((H + 16, W), (H, W), "left", "256x256"),
    ],
)
def test_images_that_are_not_the_configured_size_are_refused(
    shape_left: tuple[int, int], shape_right: tuple[int, int], named: str, size: str
) -> None:
    """Before, a 512x480 pair (or 1x1 after it) was taken as it came, on the first frame."""
    p = VisualPipeline()
    p.reset()
    left, right = np.zeros(shape_left, np.uint8), np.zeros(shape_right, np.uint8)
    with pytest.raises(
        VisionError, match=rf"{named} is {size} but .*image_width x image_height is 256x240"
    ):
        p.step(left, right)
    assert p.frame == 0
    assert p.step(*pair()).frame == 1


def test_a_pipeline_configured_for_another_size_takes_only_that_size() -> None:
    p = VisualPipeline(image_width=512, image_height=480)
    p.reset((0.0, 0.0, 512.0, 480.0), None, left_disparity_px=512.0)
    assert p.step(*pair(512, 480)).frame == 1
    with pytest.raises(VisionError, match=r"left is 256x240 but .* is 512x480"):
        p.step(*pair())
    with pytest.raises(VisionError, match="image_width = 0"):
        VisualPipeline(image_width=0)
    with pytest.raises(VisionError, match=r"image_width x image_height\) is 200x240 .* fine level"):
        VisualPipeline(image_width=200)
    with pytest.raises(VisionError, match="image_height = -1"):
        VisualPipeline(image_height=-1)


# --------------------------------------------------------------------------------------------
# Item 8: every argument's error names it
# --------------------------------------------------------------------------------------------

STEREO_FIELDS = [
    "coarse_cols", "coarse_rows", "coarse_block", "coarse_search_w", "coarse_search_h",
    "fine_cols", "fine_rows", "fine_block", "fine_search_w", "fine_search_h",
    "min_texture", "uniqueness", "lr_tolerance", "subpixel", "parallel", "kernel",
]  # fmt: skip
MOTION_FIELDS = [
    "cols", "rows", "block", "search_w", "search_h", "min_texture", "uniqueness", "parallel",
    "kernel",
]  # fmt: skip
PIPELINE_FIELDS = [
    "left_max", "right_min", "far_max_px", "near_min_px", "no_occlusion_min_visible",
    "complete_max_visible", "stereo_sad_ratio", "motion_sad_ratio", "max_occluded_frames",
    "depth_gate_px", "max_global_shift_px", "image_width", "image_height", "rig",
    "stereo", "motion",
]  # fmt: skip
WRONG = [None, "x", [1]]


@pytest.mark.parametrize("value", WRONG, ids=repr)
@pytest.mark.parametrize(
    ("cls", "field"),
    [(StereoConfig, f) for f in STEREO_FIELDS]
    + [(MotionConfig, f) for f in MOTION_FIELDS]
    + [(VisualPipeline, f) for f in PIPELINE_FIELDS],
)
def test_a_value_of_the_wrong_type_is_an_error_naming_the_field(
    cls: type, field: str, value: Any
) -> None:
    """Before, ``StereoConfig(kernel=None)`` raised TypeError "'None' is not an instance of
    'str'"."""
    if value is None and field in ("rig", "stereo", "motion"):
        value = 3  # None is these fields' default
    if field == "kernel" and value == "x":
        shown = re.escape('"x" (must be')  # a str, of the wrong value
    else:
        shown = re.escape(f"{value!r} (expected")
    with pytest.raises(VisionError, match=rf"invalid config: {field} = {shown}"):
        cls(**{field: value})


@pytest.mark.parametrize("field", STEREO_FIELDS)
def test_assigning_a_config_field_is_checked_and_names_it(field: str) -> None:
    c = StereoConfig()
    before = repr(c)
    with pytest.raises(VisionError, match=rf"{field} = "):
        setattr(c, field, None)
    assert repr(c) == before
    with pytest.raises(AttributeError, match="no field"):
        c.nonsense = 1  # type: ignore[attr-defined]


def test_an_assignment_out_of_range_is_refused_and_a_valid_one_taken() -> None:
    c = StereoConfig()
    with pytest.raises(VisionError, match=r"coarse_cols = 0 .*1..=1024"):
        c.coarse_cols = 0
    with pytest.raises(VisionError, match=r"coarse_search_h = 8 .*coarse_block"):
        c.coarse_search_h = 8
    with pytest.raises(VisionError, match="uniqueness = 2"):
        c.uniqueness = 2.0
    assert c == StereoConfig()
    c.kernel = "scalar"
    c.fine_search_w = 40
    assert c == StereoConfig(kernel="scalar", fine_search_w=40)
    m = MotionConfig()
    with pytest.raises(VisionError, match="search_w = 8"):
        m.search_w = 8
    m.search_w = 48
    assert m.search_w == 48


def test_the_level_fields_are_named_as_the_config_spells_them() -> None:
    with pytest.raises(VisionError, match=r"invalid config: fine_rows = 0"):
        StereoConfig(fine_rows=0)
    with pytest.raises(VisionError, match=r"coarse_search_w = 8 .*coarse_block"):
        StereoConfig(coarse_search_w=8)
    with pytest.raises(VisionError, match=r"fine_cols = 2000"):
        StereoConfig(fine_cols=2000)
    with pytest.raises(
        VisionError, match=r"fine_cols = 1180591620717411303424 \(expected a 64-bit"
    ):
        StereoConfig(fine_cols=2**70)


@pytest.mark.parametrize(
    ("call", "named"),
    [
        (lambda p, a, b: p.reset((1.0, 2.0, 3.0)), "left"),
        (lambda p, a, b: p.reset(None, "box"), "right"),
        (
            lambda p, a, b: p.reset((0.0, 0.0, 9.0, 9.0), left_disparity_px="near"),
            "left_disparity_px",
        ),
        (
            lambda p, a, b: p.reset(None, (0.0, 0.0, 9.0, 9.0), right_disparity_px=[1]),
            "right_disparity_px",
        ),
        (lambda p, a, b: p.step(a, b, ego_shift_px="a"), "ego_shift_px"),
        (lambda p, a, b: p.step(a, b, ego_step_m=(0.1,)), "ego_step_m"),
        (lambda p, a, b: native.StereoMatcher().match(a, b, reference=3), "reference"),  # type: ignore[arg-type]
        (lambda p, a, b: native.StereoMatcher("paper"), "config"),  # type: ignore[arg-type]
        (lambda p, a, b: native.MotionMatcher(StereoConfig()), "config"),  # type: ignore[arg-type]
    ],
)
def test_call_arguments_of_the_wrong_type_are_named(call: Any, named: str) -> None:
    p = VisualPipeline()
    p.reset()
    left, right = pair()
    with pytest.raises(VisionError, match=rf"invalid argument: {named} = .*\(expected "):
        call(p, left, right)
    assert p.step(left, right).frame == 1
