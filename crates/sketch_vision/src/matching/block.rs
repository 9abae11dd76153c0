//! The block matcher shared by stereo and motion: a grid of cells, a window of candidate
//! displacements per cell, the best and second-best SAD, texture, validity and sub-pixel refinement.
//!
//! The exact definition (margins, scan order, ties, reasons) is `docs/matching.md`; the numpy
//! reference in `tests/reference_matchers.py` implements the same text.
//!
//! Longer than 700 lines for a reason: about 330 of them are the tests of one cell's rules
//! (second best, edge, sub-pixel fits) on hand-computed tables.

use super::image::GrayImage;
use super::kernel::{row_minima, scan_window, Kernel, Scan};
use crate::error::{Result, VisionError};

/// `second_sad` / `min_sad` when there is no such candidate.
pub const NO_SAD: u32 = u32::MAX;

/// Why a cell is (in)valid. The numeric codes cross the Python boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Reason {
    /// The match can be trusted.
    Valid = 0,
    /// No candidate of the window lies inside the searched image, or (stereo, with
    /// `reject_cut_edge`) the best lies on a side of the window that the image cut.
    OutOfImage = 1,
    /// The template's mean absolute gradient is below `min_texture` and (stereo) its match is
    /// not distinct enough to forgive it (`low_texture_uniqueness`).
    LowTexture = 2,
    /// The second best SAD (outside the best's neighbourhood) is too close to the best, or
    /// (stereo, the frame-wide dy rule) the best's dy strays from the frame's median dy: a
    /// periodic texture's repeat, ambiguous as well.
    NotUnique = 3,
    /// The other reference direction disagrees (stereo `match_both` only).
    LrInconsistent = 4,
}

/// How the sub-pixel offset `δ` is fitted through `s₋ = SAD(dx−1)`, `s₀ = SAD(dx)` and
/// `s₊ = SAD(dx+1)` (`docs/matching.md`). The SAD of a textured block grows about linearly with
/// the distance from the true shift, a "V", not a parabola; the parabola is the classic choice
/// for squared differences and is kept for comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SubpixelFit {
    /// Two lines of opposite slope through the three SADs, the steeper through the larger
    /// neighbour: `δ = (s₋ − s₊) / (2·(max(s₋, s₊) − s₀))`. Exact on a V-shaped SAD.
    Equiangular,
    /// The parabola `δ = (s₋ − s₊) / (2·(s₋ − 2·s₀ + s₊))`; on a V it is pulled towards the
    /// integer match (a true offset `t` comes out as `t / (2·(1 − t))`).
    Parabola,
}

impl SubpixelFit {
    /// The offset in `[−0.5, 0.5]`, 0 where the fit is undefined (a denominator that is not
    /// positive). Computed in f64, as the numpy reference does.
    pub fn delta(self, sm: u32, s0: u32, sp: u32) -> f64 {
        let (sm, s0, sp) = (f64::from(sm), f64::from(s0), f64::from(sp));
        let denom = match self {
            SubpixelFit::Equiangular => sm.max(sp) - s0,
            SubpixelFit::Parabola => sm - 2.0 * s0 + sp,
        };
        if denom > 0.0 {
            ((sm - sp) / (2.0 * denom)).clamp(-0.5, 0.5)
        } else {
            0.0
        }
    }
}

/// Size of one level: its grid of cells and its search area, all in pixels of that level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LevelConfig {
    /// Number of cell columns. More columns cover more of the image width at the same block size.
    pub cols: usize,
    /// Number of cell rows.
    pub rows: usize,
    /// Side of a square block (template) in pixels. Larger blocks match more robustly but blur
    /// depth edges.
    pub block: usize,
    /// Width of the search area in which the block is placed: `search_w − block + 1` horizontal
    /// displacements.
    pub search_w: usize,
    /// Height of the search area: `search_h − block + 1` vertical displacements.
    pub search_h: usize,
}

impl LevelConfig {
    /// Checks the ranges: at least one cell, a block of 2..=128 px, a search area no smaller than
    /// the block and at most 1024 px a side.
    pub fn validate(&self, level: &'static str) -> Result<()> {
        let bad = |field: &'static str, value: usize, why: &'static str| {
            Err(VisionError::InvalidConfig {
                field,
                value: format!("{value} (level {level})"),
                why,
            })
        };
        if self.cols == 0 || self.cols > 1024 {
            return bad("cols", self.cols, "must be 1..=1024");
        }
        if self.rows == 0 || self.rows > 1024 {
            return bad("rows", self.rows, "must be 1..=1024");
        }
        if !(2..=128).contains(&self.block) {
            return bad("block", self.block, "must be 2..=128 pixels");
        }
        if self.search_w < self.block || self.search_w > 1024 {
            return bad("search_w", self.search_w, "must be block..=1024 pixels");
        }
        if self.search_h < self.block || self.search_h > 1024 {
            return bad("search_h", self.search_h, "must be block..=1024 pixels");
        }
        Ok(())
    }

    /// Checks that an image of this size holds the grid and the search area.
    pub fn check_fits(
        &self,
        what: &'static str,
        level: &'static str,
        w: usize,
        h: usize,
    ) -> Result<()> {
        let too_small = |need_w, need_h, why| {
            Err(VisionError::TooSmall {
                what,
                level,
                width: w,
                height: h,
                need_w,
                need_h,
                why,
            })
        };
        let (gw, gh) = (self.cols * self.block, self.rows * self.block);
        if gw > w || gh > h {
            return too_small(gw, gh, "grid");
        }
        if self.search_w > w || self.search_h > h {
            return too_small(self.search_w, self.search_h, "search area");
        }
        Ok(())
    }

    /// Horizontal and vertical displacement counts of the search area.
    pub fn counts(&self) -> (usize, usize) {
        (
            self.search_w - self.block + 1,
            self.search_h - self.block + 1,
        )
    }

    /// The grid centred on an image of this size (call after [`Self::check_fits`]).
    pub fn grid(&self, width: usize, height: usize) -> Grid {
        Grid {
            cols: self.cols,
            rows: self.rows,
            block: self.block,
            margin_x: (width - self.cols * self.block) / 2,
            margin_y: (height - self.rows * self.block) / 2,
        }
    }
}

/// Where a level's cells sit on the image: centred, with the left-over pixels split as margins.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    /// Cell columns.
    pub cols: usize,
    /// Cell rows.
    pub rows: usize,
    /// Block side in pixels.
    pub block: usize,
    /// Pixels left of the first column: `(width − cols·block) / 2`.
    pub margin_x: usize,
    /// Pixels above the first row: `(height − rows·block) / 2`.
    pub margin_y: usize,
}

impl Grid {
    /// Top-left pixel of cell `(col, row)`.
    pub fn origin(&self, col: usize, row: usize) -> (usize, usize) {
        (
            self.margin_x + col * self.block,
            self.margin_y + row * self.block,
        )
    }

    /// The cell column holding pixel column `x`, or `None` outside the grid.
    pub fn col_of(&self, x: i64) -> Option<usize> {
        let c = (x - self.margin_x as i64).div_euclid(self.block as i64);
        (0..self.cols as i64).contains(&c).then_some(c as usize)
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Whether the grid has no cells (never, for a validated config).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The candidate displacements of one cell: `dx ∈ dx_lo..dx_lo+nx`, `dy ∈ dy_lo..dy_lo+ny`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Smallest horizontal displacement.
    pub dx_lo: i64,
    /// Smallest vertical displacement.
    pub dy_lo: i64,
    /// Number of horizontal displacements.
    pub nx: usize,
    /// Number of vertical displacements.
    pub ny: usize,
}

impl Window {
    /// `n` displacements centred on `centre`: `centre − n/2 ..= centre − n/2 + n − 1`.
    pub fn centred(cx: i64, cy: i64, nx: usize, ny: usize) -> Self {
        Self {
            dx_lo: cx - (nx / 2) as i64,
            dy_lo: cy - (ny / 2) as i64,
            nx,
            ny,
        }
    }
}

/// Thresholds that decide a cell's validity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Minimum mean absolute gradient of the template (grey levels per pixel step). Larger
    /// rejects more weakly textured cells; 0 accepts all.
    pub min_texture: f64,
    /// A cell is not unique when `min_sad > uniqueness · second_sad`. Smaller is stricter; 1
    /// rejects only ties.
    pub uniqueness: f64,
}

impl Thresholds {
    /// Checks `min_texture ≥ 0` and `0 < uniqueness ≤ 1`, both finite.
    pub fn validate(&self) -> Result<()> {
        if !(self.min_texture.is_finite() && self.min_texture >= 0.0) {
            return Err(VisionError::InvalidConfig {
                field: "min_texture",
                value: self.min_texture.to_string(),
                why: "must be finite and >= 0",
            });
        }
        if !(self.uniqueness > 0.0 && self.uniqueness <= 1.0) {
            return Err(VisionError::InvalidConfig {
                field: "uniqueness",
                value: self.uniqueness.to_string(),
                why: "must be in (0, 1]",
            });
        }
        Ok(())
    }
}

/// Where the second best is sought (`docs/matching.md`): outside ±1 of the best in dx *and*
/// dy, or in dx only (any dy). With a vertical search a vertically structured block ties with
/// itself two rows away at the same dx; that is no ambiguity of the disparity, which `Dx` does
/// not count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UniquenessSpan {
    /// Outside the 3×3 neighbourhood of the best (`|dx − bdx| > 1` or `|dy − bdy| > 1`).
    DxDy,
    /// Outside ±1 of the best in dx, at any dy (`|dx − bdx| > 1`).
    Dx,
}

/// How a level decides a cell: thresholds, the second best's span, the image-edge rule and the
/// sub-pixel fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rules {
    /// Texture and uniqueness thresholds.
    pub thresholds: Thresholds,
    /// Where the second best is sought.
    pub span: UniquenessSpan,
    /// Reject a best on an edge of the window that the image cut (reason out of image): the
    /// true match may lie beyond the image.
    pub reject_cut_edge: bool,
    /// A cell under `min_texture` is still judged by the other rules when its match is this
    /// distinct: `min_sad < low_texture_uniqueness · second_sad`; 0 never (see
    /// [`Thresholds`]).
    pub low_texture_uniqueness: f64,
    /// How to refine dx to sub-pixel precision; None leaves it an integer.
    pub subpixel: Option<SubpixelFit>,
}

/// The result of one cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellMatch {
    /// Integer horizontal displacement of the best match (0 when out of image).
    pub dx: i32,
    /// Integer vertical displacement of the best match.
    pub dy: i32,
    /// `dx` refined by the sub-pixel fit (equal to `dx` when refinement is off or impossible).
    pub dx_subpixel: f32,
    /// The minimum SAD (`NO_SAD` when out of image).
    pub min_sad: u32,
    /// The smallest SAD outside the best's neighbourhood ([`UniquenessSpan`]), or `NO_SAD`.
    pub second_sad: u32,
    /// Sum of absolute differences of adjacent template pixels (horizontal and vertical).
    pub texture_sum: u32,
    /// `texture_sum` per adjacent pair: the mean absolute gradient.
    pub texture: f32,
    /// Validity.
    pub reason: Reason,
}

/// A cell no candidate was evaluated for.
pub(crate) const UNMATCHED: CellMatch = CellMatch {
    dx: 0,
    dy: 0,
    dx_subpixel: 0.0,
    min_sad: NO_SAD,
    second_sad: NO_SAD,
    texture_sum: 0,
    texture: 0.0,
    reason: Reason::OutOfImage,
};

impl CellMatch {
    /// Whether the cell is valid.
    pub fn valid(&self) -> bool {
        self.reason == Reason::Valid
    }
}

/// One level's results, row-major over the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridMatch {
    /// Where the cells sit.
    pub grid: Grid,
    /// One entry per cell, row-major.
    pub cells: Vec<CellMatch>,
}

impl GridMatch {
    /// The cell at `(col, row)`.
    pub fn cell(&self, col: usize, row: usize) -> &CellMatch {
        &self.cells[row * self.grid.cols + col]
    }
}

/// Sum of absolute differences of horizontally and vertically adjacent pixels inside the block.
fn texture_sum(img: &GrayImage<'_>, x0: usize, y0: usize, block: usize) -> u32 {
    let (w, d) = (img.width(), img.data());
    let mut sum = 0u32;
    for y in y0..y0 + block {
        let row = &d[y * w + x0..y * w + x0 + block];
        // Two shifted slices rather than `windows(2)`, so that the loop vectorises.
        sum += row[..block - 1]
            .iter()
            .zip(&row[1..])
            .map(|(a, b)| u32::from(a.abs_diff(*b)))
            .sum::<u32>();
        if y + 1 < y0 + block {
            let next = &d[(y + 1) * w + x0..(y + 1) * w + x0 + block];
            sum += row
                .iter()
                .zip(next)
                .map(|(a, b)| u32::from(a.abs_diff(*b)))
                .sum::<u32>();
        }
    }
    sum
}

/// The images of one level match: the template image and the searched one (both prefiltered
/// when a prefilter is on), and the unfiltered template image whose gradient is the texture.
#[derive(Clone, Copy)]
pub(crate) struct Images<'a> {
    /// Where the texture is measured: the template image as the camera gave it.
    pub texture: &'a GrayImage<'a>,
    /// Template image of the SAD.
    pub tmpl: &'a GrayImage<'a>,
    /// Searched image of the SAD.
    pub search: &'a GrayImage<'a>,
}

impl<'a> Images<'a> {
    /// Plain SAD: the texture is measured on the template image itself.
    pub fn plain(tmpl: &'a GrayImage<'a>, search: &'a GrayImage<'a>) -> Self {
        Self {
            texture: tmpl,
            tmpl,
            search,
        }
    }
}

/// Matches one cell whose template's top-left is `(x0, y0)`; `table` is scratch space.
#[allow(clippy::too_many_arguments)]
pub(crate) fn match_cell(
    kernel: Kernel,
    images: Images<'_>,
    origin: (usize, usize),
    block: usize,
    win: Window,
    rules: Rules,
    table: &mut Vec<u32>,
) -> CellMatch {
    let tex = texture_sum(images.texture, origin.0, origin.1, block);
    match_cell_textured(kernel, images, origin, block, win, rules, table, tex)
}

/// [`match_cell`] with the template's `texture_sum` known (a cell matched again: the same
/// template has the same texture), which is a good part of a small window's cost.
#[allow(clippy::too_many_arguments)]
pub(crate) fn match_cell_textured(
    kernel: Kernel,
    images: Images<'_>,
    (x0, y0): (usize, usize),
    block: usize,
    win: Window,
    rules: Rules,
    table: &mut Vec<u32>,
    tex: u32,
) -> CellMatch {
    let (tmpl, search) = (images.tmpl, images.search);
    let texture = tex as f32 / (2 * block * (block - 1)) as f32;
    let (sw, sh) = (search.width() as i64, search.height() as i64);
    let (x0i, y0i, b) = (x0 as i64, y0 as i64, block as i64);
    // Clip the window to the displacements whose block lies wholly inside the searched image.
    let dx_min = win.dx_lo.max(-x0i);
    let dx_max = (win.dx_lo + win.nx as i64 - 1).min(sw - b - x0i);
    let dy_min = win.dy_lo.max(-y0i);
    let dy_max = (win.dy_lo + win.ny as i64 - 1).min(sh - b - y0i);
    if dx_min > dx_max || dy_min > dy_max {
        return CellMatch {
            dx: 0,
            dy: 0,
            dx_subpixel: 0.0,
            min_sad: NO_SAD,
            second_sad: NO_SAD,
            texture_sum: tex,
            texture,
            reason: Reason::OutOfImage,
        };
    }
    // Entries outside the clipped window stay NO_SAD; a window the image does not clip is
    // written whole by the scan.
    let clipped = dx_min > win.dx_lo
        || dy_min > win.dy_lo
        || dx_max < win.dx_lo + win.nx as i64 - 1
        || dy_max < win.dy_lo + win.ny as i64 - 1;
    // The table, then one minimum per row (both searches for the best and second best read
    // them: each row's entries are passed over once, not twice).
    let cells = win.nx * win.ny;
    table.resize(cells + win.ny, NO_SAD);
    if clipped {
        table[..cells].fill(NO_SAD);
    }
    let t_start = y0 * tmpl.width() + x0;
    let s_start = ((y0i + dy_min) * sw + x0i + dx_min) as usize;
    let o_start = (dy_min - win.dy_lo) as usize * win.nx + (dx_min - win.dx_lo) as usize;
    let scan = Scan {
        block,
        t_stride: tmpl.width(),
        s_stride: search.width(),
        nx: (dx_max - dx_min + 1) as usize,
        ny: (dy_max - dy_min + 1) as usize,
        out_stride: win.nx,
    };
    scan_window(
        kernel,
        &tmpl.data()[t_start..],
        &search.data()[s_start..],
        scan,
        &mut table[o_start..cells],
    );

    let (table, minima) = table.split_at_mut(cells);
    row_minima(kernel, table, win.nx, minima);
    let (best, min_sad) = first_minimum(table, win.nx, minima);
    let (bi, bj) = (best % win.nx, best / win.nx);
    let second_sad = second_best(table, win.nx, (bi, bj), rules.span, minima);
    let dx = win.dx_lo + bi as i64;
    let dy = win.dy_lo + bj as i64;
    let mut delta = 0.0f64;
    if let Some(fit) = rules.subpixel {
        if bi > 0 && bi + 1 < win.nx {
            let (sm, sp) = (table[best - 1], table[best + 1]);
            if sm != NO_SAD && sp != NO_SAD {
                delta = fit.delta(sm, min_sad, sp);
            }
        }
    }
    // A side of the window is cut when the image clipped it; a best on it may be a match that
    // continues beyond the image.
    let cut_edge = (dx == dx_min && dx_min > win.dx_lo)
        || (dx == dx_max && dx_max < win.dx_lo + win.nx as i64 - 1)
        || (dy == dy_min && dy_min > win.dy_lo)
        || (dy == dy_max && dy_max < win.dy_lo + win.ny as i64 - 1);
    let th = rules.thresholds;
    // The edge rule marks only otherwise valid cells (as the left–right check does).
    // Weak texture is forgiven a match far more distinct than sensor noise ever gives (a flat
    // patch under independent noise has min/second ≥ 0.8).
    let distinct = second_sad != NO_SAD
        && f64::from(min_sad) < rules.low_texture_uniqueness * f64::from(second_sad);
    let reason = if f64::from(texture) < th.min_texture && !distinct {
        Reason::LowTexture
    } else if second_sad != NO_SAD && f64::from(min_sad) > th.uniqueness * f64::from(second_sad) {
        Reason::NotUnique
    } else if rules.reject_cut_edge && cut_edge {
        Reason::OutOfImage
    } else {
        Reason::Valid
    };
    CellMatch {
        dx: dx as i32,
        dy: dy as i32,
        dx_subpixel: (dx as f64 + delta) as f32,
        min_sad,
        second_sad,
        texture_sum: tex,
        texture,
        reason,
    }
}

/// Where the best is and its SAD: the first minimum in scan order (dy outer, dx inner), which
/// is table order; `(0, NO_SAD)` for a table of misses. From the rows' `minima`
/// ([`row_minima`], `NO_SAD` being `u32::MAX`), then the place in the first row that holds the smallest: the hot loop
/// scans one row entry by entry, not the table.
fn first_minimum(table: &[u32], nx: usize, minima: &[u32]) -> (usize, u32) {
    let (mut min_sad, mut bj) = (NO_SAD, 0);
    for (j, &m) in minima.iter().enumerate() {
        if m < min_sad {
            (min_sad, bj) = (m, j);
        }
    }
    let row = &table[bj * nx..][..nx];
    let bi = row.iter().position(|&s| s == min_sad).unwrap_or(0);
    (bj * nx + bi, min_sad)
}

/// The smallest SAD of `table` (rows of `nx`) outside the best `(bi, bj)`'s neighbourhood, or
/// `NO_SAD`. Row by row (a minimum, so the order does not matter), not entry by entry with a
/// division: this loop is hot. A row wholly outside the neighbourhood gives its minimum from
/// `minima` ([`row_minima`]); the others, the slices left and right of the best's columns.
fn second_best(
    table: &[u32],
    nx: usize,
    (bi, bj): (usize, usize),
    span: UniquenessSpan,
    minima: &[u32],
) -> u32 {
    let min = |s: &[u32]| s.iter().copied().min().unwrap_or(NO_SAD);
    // Columns bi−1..=bi+1 (clipped to the row) are the best's neighbourhood.
    let (lo, hi) = (bi.saturating_sub(1), (bi + 2).min(nx));
    let mut second = NO_SAD;
    for (j, row) in table.chunks_exact(nx).enumerate() {
        let whole_row = match span {
            UniquenessSpan::DxDy => j.abs_diff(bj) > 1,
            UniquenessSpan::Dx => false,
        };
        let m = if whole_row {
            minima[j]
        } else {
            min(&row[..lo]).min(min(&row[hi..]))
        };
        second = second.min(m);
    }
    second
}

/// What a level match needs besides the images: the grid, the window of each cell, thresholds.
pub(crate) struct LevelJob<'a, W: Fn(usize, usize) -> Window + Sync> {
    /// The SAD kernel.
    pub kernel: Kernel,
    /// The grid over the template image.
    pub grid: Grid,
    /// The candidate window of cell `(col, row)`.
    pub window: &'a W,
    /// How a cell is decided.
    pub rules: Rules,
    /// Whether to spread cells over threads.
    pub parallel: bool,
}

/// Matches every cell of a grid of `tmpl` against `search`.
pub(crate) fn match_grid<W: Fn(usize, usize) -> Window + Sync>(
    job: &LevelJob<'_, W>,
    images: Images<'_>,
) -> GridMatch {
    let grid = job.grid;
    let run = |range: std::ops::Range<usize>, out: &mut [CellMatch]| {
        let mut table = Vec::new();
        for (k, slot) in range.zip(out.iter_mut()) {
            let (col, row) = (k % grid.cols, k / grid.cols);
            *slot = match_cell(
                job.kernel,
                images,
                grid.origin(col, row),
                grid.block,
                (job.window)(col, row),
                job.rules,
                &mut table,
            );
        }
    };
    let mut cells = vec![UNMATCHED; grid.len()];
    let threads = if job.parallel {
        std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(grid.len())
    } else {
        1
    };
    if threads <= 1 {
        run(0..grid.len(), &mut cells);
    } else {
        let chunk = grid.len().div_ceil(threads);
        std::thread::scope(|scope| {
            for (i, out) in cells.chunks_mut(chunk).enumerate() {
                let run = &run;
                scope.spawn(move || run(i * chunk..i * chunk + out.len(), out));
            }
        });
    }
    GridMatch { grid, cells }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No thresholds, the 3×3 span, no edge rule, the given fit.
    fn rules(subpixel: Option<SubpixelFit>) -> Rules {
        Rules {
            thresholds: Thresholds {
                min_texture: 0.0,
                uniqueness: 1.0,
            },
            span: UniquenessSpan::DxDy,
            reject_cut_edge: false,
            low_texture_uniqueness: 0.0,
            subpixel,
        }
    }

    fn minima(table: &[u32], nx: usize) -> Vec<u32> {
        let mut out = vec![0; table.len() / nx];
        row_minima(Kernel::Scalar, table, nx, &mut out);
        let mut simd = vec![0; out.len()];
        row_minima(Kernel::auto(), table, nx, &mut simd);
        assert_eq!(simd, out);
        out
    }

    #[test]
    fn first_minimum_is_the_first_smallest_in_table_order() {
        // Ties within a row and across rows; a table of misses.
        let t = [5, 3, 9, 3, 7, 3, 2, 8, 2, 2, 9, 9];
        let first = |t: &[u32], nx: usize| first_minimum(t, nx, &minima(t, nx));
        assert_eq!(first(&t, 4), (6, 2));
        assert_eq!(first(&t, 3), (6, 2));
        assert_eq!(first(&t[..6], 3), (1, 3));
        assert_eq!(first(&[NO_SAD; 6], 2), (0, NO_SAD));
        for nx in [1, 2, 3, 4, 6, 12] {
            let want = t.iter().enumerate().fold(
                (0, NO_SAD),
                |(b, m), (k, &s)| if s < m { (k, s) } else { (b, m) },
            );
            assert_eq!(first(&t, nx), want, "nx {nx}");
        }
    }

    #[test]
    fn second_best_equals_its_definition_entry_by_entry() {
        // Every best place (corners, edges, inside) of small tables, both spans, with ties.
        for (nx, ny) in [(1usize, 1usize), (1, 5), (2, 1), (3, 3), (5, 4), (17, 9)] {
            let table: Vec<u32> = (0..nx * ny)
                .map(|k| {
                    let v = crate::synthetic::value_noise(k as i64, 0, (nx * 31 + ny) as u64);
                    (v as u32) % 7
                })
                .collect();
            for best in 0..nx * ny {
                let (bi, bj) = (best % nx, best / nx);
                for span in [UniquenessSpan::DxDy, UniquenessSpan::Dx] {
                    let want = (0..nx * ny)
                        .filter(|k| {
                            let (i, j) = (k % nx, k / nx);
                            match span {
                                UniquenessSpan::DxDy => i.abs_diff(bi) > 1 || j.abs_diff(bj) > 1,
                                UniquenessSpan::Dx => i.abs_diff(bi) > 1,
                            }
                        })
                        .map(|k| table[k])
                        .min()
                        .unwrap_or(NO_SAD);
                    let got = second_best(&table, nx, (bi, bj), span, &minima(&table, nx));
                    assert_eq!(got, want, "{nx}x{ny} best {best} {span:?}");
                }
            }
        }
    }

    #[test]
    fn centred_window_even_and_odd_counts() {
        let w = Window::centred(10, 0, 17, 9);
        assert_eq!((w.dx_lo, w.dy_lo), (2, -4));
        let w = Window::centred(0, 0, 4, 1);
        assert_eq!((w.dx_lo, w.dy_lo), (-2, 0));
    }

    #[test]
    fn grid_margins_and_columns() {
        let cfg = LevelConfig {
            cols: 16,
            rows: 10,
            block: 16,
            search_w: 32,
            search_h: 24,
        };
        let g = cfg.grid(256, 240);
        assert_eq!((g.margin_x, g.margin_y), (0, 40));
        assert_eq!(g.origin(1, 2), (16, 72));
        assert_eq!(g.col_of(-1), None);
        assert_eq!(g.col_of(255), Some(15));
        assert_eq!(g.col_of(256), None);
    }

    #[test]
    fn hand_built_cell_finds_shift_second_best_and_texture() {
        // 2x2 template [0 100; 0 100] at (0,0) of a 2x2 image; searched 5x2 row [0 0 100 0 100].
        let tmpl = [0u8, 100, 0, 100];
        let search = [0u8, 0, 100, 0, 100, 0, 0, 100, 0, 100];
        let t = GrayImage::new("t", &tmpl, 2, 2).unwrap();
        let s = GrayImage::new("s", &search, 5, 2).unwrap();
        let win = Window {
            dx_lo: 0,
            dy_lo: 0,
            nx: 4,
            ny: 1,
        };
        let mut table = Vec::new();
        let m = match_cell(
            Kernel::Scalar,
            Images::plain(&t, &s),
            (0, 0),
            2,
            win,
            rules(None),
            &mut table,
        );
        // SADs: dx0: |0-0|+|100-0|+.. = 200, dx1: 0, dx2: 400, dx3: 0.
        // The table, then its one row's minimum.
        assert_eq!(table, vec![200, 0, 400, 0, 0]);
        assert_eq!((m.dx, m.min_sad), (1, 0));
        // dx3 is outside ±1 of dx1, and ties the best.
        assert_eq!(m.second_sad, 0);
        // texture: horizontal |0-100| twice, vertical |0-0| and |100-100|: 200 over 4 pairs.
        assert_eq!((m.texture_sum, m.texture), (200, 50.0));
        let m = match_cell(
            Kernel::Scalar,
            Images::plain(&t, &s),
            (0, 0),
            2,
            win,
            Rules {
                thresholds: Thresholds {
                    min_texture: 0.0,
                    uniqueness: 0.9,
                },
                ..rules(None)
            },
            &mut table,
        );
        // 0 > 0.9 * 0 is false: a perfect tie at SAD 0 is still accepted by the ratio test.
        assert_eq!(m.reason, Reason::Valid);
    }

    #[test]
    fn a_distinct_match_forgives_weak_texture_and_a_tie_does_not() {
        // Template [10 12] (texture 1) at x0 = 0; searched row [10 12 40 40 40]: dx 0 has SAD
        // 0, the second best (dx 2, 3) 116; a flat searched row ties everywhere.
        let tmpl = [10u8, 12, 0, 0, 0, 10, 12, 0, 0, 0];
        let t = GrayImage::new("t", &tmpl, 5, 2).unwrap();
        let win = Window {
            dx_lo: 0,
            dy_lo: 0,
            nx: 4,
            ny: 1,
        };
        let cell = |search: &[u8], lt: f64| {
            let s = GrayImage::new("s", search, 5, 2).unwrap();
            let r = Rules {
                thresholds: Thresholds {
                    min_texture: 3.0,
                    uniqueness: 0.9,
                },
                low_texture_uniqueness: lt,
                ..rules(None)
            };
            match_cell(
                Kernel::Scalar,
                Images::plain(&t, &s),
                (0, 0),
                2,
                win,
                r,
                &mut Vec::new(),
            )
        };
        let distinct = [10u8, 12, 40, 40, 40, 10, 12, 40, 40, 40];
        let m = cell(&distinct, 0.6);
        assert_eq!((m.texture, m.min_sad, m.second_sad), (1.0, 0, 116));
        assert_eq!(m.reason, Reason::Valid);
        // Off (0), the texture rule alone decides.
        assert_eq!(cell(&distinct, 0.0).reason, Reason::LowTexture);
        // A tie (0 < 0.6 · 0 is false) is never distinct.
        let flat = [11u8; 10];
        let m = cell(&flat, 0.6);
        assert_eq!((m.min_sad, m.second_sad), (4, 4));
        assert_eq!(m.reason, Reason::LowTexture);
    }

    #[test]
    fn window_outside_image_is_out_of_image() {
        let img = [7u8; 16];
        let t = GrayImage::new("t", &img, 4, 4).unwrap();
        let win = Window {
            dx_lo: 10,
            dy_lo: 0,
            nx: 2,
            ny: 1,
        };
        let m = match_cell(
            Kernel::Scalar,
            Images::plain(&t, &t),
            (0, 0),
            2,
            win,
            rules(Some(SubpixelFit::Parabola)),
            &mut Vec::new(),
        );
        assert_eq!(m.reason, Reason::OutOfImage);
        assert_eq!(m.min_sad, NO_SAD);
    }

    #[test]
    fn parabola_refines_towards_smaller_neighbour() {
        // A flat 2x2 zero template against a 6x2 image whose second row is zero, so that
        // SAD(dx) = row0[dx] + row0[dx + 1] = 40, 10, 10, 20, 20 for dx = 0..4.
        let t_img = [0u8; 4];
        let s_img = [40u8, 0, 10, 0, 20, 0, 0, 0, 0, 0, 0, 0];
        let t = GrayImage::new("t", &t_img, 2, 2).unwrap();
        let s = GrayImage::new("s", &s_img, 6, 2).unwrap();
        let win = Window {
            dx_lo: 0,
            dy_lo: 0,
            nx: 5,
            ny: 1,
        };
        let mut table = Vec::new();
        let m = match_cell(
            Kernel::Scalar,
            Images::plain(&t, &s),
            (0, 0),
            2,
            win,
            rules(Some(SubpixelFit::Parabola)),
            &mut table,
        );
        assert_eq!(table[..5], [40, 10, 10, 20, 20]);
        // The first minimum wins the tie: dx = 1. Parabola through 40, 10, 10:
        // delta = (40 - 10) / (2 * (40 - 20 + 10)) = 0.5.
        assert_eq!(m.dx, 1);
        assert_eq!(m.dx_subpixel, 1.5);
        // Second best outside dx 0..=2: min(20, 20).
        assert_eq!(m.second_sad, 20);
    }

    #[test]
    fn dx_span_ignores_the_same_dx_in_other_rows() {
        // A template of two vertical stripes, searched over 3 rows of a vertically constant
        // image: every dy of the best dx ties with it; dx ± 2 and beyond differ.
        let tmpl = [0u8, 100, 0, 100];
        let row = [0u8, 0, 100, 0, 0, 0, 0];
        let search: Vec<u8> = (0..4).flat_map(|_| row).collect();
        let t = GrayImage::new("t", &tmpl, 2, 2).unwrap();
        let s = GrayImage::new("s", &search, 7, 4).unwrap();
        let win = Window {
            dx_lo: 0,
            dy_lo: 0,
            nx: 6,
            ny: 3,
        };
        let mut table = Vec::new();
        let run = |span, table: &mut Vec<u32>| {
            let r = Rules {
                span,
                ..rules(None)
            };
            match_cell(
                Kernel::Scalar,
                Images::plain(&t, &s),
                (0, 0),
                2,
                win,
                r,
                table,
            )
        };
        let m = run(UniquenessSpan::DxDy, &mut table);
        // SAD per dx (any dy): 200, 0, 400, 200, 200, 200; best dx 1 at dy 0; dy 2 of dx 1 is
        // outside the 3×3 neighbourhood and ties.
        assert_eq!(&table[..6], &[200, 0, 400, 200, 200, 200]);
        assert_eq!((m.dx, m.dy, m.min_sad, m.second_sad), (1, 0, 0, 0));
        let m = run(UniquenessSpan::Dx, &mut table);
        assert_eq!((m.dx, m.dy, m.min_sad, m.second_sad), (1, 0, 0, 200));
    }

    #[test]
    fn a_best_on_a_cut_edge_is_out_of_image_with_the_edge_rule() {
        // Template [9 200] at x0 = 1; searched rows [200 9 200 0 0]: the window dx −3..=1 is
        // cut to −1..=1 by the image's left edge; the best, dx 0 (SAD 0), is inside.
        let img = [0u8, 9, 200, 0, 0, 0, 9, 200, 0, 0];
        let search = [200u8, 9, 200, 0, 0, 200, 9, 200, 0, 0];
        let t = GrayImage::new("t", &img, 5, 2).unwrap();
        let s = GrayImage::new("s", &search, 5, 2).unwrap();
        let win = Window {
            dx_lo: -3,
            dy_lo: 0,
            nx: 5,
            ny: 1,
        };
        let run = |reject_cut_edge| {
            let r = Rules {
                reject_cut_edge,
                ..rules(None)
            };
            match_cell(
                Kernel::Scalar,
                Images::plain(&t, &s),
                (1, 0),
                2,
                win,
                r,
                &mut Vec::new(),
            )
        };
        let m = run(false);
        assert_eq!((m.dx, m.reason), (0, Reason::Valid));
        // Shift the best onto the cut: the template now equals the searched block at x 0.
        let img2 = [0u8, 200, 9, 0, 0, 0, 200, 9, 0, 0];
        let t2 = GrayImage::new("t", &img2, 5, 2).unwrap();
        for (reject, want) in [(false, Reason::Valid), (true, Reason::OutOfImage)] {
            let r = Rules {
                reject_cut_edge: reject,
                ..rules(None)
            };
            let m = match_cell(
                Kernel::Scalar,
                Images::plain(&t2, &s),
                (1, 0),
                2,
                win,
                r,
                &mut Vec::new(),
            );
            assert_eq!((m.dx, m.min_sad, m.reason), (-1, 0, want));
        }
        // With the rule, a best inside the cut window stays valid.
        let m = run(true);
        assert_eq!(m.reason, Reason::Valid);
    }

    #[test]
    fn equiangular_fit_is_exact_on_a_v_and_the_parabola_is_biased() {
        // SAD(x) = 800·|x − t| + 7 sampled at −1, 0, +1, for true offsets t of either sign.
        for t in [-0.5, -0.375, -0.25, -0.125, 0.0, 0.125, 0.25, 0.375, 0.5] {
            let s = |x: f64| (800.0 * (x - t).abs() + 7.0) as u32;
            let (sm, s0, sp) = (s(-1.0), s(0.0), s(1.0));
            assert_eq!(SubpixelFit::Equiangular.delta(sm, s0, sp), t, "t = {t}");
            let want = t / (2.0 * (1.0 - f64::abs(t)));
            let got = SubpixelFit::Parabola.delta(sm, s0, sp);
            assert!(
                (got - want).abs() < 1e-12,
                "parabola at t = {t}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn both_fits_are_exact_on_symmetric_and_parabolic_cases() {
        // An exact integer shift: equal neighbours give δ = 0 for both.
        for fit in [SubpixelFit::Equiangular, SubpixelFit::Parabola] {
            assert_eq!(fit.delta(50, 10, 50), 0.0);
            // A flat curve (no minimum to fit) gives 0, never NaN.
            assert_eq!(fit.delta(10, 10, 10), 0.0);
        }
        // SAD = 16·(x − 0.25)²: 25, 1, 9.
        assert_eq!(SubpixelFit::Parabola.delta(25, 1, 9), 0.25);
        // The V through the same points: (25 − 9) / (2·(25 − 1)) = 1/3.
        assert_eq!(SubpixelFit::Equiangular.delta(25, 1, 9), 16.0 / 48.0);
    }
}
