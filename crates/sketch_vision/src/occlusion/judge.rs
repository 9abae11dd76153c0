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
//! When the images are at hand, the pixels' evidence over the extent ([`crate::pixels`]) then
//! corrects a verdict the 16-px cells are too coarse for: a thin or half-hidden pole whose cells
//! all fail is seen, and one whose cells all match while most of its pixels are covered is
//! occluded ([`PixelVisibility::refine`]).

use crate::block::{CellMatch, Grid, Reason};
use crate::columns::{target_columns, ColumnQuery};
use crate::error::{Result, VisionError};
use crate::image::GrayImage;
use crate::pixels::PixelVisibility;
use crate::stereo::Reference;

/// The target's appearance in one image. The codes equal Python's `stereo_sketch.states.Appearance`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Appearance {
    /// Fully visible (NO).
    NoOcclusion = 0,
    /// Hidden on its left side (LO).
    LeftOccluded = 1,
    /// Hidden on its right side (RO).
    RightOccluded = 2,
    /// Not visible at all (CO).
    CompletelyOccluded = 3,
}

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

/// An axis-aligned box on the cell grid, in cell units: cell `(c, r)` spans `[c, c+1) × [r, r+1)`,
/// so pixel `x` of the fine image is cell coordinate `(x − margin_x) / block`. Edges may be
/// fractional and may lie outside the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellBox {
    /// Left edge.
    pub x0: f64,
    /// Top edge.
    pub y0: f64,
    /// Right edge (exclusive).
    pub x1: f64,
    /// Bottom edge (exclusive).
    pub y1: f64,
}

impl CellBox {
    /// A box from a pixel rectangle `[x0, x1) × [y0, y1)` of the image that `grid` tiles.
    pub fn from_pixels(grid: &Grid, x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        let (b, mx, my) = (
            grid.block as f64,
            grid.margin_x as f64,
            grid.margin_y as f64,
        );
        Self {
            x0: (x0 - mx) / b,
            y0: (y0 - my) / b,
            x1: (x1 - mx) / b,
            y1: (y1 - my) / b,
        }
    }

    /// The smallest box holding the given row-major cells of a grid `cols` wide, or `None`.
    pub fn around_cells(cols: usize, cells: impl Iterator<Item = usize>) -> Option<Self> {
        let mut b: Option<CellBox> = None;
        for i in cells {
            let (c, r) = ((i % cols) as f64, (i / cols) as f64);
            let cell = CellBox {
                x0: c,
                y0: r,
                x1: c + 1.0,
                y1: r + 1.0,
            };
            b = Some(match b {
                None => cell,
                Some(b) => CellBox {
                    x0: b.x0.min(cell.x0),
                    y0: b.y0.min(cell.y0),
                    x1: b.x1.max(cell.x1),
                    y1: b.y1.max(cell.y1),
                },
            });
        }
        b
    }

    /// Centre `(x, y)`.
    pub fn centre(&self) -> (f64, f64) {
        ((self.x0 + self.x1) * 0.5, (self.y0 + self.y1) * 0.5)
    }

    /// Width in cells.
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    /// Height in cells.
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }

    /// Whether all four edges are finite and the box has a positive area.
    pub fn is_valid(&self) -> bool {
        [self.x0, self.y0, self.x1, self.y1]
            .iter()
            .all(|v| v.is_finite())
            && self.x1 > self.x0
            && self.y1 > self.y0
    }

    /// Whether the centre of cell `(col, row)` lies inside.
    pub fn holds_cell(&self, col: usize, row: usize) -> bool {
        let (x, y) = (col as f64 + 0.5, row as f64 + 0.5);
        self.x0 <= x && x < self.x1 && self.y0 <= y && y < self.y1
    }

    /// The box moved by `(dx, dy)` cells.
    pub fn shifted(&self, dx: f64, dy: f64) -> Self {
        Self {
            x0: self.x0 + dx,
            y0: self.y0 + dy,
            x1: self.x1 + dx,
            y1: self.y1 + dy,
        }
    }

    /// The box grown by `m` cells on every side.
    pub fn dilated(&self, m: f64) -> Self {
        Self {
            x0: self.x0 - m,
            y0: self.y0 - m,
            x1: self.x1 + m,
            y1: self.y1 + m,
        }
    }

    /// Whether a carried (unseen) target with this extent counts as in view: more than
    /// [`IN_VIEW_FRACTION`] of its width lies in the grid's columns, and it overlaps the rows.
    /// The oracle keeps a target in view to its last pixel, but a sliver at the edge shows no
    /// target cells, and a carried extent is only as good as the odometry that moves it.
    pub fn in_view(&self, cols: usize, rows: usize) -> bool {
        let inside = (self.x1.min(cols as f64) - self.x0.max(0.0)).max(0.0);
        inside > IN_VIEW_FRACTION * self.width() && self.y1 > 0.0 && self.y0 < rows as f64
    }
}

/// The share of a carried target's width that must lie in the image for it to count as in view
/// ([`CellBox::in_view`]): 0.25, 0.35 and 0.4 measured the same on the accuracy bench (whole
/// status), the centre (0.5) 0.3 points lower, 0.1 0.2 lower.
pub const IN_VIEW_FRACTION: f64 = 0.25;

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
    /// resolution, [`crate::columns`]) for its position, or `None`: then the centre of the
    /// extent's in-image part is taken. The hidden part is split into left and right at the
    /// extent's centre either way (the measured columns show only the visible part).
    pub centre_column: Option<f64>,
    /// The visible target's columns `[first, last)` (cells) measured at pixel resolution, or
    /// `None`: then the extent's in-image part. The occluder's reach is measured from them.
    pub visible_columns: Option<(f64, f64)>,
    /// This image (the reference) and the other one, when at hand: the occluder's columns are
    /// then measured at pixel resolution too ([`crate::columns`]), not to the cell.
    pub images: Option<(Reference, GrayImage<'a>, GrayImage<'a>)>,
    /// Where the images of vertical lines meet (cell coordinates; below the image for cameras
    /// tilted down, see [`crate::rig`]), or `None` when they are image columns. With it the
    /// extent's columns hold at its middle row and lean towards this point above and below, and
    /// each judged cell counts by how much of it the leaning extent covers (for the visible
    /// fraction and the hidden counts left and right of the centre column).
    pub vanishing: Option<[f64; 2]>,
    /// The pixels' evidence over the extent ([`crate::pixels`]), when the images are at hand:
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
struct Flags {
    /// Stereo (unless rescued) or, for a previous target cell, motion mismatch.
    bad: Vec<bool>,
    /// A previous target cell whose stereo match fails but whose motion match is good.
    rescued: Vec<bool>,
    /// Valid, not mismatched, not a target cell, nearer than the target by the tolerance.
    nearer: Vec<bool>,
    /// Nearer, or bad and within `mismatch_reach` 8-neighbour steps through bad cells of a
    /// nearer cell (every bad cell when `need_matched_neighbour` is off).
    hidden: Vec<bool>,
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
fn neighbours8(i: usize, cols: usize, rows: usize) -> impl Iterator<Item = usize> {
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
        out.appearance = p.refine(out.appearance, side_left, side_right);
    }
    Ok(out)
}

/// Neighbouring cells of one occluder differ in disparity by at most this much (px), or by
/// [`CONTINUITY_FRACTION`] of it where that is more ([`occluder_reach`]).
const CONTINUITY_PX: f64 = 2.0;
/// See [`CONTINUITY_PX`].
const CONTINUITY_FRACTION: f64 = 0.1;

/// How close (px) to the edge band without stereo partners an occluder's columns must come to
/// be taken as running on to the image's edge ([`occluder_reach`]).
const BAND_SLACK_PX: f64 = 8.0;

/// [`OcclusionResult::occluder_reach`]: the nearer cells connected (8-neighbours, through
/// nearer cells and hidden mismatched ones) to the hidden cells of the extent, and how far their
/// columns reach past `[t0, t1)`, the target's columns. With the images, the occluder's columns
/// are its pixel columns over the rows it hides (the union of the runs found at its cells'
/// nearest, median and farthest disparity, within a cell of its cells' span), and an occluder
/// that reaches the edge band without stereo partners is taken to run on to the image's edge.
fn occluder_reach(
    input: &OcclusionInput<'_>,
    f: &Flags,
    cells: &[CellJudgement],
    t0: f64,
    t1: f64,
) -> Option<[f64; 2]> {
    let grid = input.grid;
    let (cols, rows) = (grid.cols, grid.rows);
    let hides = |j: CellJudgement| matches!(j, CellJudgement::Mismatched | CellJudgement::Occluder);
    let mut reached = vec![false; cells.len()];
    let mut stack: Vec<usize> = (0..cells.len()).filter(|&i| hides(cells[i])).collect();
    let hidden_rows = stack.iter().fold((rows, 0), |(a, b), &i| {
        (a.min(i / cols), b.max(i / cols + 1))
    });
    // The disparity each reached cell carries on: its own for a nearer cell, its
    // predecessor's for a mismatched one (NaN: none yet). A step to a nearer cell must keep
    // it within the tolerance, so an occluder does not run on into another one at another depth.
    let mut carried = vec![f64::NAN; cells.len()];
    for &i in &stack {
        reached[i] = true;
        if f.nearer[i] {
            carried[i] = input.disparity[i] as f64;
        }
    }
    let mut nearer = Vec::new();
    while let Some(i) = stack.pop() {
        if f.nearer[i] {
            nearer.push(i);
        }
        let d = carried[i];
        for j in neighbours8(i, cols, rows) {
            if reached[j] {
                continue;
            }
            if f.nearer[j] {
                let dj = input.disparity[j] as f64;
                if d.is_nan() || (dj - d).abs() <= CONTINUITY_PX.max(CONTINUITY_FRACTION * d) {
                    reached[j] = true;
                    carried[j] = dj;
                    stack.push(j);
                }
            } else if f.hidden[j] {
                reached[j] = true;
                carried[j] = d;
                stack.push(j);
            }
        }
    }
    let lo = nearer.iter().map(|&i| i % cols).min()?;
    let hi = nearer.iter().map(|&i| i % cols + 1).max()?;
    let (mut o0, mut o1) = (lo as f64, hi as f64);
    if let Some((reference, tmpl, search)) = input.images {
        // The occluder's rows beside the target's hidden part, else all of its rows.
        let in_rows = |i: &&usize| (hidden_rows.0..hidden_rows.1).contains(&(**i / cols));
        let beside: Vec<usize> = nearer.iter().filter(in_rows).copied().collect();
        let own = if beside.is_empty() { &nearer } else { &beside };
        let r0 = own.iter().map(|&i| i / cols).min()?;
        let r1 = own.iter().map(|&i| i / cols + 1).max()?;
        let mut d: Vec<f64> = own.iter().map(|&i| input.disparity[i] as f64).collect();
        d.sort_by(f64::total_cmp);
        let b = grid.block as f64;
        let px = |x: f64| (grid.margin_x as f64 + x * b).round() as i64;
        // At the cells' nearest, median and farthest disparity: a box seen at an angle shows
        // a side face whose disparity drifts away from its front's.
        let (mut a0, mut z0) = (f64::INFINITY, f64::NEG_INFINITY);
        for disparity_px in [d[0], d[d.len() / 2], d[d.len() - 1]] {
            let q = ColumnQuery {
                reference,
                rows: (
                    grid.margin_y + r0 * grid.block,
                    grid.margin_y + r1 * grid.block,
                ),
                cols: (px(o0 - 1.0), px(o1 + 1.0)),
                disparity_px,
            };
            if let Some((a, z)) = target_columns(&tmpl, &search, &q) {
                let (a, z) = (
                    (a - grid.margin_x as f64) / b,
                    (z - grid.margin_x as f64) / b,
                );
                if z > o0 && a < o1 {
                    (a0, z0) = (a0.min(a), z0.max(z));
                }
            }
        }
        if a0 < z0 {
            (o0, o1) = (a0, z0);
        }
        // The band along one edge whose pixels have no partner in the other image (the left
        // image's first d columns, the right image's last d) shows no disparity: an occluder
        // that reaches it may go on to the edge, unseen, so it is taken to.
        let near_px = d[d.len() / 2];
        let cell = |x: f64| (x - grid.margin_x as f64) / b;
        let width = input.image_width as f64;
        match reference {
            Reference::Left if o0 <= cell(near_px + BAND_SLACK_PX) => o0 = o0.min(cell(0.0)),
            Reference::Right if o1 >= cell(width - near_px - BAND_SLACK_PX) => {
                o1 = o1.max(cell(width))
            }
            _ => {}
        }
    }
    Some([t0 - o0, o1 - t1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::block::NO_SAD;

    const COLS: usize = 16;
    const ROWS: usize = 10;

    fn grid() -> Grid {
        Grid {
            cols: COLS,
            rows: ROWS,
            block: 16,
            margin_x: 0,
            margin_y: 0,
        }
    }

    fn good() -> CellMatch {
        CellMatch {
            dx: -30,
            dy: 0,
            dx_subpixel: -30.0,
            min_sad: 100,
            second_sad: 5000,
            texture_sum: 4000,
            texture: 8.3,
            reason: Reason::Valid,
        }
    }

    /// A scene: background at 10 px everywhere, the target at 30 px over `target` (c0, c1, r0,
    /// r1), an occluder at 50 px over `occ`, and the given cells mismatched (high SAD).
    struct Scene {
        stereo: Vec<CellMatch>,
        disparity: Vec<f32>,
        target: Vec<bool>,
    }

    fn rect(i: usize, r: (usize, usize, usize, usize)) -> bool {
        let (c, row) = (i % COLS, i / COLS);
        (r.0..r.1).contains(&c) && (r.2..r.3).contains(&row)
    }

    fn scene(
        target: (usize, usize, usize, usize),
        occ: Option<(usize, usize, usize, usize)>,
        bad: &[usize],
    ) -> Scene {
        let n = COLS * ROWS;
        let mut s = Scene {
            stereo: vec![good(); n],
            disparity: vec![10.0; n],
            target: vec![false; n],
        };
        for i in 0..n {
            if rect(i, target) {
                s.disparity[i] = 30.0;
                s.target[i] = true;
            }
            if occ.is_some_and(|o| rect(i, o)) {
                s.disparity[i] = 50.0;
                s.target[i] = false;
            }
            if bad.contains(&i) {
                s.stereo[i].min_sad = 3000;
                s.target[i] = false;
            }
        }
        s
    }

    fn input<'a>(s: &'a Scene, extent: CellBox) -> OcclusionInput<'a> {
        OcclusionInput {
            grid: grid(),
            image_width: 256,
            stereo: &s.stereo,
            disparity: &s.disparity,
            motion: None,
            prev_target: None,
            target: &s.target,
            extent,
            target_disparity_px: 30.0,
            centre_column: None,
            visible_columns: None,
            images: None,
            vanishing: None,
            pixels: None,
        }
    }

    const EXTENT: CellBox = CellBox {
        x0: 6.0,
        y0: 3.0,
        x1: 10.0,
        y1: 7.0,
    };

    fn judge_default(s: &Scene, extent: CellBox) -> OcclusionResult {
        judge(&OcclusionConfig::DEFAULT, &input(s, extent)).unwrap()
    }

    #[test]
    fn fully_visible_target_is_not_occluded() {
        let s = scene((6, 10, 3, 7), None, &[]);
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::NoOcclusion);
        assert_eq!(r.matched, 16);
        assert_eq!(r.visible_fraction, 1.0);
        assert_eq!(r.centre_column_px, 128.0);
        assert_eq!(r.position_fraction, 0.5);
        assert_eq!(r.disparity_px, 30.0);
        assert_eq!(r.cells[3 * COLS + 6], CellJudgement::Matched);
        assert_eq!(r.cells[0], CellJudgement::Outside);
    }

    #[test]
    fn occluder_over_the_left_part_is_left_occlusion() {
        // A nearer box covers columns 6..8 of the target 6..10.
        let s = scene((6, 10, 3, 7), Some((4, 8, 3, 7)), &[]);
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::LeftOccluded);
        assert_eq!((r.matched, r.occluder), (8, 8));
        assert_eq!((r.hidden_left, r.hidden_right), (8.0, 0.0));
        assert!(r.neighbour_matched);
        assert_eq!(r.cells[3 * COLS + 6], CellJudgement::Occluder);
    }

    #[test]
    fn mismatched_right_edge_next_to_a_matched_occluder_is_right_occlusion() {
        // The occluder lies right of the extent; the target's right column is mismatched.
        let bad: Vec<usize> = (3..7).map(|r| r * COLS + 9).collect();
        let s = scene((6, 10, 3, 7), Some((10, 13, 3, 7)), &bad);
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::RightOccluded);
        assert_eq!((r.matched, r.mismatched, r.occluder), (12, 4, 0));
        assert!(r.neighbour_matched);
    }

    #[test]
    fn mismatch_without_a_matched_neighbour_is_not_an_occlusion() {
        let bad: Vec<usize> = (3..7).map(|r| r * COLS + 9).collect();
        let s = scene((6, 10, 3, 7), None, &bad);
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::NoOcclusion);
        let any = OcclusionConfig {
            need_matched_neighbour: false,
            ..OcclusionConfig::DEFAULT
        };
        let r = judge(&any, &input(&s, EXTENT)).unwrap();
        assert_eq!(r.appearance, Appearance::RightOccluded);
    }

    #[test]
    fn outline_mismatches_against_the_background_hide_nothing() {
        // The target's right column is mismatched (mixed with the background); an occluder
        // covers its left column. Only the left side is hidden.
        let bad: Vec<usize> = (3..7).map(|r| r * COLS + 9).collect();
        let s = scene((6, 10, 3, 7), Some((4, 7, 3, 7)), &bad);
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::LeftOccluded);
        assert_eq!((r.matched, r.occluder, r.mismatched), (8, 4, 0));
        assert_eq!(r.cells[3 * COLS + 9], CellJudgement::Boundary);
        let h = hidden_cells(&OcclusionConfig::DEFAULT, &input(&s, EXTENT)).unwrap();
        assert!(h[3 * COLS + 5] && h[3 * COLS + 6] && !h[3 * COLS + 9] && !h[3 * COLS + 7]);
    }

    #[test]
    fn mismatch_reach_limits_how_far_an_occluder_hides() {
        // Two mismatched columns (8, 9) between the target (6..8) and an occluder at 10..13.
        let bad: Vec<usize> = (3..7).flat_map(|r| [r * COLS + 8, r * COLS + 9]).collect();
        let s = scene((6, 10, 3, 7), Some((10, 13, 3, 7)), &bad);
        let narrow = OcclusionConfig {
            mismatch_reach: 1,
            ..OcclusionConfig::DEFAULT
        };
        let r = judge(&narrow, &input(&s, EXTENT)).unwrap();
        assert_eq!((r.matched, r.mismatched), (8, 4));
        assert_eq!(r.cells[3 * COLS + 8], CellJudgement::Boundary);
        let r = judge_default(&s, EXTENT);
        assert_eq!((r.matched, r.mismatched), (8, 8));
        assert_eq!(r.appearance, Appearance::RightOccluded);
    }

    #[test]
    fn neighbours_of_corner_and_inner_cells() {
        let mut v: Vec<usize> = neighbours8(0, 4, 3).collect();
        v.sort_unstable();
        assert_eq!(v, vec![1, 4, 5]);
        assert_eq!(neighbours8(5, 4, 3).count(), 8);
        assert_eq!(neighbours8(11, 4, 3).count(), 3);
    }

    #[test]
    fn no_matched_cell_is_complete_occlusion() {
        let s = scene((6, 10, 3, 7), Some((5, 11, 2, 8)), &[]);
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::CompletelyOccluded);
        assert_eq!(r.matched, 0);
        assert_eq!(r.occluder, 16);
    }

    #[test]
    fn background_showing_through_does_not_hide_the_target() {
        // A round-ish target: the extent's corners show the far background.
        let mut s = scene((6, 10, 3, 7), None, &[]);
        for i in [3 * COLS + 6, 3 * COLS + 9, 6 * COLS + 6, 6 * COLS + 9] {
            s.disparity[i] = 10.0;
            s.target[i] = false;
        }
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.appearance, Appearance::NoOcclusion);
        assert_eq!(r.cells[3 * COLS + 6], CellJudgement::Background);
    }

    #[test]
    fn a_bottom_strip_tie_counts_as_left() {
        // A low obstacle hides the bottom row evenly on both sides of the centre.
        let s = scene((6, 10, 3, 7), Some((0, 16, 6, 10)), &[]);
        let r = judge_default(&s, EXTENT);
        assert_eq!((r.hidden_left, r.hidden_right), (2.0, 2.0));
        assert_eq!(r.appearance, Appearance::LeftOccluded);
    }

    #[test]
    fn motion_mismatch_of_previous_target_cells_counts() {
        let s = scene((6, 10, 3, 7), Some((3, 6, 3, 7)), &[]);
        let mut motion = vec![good(); COLS * ROWS];
        let mut prev = vec![false; COLS * ROWS];
        for r in 3..7 {
            motion[r * COLS + 6].min_sad = 3500;
            prev[r * COLS + 6] = true;
            motion[r * COLS + 7].reason = Reason::NotUnique;
            motion[r * COLS + 7].min_sad = NO_SAD; // not a previous target cell: ignored
        }
        let mut inp = input(&s, EXTENT);
        inp.motion = Some(&motion);
        inp.prev_target = Some(&prev);
        let r = judge(&OcclusionConfig::DEFAULT, &inp).unwrap();
        assert_eq!(r.appearance, Appearance::LeftOccluded);
        assert_eq!((r.matched, r.mismatched), (12, 4));
    }

    #[test]
    fn a_stereo_failure_with_a_good_motion_match_is_still_matched() {
        // Column 7 fails in stereo (half-occluded for the other camera) but the motion matcher
        // finds the previous target texture there: matched, not hidden.
        let bad: Vec<usize> = (3..7).map(|r| r * COLS + 7).collect();
        let mut s = scene((6, 10, 3, 7), Some((8, 12, 2, 9)), &bad);
        for &i in &bad {
            s.stereo[i].reason = Reason::LrInconsistent;
        }
        let motion = vec![good(); COLS * ROWS];
        let prev: Vec<bool> = (0..COLS * ROWS).map(|i| rect(i, (6, 10, 3, 7))).collect();
        let mut inp = input(&s, EXTENT);
        inp.motion = Some(&motion);
        inp.prev_target = Some(&prev);
        let r = judge(&OcclusionConfig::DEFAULT, &inp).unwrap();
        assert_eq!(r.cells[3 * COLS + 7], CellJudgement::Matched);
        assert_eq!((r.matched, r.occluder, r.mismatched), (8, 8, 0));
        // Without motion the same cells are mismatched next to the occluder.
        let r = judge_default(&s, EXTENT);
        assert_eq!((r.matched, r.occluder, r.mismatched), (4, 8, 4));
    }

    #[test]
    fn low_texture_cells_are_unknown() {
        let mut s = scene((6, 10, 3, 7), None, &[]);
        s.stereo[4 * COLS + 7].reason = Reason::LowTexture;
        s.disparity[4 * COLS + 7] = f32::NAN;
        s.target[4 * COLS + 7] = false;
        let r = judge_default(&s, EXTENT);
        assert_eq!(r.cells[4 * COLS + 7], CellJudgement::Unknown);
        assert_eq!(r.appearance, Appearance::NoOcclusion);
    }

    #[test]
    fn a_box_is_in_view_while_more_than_a_quarter_of_it_is() {
        let b = CellBox {
            x0: -2.0,
            y0: 2.0,
            x1: 2.0,
            y1: 6.0,
        };
        assert!(b.in_view(16, 10), "half in");
        assert!(b.shifted(-0.9, 0.0).in_view(16, 10), "0.275 in");
        assert!(!b.shifted(-1.0, 0.0).in_view(16, 10), "a quarter in");
        assert!(!b.shifted(-5.0, 0.0).in_view(16, 10));
        assert!(b.shifted(16.9, 0.0).in_view(16, 10));
        assert!(!b.shifted(17.0, 0.0).in_view(16, 10));
        assert!(!b.shifted(2.0, 8.0).in_view(16, 10), "below the rows");
    }

    #[test]
    fn boxes_convert_from_pixels() {
        let g = Grid {
            margin_x: 8,
            ..grid()
        };
        let b = CellBox::from_pixels(&g, 40.0, 32.0, 72.0, 64.0);
        assert_eq!(
            b,
            CellBox {
                x0: 2.0,
                y0: 2.0,
                x1: 4.0,
                y1: 4.0
            }
        );
        assert!(b.holds_cell(2, 2) && b.holds_cell(3, 3) && !b.holds_cell(4, 3));
        let a = CellBox::around_cells(COLS, [COLS + 2, 2 * COLS + 5].into_iter()).unwrap();
        assert_eq!(
            a,
            CellBox {
                x0: 2.0,
                y0: 1.0,
                x1: 6.0,
                y1: 3.0
            }
        );
        assert!(CellBox::around_cells(COLS, std::iter::empty()).is_none());
    }

    #[test]
    fn bad_input_is_an_error() {
        let s = scene((6, 10, 3, 7), None, &[]);
        let c = OcclusionConfig::DEFAULT;
        let mut i = input(&s, EXTENT);
        i.target = &s.target[1..];
        assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
        let mut i = input(&s, EXTENT);
        i.extent = CellBox {
            x0: 3.0,
            y0: 0.0,
            x1: 3.0,
            y1: 1.0,
        };
        assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
        let mut i = input(&s, EXTENT);
        i.target_disparity_px = f64::NAN;
        assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
        let mut i = input(&s, EXTENT);
        i.image_width = 0;
        assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
        let bad = OcclusionConfig {
            complete_max_visible: 0.96,
            ..OcclusionConfig::DEFAULT
        };
        assert!(bad.validate().is_err());
        let bad = OcclusionConfig {
            stereo_sad_ratio: -1.0,
            ..OcclusionConfig::DEFAULT
        };
        assert!(bad.validate().is_err());
    }

    /// A pole one cell wide in column 6, its bottom two rows behind a low nearer box over
    /// columns `box_cols`, with the given vanishing point.
    fn hidden_bottom(box_cols: (usize, usize), vanishing: Option<[f64; 2]>) -> OcclusionResult {
        let s = scene((6, 7, 2, 6), Some((box_cols.0, box_cols.1, 6, 8)), &[]);
        let extent = CellBox {
            x0: 6.0,
            y0: 2.0,
            x1: 7.0,
            y1: 8.0,
        };
        let mut i = input(&s, extent);
        i.vanishing = vanishing;
        judge(&OcclusionConfig::DEFAULT, &i).unwrap()
    }

    #[test]
    fn a_hidden_bottom_strip_is_on_the_side_its_occluder_reaches_farther() {
        // The box reaches 3 cells past the pole on the left and 1 on the right: left occluded,
        // and the other way round; with or without leaning columns (the lean decides which
        // half of the pole holds more hidden pixels, not where the box is).
        for v in [None, Some([8.0, 80.0]), Some([2.0, 80.0])] {
            let left = hidden_bottom((3, 8), v);
            assert_eq!((left.matched, left.occluder), (4, 2));
            assert_eq!(left.occluder_reach, Some([3.0, 1.0]));
            assert_eq!(left.appearance, Appearance::LeftOccluded, "{left:?}");
            assert!((left.visible_fraction - 4.0 / 6.0).abs() < 0.05);
            let right = hidden_bottom((5, 10), v);
            assert_eq!(right.occluder_reach, Some([1.0, 3.0]));
            assert_eq!(right.appearance, Appearance::RightOccluded, "{right:?}");
        }
        // Evenly: a tie, called left as in Python.
        assert_eq!(
            hidden_bottom((5, 8), None).appearance,
            Appearance::LeftOccluded
        );
    }

    #[test]
    fn the_reach_stops_where_the_occluder_meets_another_region_at_another_depth() {
        // The box of `hidden_bottom` over columns 3..8 at disparity 50, and beside it a nearer
        // one over columns 8..14 at 70: the box still reaches 3 cells left and 1 right.
        let mut s = scene((6, 7, 2, 6), Some((3, 8, 6, 8)), &[]);
        for row in 6..8 {
            for col in 8..14 {
                s.disparity[row * COLS + col] = 70.0;
            }
        }
        let extent = CellBox {
            x0: 6.0,
            y0: 2.0,
            x1: 7.0,
            y1: 8.0,
        };
        let r = judge(&OcclusionConfig::DEFAULT, &input(&s, extent)).unwrap();
        assert_eq!(r.occluder_reach, Some([3.0, 1.0]));
        assert_eq!(r.appearance, Appearance::LeftOccluded);
    }

    #[test]
    fn the_reach_counts_the_whole_connected_occluder_not_only_its_cells_in_the_extent() {
        // A pole two cells wide; a low box hides the bottom of its left column only, so the
        // hidden cells lie left, but the box runs on below the pole and far to its right: it
        // reaches farther right.
        let mut s = scene((3, 5, 2, 8), Some((2, 4, 6, 8)), &[]);
        let box_cells = (8..10).flat_map(|r| (2..12).map(move |c| (r, c)));
        for (row, col) in box_cells.chain((6..8).flat_map(|r| (5..12).map(move |c| (r, c)))) {
            s.disparity[row * COLS + col] = 50.0;
        }
        let extent = CellBox {
            x0: 3.0,
            y0: 2.0,
            x1: 5.0,
            y1: 8.0,
        };
        let r = judge(&OcclusionConfig::DEFAULT, &input(&s, extent)).unwrap();
        assert!(r.hidden_left > 0.0, "{r:?}");
        assert_eq!(r.occluder_reach, Some([1.0, 7.0]));
        assert_eq!(r.appearance, Appearance::RightOccluded);
    }

    /// A 256×160 stereo pair (grid 16×10 of 16 px): a textured pole at disparity 30 over
    /// left-image columns [96, 128) and rows [32, 128), and in front of its bottom a textured
    /// box at disparity 50 over left columns `[box_x.0, box_x.1)` and rows [96, 128); the
    /// background is plain.
    fn box_pair(box_x: (i64, i64)) -> (Vec<u8>, Vec<u8>) {
        let (w, h) = (256i64, 160i64);
        let surface = |x_left: i64, y: i64| -> u8 {
            if (box_x.0..box_x.1).contains(&x_left) && (96..128).contains(&y) {
                crate::synthetic::value_noise(x_left, y, 7).round() as u8
            } else if (96..128).contains(&x_left) && (32..128).contains(&y) {
                crate::synthetic::value_noise(x_left, y, 3).round() as u8
            } else {
                120
            }
        };
        let mut l = vec![0u8; (w * h) as usize];
        let mut r = vec![0u8; (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as usize;
                l[i] = surface(x, y);
                // The right image shows at x the nearest surface whose left column is x + d.
                let in_box = (box_x.0..box_x.1).contains(&(x + 50)) && (96..128).contains(&y);
                let in_pole = (96..128).contains(&(x + 30)) && (32..128).contains(&y);
                r[i] = if in_box {
                    surface(x + 50, y)
                } else if in_pole {
                    surface(x + 30, y)
                } else {
                    120
                };
            }
        }
        (l, r)
    }

    /// The pole of [`box_pair`] (cells 6..8) judged with the box's cells `box_cells` nearer,
    /// with the images or without.
    fn judge_box(box_x: (i64, i64), box_cells: (usize, usize), images: bool) -> OcclusionResult {
        let (l, r) = box_pair(box_x);
        let s = scene((6, 8, 2, 6), Some((box_cells.0, box_cells.1, 6, 8)), &[]);
        let extent = CellBox {
            x0: 6.0,
            y0: 2.0,
            x1: 8.0,
            y1: 8.0,
        };
        let mut i = input(&s, extent);
        let (li, ri) = (
            GrayImage::new("left", &l, 256, 160).unwrap(),
            GrayImage::new("right", &r, 256, 160).unwrap(),
        );
        if images {
            i.images = Some((Reference::Left, li, ri));
        }
        judge(&OcclusionConfig::DEFAULT, &i).unwrap()
    }

    #[test]
    fn with_the_images_the_occluders_reach_is_measured_to_the_pixel() {
        // The box covers left columns [76, 166): its cells 4..10 reach 2 cells past the pole
        // either way (a tie, left), its pixels 1.25 cells left and 2.4 right.
        let cells = judge_box((76, 166), (4, 10), false);
        assert_eq!(cells.occluder_reach, Some([2.0, 2.0]));
        assert_eq!(cells.appearance, Appearance::LeftOccluded);
        let pixels = judge_box((76, 166), (4, 10), true);
        let [l, r] = pixels.occluder_reach.unwrap();
        assert!((l - 1.25).abs() < 0.2 && (r - 2.375).abs() < 0.2, "{l} {r}");
        assert_eq!(pixels.appearance, Appearance::RightOccluded);
    }

    #[test]
    fn an_occluder_reaching_the_band_without_stereo_partners_runs_to_the_image_edge() {
        // The box covers left columns [20, 176); the left image's first 50 columns have no
        // partner in the right image at its disparity, so its pixels match from column 50 only
        // (2.9 cells past the pole against 3 on the right); reaching that band, it is taken to
        // run on to the edge: 6 cells left, left occluded (as the oracle, 4.75 against 3).
        let r = judge_box((20, 176), (4, 11), true);
        let [left, right] = r.occluder_reach.unwrap();
        assert_eq!(left, 6.0);
        assert!((right - 3.0).abs() < 0.2, "{right}");
        assert_eq!(r.appearance, Appearance::LeftOccluded);
    }

    #[test]
    fn a_measured_centre_is_the_position_but_not_the_split() {
        // Hidden on the right; the measured centre (of the visible part) lies left of the
        // extent's, but the hidden cells are still split at the extent's centre.
        let s = scene((6, 8, 3, 7), Some((8, 12, 2, 9)), &[]);
        let mut i = input(&s, EXTENT);
        i.centre_column = Some(7.0);
        let r = judge(&OcclusionConfig::DEFAULT, &i).unwrap();
        assert_eq!(r.centre_column_px, 7.0 * 16.0);
        assert_eq!(r.appearance, Appearance::RightOccluded);
        assert_eq!((r.hidden_left, r.hidden_right), (0.0, 8.0));
    }

    #[test]
    fn the_grid_margins_count_through_the_first_and_last_rows() {
        // A pole from above the image's top to row 3, visible in rows 0..2 and hidden by a
        // nearer box in row 2; the grid starts 2 cells below the image's top, which the
        // extent reaches: row 0 stands for those rows too (visible 4 of 5 rows, not 2 of 3).
        let s = scene((6, 7, 0, 2), Some((5, 8, 2, 3)), &[]);
        let extent = CellBox {
            x0: 6.0,
            y0: -2.0,
            x1: 7.0,
            y1: 3.0,
        };
        let mut i = input(&s, extent);
        i.grid.margin_y = 32;
        let r = judge(&OcclusionConfig::DEFAULT, &i).unwrap();
        assert!(
            (r.visible_fraction - 4.0 / 5.0).abs() < 1e-9,
            "{}",
            r.visible_fraction
        );
        i.grid.margin_y = 0;
        let r = judge(&OcclusionConfig::DEFAULT, &i).unwrap();
        assert!(
            (r.visible_fraction - 2.0 / 3.0).abs() < 1e-9,
            "{}",
            r.visible_fraction
        );
    }
}
