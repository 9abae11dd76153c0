"""A pure-numpy reference of the SAD block matchers, written from ``docs/matching.md`` alone.

It is deliberately plain: one Python loop over the cells of a level, and inside a cell one
vectorised SAD volume over every candidate that lies inside the searched image
(``sliding_window_view``). The native matchers must give the same integer results (dx, dy,
min SAD, second SAD, reason), the same float32 texture bit for bit, and the same sub-pixel dx and
disparity. Nothing here imports the native module.

Longer than 700 lines for a reason: every matcher, rule and re-match pass of the text, each
written once, so that one file reads against ``docs/matching.md``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from numpy.typing import NDArray

NO_SAD = 2**32 - 1
REASON_VALID = 0
REASON_OUT_OF_IMAGE = 1
REASON_LOW_TEXTURE = 2
REASON_NOT_UNIQUE = 3
REASON_LR_INCONSISTENT = 4

Image = NDArray[np.uint8]
Placement = Literal["centred", "epipolar_left", "epipolar_right"]
SubpixelFit = Literal["equiangular", "parabola"]
Prefilter = Literal["none", "xsobel"]
UniquenessSpan = Literal["dx", "dxdy"]
LrRule = Literal["centre", "overlap"]
Reference = Literal["left", "right"]


@dataclass(frozen=True)
class RefStereoConfig:
    """The matching fields of ``StereoConfig`` (same names and defaults)."""

    coarse_cols: int = 8
    coarse_rows: int = 5
    coarse_block: int = 16
    coarse_search_w: int = 64
    coarse_search_h: int = 24
    fine_cols: int = 16
    fine_rows: int = 10
    fine_block: int = 16
    fine_search_w: int = 32
    fine_search_h: int = 24
    min_texture: float = 3.0
    uniqueness: float = 0.9
    uniqueness_span: UniquenessSpan = "dx"
    reject_cut_edge: bool = True
    low_texture_uniqueness: float = 0.6
    lr_tolerance: int = 1
    lr_rule: LrRule = "overlap"
    subpixel: bool = True
    subpixel_fit: SubpixelFit = "equiangular"
    prefilter: Prefilter = "xsobel"
    prefilter_cap: int = 31
    max_dy_from_median: float = 2.0
    rematch: bool = True


@dataclass(frozen=True)
class RefMotionConfig:
    """The matching fields of ``MotionConfig`` (same names and defaults)."""

    cols: int = 16
    rows: int = 10
    block: int = 16
    search_w: int = 32
    search_h: int = 24
    min_texture: float = 3.0
    uniqueness: float = 0.95


@dataclass
class RefLevel:
    """Per-cell results of one grid level, arrays of shape ``(rows, cols)``."""

    dx: NDArray[np.int32]
    dy: NDArray[np.int32]
    dx_subpixel: NDArray[np.float32]
    min_sad: NDArray[np.uint32]
    second_sad: NDArray[np.uint32]
    texture: NDArray[np.float32]
    reason: NDArray[np.uint8]

    @property
    def valid(self) -> NDArray[np.bool_]:
        """``reason == 0``."""
        out: NDArray[np.bool_] = self.reason == REASON_VALID
        return out


@dataclass
class RefStereoResult:
    """A stereo level plus its disparity; ``coarse`` is the coarse level (``None`` on it)."""

    level: RefLevel
    disparity: NDArray[np.float32]
    coarse: RefStereoResult | None


def grid_margins(width: int, height: int, cols: int, rows: int, block: int) -> tuple[int, int]:
    """``(margin_x, margin_y)`` of a grid centred on the image."""
    return (width - cols * block) // 2, (height - rows * block) // 2


def downsample(image: Image) -> Image:
    """2x2 averaging with rounding to ``(height // 2, width // 2)``."""
    h2, w2 = image.shape[0] // 2, image.shape[1] // 2
    a = image[: 2 * h2, : 2 * w2].astype(np.uint16)
    s = a[0::2, 0::2] + a[0::2, 1::2] + a[1::2, 0::2] + a[1::2, 1::2]
    return ((s + 2) // 4).astype(np.uint8)


def texture_of(template: NDArray[np.int32]) -> np.float32:
    """Mean absolute horizontal and vertical gradient of a square block, as float32."""
    block = template.shape[0]
    tex = int(np.abs(np.diff(template, axis=1)).sum()) + int(
        np.abs(np.diff(template, axis=0)).sum()
    )
    return np.float32(np.float32(tex) / np.float32(2 * block * (block - 1)))


def xsobel(image: Image, cap: int) -> Image:
    """``clip(Sobel_x, -cap, cap) + cap`` with the edge pixels repeated outside the image."""
    p = np.pad(image.astype(np.int32), 1, mode="edge")
    col = p[:-2] + 2 * p[1:-1] + p[2:]  # the vertical [1 2 1] sum, padded columns kept
    g = col[:, 2:] - col[:, :-2]
    out: Image = (np.clip(g, -cap, cap) + cap).astype(np.uint8)
    return out


def subpixel_delta(fit: SubpixelFit, sm: int, s0: int, sp: int) -> float:
    """The sub-pixel offset through ``SAD(dx-1), SAD(dx), SAD(dx+1)``, in float64, clamped to
    [-0.5, 0.5]; 0 where the denominator is not positive."""
    if fit == "equiangular":
        den = 2.0 * (float(max(sm, sp)) - float(s0))
    else:
        den = 2.0 * float(sm - 2 * s0 + sp)
    if den <= 0.0:
        return 0.0
    return min(0.5, max(-0.5, (float(sm) - float(sp)) / den))


def round_half_away(values: NDArray[np.floating]) -> NDArray[np.int64]:
    """Round half away from zero, exactly (no ``floor(x + 0.5)`` double rounding)."""
    v = np.asarray(values, dtype=np.float64)
    t = np.trunc(v)
    up = np.abs(v - t) >= 0.5
    return (t + np.where(up, np.sign(v), 0.0)).astype(np.int64)


def match_grid(
    template_image: Image,
    search_image: Image,
    *,
    cols: int,
    rows: int,
    block: int,
    search_w: int,
    search_h: int,
    placement: Placement,
    centres: NDArray[np.int64] | None,
    min_texture: float,
    uniqueness: float,
    subpixel: bool,
    subpixel_fit: SubpixelFit = "equiangular",
    texture_image: Image | None = None,
    uniqueness_span: UniquenessSpan = "dxdy",
    reject_cut_edge: bool = False,
    low_texture_uniqueness: float = 0.0,
    reach: NDArray[np.int64] | None = None,
) -> RefLevel:
    """Match every cell of one level. ``centres`` is ``(rows, cols, 2)`` of ``(cx, cy)``;
    ``reach`` (``(rows, cols, 2)``, centred placement only) widens a cell's dx range to take in
    ``reach[r, c, 0] ..= reach[r, c, 1]``.
    The texture is measured on ``texture_image`` (the unfiltered template image) when given.
    ``uniqueness_span`` is where the second best is sought; ``reject_cut_edge`` makes a best
    on a side of the window that the image cut "out of image"; a cell under ``min_texture``
    whose ``best < low_texture_uniqueness · second`` is judged by the other rules."""
    height, width = template_image.shape
    assert search_image.shape == template_image.shape
    x_img = (template_image if texture_image is None else texture_image).astype(np.int32)
    assert cols * block <= width and rows * block <= height
    assert search_w <= width and search_h <= height
    mx, my = grid_margins(width, height, cols, rows, block)
    nx, ny = search_w - block + 1, search_h - block + 1
    assert nx >= 1 and ny >= 1
    t_img = template_image.astype(np.int32)
    s_img = search_image.astype(np.int32)

    shape = (rows, cols)
    dx_out = np.zeros(shape, np.int32)
    dy_out = np.zeros(shape, np.int32)
    sub_out = np.zeros(shape, np.float32)
    min_out = np.full(shape, NO_SAD, np.uint32)
    second_out = np.full(shape, NO_SAD, np.uint32)
    tex_out = np.zeros(shape, np.float32)
    reason_out = np.zeros(shape, np.uint8)

    for r in range(rows):
        y0 = my + r * block
        for c in range(cols):
            x0 = mx + c * block
            tpl = t_img[y0 : y0 + block, x0 : x0 + block]
            texture = texture_of(x_img[y0 : y0 + block, x0 : x0 + block])
            tex_out[r, c] = texture

            if placement == "centred":
                assert centres is not None
                cx, cy = int(centres[r, c, 0]), int(centres[r, c, 1])
                dx_lo = cx - nx // 2
            elif placement == "epipolar_left":
                cy = 0
                dx_lo = -(nx - 1)
            else:
                cy = 0
                dx_lo = 0
            dy_lo = cy - ny // 2
            wnx = nx
            if reach is not None:
                lo = min(dx_lo, int(reach[r, c, 0]))
                wnx = max(dx_lo + nx - 1, int(reach[r, c, 1])) - lo + 1
                dx_lo = lo
            # The evaluated candidates: the window, less the displacements outside the image.
            ex_lo, ex_hi = max(dx_lo, -x0), min(dx_lo + wnx - 1, width - block - x0)
            ey_lo, ey_hi = max(dy_lo, -y0), min(dy_lo + ny - 1, height - block - y0)
            if ex_lo > ex_hi or ey_lo > ey_hi:
                reason_out[r, c] = REASON_OUT_OF_IMAGE
                continue

            region = s_img[y0 + ey_lo : y0 + ey_hi + block, x0 + ex_lo : x0 + ex_hi + block]
            windows = sliding_window_view(region, (block, block))
            sads = np.abs(windows - tpl).sum(axis=(2, 3), dtype=np.int64)
            # argmin returns the first minimum in row-major order: dy outer, dx inner.
            k = int(np.argmin(sads))
            by, bx = divmod(k, sads.shape[1])
            best = int(sads[by, bx])
            bdx, bdy = ex_lo + bx, ey_lo + by

            ys = np.arange(ey_lo, ey_hi + 1)[:, None]
            xs = np.arange(ex_lo, ex_hi + 1)[None, :]
            if uniqueness_span == "dxdy":
                outside = (np.abs(xs - bdx) > 1) | (np.abs(ys - bdy) > 1)
            else:
                outside = np.broadcast_to(np.abs(xs - bdx) > 1, sads.shape)
            second = int(sads[outside].min()) if bool(outside.any()) else NO_SAD

            delta = 0.0
            if subpixel and ex_lo <= bdx - 1 and bdx + 1 <= ex_hi:
                sm, sp = int(sads[by, bx - 1]), int(sads[by, bx + 1])
                delta = subpixel_delta(subpixel_fit, sm, best, sp)

            dx_out[r, c] = bdx
            dy_out[r, c] = bdy
            sub_out[r, c] = np.float32(float(bdx) + delta)
            min_out[r, c] = best
            second_out[r, c] = second
            cut = (
                (bdx == ex_lo and ex_lo > dx_lo)
                or (bdx == ex_hi and ex_hi < dx_lo + wnx - 1)
                or (bdy == ey_lo and ey_lo > dy_lo)
                or (bdy == ey_hi and ey_hi < dy_lo + ny - 1)
            )
            distinct = second != NO_SAD and float(best) < low_texture_uniqueness * float(second)
            if float(texture) < min_texture and not distinct:
                reason_out[r, c] = REASON_LOW_TEXTURE
            elif second != NO_SAD and float(best) > uniqueness * float(second):
                reason_out[r, c] = REASON_NOT_UNIQUE
            elif reject_cut_edge and cut:  # otherwise valid, its best on a cut side
                reason_out[r, c] = REASON_OUT_OF_IMAGE
            else:
                reason_out[r, c] = REASON_VALID

    return RefLevel(dx_out, dy_out, sub_out, min_out, second_out, tex_out, reason_out)


def _disparity(level: RefLevel, reference: Reference) -> NDArray[np.float32]:
    sign = np.float32(-1.0 if reference == "left" else 1.0)
    disp = (sign * level.dx_subpixel).astype(np.float32)
    return np.where(level.valid, disp, np.float32(np.nan)).astype(np.float32)


def _coarse_centres(
    fine_shape: tuple[int, int],
    coarse_shape: tuple[int, int],
    cfg: RefStereoConfig,
    coarse: RefLevel,
) -> NDArray[np.int64]:
    centres = np.zeros((cfg.fine_rows, cfg.fine_cols, 2), np.int64)
    for r, c, _, _, rr, cc in _fine_cells(fine_shape, coarse_shape, cfg):
        if coarse.min_sad[rr, cc] != NO_SAD:  # some candidate was inside the image
            centres[r, c] = (2 * int(coarse.dx[rr, cc]), 2 * int(coarse.dy[rr, cc]))
    return centres


def _fine_cells(
    fine_shape: tuple[int, int], coarse_shape: tuple[int, int], cfg: RefStereoConfig
) -> Iterator[tuple[int, int, int, int, int, int]]:
    """Each fine cell's (row, column, x0, y0) with the coarse cell (row, column) it lies in."""
    fh, fw = fine_shape
    ch, cw = coarse_shape
    b, cb = cfg.fine_block, cfg.coarse_block
    mx, my = grid_margins(fw, fh, cfg.fine_cols, cfg.fine_rows, b)
    cmx, cmy = grid_margins(cw, ch, cfg.coarse_cols, cfg.coarse_rows, cb)
    for r in range(cfg.fine_rows):
        y0 = my + r * b
        rr = min(max(((y0 + b // 2) // 2 - cmy) // cb, 0), cfg.coarse_rows - 1)
        for c in range(cfg.fine_cols):
            x0 = mx + c * b
            cc = min(max(((x0 + b // 2) // 2 - cmx) // cb, 0), cfg.coarse_cols - 1)
            yield r, c, x0, y0, rr, cc


def _edge_reach(
    fine_shape: tuple[int, int],
    coarse_shape: tuple[int, int],
    cfg: RefStereoConfig,
    coarse: RefLevel,
    reference: Reference,
    centres: NDArray[np.int64],
) -> NDArray[np.int64]:
    """The dx a fine cell's window must take in (``docs/matching.md``, the edge rule): one
    past the searched image's edge when its coarse cell is invalid and the image cut that
    cell's one-sided window on the side the search runs to, its rows then centred on dy 0
    (written into ``centres``); otherwise an empty reach."""
    _, fw = fine_shape
    ch, cw = coarse_shape
    b, cb = cfg.fine_block, cfg.coarse_block
    cmx, _ = grid_margins(cw, ch, cfg.coarse_cols, cfg.coarse_rows, cb)
    cnx = cfg.coarse_search_w - cb + 1
    big = 1 << 40
    reach = np.zeros((cfg.fine_rows, cfg.fine_cols, 2), np.int64)
    reach[..., 0], reach[..., 1] = big, -big
    if not cfg.reject_cut_edge:
        return reach
    for r, c, x0, _, rr, cc in _fine_cells(fine_shape, coarse_shape, cfg):
        if coarse.reason[rr, cc] == REASON_VALID:
            continue
        cx0 = cmx + cc * cb
        if reference == "right" and cw - cb - cx0 < cnx - 1:
            reach[r, c, 1] = fw - b - x0 + 1
        elif reference == "left" and cx0 < cnx - 1:
            reach[r, c, 0] = -x0 - 1
        else:
            continue
        centres[r, c, 1] = 0  # the invalid coarse cell's dy is no evidence
    return reach


def stereo_match(
    left: Image,
    right: Image,
    cfg: RefStereoConfig,
    reference: Reference = "left",
    coarse_left: Image | None = None,
    coarse_right: Image | None = None,
) -> RefStereoResult:
    """Coarse-to-fine stereo for one reference direction, the dy rule applied to its fine level."""
    res = _stereo_levels(left, right, cfg, reference, coarse_left, coarse_right)
    _dy_rule(res.level, cfg.max_dy_from_median)
    res.disparity = _disparity(res.level, reference)
    return res


DY_RULE_MIN_CELLS = 8


def _dy_rule(level: RefLevel, bound: float) -> None:
    """Valid cells more than ``bound`` px from the median dy of the level's valid cells (taken
    before any is marked) become not unique; off for ``bound == 0`` or under 8 valid cells."""
    valid = level.valid
    if bound <= 0 or int(valid.sum()) < DY_RULE_MIN_CELLS:
        return
    dy = level.dy.astype(np.float64)
    median = float(np.median(dy[valid]))
    level.reason[valid & (np.abs(dy - median) > bound)] = REASON_NOT_UNIQUE


def _sad_image(image: Image, cfg: RefStereoConfig) -> Image:
    """The image the SADs are taken on: as it is, or its capped x-Sobel."""
    return image if cfg.prefilter == "none" else xsobel(image, cfg.prefilter_cap)


def _coarse_level(
    ctmpl: Image,
    csrch: Image,
    cfg: RefStereoConfig,
    placement: Placement,
    centres: NDArray[np.int64] | None,
    search_h: int,
) -> RefLevel:
    """The coarse grid on the half-size images under the config's rules: the one-sided search
    (``placement`` epipolar, no centres) or the dy-bounded pass's (centred, ``search_h`` its
    rows)."""
    return match_grid(
        _sad_image(ctmpl, cfg),
        _sad_image(csrch, cfg),
        cols=cfg.coarse_cols,
        rows=cfg.coarse_rows,
        block=cfg.coarse_block,
        search_w=cfg.coarse_search_w,
        search_h=search_h,
        placement=placement,
        centres=centres,
        min_texture=cfg.min_texture,
        uniqueness=cfg.uniqueness,
        subpixel=cfg.subpixel,
        subpixel_fit=cfg.subpixel_fit,
        texture_image=ctmpl,
        uniqueness_span=cfg.uniqueness_span,
        reject_cut_edge=cfg.reject_cut_edge,
        low_texture_uniqueness=cfg.low_texture_uniqueness,
    )


def _fine_level(
    tmpl: Image,
    srch: Image,
    cfg: RefStereoConfig,
    centres: NDArray[np.int64],
    reach: NDArray[np.int64] | None = None,
    search_h: int | None = None,
) -> RefLevel:
    """The fine grid with its windows centred on ``centres`` (the coarse level's or a
    re-match's proposals), under the config's fine rules; ``search_h`` replaces the config's
    (the dy-bounded pass)."""
    return match_grid(
        _sad_image(tmpl, cfg),
        _sad_image(srch, cfg),
        cols=cfg.fine_cols,
        rows=cfg.fine_rows,
        block=cfg.fine_block,
        search_w=cfg.fine_search_w,
        search_h=cfg.fine_search_h if search_h is None else search_h,
        placement="centred",
        centres=centres,
        min_texture=cfg.min_texture,
        uniqueness=cfg.uniqueness,
        subpixel=cfg.subpixel,
        subpixel_fit=cfg.subpixel_fit,
        texture_image=tmpl,
        uniqueness_span=cfg.uniqueness_span,
        reject_cut_edge=cfg.reject_cut_edge,
        low_texture_uniqueness=cfg.low_texture_uniqueness,
        reach=reach,
    )


def _stereo_levels(
    left: Image,
    right: Image,
    cfg: RefStereoConfig,
    reference: Reference,
    coarse_left: Image | None,
    coarse_right: Image | None,
) -> RefStereoResult:
    """Both levels of one direction, no dy rule."""
    if (coarse_left is None) != (coarse_right is None):
        raise ValueError("pass both coarse images or neither")
    cl = downsample(left) if coarse_left is None else coarse_left
    cr = downsample(right) if coarse_right is None else coarse_right
    if reference == "left":
        tmpl, srch, ctmpl, csrch = left, right, cl, cr
        placement: Placement = "epipolar_left"
    else:
        tmpl, srch, ctmpl, csrch = right, left, cr, cl
        placement = "epipolar_right"

    coarse = _coarse_level(ctmpl, csrch, cfg, placement, None, cfg.coarse_search_h)
    centres = _coarse_centres(
        (tmpl.shape[0], tmpl.shape[1]), (ctmpl.shape[0], ctmpl.shape[1]), cfg, coarse
    )
    reach = _edge_reach(
        (tmpl.shape[0], tmpl.shape[1]),
        (ctmpl.shape[0], ctmpl.shape[1]),
        cfg,
        coarse,
        reference,
        centres,
    )
    fine = _fine_level(tmpl, srch, cfg, centres, reach)
    coarse_result = RefStereoResult(coarse, _disparity(coarse, reference), None)
    return RefStereoResult(fine, _disparity(fine, reference), coarse_result)


def _partners(cfg: RefStereoConfig, width: int, c: int, d: int) -> list[int]:
    """The other direction's cells (maybe outside the grid) that a cell in column ``c`` matched
    at ``d`` is compared with."""
    b = cfg.fine_block
    mx = (width - cfg.fine_cols * b) // 2
    x = mx + c * b + d  # the matched block's first pixel in the other image
    if cfg.lr_rule == "centre":
        return [(x + b // 2 - mx) // b]
    return [(x - mx) // b, (x + b - 1 - mx) // b]  # the cells of its first and last pixel


def _lr_marks(
    own: RefLevel, other: RefLevel, cfg: RefStereoConfig, width: int
) -> NDArray[np.bool_]:
    """Valid cells that no partner with a best (``min_sad`` not ``NO_SAD``) confirms."""
    marks = np.zeros(own.reason.shape, np.bool_)
    for r in range(cfg.fine_rows):
        for c in range(cfg.fine_cols):
            if own.reason[r, c] != REASON_VALID:
                continue
            d = int(own.dx[r, c])
            marks[r, c] = not any(
                0 <= cp < cfg.fine_cols
                and other.min_sad[r, cp] != NO_SAD
                and abs(d + int(other.dx[r, cp])) <= cfg.lr_tolerance
                for cp in _partners(cfg, width, c, d)
            )
    return marks


def _copy(level: RefLevel) -> RefLevel:
    return RefLevel(
        level.dx.copy(),
        level.dy.copy(),
        level.dx_subpixel.copy(),
        level.min_sad.copy(),
        level.second_sad.copy(),
        level.texture.copy(),
        level.reason.copy(),
    )


def _checked(
    lv: RefLevel, rv: RefLevel, cfg: RefStereoConfig, width: int
) -> tuple[RefLevel, RefLevel]:
    """Copies of both directions' fine levels after the left-right check and the dy rule."""
    lc, rc = _copy(lv), _copy(rv)
    marks_l = _lr_marks(lc, rc, cfg, width)
    marks_r = _lr_marks(rc, lc, cfg, width)
    lc.reason[marks_l] = REASON_LR_INCONSISTENT
    rc.reason[marks_r] = REASON_LR_INCONSISTENT
    _dy_rule(lc, cfg.max_dy_from_median)
    _dy_rule(rc, cfg.max_dy_from_median)
    return lc, rc


REMATCH_MIN_NEIGHBOURS = 2
REMATCH_SPREAD = 2


def _neighbour_centre(level: RefLevel, r: int, c: int) -> tuple[int, int] | None:
    """The lower-median (dx, dy) of the valid cells among the 8 around (r, c), if at least 2
    are valid and their dx lie within 2 px."""
    rows, cols = level.reason.shape
    near = [
        (rr, cc)
        for rr in range(max(r - 1, 0), min(r + 2, rows))
        for cc in range(max(c - 1, 0), min(c + 2, cols))
        if (rr, cc) != (r, c) and level.reason[rr, cc] == REASON_VALID
    ]
    if len(near) < REMATCH_MIN_NEIGHBOURS:
        return None
    dxs = sorted(int(level.dx[p]) for p in near)
    dys = sorted(int(level.dy[p]) for p in near)
    if dxs[-1] - dxs[0] > REMATCH_SPREAD:
        return None
    return dxs[(len(dxs) - 1) // 2], dys[(len(dys) - 1) // 2]


Proposals = dict[tuple[int, int], tuple[int, int]]


def _neighbour_proposals(level: RefLevel) -> Proposals:
    out: Proposals = {}
    rows, cols = level.reason.shape
    for r in range(rows):
        for c in range(cols):
            if level.reason[r, c] in (REASON_NOT_UNIQUE, REASON_LR_INCONSISTENT):
                centre = _neighbour_centre(level, r, c)
                if centre is not None:
                    out[(r, c)] = centre
    return out


def _partner_proposals(
    this: RefLevel, other: RefLevel, cfg: RefStereoConfig, width: int
) -> Proposals:
    """Invalid partners of the left-right failures that their neighbours back, centred on the
    opposite displacement; the first proposal (row-major) wins."""
    out: Proposals = {}
    rows, cols = this.reason.shape
    for r in range(rows):
        for c in range(cols):
            if this.reason[r, c] != REASON_LR_INCONSISTENT:
                continue
            centre = _neighbour_centre(this, r, c)
            d = int(this.dx[r, c])
            if centre is None or abs(d - centre[0]) > REMATCH_SPREAD:
                continue
            for cp in _partners(cfg, width, c, d):
                if 0 <= cp < cols and other.reason[r, cp] != REASON_VALID:
                    out.setdefault((r, cp), (-d, -int(this.dy[r, c])))
    return out


def _rematch(
    level: RefLevel,
    proposals: Proposals,
    tmpl: Image,
    srch: Image,
    cfg: RefStereoConfig,
) -> None:
    """Matches the proposed cells again, windows centred on the proposals, and keeps the new
    matches that are valid."""
    if not proposals:
        return
    centres = np.zeros((cfg.fine_rows, cfg.fine_cols, 2), np.int64)
    for (r, c), centre in proposals.items():
        centres[r, c] = centre
    new = _fine_level(tmpl, srch, cfg, centres)
    take = np.zeros(level.reason.shape, np.bool_)
    for r, c in proposals:
        take[r, c] = new.reason[r, c] == REASON_VALID
    for name in ("dx", "dy", "dx_subpixel", "min_sad", "second_sad", "texture", "reason"):
        getattr(level, name)[take] = getattr(new, name)[take]


DY_PASS_BOUND = 1.0


def _dy_range(median: float, bound: float, fny: int) -> tuple[int, int] | None:
    """The fine rows ``lo..=hi`` with ``|dy - median| <= bound``; None when ``bound`` is 0,
    no row is accepted or they outnumber the fine window's ``fny`` rows."""
    if bound <= 0:
        return None
    lo, hi = math.ceil(median - bound), math.floor(median + bound)
    return (lo, hi) if lo <= hi and hi - lo + 1 <= fny else None


def _dy_pass(
    level: RefLevel,
    checked: RefLevel,
    images: tuple[Image, Image, Image, Image],
    cfg: RefStereoConfig,
    reference: Reference,
) -> None:
    """The dy-bounded pass of one direction: the checked level's cells that are not unique or
    failed the left-right check with their best outside the rows within 1 px
    (``DY_PASS_BOUND``) and the dy rule's bound of the median dy of its valid cells, searched
    again over those rows alone: the coarse cell over its whole one-sided dx range, the fine
    cell centred on twice that best. ``images``: template, searched, and their coarse
    halves. Keeps the new matches that are valid."""
    tmpl, srch, ctmpl, csrch = images
    valid = checked.valid
    if int(valid.sum()) < DY_RULE_MIN_CELLS:
        return
    fny = cfg.fine_search_h - cfg.fine_block + 1
    median = float(np.median(checked.dy[valid].astype(np.float64)))
    rows = _dy_range(median, min(cfg.max_dy_from_median, DY_PASS_BOUND), fny)
    if rows is None:
        return
    lo, hi = rows
    todo = np.isin(checked.reason, (REASON_NOT_UNIQUE, REASON_LR_INCONSISTENT)) & (
        (checked.dy < lo) | (checked.dy > hi)
    )
    if not bool(todo.any()):
        return
    clo, chi = lo // 2, (hi + 1) // 2
    cnx, cny = cfg.coarse_search_w - cfg.coarse_block + 1, chi - clo + 1
    dx_lo = -(cnx - 1) if reference == "left" else 0
    coarse_centres = np.zeros((cfg.coarse_rows, cfg.coarse_cols, 2), np.int64)
    coarse_centres[...] = (dx_lo + cnx // 2, clo + cny // 2)
    coarse = _coarse_level(ctmpl, csrch, cfg, "centred", coarse_centres, cfg.coarse_block + cny - 1)
    ny = hi - lo + 1
    centres = np.zeros((cfg.fine_rows, cfg.fine_cols, 2), np.int64)
    searched = np.zeros(todo.shape, np.bool_)
    shapes = ((tmpl.shape[0], tmpl.shape[1]), (ctmpl.shape[0], ctmpl.shape[1]))
    for r, c, _, _, rr, cc in _fine_cells(*shapes, cfg):
        if todo[r, c] and coarse.min_sad[rr, cc] != NO_SAD:
            centres[r, c] = (2 * int(coarse.dx[rr, cc]), lo + ny // 2)
            searched[r, c] = True
    new = _fine_level(tmpl, srch, cfg, centres, search_h=cfg.fine_block + ny - 1)
    take = searched & (new.reason == REASON_VALID)
    for name in ("dx", "dy", "dx_subpixel", "min_sad", "second_sad", "texture", "reason"):
        getattr(level, name)[take] = getattr(new, name)[take]


def stereo_match_both(
    left: Image, right: Image, cfg: RefStereoConfig
) -> tuple[RefStereoResult, RefStereoResult]:
    """Both directions with the left-right check, then the dy rule, applied to the fine level;
    with ``rematch``, the neighbour pass, the partner pass and the dy-bounded pass, each
    followed by the checks."""
    res_l = _stereo_levels(left, right, cfg, "left", None, None)
    res_r = _stereo_levels(left, right, cfg, "right", None, None)
    width = left.shape[1]
    lv, rv = res_l.level, res_r.level
    lc, rc = _checked(lv, rv, cfg, width)
    if cfg.rematch:
        _rematch(lv, _neighbour_proposals(lc), left, right, cfg)
        _rematch(rv, _neighbour_proposals(rc), right, left, cfg)
        lc, rc = _checked(lv, rv, cfg, width)
        pl = _partner_proposals(rc, lc, cfg, width)
        pr = _partner_proposals(lc, rc, cfg, width)
        _rematch(lv, pl, left, right, cfg)
        _rematch(rv, pr, right, left, cfg)
        lc, rc = _checked(lv, rv, cfg, width)
        cl, cr = downsample(left), downsample(right)
        _dy_pass(lv, lc, (left, right, cl, cr), cfg, "left")
        _dy_pass(rv, rc, (right, left, cr, cl), cfg, "right")
        lc, rc = _checked(lv, rv, cfg, width)
    res_l.level, res_r.level = lc, rc
    res_l.disparity = _disparity(lc, "left")
    res_r.disparity = _disparity(rc, "right")
    return res_l, res_r


def motion_match(
    prev: Image,
    curr: Image,
    cfg: RefMotionConfig,
    predicted: NDArray[np.floating] | None = None,
) -> RefLevel:
    """Motion vectors from ``prev`` (template) to ``curr`` (searched), windows centred on the
    per-cell prediction ``(rows, cols, 2)`` of ``(dx, dy)`` rounded half away from zero."""
    if predicted is None:
        centres = np.zeros((cfg.rows, cfg.cols, 2), np.int64)
    else:
        centres = round_half_away(predicted)
    return match_grid(
        prev,
        curr,
        cols=cfg.cols,
        rows=cfg.rows,
        block=cfg.block,
        search_w=cfg.search_w,
        search_h=cfg.search_h,
        placement="centred",
        centres=centres,
        min_texture=cfg.min_texture,
        uniqueness=cfg.uniqueness,
        subpixel=False,
    )
