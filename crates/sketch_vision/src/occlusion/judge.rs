//! Occlusion judgment (paper §3.2.2): within the target's extent, which cells still show the
//! target, which are mismatched or covered by a nearer region, and from that the target's
//! appearance in this image (not occluded, left- or right-occluded, completely occluded), with
//! its position and disparity.
//!
//! A cell is *bad* when its stereo match is not unique or left–right inconsistent, or its
//! minimum SAD exceeds `stereo_sad_ratio · texture_sum`; or, when it was a target cell in the
//! previous frame, when its motion match (previous → current) is invalid or its minimum SAD
//! exceeds `motion_sad_ratio · texture_sum` (the target's texture is gone from there). A cell of
//! the extent is then
//! - **matched** when it is a target cell and not bad, or a previous target cell whose stereo
//!   match fails while its motion match is good (valid, SAD within `motion_sad_ratio`): the
//!   target's texture is still there in this image and only the other camera misses it (the
//!   half-occluded band beside a nearer object); such a cell is not bad;
//! - an **occluder** cell when it is valid, not bad, not a target cell and nearer than the target
//!   by more than `depth_tolerance_px`: a correctly matched nearer neighbour;
//! - **mismatched** when it is bad and next to an occluder cell anywhere in the grid (within
//!   `mismatch_reach` 8-neighbour steps through bad cells): the paper's "mismatched while its
//!   neighbour is correctly matched";
//! - **boundary** when it is bad but attached to no occluder: a mixed cell on the target's own
//!   outline against the background, which hides nothing;
//! - **background** when it is valid and otherwise not the target (farther, or another region);
//! - **unknown** when its stereo match is invalid for want of texture or image.
//!
//! With `need_matched_neighbour` off every bad cell counts as mismatched.
//!
//! Mismatched and occluder cells are *hidden*. The target is completely occluded when no cell is
//! matched (or the visible fraction `matched / (matched + hidden)` is at most
//! `complete_max_visible`); occluded on the left or right when part of it is hidden; and not
//! occluded otherwise. The cut points default to Python's `StatusConfig` (0.95 and 0.05).
//!
//! The side of a partial occlusion is the side its occluder reaches farther past the target's
//! columns, as the oracle names it: the nearer cells connected to the hidden cells, their
//! columns measured at pixel resolution when the images are at hand
//! ([`OcclusionResult::occluder_reach`]). An occluder of the target's left half reaches past its
//! left edge; a low box hiding a strip across the whole bottom is named by the way it extends,
//! which tells a robot the short way round. Without a nearer cell (`need_matched_neighbour`
//! off) the side holding more hidden cells left or right of the centre column decides. A tie
//! counts as left, as in `StatusConfig.appearance` in Python.
//!
//! When the images are at hand, the pixels' evidence over the extent ([`crate::occlusion::pixels`]) then
//! corrects a verdict the 16-px cells are too coarse for: a thin or half-hidden pole whose cells
//! all fail is seen, and one whose cells all match while most of its pixels are covered is
//! occluded ([`PixelVisibility::refine`]). A target in the band along the edge whose pixels
//! have no stereo partner, with no evidence of an occlusion at all (no hidden cell or pixel,
//! no nearer region reaching the band), is not occluded ([`crate::occlusion::band`];
//! [`OcclusionResult::plain_in_band`] says so, and the tracker keeps a target it carried
//! hidden into the band hidden).

use super::band::in_plain_view_in_band;
use super::pixels::PixelVisibility;
use super::reach::occluder_reach;
use crate::cell_box::CellBox;
use crate::error::{Result, VisionError};
use crate::matching::block::{CellMatch, Grid, Reason};
use crate::matching::image::GrayImage;
use crate::matching::stereo::Reference;
use crate::status::Appearance;

/// What one cell of the target's extent shows. The codes cross the Python boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum CellJudgement {
    /// Not in the target's extent (or not judged).
    Outside = 0,
    /// A target cell, correctly matched.
    Matched = 1,
    /// Stereo or motion matching failed here, next to (or connected through other mismatched
    /// cells to) a matched nearer region: hidden.
    Mismatched = 2,
    /// A valid cell of a nearer region: hidden.
    Occluder = 3,
    /// A valid cell farther than or beside the target: not the target, not hidden.
    Background = 4,
    /// No trustworthy stereo match (low texture, out of image).
    Unknown = 5,
    /// Mismatched, but attached to no matched nearer region: a mixed cell on the target's own
    /// outline (half target, half background), not hidden.
    Boundary = 6,
}

/// Thresholds of the judgment. The default is [`OcclusionConfig::DEFAULT`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OcclusionConfig {
    /// A valid stereo cell is mismatched when `min_sad > stereo_sad_ratio · texture_sum`. Smaller
    /// calls more cells mismatched (more occlusions, also false ones); larger trusts worse
    /// matches. Default 0.5.
    pub stereo_sad_ratio: f64,
    /// The same for the motion match of a cell that was a target cell in the previous frame.
    /// Default 0.5.
    pub motion_sad_ratio: f64,
    /// Disparity margin in fine pixels: a valid cell nearer than the target by more than this is
    /// an occluder. Larger ignores thin depth steps; smaller takes depth noise for occluders.
    /// Default 5.
    pub depth_tolerance_px: f64,
    /// A visible fraction at or above this is *not occluded* (Python `no_occlusion_min_visible`).
    /// Larger calls small bites occlusions. Default 0.95.
    pub no_occlusion_min_visible: f64,
    /// A visible fraction at or below this is *completely occluded* (Python
    /// `complete_max_visible`). Default 0.05.
    pub complete_max_visible: f64,
    /// Count a mismatched cell as hidden only when it is attached to a correctly matched nearer
    /// region, and call a partial occlusion only with such a region in or next to the extent
    /// (the paper's condition). `false` takes every mismatch as hidden. Default `true`.
    pub need_matched_neighbour: bool,
    /// A bad cell counts as hidden when it is within this many 8-neighbour steps, through bad
    /// cells, of a correctly matched nearer cell. Larger counts wider bands of mismatches at an
    /// occluder's edge, but also lets the occluder's influence run along the target's outline; 0
    /// counts only the nearer cells themselves. Default 2: a depth step leaves a band of mixed
    /// and half-occluded cells about one cell wide (more for larger disparity steps).
    pub mismatch_reach: usize,
}

impl OcclusionConfig {
    /// The defaults documented on each field.
    pub const DEFAULT: OcclusionConfig = OcclusionConfig {
        stereo_sad_ratio: 0.5,
        motion_sad_ratio: 0.5,
        depth_tolerance_px: 5.0,
        no_occlusion_min_visible: 0.95,
        complete_max_visible: 0.05,
        need_matched_neighbour: true,
        mismatch_reach: 2,
    };

    /// Checks that the ratios and the tolerance are finite and ≥ 0 and that
    /// `0 ≤ complete_max_visible < no_occlusion_min_visible ≤ 1`.
    pub fn validate(&self) -> Result<()> {
        for (field, v) in [
            ("stereo_sad_ratio", self.stereo_sad_ratio),
            ("motion_sad_ratio", self.motion_sad_ratio),
            ("depth_tolerance_px", self.depth_tolerance_px),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    why: "must be finite and >= 0",
                });
            }
        }
        let (lo, hi) = (self.complete_max_visible, self.no_occlusion_min_visible);
        if self.mismatch_reach > 1024 {
            return Err(VisionError::InvalidConfig {
                field: "mismatch_reach",
                value: self.mismatch_reach.to_string(),
                why: "must be 0..=1024 cells",
            });
        }
        if !(0.0 <= lo && lo < hi && hi <= 1.0) {
            return Err(VisionError::InvalidConfig {
                field: "complete_max_visible",
                value: format!("{lo} (no_occlusion_min_visible {hi})"),
                why: "need 0 <= complete_max_visible < no_occlusion_min_visible <= 1",
            });
        }
        Ok(())
    }
}

impl Default for OcclusionConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Everything the judgment looks at, for one image. Slices are per cell of `grid`, row-major.
#[derive(Debug, Clone, Copy)]
pub struct OcclusionInput<'a> {
    /// The fine grid of this image.
    pub grid: Grid,
    /// Image width in pixels (for the position fraction).
    pub image_width: usize,
    /// Fine stereo cells with this image as the reference.
    pub stereo: &'a [CellMatch],
    /// Their disparities (fine pixels, NaN where invalid), as `StereoMatch::disparity` gives.
    pub disparity: &'a [f32],
    /// Motion cells previous → current of this camera, if there is a previous frame.
    pub motion: Option<&'a [CellMatch]>,
    /// Target cells of the previous frame (whose motion matches count), if known.
    pub prev_target: Option<&'a [bool]>,
    /// Current target cells.
    pub target: &'a [bool],
    /// The target's full extent (including hidden parts).
    pub extent: CellBox,
    /// The target's disparity in fine pixels.
    pub target_disparity_px: f64,
    /// The target's centre column (cells) measured finer than the extent (e.g. at pixel
    /// resolution, [`crate::occlusion::columns`]) for its position, or `None`: then the centre of the
    /// extent's in-image part is taken. The hidden part is split into left and right at the
    /// extent's centre either way (the measured columns show only the visible part).
    pub centre_column: Option<f64>,
    /// The visible target's columns `[first, last)` (cells) measured at pixel resolution, or
    /// `None`: then the extent's in-image part. The occluder's reach is measured from them.
    pub visible_columns: Option<(f64, f64)>,
    /// This image (the reference) and the other one, when at hand: the occluder's columns are
    /// then measured at pixel resolution too ([`crate::occlusion::columns`]), not to the cell.
    pub images: Option<(Reference, GrayImage<'a>, GrayImage<'a>)>,
    /// Where the images of vertical lines meet (cell coordinates; below the image for cameras
    /// tilted down, see [`crate::rig`]), or `None` when they are image columns. With it the
    /// extent's columns hold at its middle row and lean towards this point above and below, and
    /// each judged cell counts by how much of it the leaning extent covers (for the visible
    /// fraction and the hidden counts left and right of the centre column).
    pub vanishing: Option<[f64; 2]>,
    /// The pixels' evidence over the extent ([`crate::occlusion::pixels`]), when the images are at hand:
    /// it corrects a verdict the cells are too coarse for ([`PixelVisibility::refine`]).
    pub pixels: Option<PixelVisibility>,
}

/// The judgment for one image.
#[derive(Debug, Clone, PartialEq)]
pub struct OcclusionResult {
    /// The appearance class.
    pub appearance: Appearance,
    /// Per cell, row-major.
    pub cells: Vec<CellJudgement>,
    /// Matched cells.
    pub matched: usize,
    /// Mismatched cells.
    pub mismatched: usize,
    /// Occluder cells.
    pub occluder: usize,
    /// `matched / (matched + hidden)`, 0 when both are 0 (with a vanishing point, each cell
    /// weighted by the part of it that the leaning extent covers; the first and last rows also
    /// stand for the extent's part in the image rows above and below the grid).
    pub visible_fraction: f64,
    /// Hidden cells left of the centre column of the extent's in-image part (a cell on it counts
    /// half; with a vanishing point, the covered part of each cell left of that column).
    pub hidden_left: f64,
    /// Hidden cells right of it.
    pub hidden_right: f64,
    /// How far (cells) the nearer region that hides the target reaches past the columns of the
    /// extent's in-image part, left and right (negative where it stops short), or `None` when
    /// no nearer cell is connected to the extent's hidden cells. A partial occlusion is on the
    /// side it reaches farther, as the oracle names it: an occluder of the left half reaches
    /// past the left edge, and a low one hiding the whole bottom is named by the way it extends.
    pub occluder_reach: Option<[f64; 2]>,
    /// Whether a valid nearer cell lies in the extent or the ring around it.
    pub neighbour_matched: bool,
    /// The target's centre column in pixels: the measured one when given
    /// ([`OcclusionInput::centre_column`]), else the centre of the extent's in-image part
    /// (Python's oracle also takes the in-image part of the projection).
    pub centre_column_px: f64,
    /// `centre_column_px / image_width`: compare with Python's `left_max` / `right_min`.
    pub position_fraction: f64,
    /// The target's disparity in fine pixels (as given): compare with `far_max_px` / `near_min_px`.
    pub disparity_px: f64,
    /// The visible target's columns `[first, last)` (cells) measured at pixel resolution, as
    /// given ([`OcclusionInput::visible_columns`]).
    pub visible_columns: Option<(f64, f64)>,
    /// The target lies in the band without stereo partners with no evidence either way there,
    /// so it was called not occluded ([`crate::occlusion::band`]).
    pub plain_in_band: bool,
}

fn check_len(what: &str, len: usize, cells: usize) -> Result<()> {
    if len == cells {
        Ok(())
    } else {
        Err(VisionError::BadGrid(format!(
            "{what}: {len} entries for a grid of {cells} cells"
        )))
    }
}

/// Whether a stereo cell is mismatched (see the module text).
pub fn stereo_mismatched(cell: &CellMatch, ratio: f64) -> bool {
    match cell.reason {
        Reason::NotUnique | Reason::LrInconsistent => true,
        Reason::Valid => cell.min_sad as f64 > ratio * cell.texture_sum as f64,
        Reason::LowTexture | Reason::OutOfImage => false,
    }
}

/// Whether a motion cell is mismatched: invalid for a reason other than texture or image, or with
/// `min_sad > ratio · texture_sum`.
pub fn motion_mismatched(cell: &CellMatch, ratio: f64) -> bool {
    match cell.reason {
        Reason::LowTexture | Reason::OutOfImage => false,
        Reason::Valid => cell.min_sad as f64 > ratio * cell.texture_sum as f64,
        Reason::NotUnique | Reason::LrInconsistent => true,
    }
}

fn validate(config: &OcclusionConfig, input: &OcclusionInput<'_>) -> Result<()> {
    config.validate()?;
    let n = input.grid.len();
    check_len("stereo", input.stereo.len(), n)?;
    check_len("disparity", input.disparity.len(), n)?;
    check_len("target", input.target.len(), n)?;
    if let Some(m) = input.motion {
        check_len("motion", m.len(), n)?;
    }
    if let Some(p) = input.prev_target {
        check_len("prev_target", p.len(), n)?;
    }
    if input.image_width == 0 {
        return Err(VisionError::BadGrid("image_width is 0".into()));
    }
    if !input.extent.is_valid() {
        return Err(VisionError::BadGrid(format!(
            "extent {:?} is not a finite box of positive area",
            input.extent
        )));
    }
    let td = input.target_disparity_px;
    if !td.is_finite() {
        return Err(VisionError::BadGrid(format!(
            "target disparity {td} is not finite"
        )));
    }
    Ok(())
}

/// Per-cell flags over the whole grid.
pub(super) struct Flags {
    /// Stereo (unless rescued) or, for a previous target cell, motion mismatch.
    pub(super) bad: Vec<bool>,
    /// A previous target cell whose stereo match fails but whose motion match is good.
    pub(super) rescued: Vec<bool>,
    /// Valid, not mismatched, not a target cell, nearer than the target by the tolerance.
    pub(super) nearer: Vec<bool>,
    /// Nearer, or bad and within `mismatch_reach` 8-neighbour steps through bad cells of a
    /// nearer cell (every bad cell when `need_matched_neighbour` is off).
    pub(super) hidden: Vec<bool>,
}

fn flags(config: &OcclusionConfig, input: &OcclusionInput<'_>) -> Flags {
    let (cols, rows) = (input.grid.cols, input.grid.rows);
    let n = cols * rows;
    let td = input.target_disparity_px;
    let stereo_bad: Vec<bool> = (0..n)
        .map(|i| stereo_mismatched(&input.stereo[i], config.stereo_sad_ratio))
        .collect();
    let mut motion_bad = vec![false; n];
    let mut tracked = vec![false; n];
    if let Some(m) = input.motion {
        for i in 0..n {
            let was_target = input.prev_target.is_none_or(|p| p[i]);
            if was_target {
                motion_bad[i] = motion_mismatched(&m[i], config.motion_sad_ratio);
                tracked[i] = input.prev_target.is_some() && m[i].valid() && !motion_bad[i];
            }
        }
    }
    // A stereo failure where the motion matcher still finds the target's texture is the other
    // camera's occlusion (a half-occluded band), not this image's.
    let rescued: Vec<bool> = (0..n).map(|i| stereo_bad[i] && tracked[i]).collect();
    let bad: Vec<bool> = (0..n)
        .map(|i| (stereo_bad[i] && !rescued[i]) || motion_bad[i])
        .collect();
    let nearer: Vec<bool> = (0..n)
        .map(|i| {
            input.stereo[i].valid()
                && !bad[i]
                && !input.target[i]
                && input.disparity[i] as f64 > td + config.depth_tolerance_px
        })
        .collect();
    let mut hidden = nearer.clone();
    if !config.need_matched_neighbour {
        for (h, b) in hidden.iter_mut().zip(&bad) {
            *h |= *b;
        }
        return Flags {
            bad,
            rescued,
            nearer,
            hidden,
        };
    }
    // Breadth-first from the nearer cells through bad cells, at most `mismatch_reach` steps.
    let mut front: Vec<usize> = (0..n).filter(|&i| nearer[i]).collect();
    for _ in 0..config.mismatch_reach {
        let mut next = Vec::new();
        for &i in &front {
            for j in neighbours8(i, cols, rows) {
                if bad[j] && !hidden[j] {
                    hidden[j] = true;
                    next.push(j);
                }
            }
        }
        front = next;
    }
    Flags {
        bad,
        rescued,
        nearer,
        hidden,
    }
}

/// The up to 8 neighbours of cell `i` in a `cols × rows` grid.
pub(super) fn neighbours8(i: usize, cols: usize, rows: usize) -> impl Iterator<Item = usize> {
    let (c, r) = (i % cols, i / cols);
    (r.saturating_sub(1)..(r + 2).min(rows))
        .flat_map(move |nr| (c.saturating_sub(1)..(c + 2).min(cols)).map(move |nc| (nr, nc)))
        .filter(move |&(nr, nc)| (nr, nc) != (r, c))
        .map(move |(nr, nc)| nr * cols + nc)
}

/// Per cell of the whole grid (row-major): whether it hides the target, i.e. is a valid nearer
/// cell or a mismatched cell attached to one (see the module text). The extent is not used.
/// Errors as [`judge`].
pub fn hidden_cells(config: &OcclusionConfig, input: &OcclusionInput<'_>) -> Result<Vec<bool>> {
    validate(config, input)?;
    Ok(flags(config, input).hidden)
}

/// Judges the target's occlusion in one image (see the module text).
///
/// Errors: an invalid config, a slice of the wrong length, a zero image width, an extent that is
/// not a finite box of positive area, or a non-finite target disparity.
pub fn judge(config: &OcclusionConfig, input: &OcclusionInput<'_>) -> Result<OcclusionResult> {
    validate(config, input)?;
    let grid = input.grid;
    let f = flags(config, input);
    // The centre of the extent's in-image part (of the whole extent when none is in the image).
    let e = input.extent;
    let (x0, x1) = (e.x0.max(0.0), e.x1.min(grid.cols as f64));
    let cx = if x1 > x0 {
        (x0 + x1) * 0.5
    } else {
        e.centre().0
    };
    let position = input.centre_column.filter(|c| c.is_finite()).unwrap_or(cx);
    let ring = e.dilated(1.0);
    let mut out = OcclusionResult {
        appearance: Appearance::NoOcclusion,
        cells: vec![CellJudgement::Outside; grid.len()],
        matched: 0,
        mismatched: 0,
        occluder: 0,
        visible_fraction: 0.0,
        hidden_left: 0.0,
        hidden_right: 0.0,
        occluder_reach: None,
        neighbour_matched: false,
        centre_column_px: grid.margin_x as f64 + position * grid.block as f64,
        position_fraction: 0.0,
        disparity_px: input.target_disparity_px,
        visible_columns: input.visible_columns,
        plain_in_band: false,
    };
    out.position_fraction = out.centre_column_px / input.image_width as f64;
    // The extent's horizontal offset at row centre y: 0 without a vanishing point, else the lean
    // of its centre line through the vanishing point, 0 at its middle row.
    let ym = (e.y0.max(0.0) + e.y1.min(grid.rows as f64)) * 0.5;
    let ex = e.centre().0;
    let lean = |y: f64| match input.vanishing {
        Some([vx, vy]) if (vy - ym).abs() > 1e-9 => (ex - vx) * (ym - y) / (vy - ym),
        _ => 0.0,
    };
    // The image rows above and below the grid (its margins) hold part of the target too, which
    // the oracle counts: the grid's first and last rows stand for the extent's part there.
    let margin_rows = grid.margin_y as f64 / grid.block as f64;
    let band_rows = |row: usize| {
        let mut w = 1.0;
        if row == 0 {
            w += (-e.y0).clamp(0.0, margin_rows);
        }
        if row + 1 == grid.rows {
            w += (e.y1 - grid.rows as f64).clamp(0.0, margin_rows);
        }
        w
    };
    let (mut seen_w, mut hidden_w) = (0.0, 0.0);
    for row in 0..grid.rows {
        let off = lean(row as f64 + 0.5);
        let band = e.shifted(off, 0.0);
        for col in 0..grid.cols {
            let i = row * grid.cols + col;
            if !ring.holds_cell(col, row) {
                continue;
            }
            out.neighbour_matched |= f.nearer[i];
            if !band.holds_cell(col, row) {
                continue;
            }
            let j = if (input.target[i] || f.rescued[i]) && !f.bad[i] {
                CellJudgement::Matched
            } else if f.nearer[i] {
                CellJudgement::Occluder
            } else if f.bad[i] && f.hidden[i] {
                CellJudgement::Mismatched
            } else if f.bad[i] {
                CellJudgement::Boundary
            } else if input.stereo[i].valid() {
                CellJudgement::Background
            } else {
                CellJudgement::Unknown
            };
            out.cells[i] = j;
            match j {
                CellJudgement::Matched => out.matched += 1,
                CellJudgement::Mismatched => out.mismatched += 1,
                CellJudgement::Occluder => out.occluder += 1,
                _ => {}
            }
            // The cell's share left and right of the centre column: the part of it the (leaning)
            // extent covers, or the whole cell by its centre without a vanishing point.
            let (l, r) = if input.vanishing.is_some() {
                let (a, b) = (band.x0.max(col as f64), band.x1.min(col as f64 + 1.0));
                ((b.min(cx) - a).max(0.0), (b - a.max(cx)).max(0.0))
            } else {
                let x = col as f64 + 0.5;
                match x.total_cmp(&cx) {
                    std::cmp::Ordering::Less => (1.0, 0.0),
                    std::cmp::Ordering::Greater => (0.0, 1.0),
                    std::cmp::Ordering::Equal => (0.5, 0.5),
                }
            };
            let (l, r) = (l * band_rows(row), r * band_rows(row));
            match j {
                CellJudgement::Matched => seen_w += l + r,
                CellJudgement::Mismatched | CellJudgement::Occluder => {
                    hidden_w += l + r;
                    out.hidden_left += l;
                    out.hidden_right += r;
                }
                _ => {}
            }
        }
    }
    if seen_w + hidden_w > 0.0 {
        out.visible_fraction = seen_w / (seen_w + hidden_w);
    }
    let (t0, t1) = input.visible_columns.unwrap_or((x0, x1));
    out.occluder_reach = occluder_reach(input, &f, &out.cells, t0, t1);
    // The evidence for each side: the occluder's reach, else the hidden cells.
    let [side_left, side_right] = out
        .occluder_reach
        .unwrap_or([out.hidden_left, out.hidden_right]);
    out.appearance = if out.matched == 0 || out.visible_fraction <= config.complete_max_visible {
        Appearance::CompletelyOccluded
    } else if out.visible_fraction >= config.no_occlusion_min_visible
        || (config.need_matched_neighbour && !out.neighbour_matched)
    {
        Appearance::NoOcclusion
    } else if side_right > side_left {
        Appearance::RightOccluded
    } else {
        Appearance::LeftOccluded
    };
    if let Some(p) = input.pixels {
        out.appearance = p.refine(out.appearance, side_left, side_right, out.occluder_reach);
    }
    // No evidence at all in the band without stereo partners is no occlusion there.
    if out.appearance == Appearance::CompletelyOccluded
        && out.matched + out.mismatched + out.occluder == 0
        && input.pixels.is_none_or(|p| p.hidden == 0)
        && in_plain_view_in_band(input, &f)
    {
        out.appearance = Appearance::NoOcclusion;
        out.plain_in_band = true;
    }
    Ok(out)
}
