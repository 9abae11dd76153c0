//! Fixtures shared by the unit tests of several stages: the paper's fine grid without margins,
//! a well-matched cell at a given disparity, band-limited texture and per-pixel noise.

use crate::matching::block::{CellMatch, Grid, Reason};

/// Columns of the paper's fine grid.
pub(crate) const COLS: usize = 16;
/// Rows of the paper's fine grid.
pub(crate) const ROWS: usize = 10;

/// The paper's fine grid, 16×10 cells of 16 px, without margins (a 256 px wide image).
pub(crate) fn grid() -> Grid {
    Grid {
        cols: COLS,
        rows: ROWS,
        block: 16,
        margin_x: 0,
        margin_y: 0,
    }
}

/// A valid, unique, well-textured stereo cell at disparity `d` (fine px): SAD 100 against a
/// texture sum of 4000, far below any mismatch ratio.
pub(crate) fn matched_cell(d: f32) -> CellMatch {
    CellMatch {
        dx: -(d as i32),
        dy: 0,
        dx_subpixel: -d,
        min_sad: 100,
        second_sad: 5000,
        texture_sum: 4000,
        texture: 8.3,
        reason: Reason::Valid,
    }
}

/// Band-limited, non-periodic texture (see [`crate::synthetic::value_noise`]), seed 0.
pub(crate) fn texture(x: i64, y: i64) -> u8 {
    crate::synthetic::value_noise(x, y, 0).round() as u8
}

/// Per-pixel hashed noise in `0..=255`: texture with detail at every pixel, for the tests of
/// pixel-resolution measurements (a column's edge is sharp to the pixel).
pub(crate) fn pixel_noise(x: i64, y: i64) -> u8 {
    let mut v = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    v ^= v >> 29;
    v = v.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    (v >> 56) as u8
}
