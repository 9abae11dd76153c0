"""Synthetic scenes with known geometry: the matchers recover it where it is recoverable.

The scenes are fronto-parallel layers of band-limited texture at the paper's sizes (256x240,
16x10 fine cells and 8x5 coarse cells of 16 px). Which cells are *recoverable* is computed from
the per-pixel layer labels of the rendering, not hand-listed: a cell counts when its template shows
one textured layer, the same layer is visible where that block lands in the other image, and the
same holds for the coarse cell that centres its fine window.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import pytest
from numpy.typing import NDArray

import stereo_sketch as ss
from tests import reference_matchers as ref
from tests.scenes import Pair, layered_pair, quantise, texture

H, W, M = 240, 256, 64  # image size and the canvas margin around it
CFG = ref.RefStereoConfig()  # the paper's sizes
Reference = Literal["left", "right"]


def _canvas() -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    ys, xs = np.mgrid[0 : H + 2 * M, 0 : W + 2 * M]
    return ys - M, xs - M  # image coordinates of the canvas


def true_shift(pair: Pair, layer: int, reference: Reference) -> tuple[int, int]:
    """The integer (dx, dy) that the matcher should find for a cell showing ``layer``."""
    d = pair.disparities[layer]
    return (-d, -pair.dy) if reference == "left" else (d, pair.dy)


def _uniform(labels: NDArray[np.int64], x: int, y: int, w: int, h: int) -> int | None:
    """The one label of the rectangle, or None if it is mixed or leaves the image."""
    if x < 0 or y < 0 or x + w > labels.shape[1] or y + h > labels.shape[0]:
        return None
    patch = labels[y : y + h, x : x + w]
    k = int(patch[0, 0])
    return k if bool(np.all(patch == k)) else None


def _footprint_clean(pair: Pair, reference: Reference, x: int, y: int, size: int) -> int | None:
    """The layer shown by the template rectangle if that layer is also what the other image shows
    at the true match, else None."""
    tl, sl = (
        (pair.left_labels, pair.right_labels)
        if reference == "left"
        else (pair.right_labels, pair.left_labels)
    )
    k = _uniform(tl, x, y, size, size)
    if k is None:
        return None
    dx, dy = true_shift(pair, k, reference)
    return k if _uniform(sl, x + dx, y + dy, size, size) == k else None


def recoverable(pair: Pair, reference: Reference, textured: set[int]) -> NDArray[np.int64]:
    """Per fine cell: the layer whose shift must be found, or -1 where none is guaranteed."""
    b, cb = CFG.fine_block, CFG.coarse_block
    mx, my = ref.grid_margins(W, H, CFG.fine_cols, CFG.fine_rows, b)
    cmx, cmy = ref.grid_margins(W // 2, H // 2, CFG.coarse_cols, CFG.coarse_rows, cb)
    out = np.full((CFG.fine_rows, CFG.fine_cols), -1, np.int64)
    for r in range(CFG.fine_rows):
        for c in range(CFG.fine_cols):
            x0, y0 = mx + c * b, my + r * b
            k = _footprint_clean(pair, reference, x0, y0, b)
            if k is None or k not in textured:
                continue
            cc = min(max(((x0 + b // 2) // 2 - cmx) // cb, 0), CFG.coarse_cols - 1)
            rr = min(max(((y0 + b // 2) // 2 - cmy) // cb, 0), CFG.coarse_rows - 1)
            # The coarse cell, in fine pixels, must show the same layer, visibly matched.
            ck = _footprint_clean(pair, reference, 2 * (cmx + cc * cb), 2 * (cmy + rr * cb), 2 * cb)
            if ck == k:
                out[r, c] = k
    return out


def lr_partner(c: int, dx: int) -> int:
    """The other direction's column that holds the centre of the block matched at ``dx``."""
    b = CFG.fine_block
    mx = (W - CFG.fine_cols * b) // 2
    return (mx + c * b + dx + b // 2 - mx) // b


def both_recoverable(pair: Pair, textured: set[int]) -> dict[Reference, NDArray[np.int64]]:
    """Recoverable cells whose left-right partner is recoverable too (so the LR check passes)."""
    rec: dict[Reference, NDArray[np.int64]] = {
        "left": recoverable(pair, "left", textured),
        "right": recoverable(pair, "right", textured),
    }
    out: dict[Reference, NDArray[np.int64]] = {}
    sides: list[tuple[Reference, Reference]] = [("left", "right"), ("right", "left")]
    for me, other in sides:
        mine = rec[me].copy()
        for r, c in zip(*np.nonzero(mine >= 0), strict=True):
            dx, _ = true_shift(pair, int(mine[r, c]), me)
            cp = lr_partner(int(c), dx)
            if not (0 <= cp < CFG.fine_cols and rec[other][r, cp] == mine[r, c]):
                mine[r, c] = -1
        out[me] = mine
    return out


def assert_recovers(
    result: Any, pair: Pair, cells: NDArray[np.int64], reference: Reference
) -> None:
    """Every cell with a layer in ``cells`` is valid with that layer's exact integer shift and a
    sub-pixel disparity within 0.25 px."""
    rs, cs = np.nonzero(cells >= 0)
    assert rs.size > 0
    for r, c in zip(rs.tolist(), cs.tolist(), strict=True):
        k = int(cells[r, c])
        dx, dy = true_shift(pair, k, reference)
        where = f"{reference} cell (row {r}, col {c}), layer {k}"
        assert int(result.reason[r, c]) == ss.REASON_VALID, where
        assert (int(result.dx[r, c]), int(result.dy[r, c])) == (dx, dy), where
        assert abs(float(result.dx_subpixel[r, c]) - dx) <= 0.25, where
        assert abs(float(result.disparity[r, c]) - pair.disparities[k]) <= 0.25, where


# --------------------------------------------------------------------------------------------
# (a) Two depths, a vertical calibration offset and a textureless patch
# --------------------------------------------------------------------------------------------

FAR, NEAR, DY = 6, 20, 2


def two_depth_scene(seed: int) -> Pair:
    """A far background at disparity 6, a near horizontal band at disparity 20 (scene rows
    96..143, so that coarse row 2 lies inside it in both images), a flat grey patch in the
    background (x >= 160, y >= 168), and the right camera 2 px off vertically. Sensor noise of
    2 grey levels in each image."""
    rng = np.random.default_rng(seed)
    sy, sx = _canvas()
    bg = texture(rng, H + 2 * M, W + 2 * M)
    fg = texture(rng, H + 2 * M, W + 2 * M)
    flat = np.full(bg.shape, 128.0)
    everywhere = np.ones(bg.shape, np.bool_)
    patch = (sx >= 160) & (sy >= 168)
    band = (sy >= 96) & (sy < 144)
    layers = [(bg, everywhere, FAR), (flat, patch, FAR), (fg, band, NEAR)]
    return layered_pair(layers, H, W, dy=DY, rng=rng, noise=2.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("reference", ["left", "right"])
def test_two_depths_and_vertical_offset_are_recovered(seed: int, reference: Reference) -> None:
    pair = two_depth_scene(seed)
    m = ss.StereoMatcher(ss.StereoConfig())
    res = m.match(pair.left, pair.right, reference=reference)
    cells = recoverable(pair, reference, textured={0, 2})
    # Both depths are present among the checked cells, and many cells are checked.
    assert {0, 2} <= set(cells[cells >= 0].tolist())
    assert int(np.count_nonzero(cells >= 0)) >= 60
    assert_recovers(res, pair, cells, reference)

    # The coarse level found the halved shift of each pure coarse cell.
    coarse = res.coarse
    assert coarse is not None
    assert coarse.dx.shape == (CFG.coarse_rows, CFG.coarse_cols)
    for r, c in zip(*np.nonzero(cells >= 0), strict=True):
        k = int(cells[r, c])
        dx, dy = true_shift(pair, k, reference)
        assert (int(coarse.dx[r // 2, c // 2]), int(coarse.dy[r // 2, c // 2])) == (
            dx // 2,
            dy // 2,
        )

    # Textureless cells (the template wholly inside the flat patch) are invalid as low-texture.
    labels = pair.left_labels if reference == "left" else pair.right_labels
    b = CFG.fine_block
    mx, my = ref.grid_margins(W, H, CFG.fine_cols, CFG.fine_rows, b)
    flat_cells = [
        (r, c)
        for r in range(CFG.fine_rows)
        for c in range(CFG.fine_cols)
        if _uniform(labels, mx + c * b, my + r * b, b, b) == 1
    ]
    assert len(flat_cells) >= 10
    for r, c in flat_cells:
        assert int(res.reason[r, c]) == ss.REASON_LOW_TEXTURE, (r, c)
        assert not bool(res.valid[r, c])
        assert np.isnan(res.disparity[r, c])
        assert float(res.texture[r, c]) < 3.0


def test_two_depths_survive_the_lr_check() -> None:
    pair = two_depth_scene(3)
    both = ss.StereoMatcher(ss.StereoConfig()).match_both(pair.left, pair.right)
    cells = both_recoverable(pair, textured={0, 2})
    assert int(np.count_nonzero(cells["left"] >= 0)) >= 50
    assert_recovers(both.left, pair, cells["left"], "left")
    assert_recovers(both.right, pair, cells["right"], "right")


def test_subpixel_off_gives_integer_disparity() -> None:
    pair = two_depth_scene(4)
    res = ss.StereoMatcher(ss.StereoConfig(subpixel=False)).match(pair.left, pair.right)
    valid = np.asarray(res.valid)
    assert int(np.count_nonzero(valid)) > 100
    np.testing.assert_array_equal(res.dx_subpixel, res.dx.astype(np.float32))
    np.testing.assert_array_equal(res.disparity[valid], -res.dx[valid].astype(np.float32))


# --------------------------------------------------------------------------------------------
# (b) A foreground patch occluding the background: the half-occluded band
# --------------------------------------------------------------------------------------------

BG, FG = 4, 36


def occlusion_scene(seed: int) -> Pair:
    """A textured background at disparity 4 and a textured patch at disparity 36 over left
    x 128..191, y 72..167 (grid- and coarse-aligned). In the left image the background at
    x 96..127 is hidden from the right camera; in the right image the background at x 156..187."""
    rng = np.random.default_rng(seed)
    sy, sx = _canvas()
    bg = texture(rng, H + 2 * M, W + 2 * M)
    fg = texture(rng, H + 2 * M, W + 2 * M)
    patch = (sx >= 128) & (sx < 192) & (sy >= 72) & (sy < 168)
    return layered_pair(
        [(bg, np.ones(bg.shape, np.bool_), BG), (fg, patch, FG)], H, W, rng=rng, noise=2.0
    )


def occluded_cells(pair: Pair, reference: Reference) -> list[tuple[int, int]]:
    """Cells whose template shows background that the other camera cannot see at all."""
    tl, sl = (
        (pair.left_labels, pair.right_labels)
        if reference == "left"
        else (pair.right_labels, pair.left_labels)
    )
    b = CFG.fine_block
    mx, my = ref.grid_margins(W, H, CFG.fine_cols, CFG.fine_rows, b)
    dx, dy = true_shift(pair, 0, reference)
    return [
        (r, c)
        for r in range(CFG.fine_rows)
        for c in range(CFG.fine_cols)
        if _uniform(tl, mx + c * b, my + r * b, b, b) == 0
        and _uniform(sl, mx + c * b + dx, my + r * b + dy, b, b) == 1
    ]


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_half_occluded_band_is_caught_by_the_lr_check(seed: int) -> None:
    pair = occlusion_scene(seed)
    # uniqueness = 1 turns the uniqueness test off (and the dy rule is off, as it calls an
    # ambiguous cell matched rows off not unique; and the re-match, whose second look at an LR
    # failure the uniqueness test vets), so that only the LR check can reject. With the default
    # thresholds the re-match leaves the band invalid (the test below).
    m = ss.StereoMatcher(ss.StereoConfig(uniqueness=1.0, max_dy_from_median=0.0, rematch=False))
    both = m.match_both(pair.left, pair.right)
    sides: list[tuple[Reference, ss.StereoResult]] = [("left", both.left), ("right", both.right)]
    for reference, res in sides:
        occ = occluded_cells(pair, reference)
        # Rows 2-7 of left columns 6-7 and of right column 10 (see occlusion_scene).
        assert len(occ) == (12 if reference == "left" else 6), (reference, occ)
        single = m.match(pair.left, pair.right, reference=reference)
        for r, c in occ:
            assert int(res.reason[r, c]) == ss.REASON_LR_INCONSISTENT, (reference, r, c)
            assert np.isnan(res.disparity[r, c])
            # Matched one way only, the same cell looks fine: it is the LR check that catches it.
            assert int(single.reason[r, c]) == ss.REASON_VALID, (reference, r, c)
    cells = both_recoverable(pair, textured={0, 1})
    assert {0, 1} <= set(cells["left"][cells["left"] >= 0].tolist())
    assert_recovers(both.left, pair, cells["left"], "left")
    assert_recovers(both.right, pair, cells["right"], "right")


def test_half_occluded_band_is_invalid_with_default_thresholds() -> None:
    pair = occlusion_scene(5)
    both = ss.StereoMatcher(ss.StereoConfig()).match_both(pair.left, pair.right)
    sides: list[tuple[Reference, ss.StereoResult]] = [("left", both.left), ("right", both.right)]
    for reference, res in sides:
        for r, c in occluded_cells(pair, reference):
            assert int(res.reason[r, c]) in (ss.REASON_NOT_UNIQUE, ss.REASON_LR_INCONSISTENT)
    cells = both_recoverable(pair, textured={0, 1})
    assert int(np.count_nonzero(cells["left"] >= 0)) >= 70
    assert_recovers(both.left, pair, cells["left"], "left")
    assert_recovers(both.right, pair, cells["right"], "right")


# --------------------------------------------------------------------------------------------
# (c) Motion: a known frame shift, and a prediction that steers the window
# --------------------------------------------------------------------------------------------

MB = 16  # motion block (the default config)


def motion_frames(
    seed: int, sx: int, sy: int
) -> tuple[NDArray[np.uint8], NDArray[np.uint8], NDArray[np.bool_]]:
    """``prev`` and ``curr = prev`` moved by ``(sx, sy)``, with a flat patch (returned as the
    ``prev`` mask) that moves with the scene."""
    rng = np.random.default_rng(seed)
    sy_, sx_ = _canvas()
    scene = texture(rng, H + 2 * M, W + 2 * M)
    flat = (sx_ >= 32) & (sx_ < 96) & (sy_ >= 136) & (sy_ < 200)
    scene[flat] = 90.0
    prev = quantise(scene[M : M + H, M : M + W], rng, 2.0)
    curr = quantise(scene[M - sy : M - sy + H, M - sx : M - sx + W], rng, 2.0)
    return prev, curr, flat[M : M + H, M : M + W]


def motion_cells(flat: NDArray[np.bool_], sx: int, sy: int) -> NDArray[np.bool_]:
    """Cells whose template is wholly textured and whose true match lies inside the image."""
    mx, my = ref.grid_margins(W, H, 16, 10, MB)
    out = np.zeros((10, 16), np.bool_)
    for r in range(10):
        for c in range(16):
            x0, y0 = mx + c * MB, my + r * MB
            inside = 0 <= x0 + sx <= W - MB and 0 <= y0 + sy <= H - MB
            out[r, c] = inside and not bool(flat[y0 : y0 + MB, x0 : x0 + MB].any())
    return out


def test_motion_recovers_a_known_shift_and_flat_cells_are_low_texture() -> None:
    sx, sy = 5, -3
    prev, curr, flat = motion_frames(0, sx, sy)
    mv = ss.MotionMatcher(ss.MotionConfig()).match(prev, curr)
    cells = motion_cells(flat, sx, sy)
    assert int(np.count_nonzero(cells)) >= 120
    np.testing.assert_array_equal(mv.dx[cells], sx)
    np.testing.assert_array_equal(mv.dy[cells], sy)
    np.testing.assert_array_equal(mv.reason[cells], ss.REASON_VALID)
    mx, my = ref.grid_margins(W, H, 16, 10, MB)
    flat_cells = [
        (r, c)
        for r in range(10)
        for c in range(16)
        if bool(flat[my + r * MB : my + (r + 1) * MB, mx + c * MB : mx + (c + 1) * MB].all())
    ]
    assert len(flat_cells) >= 4
    for r, c in flat_cells:
        assert int(mv.reason[r, c]) == ss.REASON_LOW_TEXTURE


def test_prediction_steers_the_motion_window() -> None:
    sx, sy = 21, 7  # beyond the unpredicted window (dx -8..8, dy -4..4)
    prev, curr, flat = motion_frames(1, sx, sy)
    m = ss.MotionMatcher(ss.MotionConfig())
    cells = motion_cells(flat, sx, sy)
    assert int(np.count_nonzero(cells)) >= 100

    plain = m.match(prev, curr)
    assert bool(np.all(np.abs(plain.dx) <= 8)) and bool(np.all(np.abs(plain.dy) <= 4))
    assert not bool(np.any((plain.dx == sx) & (plain.dy == sy)))

    # Halves round away from zero: (20.5, 6.5) centres the window on (21, 7) exactly.
    exact = m.match(prev, curr, predicted=np.full((10, 16, 2), (20.5, 6.5)))
    np.testing.assert_array_equal(exact.dx[cells], sx)
    np.testing.assert_array_equal(exact.dy[cells], sy)
    np.testing.assert_array_equal(exact.reason[cells], ss.REASON_VALID)

    # An approximate prediction still finds it; a per-cell prediction steers cell by cell.
    rough = m.match(prev, curr, predicted=np.full((10, 16, 2), (15.0, 9.6)))
    np.testing.assert_array_equal(rough.dx[cells], sx)
    np.testing.assert_array_equal(rough.dy[cells], sy)
    mixed = np.zeros((10, 16, 2))
    mixed[:, 0::2] = (21.0, 7.0)
    per_cell = m.match(prev, curr, predicted=mixed)
    even = cells.copy()
    even[:, 1::2] = False
    np.testing.assert_array_equal(per_cell.dx[even], sx)
    np.testing.assert_array_equal(per_cell.dy[even], sy)
    assert bool(np.all(np.abs(per_cell.dx[:, 1::2]) <= 8))
