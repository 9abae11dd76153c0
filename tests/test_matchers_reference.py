"""The native matchers equal the numpy reference exactly, and the SIMD kernel equals the scalar one.

Hypothesis draws the config sizes (blocks, grids, search areas), the image size, the shift and the
contents (band-limited texture, shifted copies, pure noise, low-contrast noise full of ties, and
flat images with patches, where every candidate ties).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

import stereo_sketch as ss
from tests import reference_matchers as ref
from tests.scenes import quantise, texture

Image = NDArray[np.uint8]
Kind = Literal["texture", "shifted", "noise", "lowcontrast", "flat"]
KINDS: list[Kind] = ["texture", "shifted", "noise", "lowcontrast", "flat"]

# MATCHER_EXAMPLES=5000 gives a deeper search than the default run.
SETTINGS = settings(
    max_examples=max(200, int(os.environ.get("MATCHER_EXAMPLES", "300"))),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

# Thresholds are drawn from values that float32 and float64 represent alike.
MIN_TEXTURES = [0.0, 1.0, 2.5, 3.0, 8.0]
UNIQUENESS = [0.5, 0.75, 0.95, 1.0]
LOW_TEXTURE_UNIQUENESS = [0.0, 0.3, 0.6, 1.0]
SUBPIXEL_FITS: list[ref.SubpixelFit] = ["equiangular", "parabola"]
PREFILTERS: list[ref.Prefilter] = ["none", "xsobel"]
PREFILTER_CAPS = [1, 15, 31, 127]
UNIQUENESS_SPANS: list[ref.UniquenessSpan] = ["dx", "dxdy"]
LR_RULES: list[ref.LrRule] = ["centre", "overlap"]
MAX_DY_FROM_MEDIAN = [0.0, 0.5, 1.0, 2.0]  # 0 off; dy of the cases spans -3..3 plus noise


# --------------------------------------------------------------------------------------------
# Images
# --------------------------------------------------------------------------------------------


def make_pair(kind: Kind, seed: int, h: int, w: int, d: int, v: int) -> tuple[Image, Image]:
    """A pair of ``h x w`` images; for the shifted kinds the second shows the first's point
    ``(x, y)`` at ``(x - d, y - v)``, with a little independent noise."""
    rng = np.random.default_rng(seed)
    pad = 24
    if kind == "noise":
        a = rng.integers(0, 256, (h, w), dtype=np.uint8)
        b = rng.integers(0, 256, (h, w), dtype=np.uint8)
        return a, b
    if kind == "lowcontrast":
        top = int(rng.integers(1, 4))
        a = rng.integers(0, top + 1, (h, w), dtype=np.uint8)
        b = rng.integers(0, top + 1, (h, w), dtype=np.uint8)
        return a, b
    if kind == "flat":
        base = np.full((h + 2 * pad, w + 2 * pad), int(rng.integers(0, 256)), np.uint8)
        for _ in range(int(rng.integers(0, 4))):
            y, x = int(rng.integers(0, h + pad)), int(rng.integers(0, w + pad))
            ph, pw = int(rng.integers(1, 12)), int(rng.integers(1, 12))
            base[y : y + ph, x : x + pw] = int(rng.integers(0, 256))
        big = base
    elif kind == "texture":
        big = quantise(texture(rng, h + 2 * pad, w + 2 * pad, contrast=float(rng.uniform(5, 60))))
    else:
        big = rng.integers(0, 256, (h + 2 * pad, w + 2 * pad), dtype=np.uint8)
    a = np.ascontiguousarray(big[pad : pad + h, pad : pad + w])
    shifted = big[pad + v : pad + v + h, pad + d : pad + d + w].astype(np.int16)
    if kind != "flat":
        shifted = shifted + rng.integers(-2, 3, shifted.shape, dtype=np.int16)
    return a, np.ascontiguousarray(np.clip(shifted, 0, 255).astype(np.uint8))


# --------------------------------------------------------------------------------------------
# Comparisons
# --------------------------------------------------------------------------------------------


def _eq(name: str, got: NDArray[Any], want: NDArray[Any]) -> None:
    assert got.dtype == want.dtype, f"{name}: dtype {got.dtype} != {want.dtype}"
    assert got.shape == want.shape, f"{name}: shape {got.shape} != {want.shape}"
    np.testing.assert_array_equal(got, want, err_msg=name, strict=True)


def _bits_eq(name: str, got: NDArray[np.float32], want: NDArray[np.float32]) -> None:
    assert got.dtype == np.float32 and want.dtype == np.float32, name
    assert got.shape == want.shape, name
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32), err_msg=name)


def assert_level(native: Any, want: ref.RefLevel, where: str) -> None:
    """A native stereo or motion result equals a reference level."""
    _eq(f"{where}.dx", np.asarray(native.dx), want.dx)
    _eq(f"{where}.dy", np.asarray(native.dy), want.dy)
    _eq(f"{where}.min_sad", np.asarray(native.min_sad), want.min_sad)
    _eq(f"{where}.second_sad", np.asarray(native.second_sad), want.second_sad)
    _eq(f"{where}.reason", np.asarray(native.reason), want.reason)
    _eq(f"{where}.valid", np.asarray(native.valid), want.valid)
    _bits_eq(f"{where}.texture", np.asarray(native.texture), want.texture)


def assert_stereo(native: Any, want: ref.RefStereoResult, where: str) -> None:
    """A native ``StereoResult`` and its coarse level equal the reference."""
    assert_level(native, want.level, where)
    _bits_eq(f"{where}.dx_subpixel", np.asarray(native.dx_subpixel), want.level.dx_subpixel)
    disp = np.asarray(native.disparity)
    assert disp.dtype == np.float32
    np.testing.assert_array_equal(disp, want.disparity, err_msg=f"{where}.disparity")
    np.testing.assert_array_equal(np.isnan(disp), ~want.level.valid, err_msg=f"{where} NaN")
    if want.coarse is not None:
        assert native.coarse is not None
        assert_stereo(native.coarse, want.coarse, f"{where}.coarse")
    else:
        assert native.coarse is None


def assert_same_native(a: Any, b: Any, where: str, stereo: bool) -> None:
    """Two native results are identical field by field (floats bit for bit)."""
    for name in ("dx", "dy", "min_sad", "second_sad", "reason", "valid"):
        _eq(f"{where}.{name}", np.asarray(getattr(a, name)), np.asarray(getattr(b, name)))
    _bits_eq(f"{where}.texture", np.asarray(a.texture), np.asarray(b.texture))
    if stereo:
        _bits_eq(f"{where}.dx_subpixel", np.asarray(a.dx_subpixel), np.asarray(b.dx_subpixel))
        _bits_eq(f"{where}.disparity", np.asarray(a.disparity), np.asarray(b.disparity))
        if a.coarse is not None or b.coarse is not None:
            assert_same_native(a.coarse, b.coarse, f"{where}.coarse", stereo)


# --------------------------------------------------------------------------------------------
# Strategies
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StereoCase:
    cfg: ref.RefStereoConfig
    h: int
    w: int
    kind: Kind
    seed: int
    d: int
    v: int
    parallel: bool
    own_coarse: bool


@st.composite
def stereo_cases(draw: st.DrawFn, blocks: st.SearchStrategy[int] | None = None) -> StereoCase:
    fb = draw(blocks if blocks is not None else st.integers(4, 16))
    fcols, frows = draw(st.integers(1, 5)), draw(st.integers(1, 4))
    fsw, fsh = draw(st.integers(fb, fb + 16)), draw(st.integers(fb, fb + 10))
    cb = draw(st.integers(4, 12))
    ccols, crows = draw(st.integers(1, 4)), draw(st.integers(1, 3))
    csw, csh = draw(st.integers(cb, cb + 24)), draw(st.integers(cb, cb + 8))
    min_w = max(fcols * fb, fsw, 2 * ccols * cb, 2 * csw)
    min_h = max(frows * fb, fsh, 2 * crows * cb, 2 * csh)
    w = min_w + draw(st.integers(0, 24))
    h = min_h + draw(st.integers(0, 16))
    cfg = ref.RefStereoConfig(
        coarse_cols=ccols,
        coarse_rows=crows,
        coarse_block=cb,
        coarse_search_w=csw,
        coarse_search_h=csh,
        fine_cols=fcols,
        fine_rows=frows,
        fine_block=fb,
        fine_search_w=fsw,
        fine_search_h=fsh,
        min_texture=draw(st.sampled_from(MIN_TEXTURES)),
        uniqueness=draw(st.sampled_from(UNIQUENESS)),
        uniqueness_span=draw(st.sampled_from(UNIQUENESS_SPANS)),
        reject_cut_edge=draw(st.booleans()),
        low_texture_uniqueness=draw(st.sampled_from(LOW_TEXTURE_UNIQUENESS)),
        lr_tolerance=draw(st.integers(0, 2)),
        lr_rule=draw(st.sampled_from(LR_RULES)),
        subpixel=draw(st.booleans()),
        subpixel_fit=draw(st.sampled_from(SUBPIXEL_FITS)),
        prefilter=draw(st.sampled_from(PREFILTERS)),
        prefilter_cap=draw(st.sampled_from(PREFILTER_CAPS)),
        max_dy_from_median=draw(st.sampled_from(MAX_DY_FROM_MEDIAN)),
        rematch=draw(st.booleans()),
    )
    return StereoCase(
        cfg=cfg,
        h=h,
        w=w,
        kind=draw(st.sampled_from(KINDS)),
        seed=draw(st.integers(0, 2**32 - 1)),
        d=draw(st.integers(0, 20)),
        v=draw(st.integers(-3, 3)),
        parallel=draw(st.booleans()),
        own_coarse=draw(st.booleans()),
    )


@dataclass(frozen=True)
class MotionCase:
    cfg: ref.RefMotionConfig
    h: int
    w: int
    kind: Kind
    seed: int
    d: int
    v: int
    parallel: bool
    predicted: NDArray[np.floating[Any]] | None


@st.composite
def motion_cases(
    draw: st.DrawFn,
    with_prediction: bool,
    blocks: st.SearchStrategy[int] | None = None,
) -> MotionCase:
    b = draw(blocks if blocks is not None else st.integers(4, 16))
    cols, rows = draw(st.integers(1, 5)), draw(st.integers(1, 4))
    sw, sh = draw(st.integers(b, b + 16)), draw(st.integers(b, b + 10))
    w = max(cols * b, sw) + draw(st.integers(0, 24))
    h = max(rows * b, sh) + draw(st.integers(0, 16))
    cfg = ref.RefMotionConfig(
        cols=cols,
        rows=rows,
        block=b,
        search_w=sw,
        search_h=sh,
        min_texture=draw(st.sampled_from(MIN_TEXTURES)),
        uniqueness=draw(st.sampled_from(UNIQUENESS)),
    )
    seed = draw(st.integers(0, 2**32 - 1))
    predicted = None
    if with_prediction:
        # Quarter-pixel offsets (exact in float32 and float64), halves included, some far enough
        # to put a whole window outside the image.
        reach = draw(st.sampled_from([2, 12, 40]))
        rng = np.random.default_rng(seed ^ 0x5EED)
        predicted = rng.integers(-4 * reach, 4 * reach + 1, (rows, cols, 2)) / 4.0
        if draw(st.booleans()):
            predicted = predicted.astype(np.float32)  # both float dtypes are accepted
    return MotionCase(
        cfg=cfg,
        h=h,
        w=w,
        kind=draw(st.sampled_from(KINDS)),
        seed=seed,
        d=draw(st.integers(-10, 10)),
        v=draw(st.integers(-6, 6)),
        parallel=draw(st.booleans()),
        predicted=predicted,
    )


def native_stereo_config(
    cfg: ref.RefStereoConfig, parallel: bool = False, kernel: str = "auto"
) -> ss.StereoConfig:
    """The native config with the same fields as a reference config."""
    return ss.StereoConfig(
        coarse_cols=cfg.coarse_cols,
        coarse_rows=cfg.coarse_rows,
        coarse_block=cfg.coarse_block,
        coarse_search_w=cfg.coarse_search_w,
        coarse_search_h=cfg.coarse_search_h,
        fine_cols=cfg.fine_cols,
        fine_rows=cfg.fine_rows,
        fine_block=cfg.fine_block,
        fine_search_w=cfg.fine_search_w,
        fine_search_h=cfg.fine_search_h,
        min_texture=cfg.min_texture,
        uniqueness=cfg.uniqueness,
        uniqueness_span=cfg.uniqueness_span,
        reject_cut_edge=cfg.reject_cut_edge,
        low_texture_uniqueness=cfg.low_texture_uniqueness,
        lr_tolerance=cfg.lr_tolerance,
        lr_rule=cfg.lr_rule,
        subpixel=cfg.subpixel,
        subpixel_fit=cfg.subpixel_fit,
        prefilter=cfg.prefilter,
        prefilter_cap=cfg.prefilter_cap,
        max_dy_from_median=cfg.max_dy_from_median,
        rematch=cfg.rematch,
        parallel=parallel,
        kernel=kernel,
    )


def native_motion_config(
    cfg: ref.RefMotionConfig, parallel: bool = False, kernel: str = "auto"
) -> ss.MotionConfig:
    """The native config with the same fields as a reference config."""
    return ss.MotionConfig(
        cols=cfg.cols,
        rows=cfg.rows,
        block=cfg.block,
        search_w=cfg.search_w,
        search_h=cfg.search_h,
        min_texture=cfg.min_texture,
        uniqueness=cfg.uniqueness,
        parallel=parallel,
        kernel=kernel,
    )


def _stereo_matcher(case: StereoCase, kernel: str = "auto") -> ss.StereoMatcher:
    return ss.StereoMatcher(native_stereo_config(case.cfg, case.parallel, kernel))


def _motion_matcher(case: MotionCase, kernel: str = "auto") -> ss.MotionMatcher:
    return ss.MotionMatcher(native_motion_config(case.cfg, case.parallel, kernel))


def _motion_frames(case: MotionCase) -> tuple[Image, Image]:
    # The second frame shows the first's point (x, y) at (x - d, y - v).
    return make_pair(case.kind, case.seed, case.h, case.w, case.d, case.v)


# --------------------------------------------------------------------------------------------
# Native == reference
# --------------------------------------------------------------------------------------------


@pytest.mark.slow
@SETTINGS
@given(case=stereo_cases(), reference=st.sampled_from(["left", "right"]))
def test_stereo_match_equals_reference(
    case: StereoCase, reference: Literal["left", "right"]
) -> None:
    left, right = make_pair(case.kind, case.seed, case.h, case.w, case.d, case.v)
    m = _stereo_matcher(case)
    if case.own_coarse:
        rng = np.random.default_rng(case.seed + 1)
        if rng.random() < 0.5:
            cl = ref.downsample(right)  # a deliberately wrong but plausible coarse pair
            cr = ref.downsample(left)
        else:
            cl, cr = make_pair("noise", case.seed + 2, case.h // 2, case.w // 2, 0, 0)
        got = m.match(left, right, reference=reference, coarse_left=cl, coarse_right=cr)
        want = ref.stereo_match(left, right, case.cfg, reference, cl, cr)
    else:
        got = m.match(left, right, reference=reference)
        want = ref.stereo_match(left, right, case.cfg, reference)
    assert_stereo(got, want, reference)


@pytest.mark.slow
@SETTINGS
@given(case=stereo_cases())
def test_stereo_match_both_equals_reference(case: StereoCase) -> None:
    left, right = make_pair(case.kind, case.seed, case.h, case.w, case.d, case.v)
    both = _stereo_matcher(case).match_both(left, right)
    want_l, want_r = ref.stereo_match_both(left, right, case.cfg)
    assert_stereo(both.left, want_l, "left")
    assert_stereo(both.right, want_r, "right")


@pytest.mark.slow
@SETTINGS
@given(case=motion_cases(with_prediction=False))
def test_motion_equals_reference(case: MotionCase) -> None:
    prev, curr = _motion_frames(case)
    got = _motion_matcher(case).match(prev, curr)
    assert_level(got, ref.motion_match(prev, curr, case.cfg), "motion")


@pytest.mark.slow
@SETTINGS
@given(case=motion_cases(with_prediction=True))
def test_motion_with_prediction_equals_reference(case: MotionCase) -> None:
    prev, curr = _motion_frames(case)
    assert case.predicted is not None
    got = _motion_matcher(case).match(prev, curr, predicted=case.predicted)
    assert_level(got, ref.motion_match(prev, curr, case.cfg, case.predicted), "motion")


@pytest.mark.parametrize("seed", [0, 1])
def test_paper_sizes_with_the_prefilter_equal_reference(seed: int) -> None:
    """The x-Sobel prefilter at the paper's sizes, on a pair with a gain and offset between
    the cameras: the native result equals the reference's, bit for bit."""
    cfg = ref.RefStereoConfig(prefilter="xsobel")
    left, right = make_pair("shifted", seed, 240, 256, 9, 2)
    right = np.clip(np.rint(right * 0.8 + 30), 0, 255).astype(np.uint8)
    both = ss.StereoMatcher(ss.StereoConfig(prefilter="xsobel")).match_both(left, right)
    want_l, want_r = ref.stereo_match_both(left, right, cfg)
    assert_stereo(both.left, want_l, "left")
    assert_stereo(both.right, want_r, "right")
    assert int(np.count_nonzero(want_l.level.valid)) > 100


def test_reference_xsobel_by_hand() -> None:
    """Columns 0, 10, 40: the [1 2 1] column sums are 0, 40, 160; the edge repeats."""
    img = np.array([[0, 10, 40]] * 3, np.uint8)
    assert ref.xsobel(img, 127).tolist() == [[127 + 40, 127 + 127, 127 + 120]] * 3
    assert ref.xsobel(img, 31).tolist() == [[62, 62, 62]] * 3
    falling = np.array([[40, 10, 0]], np.uint8)
    assert ref.xsobel(falling, 127).tolist() == [[7, 0, 87]]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_defaults_equal_reference(seed: int) -> None:
    """The paper's sizes (256x240, 16x10 / 8x5 cells of 16 px) on textured and noisy pairs."""
    cfg = ref.RefStereoConfig()
    left, right = make_pair("shifted" if seed else "texture", seed, 240, 256, 9, 2)
    both = ss.StereoMatcher(ss.StereoConfig()).match_both(left, right)
    want_l, want_r = ref.stereo_match_both(left, right, cfg)
    assert_stereo(both.left, want_l, "left")
    assert_stereo(both.right, want_r, "right")
    assert int(np.count_nonzero(want_l.level.valid)) > 100  # the case is not vacuous
    mcfg = ref.RefMotionConfig()
    prev, curr = make_pair("texture", seed + 10, 240, 256, -3, 2)
    pred = np.full((10, 16, 2), 0.5)
    got = ss.MotionMatcher(ss.MotionConfig()).match(prev, curr, predicted=pred)
    assert_level(got, ref.motion_match(prev, curr, mcfg, pred), "motion")


# --------------------------------------------------------------------------------------------
# SIMD == scalar
# --------------------------------------------------------------------------------------------

SIMD_BLOCKS = st.one_of(st.integers(2, 20), st.sampled_from([16, 24, 31, 32, 33]))


@pytest.mark.slow
@SETTINGS
@given(case=stereo_cases(blocks=SIMD_BLOCKS))
def test_stereo_simd_equals_scalar(case: StereoCase) -> None:
    left, right = make_pair(case.kind, case.seed, case.h, case.w, case.d, case.v)
    scalar = _stereo_matcher(case, "scalar").match_both(left, right)
    if not ss.simd_available():
        with pytest.raises(ss.VisionError, match=r"(?i)simd"):
            _stereo_matcher(case, "simd").match_both(left, right)
        return
    simd = _stereo_matcher(case, "simd").match_both(left, right)
    assert_same_native(scalar.left, simd.left, "left", stereo=True)
    assert_same_native(scalar.right, simd.right, "right", stereo=True)
    auto = _stereo_matcher(case, "auto").match(left, right, reference="right")
    assert_same_native(scalar.right.coarse, auto.coarse, "auto.coarse", stereo=True)


@pytest.mark.slow
@SETTINGS
@given(case=motion_cases(with_prediction=True, blocks=SIMD_BLOCKS))
def test_motion_simd_equals_scalar(case: MotionCase) -> None:
    prev, curr = _motion_frames(case)
    scalar = _motion_matcher(case, "scalar").match(prev, curr, predicted=case.predicted)
    if not ss.simd_available():
        with pytest.raises(ss.VisionError, match=r"(?i)simd"):
            _motion_matcher(case, "simd").match(prev, curr, predicted=case.predicted)
        return
    simd = _motion_matcher(case, "simd").match(prev, curr, predicted=case.predicted)
    assert_same_native(scalar, simd, "motion", stereo=False)


# --------------------------------------------------------------------------------------------
# The reference itself, on hand-computed fixtures (so a shared misreading cannot hide)
# --------------------------------------------------------------------------------------------


def test_reference_downsample_rounds_half_up() -> None:
    img = np.array([[0, 1, 2, 3, 9], [1, 1, 2, 2, 9], [255, 255, 7, 7, 9]], np.uint8)
    # (0+1+1+1+2)//4 = 1, (2+3+2+2+2)//4 = 2; the odd column and row are dropped.
    np.testing.assert_array_equal(ref.downsample(img), np.array([[1, 2]], np.uint8))


def test_reference_texture_is_mean_abs_gradient() -> None:
    tpl = np.array([[0, 4], [2, 2]], np.int32)
    # |4-0| + |2-2| horizontally, |2-0| + |2-4| vertically = 8 over 2*2*1 = 4 pairs.
    assert ref.texture_of(tpl) == np.float32(2.0)


def test_reference_round_half_away_from_zero() -> None:
    v = np.array([-2.5, -1.5, -0.5, -0.25, 0.0, 0.25, 0.5, 1.5, 2.5, 0.49999999999999994])
    np.testing.assert_array_equal(ref.round_half_away(v), [-3, -2, -1, 0, 0, 0, 1, 2, 3, 0])


def test_reference_ties_take_the_first_candidate_and_second_skips_neighbours() -> None:
    """A flat template in a flat image: all SADs tie, so the best is the first candidate in scan
    order (smallest dy, then smallest dx), and the second best is found outside its 3x3."""
    img = np.full((8, 12), 50, np.uint8)
    lvl = ref.match_grid(
        img,
        img,
        cols=1,
        rows=1,
        block=4,
        search_w=8,
        search_h=6,
        placement="centred",
        centres=np.zeros((1, 1, 2), np.int64),
        min_texture=0.0,
        uniqueness=1.0,
        subpixel=True,
    )
    # nx = 5, ny = 3 -> dx in -2..2, dy in -1..1; all inside the 12x8 image (x0 = 4, y0 = 2).
    assert (int(lvl.dx[0, 0]), int(lvl.dy[0, 0])) == (-2, -1)
    assert int(lvl.min_sad[0, 0]) == 0 and int(lvl.second_sad[0, 0]) == 0
    assert float(lvl.dx_subpixel[0, 0]) == -2.0  # dx - 1 is outside the window: no refinement
    assert int(lvl.reason[0, 0]) == ref.REASON_VALID


@pytest.mark.parametrize(
    ("fit", "want"),
    [
        # (1120 - 1440) / (2 * (1120 - 2 * 480 + 1440)) = -0.1
        ("parabola", 0.9),
        # (1120 - 1440) / (2 * (max(1120, 1440) - 480)) = -1/6
        ("equiangular", 1.0 - 1.0 / 6.0),
    ],
)
def test_reference_subpixel_fits_and_out_of_image(fit: ref.SubpixelFit, want: float) -> None:
    """One bright column: the SADs along dx are a V whose fitted vertices are hand-computed."""
    tpl = np.zeros((6, 9), np.uint8)
    tpl[1:5, 4] = 200  # template block 4x4 at (x0, y0) = (2, 1) holds the column at i = 2
    srch = np.zeros((6, 9), np.uint8)
    srch[1:5, 5] = 120
    srch[1:5, 4] = 40
    lvl = ref.match_grid(
        tpl,
        srch,
        cols=1,
        rows=1,
        block=4,
        search_w=8,
        search_h=4,
        placement="centred",
        centres=np.zeros((1, 1, 2), np.int64),
        min_texture=0.0,
        uniqueness=1.0,
        subpixel=True,
        subpixel_fit=fit,
    )
    # Per row, the template's 200 at i = 2 and the search columns 40 (x = 4) and 120 (x = 5):
    # dx = -2: 200; -1: 200 + 40; 0: 160 + 120; 1: 40 + 80; 2: 40 + 120 + 200. Times 4 rows:
    # 800, 960, 1120, 480, 1440. Best dx = 1; second best outside dx 0..2 is 800 (dx = -2).
    assert int(lvl.dx[0, 0]) == 1 and int(lvl.dy[0, 0]) == 0
    assert int(lvl.min_sad[0, 0]) == 480 and int(lvl.second_sad[0, 0]) == 800
    assert lvl.dx_subpixel[0, 0] == np.float32(want)
    far = ref.match_grid(
        tpl,
        srch,
        cols=1,
        rows=1,
        block=4,
        search_w=8,
        search_h=4,
        placement="centred",
        centres=np.array([[[40, 0]]], np.int64),
        min_texture=0.0,
        uniqueness=1.0,
        subpixel=True,
    )
    assert int(far.reason[0, 0]) == ref.REASON_OUT_OF_IMAGE
    assert int(far.min_sad[0, 0]) == ref.NO_SAD and int(far.dx[0, 0]) == 0


# --------------------------------------------------------------------------------------------
# Knife edges of the definition, on the native matcher
# --------------------------------------------------------------------------------------------


def _single_cell_motion(block: int, search: int, min_texture: float) -> ss.MotionMatcher:
    return ss.MotionMatcher(
        ss.MotionConfig(
            cols=1, rows=1, block=block, search_w=search, search_h=search, min_texture=min_texture
        )
    )


def test_texture_equal_to_the_threshold_is_not_low() -> None:
    """Stripes 0, 6, 0, 6 in a 4x4 block: 12 horizontal steps of 6 over 24 pairs = exactly 3.0."""
    img = np.tile(np.array([0, 6, 0, 6], np.uint8), (4, 1))
    at = _single_cell_motion(4, 4, 3.0).match(img, img)
    assert at.texture[0, 0] == np.float32(3.0)
    assert int(at.reason[0, 0]) == ss.REASON_VALID
    assert int(at.second_sad[0, 0]) == ss.NO_SAD  # one candidate: nothing outside its 3x3
    above = _single_cell_motion(4, 4, 3.0000001).match(img, img)
    assert int(above.reason[0, 0]) == ss.REASON_LOW_TEXTURE


def test_uniqueness_is_compared_in_float64() -> None:
    """min 19, second 20: 19 > 0.95 * 20 is false in float64 (0.95 * 20 rounds to 19.0) but true
    if 0.95 went through float32 (0.949999988 * 20 < 19). The cell must be unique."""
    # A 2x2 template [[29, 0], [10, 0]] at x0 = 3; dx = -2..2 costs 39, 59, 19, 98, 20.
    tpl = np.zeros((2, 8), np.uint8)
    tpl[:, 3] = (29, 10)
    srch = np.zeros((2, 8), np.uint8)
    srch[:, 3] = 10
    srch[:, 5] = (29, 30)
    m = ss.MotionMatcher(
        ss.MotionConfig(
            cols=1, rows=1, block=2, search_w=6, search_h=2, min_texture=0.0, uniqueness=0.95
        )
    )
    got = m.match(tpl, srch)
    want = ref.motion_match(
        tpl,
        srch,
        ref.RefMotionConfig(cols=1, rows=1, block=2, search_w=6, search_h=2, min_texture=0.0),
    )
    assert_level(got, want, "edge")
    assert (int(want.min_sad[0, 0]), int(want.second_sad[0, 0])) == (19, 20)
    assert int(got.reason[0, 0]) == ss.REASON_VALID


def test_motion_prediction_rounds_the_given_value_exactly() -> None:
    """docs/matching.md: the prediction is rounded half away from zero. 2.49999999 (float64)
    rounds to 2; rounding it after a float32 conversion (2.5) would give 3. With a 16x16 search
    area there is one candidate, so dx and dy show the centre directly."""
    prev = quantise(texture(np.random.default_rng(0), 240, 256))
    m = ss.MotionMatcher(ss.MotionConfig(search_w=16, search_h=16, min_texture=0.0))
    for value, centre in [
        (2.5, 3),
        (-0.5, -1),
        (-1.5, -2),
        (0.4999, 0),
        (2.49999999, 2),
        (-2.49999999, -2),
        (0.49999999, 0),
    ]:
        got = m.match(prev, prev, predicted=np.full((10, 16, 2), value))
        # Columns 0 and 15 sit at the image border, where a centre of +-1..3 leaves the image.
        inner = (slice(None), slice(1, 15))
        np.testing.assert_array_equal(got.dx[inner], centre, err_msg=f"predicted {value!r}")
        np.testing.assert_array_equal(got.dy[inner], centre, err_msg=f"predicted {value!r}")


def _periodic_strip_pair() -> tuple[Image, Image]:
    """A random texture at disparity 12 with a strip (left x 48..208, all rows) that repeats
    every 20 columns: the coarse cells inside it tie at the repeats."""
    rng = np.random.default_rng(7)
    h, w = 240, 256
    scene = rng.integers(0, 256, (h, w + 12)).astype(np.uint8)
    period = rng.integers(0, 256, (h, 20)).astype(np.uint8)
    xs = np.arange(48, 208)
    scene[:, xs] = period[:, xs % 20]
    left = np.ascontiguousarray(scene[:, :w])
    right = np.ascontiguousarray(scene[:, 12 : w + 12])  # right x shows left x + 12
    right[:, 36:196] = left[:, 48:208]
    return left, right


def _left_without_and_with_rematch(left: Image, right: Image) -> tuple[Any, Any]:
    """The native left result with the re-match off and on, each after checking both
    directions against the reference bit for bit."""
    got = {}
    for rematch in (False, True):
        both = ss.StereoMatcher(ss.StereoConfig(rematch=rematch)).match_both(left, right)
        want_l, want_r = ref.stereo_match_both(left, right, ref.RefStereoConfig(rematch=rematch))
        assert_stereo(both.left, want_l, "left")
        assert_stereo(both.right, want_r, "right")
        got[rematch] = both.left
    return got[False], got[True]


def test_the_rematch_recovers_a_periodic_strip_and_equals_reference() -> None:
    """Without the re-match the left cells of columns 6..11 take a repeat 40 px or more off
    and fail the left-right check; with it they are valid at dx -12, and the reference agrees
    bit for bit either way."""
    left, right = _periodic_strip_pair()
    off, on = _left_without_and_with_rematch(left, right)
    inner = (slice(None), slice(6, 12))
    assert np.all(np.asarray(off.reason)[inner] == ref.REASON_LR_INCONSISTENT)
    assert np.all(np.asarray(off.dx)[inner] <= -52)
    assert np.all(np.asarray(on.valid)[inner])
    assert np.all(np.asarray(on.dx)[inner] == -12)
    for res in (off, on):
        assert np.all(np.asarray(res.dx)[np.asarray(res.valid)] == -12)


def _diagonal_print_pair() -> tuple[Image, Image]:
    """A random texture at disparity 12 with a patch (x 40..220, y 40..200 of the scene) whose
    texture repeats only along the diagonal (20, 6) px, as a print can: the coarse cells inside
    it tie at the repeat 6 rows up, and take it (the first in scan order)."""
    rng = np.random.default_rng(3)
    h, w = 240, 256
    scene = rng.integers(0, 256, (h, w + 12)).astype(np.uint8)
    tile = rng.integers(0, 256, (6, 400)).astype(np.uint8)
    ys, xs = np.mgrid[0:h, 0 : w + 12]
    printed = tile[ys % 6, (xs - 20 * (ys // 6)) % 400]
    patch = (ys >= 40) & (ys < 200) & (xs >= 40) & (xs < 220)
    scene = np.where(patch, printed, scene).astype(np.uint8)
    return np.ascontiguousarray(scene[:, :w]), np.ascontiguousarray(scene[:, 12 : w + 12])


def test_the_dy_bounded_pass_recovers_a_patch_with_no_valid_neighbour() -> None:
    """Without the re-match the left cells of rows 2..7, columns 4..11 take the repeat
    (dx -32, dy -6) and fail the left-right check; the inner ones have no valid neighbour, so
    only the dy-bounded pass (the rows within 1 px of the median 0) can find
    them. With the re-match every cell is valid at dx -12, dy 0; the reference agrees bit for
    bit either way."""
    left, right = _diagonal_print_pair()
    off, on = _left_without_and_with_rematch(left, right)
    patch = (slice(2, 8), slice(4, 12))
    assert np.all(np.asarray(off.reason)[patch] == ref.REASON_LR_INCONSISTENT)
    assert np.all(np.asarray(off.dx)[patch] == -32) and np.all(np.asarray(off.dy)[patch] == -6)
    valid = np.asarray(off.valid)
    assert not valid[2:8, 4:12].any()  # so no inner cell has a valid neighbour
    assert np.all(np.asarray(on.valid)[:, 1:])
    assert np.all(np.asarray(on.dx)[:, 1:] == -12) and np.all(np.asarray(on.dy)[:, 1:] == 0)
