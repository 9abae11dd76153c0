//! Region tracking (paper §3.2.2), one tracker per camera.
//!
//! The tracker keeps a model of the target region: its full **extent** (a [`CellBox`] that
//! includes parts hidden now), the mean in F of its visible cells, its disparity, its cells, and
//! a short history of extent centres. Each frame it
//!
//! 1. **predicts** the next extent, mean and disparity linearly: while the target is visible
//!    the velocity is the least-squares slope of the last `history` centres, its x, y part
//!    blended with the mean motion vector of the target's previous cells (`motion_weight`) where
//!    the motion matcher gives trustworthy vectors; while it is completely occluded the velocity
//!    stays frozen at its last value. When the robot's turn is known
//!    ([`TrackInput::ego_shift_cells`]) the remembered centres are moved by it first, so that the
//!    velocity is the target's own image motion, and the turn is added to it; a completely
//!    occluded target then holds still in the world and only the robot's motion moves it: the
//!    turn, and with the rig known the camera's step ([`TrackInput::ego_step_m`]): driving on
//!    brings it nearer (its disparity grows), a step aside moves it the other way. The
//!    neighbours' means are moved by their own mean motion;
//! 2. **re-clusters** the frame ([`Segmenter::segment`]: the cells with a valid stereo match
//!    that is not mismatched in the sense of [`crate::occlusion`]) with the predicted means
//!    (target first, then the neighbours) as initial clusters;
//! 3. **identifies** the target: the clusters whose mean disparity is within `depth_gate_px` of
//!    the predicted one and that have cells in the predicted extent grown by `gate_cells`; the
//!    target's cells are their cells inside that gate. Several such clusters, or target cells in
//!    several connected pieces, mean the target was split (their union is the target); a cluster
//!    with most of its cells outside the gate means it merged with another region (only its part
//!    inside the gate is the target);
//! 4. **updates** the extent: it is the box around the target cells, except on the sides where
//!    those cells come within `touch_cells` of a hidden cell (a valid nearer one, or a
//!    mismatched one next to it) or of the grid's edge: there the target may go on out of sight, so the box keeps its remembered width
//!    (height) and is anchored to the visible edge on the other side (hidden on both sides, it
//!    is the predicted box). When no target cell is matched the extent is the prediction
//!    (complete occlusion);
//! 5. **judges** the occlusion ([`crate::occlusion::judge`]) on the updated extent.
//!
//! The target is **lost** into the left or the right when no target cell is found and the
//! predicted extent is out of view ([`CellBox::in_view`]: no more than a quarter of it in the
//! grid), or when it stayed completely occluded for more
//! than `max_occluded_frames` frames; the side is the half of the image that holds the predicted
//! centre. (A target cut by the image edge stays visible, as in Python's oracle, which calls a
//! target lost only when no pixel of it is in the image.) A lost target is looked for again, each
//! frame, at its last extent moved into the image on the side it was lost to. When the robot's
//! motion is known the lost extent is carried by it too (a step back brings it towards the
//! image), and a region at the image's edge is taken for the target only once that extent
//! reaches the image: before, it is an obstacle standing where the target left.
//!
//! Coordinates are cells (see [`CellBox`]); the target is chosen at [`RegionTracker::reset`] by a
//! box or a point in cell coordinates ([`TargetSelection::pixel_box`] and
//! [`TargetSelection::pixel_point`] convert pixels) or as the nearest region. Until a choice
//! succeeds the tracker is [`TrackState::Unselected`] and retries on each frame.

use crate::block::{CellMatch, Grid, GridMatch, Reason};
use crate::columns::{target_columns, ColumnQuery};
use crate::error::{Result, VisionError};
use crate::image::GrayImage;
use crate::occlusion::{
    hidden_cells, judge, motion_mismatched, stereo_mismatched, Appearance, CellBox,
    OcclusionConfig, OcclusionInput, OcclusionResult,
};
use crate::pixels::{pixel_visibility, PixelQuery, PixelVisibility};
use crate::rig::Rig;
use crate::segment::{SegmentConfig, Segmentation, Segmenter};
use crate::stereo::{Reference, StereoMatch};
use nalgebra::Vector3;
use std::collections::VecDeque;

/// The side of the image a lost target went out through. Codes equal Python's `Side`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Side {
    /// Into the left.
    Left = 0,
    /// Into the right.
    Right = 1,
}

/// Where the tracker stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TrackState {
    /// No target chosen yet (none given, or the given choice found no region so far).
    Unselected,
    /// Target cells were found in this frame (it may still be partly occluded).
    Visible,
    /// No target cell found for this many consecutive frames; the extent is the prediction.
    Occluded(u32),
    /// The target left the view, or stayed occluded too long.
    Lost(Side),
}

/// How the target is chosen at the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetSelection {
    /// The operator's box in cell coordinates, the target's full extent, which is also the
    /// initial extent. The target is the region in the box nearest in depth to `disparity_px`
    /// when given (within `depth_gate_px`; a simulator's ground truth knows it), else the one
    /// with the highest score `inside² / count` (cells inside the box, weighted by the region's
    /// fraction inside it, so an occluder crossing the box loses), together with the other
    /// regions in the box within `depth_gate_px` of it; its cells are those inside the box.
    Box {
        /// The box.
        extent: CellBox,
        /// The target's disparity in fine pixels, if known.
        disparity_px: Option<f64>,
    },
    /// The operator's point in cell coordinates: the region holding that cell (or the nearest
    /// labelled cell); its bounding box is the initial extent.
    Point {
        /// Column coordinate (cells).
        x: f64,
        /// Row coordinate (cells).
        y: f64,
    },
    /// The region with the largest mean disparity among those with at least
    /// `min_target_cells` cells.
    Nearest,
}

/// Tracker settings. The default is [`TrackerConfig::DEFAULT`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    /// The clustering.
    pub segment: SegmentConfig,
    /// The occlusion judgment.
    pub occlusion: OcclusionConfig,
    /// A cluster is (part of) the target when its mean disparity is within this many fine pixels
    /// of the predicted one. Larger follows faster approaches but may take a neighbour at a
    /// similar depth for the target. Default 6.
    pub depth_gate_px: f64,
    /// Target cells must lie in the predicted extent grown by this many cells on each side.
    /// Larger tolerates worse predictions and faster growth; smaller keeps regions at the same
    /// depth from leaking in. Default 1.
    pub gate_cells: f64,
    /// Weight of the motion vectors against the linear extrapolation in the predicted image
    /// motion: 1 trusts the motion vectors alone, 0 ignores them. Default 0.5.
    pub motion_weight: f64,
    /// Number of recent centres the linear prediction fits (≥ 2). Larger smooths the velocity
    /// but follows turns later. Default 6.
    pub history: usize,
    /// Frames a completely occluded target is carried by prediction before it is lost. Larger
    /// keeps longer occlusions but risks drifting. Default 15.
    pub max_occluded_frames: u32,
    /// A side of the visible target counts as hidden when a hidden cell (or the grid's edge)
    /// lies within this many cells beyond it; there the extent keeps its remembered size. Larger
    /// keeps the size near occluders more surely (mixed cells at an occluder's edge are not
    /// taken for target growth); smaller lets the extent follow the visible cells more closely.
    /// Default 2.
    pub touch_cells: usize,
    /// Fewest cells of a region chosen by [`TargetSelection::Nearest`] or re-found after a loss.
    /// Larger ignores small, possibly wrong regions. Default 2.
    pub min_target_cells: usize,
    /// The camera rig, for an upright target standing on the floor ([`crate::rig`]): when
    /// given, the extent's bottom is the floor row at the target's disparity (a low obstacle in
    /// front hides the bottom, which no visible cell then shows), and the judgment lets the
    /// extent lean like a vertical pole; the robot's turn then moves a target out of sight by
    /// the exact image motion of a rotation, more near the image's sides. `None` (the default)
    /// assumes nothing about the target and moves it by the turn's shift alone.
    pub rig: Option<Rig>,
}

impl TrackerConfig {
    /// The defaults documented on each field.
    pub const DEFAULT: TrackerConfig = TrackerConfig {
        segment: SegmentConfig::DEFAULT,
        occlusion: OcclusionConfig::DEFAULT,
        depth_gate_px: 6.0,
        gate_cells: 1.0,
        motion_weight: 0.5,
        history: 6,
        max_occluded_frames: 15,
        touch_cells: 2,
        min_target_cells: 2,
        rig: None,
    };

    /// Checks every field: the sub-configs, `depth_gate_px` and `gate_cells` finite and ≥ 0,
    /// `0 ≤ motion_weight ≤ 1`, `2 ≤ history ≤ 64`, `1 ≤ touch_cells ≤ 64`,
    /// `min_target_cells ≥ 1`.
    pub fn validate(&self) -> Result<()> {
        self.segment.validate()?;
        self.occlusion.validate()?;
        if let Some(r) = &self.rig {
            r.validate()?;
        }
        let bad = |field: &'static str, value: String, why: &'static str| {
            Err(VisionError::InvalidConfig { field, value, why })
        };
        for (field, v) in [
            ("depth_gate_px", self.depth_gate_px),
            ("gate_cells", self.gate_cells),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v.to_string(), "must be finite and >= 0");
            }
        }
        if !(0.0..=1.0).contains(&self.motion_weight) {
            return bad(
                "motion_weight",
                self.motion_weight.to_string(),
                "must be in [0, 1]",
            );
        }
        if !(2..=64).contains(&self.history) {
            return bad("history", self.history.to_string(), "must be 2..=64");
        }
        if !(1..=64).contains(&self.touch_cells) {
            return bad(
                "touch_cells",
                self.touch_cells.to_string(),
                "must be 1..=64",
            );
        }
        if self.min_target_cells == 0 {
            return bad("min_target_cells", "0".into(), "must be >= 1");
        }
        Ok(())
    }
}

impl TargetSelection {
    /// A [`TargetSelection::Box`] from a pixel rectangle `[x0, x1) × [y0, y1)` of the image that
    /// `grid` tiles.
    pub fn pixel_box(grid: &Grid, [x0, y0, x1, y1]: [f64; 4], disparity_px: Option<f64>) -> Self {
        TargetSelection::Box {
            extent: CellBox::from_pixels(grid, x0, y0, x1, y1),
            disparity_px,
        }
    }

    /// A [`TargetSelection::Point`] from a pixel position of the image that `grid` tiles.
    pub fn pixel_point(grid: &Grid, x: f64, y: f64) -> Self {
        let b = grid.block as f64;
        TargetSelection::Point {
            x: (x - grid.margin_x as f64) / b,
            y: (y - grid.margin_y as f64) / b,
        }
    }
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One camera's per-frame input. Slices are per fine cell of `grid`, row-major.
#[derive(Debug, Clone, Copy)]
pub struct TrackInput<'a> {
    /// The fine grid.
    pub grid: Grid,
    /// Image width in pixels.
    pub image_width: usize,
    /// Fine stereo cells with this camera's image as the reference.
    pub stereo: &'a [CellMatch],
    /// Their disparities (fine pixels, NaN where invalid).
    pub disparity: &'a [f32],
    /// Motion cells previous → current of this camera (`None` on the first frame).
    pub motion: Option<&'a [CellMatch]>,
    /// How far the static scene moved right in this frame, in cells (the robot's own turning,
    /// e.g. from odometry or a global image shift); `None` when unknown. It moves a target that
    /// is out of sight (occluded or lost), so that it comes back where the robot's turn brought
    /// it, and it is taken out of the target's velocity, which then holds only the target's own
    /// image motion (a turn that stops does not carry the target on).
    pub ego_shift_cells: Option<f64>,
    /// How far (m) the camera moved in this frame (odometry), `[right, forward]` in the ground
    /// plane of its previous pose, before the turn; `None` when unknown. With the rig known it
    /// moves a target out of sight as a point that holds still: driving on brings it nearer
    /// (its disparity and its offset from the image centre grow by `Z / (Z − forward)`), and a
    /// step to the side moves it by `f · right / Z` the other way.
    pub ego_step_m: Option<[f64; 2]>,
    /// Which image holds the stereo templates, this camera's image and the other camera's:
    /// when given, the visible target's columns are measured at pixel resolution
    /// ([`crate::columns`]) for its position and the split of its hidden part into left and
    /// right. `None` takes the extent's centre column.
    pub images: Option<(Reference, GrayImage<'a>, GrayImage<'a>)>,
}

impl<'a> TrackInput<'a> {
    /// The input from a stereo result (this camera as reference), its `disparity()` and the
    /// motion grid. The image width is taken as `cols·block + 2·margin_x`.
    pub fn new(
        stereo: &'a StereoMatch,
        disparity: &'a [f32],
        motion: Option<&'a GridMatch>,
    ) -> Self {
        let grid = stereo.fine.grid;
        Self {
            grid,
            image_width: grid.cols * grid.block + 2 * grid.margin_x,
            stereo: &stereo.fine.cells,
            disparity,
            motion: motion.map(|m| m.cells.as_slice()),
            ego_shift_cells: None,
            ego_step_m: None,
            images: None,
        }
    }

    /// The same input with the stereo pair: `tmpl` is this camera's image (the templates of
    /// `reference`), `search` the other camera's.
    pub fn with_images(
        self,
        reference: Reference,
        tmpl: GrayImage<'a>,
        search: GrayImage<'a>,
    ) -> Self {
        Self {
            images: Some((reference, tmpl, search)),
            ..self
        }
    }

    /// The same input with the static scene's shift in this frame, in cells (unknown when not
    /// finite).
    pub fn with_ego_shift(self, cells: f64) -> Self {
        Self {
            ego_shift_cells: cells.is_finite().then_some(cells),
            ..self
        }
    }

    /// The same input with the camera's step in this frame, `[right, forward]` in metres
    /// (unknown when either is not finite).
    pub fn with_ego_step(self, metres: [f64; 2]) -> Self {
        Self {
            ego_step_m: metres.iter().all(|m| m.is_finite()).then_some(metres),
            ..self
        }
    }
}

/// The most a hidden target's disparity may grow (or shrink) in one frame from the forward
/// motion ([`TrackInput::ego_step_m`]): a step into the target itself would make it infinite.
const MAX_APPROACH: f64 = 1.5;

/// The target as the tracker models it after a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetRegion {
    /// Full extent in cells, hidden parts included.
    pub extent: CellBox,
    /// Mean in F of the visible target cells (the prediction when none is visible).
    pub mean: Vector3<f64>,
    /// Disparity in fine pixels (mean over the target cells, or predicted).
    pub disparity_px: f64,
    /// Per cell, row-major: whether it is a target cell now.
    pub cells: Vec<bool>,
    /// Number of target cells.
    pub count: usize,
    /// Velocity per frame: extent centre (cells, cells) and disparity (px).
    pub velocity: [f64; 3],
}

/// What the tracker predicted for this frame before looking at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// The predicted extent.
    pub extent: CellBox,
    /// The predicted mean in F (the target's seed).
    pub mean: Vector3<f64>,
    /// The predicted disparity in fine pixels.
    pub disparity_px: f64,
    /// The velocity used (cells, cells, px per frame).
    pub velocity: [f64; 3],
    /// The mean motion vector (cells per frame) of the target's previous cells that went into
    /// it, if any.
    pub motion: Option<[f64; 2]>,
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackFrame {
    /// The tracker's state after this frame.
    pub state: TrackState,
    /// This frame's clustering.
    pub segmentation: Segmentation,
    /// The initial cluster means used (target's prediction first when tracking).
    pub seeds: Vec<Vector3<f64>>,
    /// The prediction for this frame, when there was a target to predict.
    pub prediction: Option<Prediction>,
    /// The target after this frame (`None` when unselected or lost).
    pub target: Option<TargetRegion>,
    /// Indices of the clusters that make up the target.
    pub target_clusters: Vec<usize>,
    /// Indices of the other clusters with cells in or next to (within one cell of) the extent.
    pub neighbours: Vec<usize>,
    /// The target was split: over several clusters, into several connected pieces, or a seeded
    /// target cluster lost part of itself to another cluster.
    pub split: bool,
    /// The target's cluster merged with another region (most of it lies outside the gate).
    pub merged: bool,
    /// The occlusion judgment on the updated extent (`None` when unselected or lost).
    pub occlusion: Option<OcclusionResult>,
}

impl TrackFrame {
    /// The appearance, or `None` when unselected or lost.
    pub fn appearance(&self) -> Option<Appearance> {
        self.occlusion.as_ref().map(|o| o.appearance)
    }

    /// The target's status in this image in the terms of Python's `ImageStatus`, before the
    /// position and disparity cut points of `StatusConfig` are applied.
    pub fn view(&self) -> TargetView {
        match (self.state, &self.occlusion) {
            (TrackState::Lost(side), _) => TargetView::Lost(side),
            (_, Some(o)) => TargetView::Seen {
                appearance: o.appearance,
                position_fraction: o.position_fraction,
                disparity_px: o.disparity_px,
            },
            (_, None) => TargetView::Unselected,
        }
    }
}

/// One image's target status, ready for the class cut points: seen (possibly completely
/// occluded, then carried by prediction), lost to a side, or not chosen yet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TargetView {
    /// No target chosen yet.
    Unselected,
    /// The target is in view.
    Seen {
        /// Its appearance.
        appearance: Appearance,
        /// Centre column of its extent's in-image part as a fraction of the image width
        /// (Python `StatusConfig.position` takes `fraction · width`).
        position_fraction: f64,
        /// Its disparity in fine pixels (Python `StatusConfig.disparity`).
        disparity_px: f64,
    },
    /// Lost into a side.
    Lost(Side),
}

/// The tracker's memory of the target.
#[derive(Debug, Clone)]
struct Model {
    extent: CellBox,
    mean: Vector3<f64>,
    disparity_px: f64,
    cells: Vec<bool>,
    /// Recent (centre x, centre y, disparity px), oldest first.
    history: VecDeque<[f64; 3]>,
    /// Per frame: centre x, centre y (cells), disparity (px).
    velocity: [f64; 3],
}

/// The region tracker of one camera.
#[derive(Debug, Clone)]
pub struct RegionTracker {
    config: TrackerConfig,
    segmenter: Segmenter,
    selection: Option<TargetSelection>,
    state: TrackState,
    model: Option<Model>,
    /// Previous frame's clustering (for the neighbours' seeds and motion).
    prev: Option<Segmentation>,
    prev_target_clusters: Vec<usize>,
    /// The target was lost by staying hidden too long while in view (not by leaving the view):
    /// then only a sighting brings it back.
    lost_in_view: bool,
    /// The appearance of the last frame (`None` while unselected or lost).
    last_appearance: Option<Appearance>,
}

impl RegionTracker {
    /// A tracker with a validated config, with no target chosen: call [`Self::reset`] with a
    /// selection before the first frame.
    pub fn new(config: TrackerConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            segmenter: Segmenter::new(config.segment)?,
            config,
            selection: None,
            state: TrackState::Unselected,
            model: None,
            prev: None,
            prev_target_clusters: Vec::new(),
            lost_in_view: false,
            last_appearance: None,
        })
    }

    /// The config.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// The state after the last frame.
    pub fn state(&self) -> TrackState {
        self.state
    }

    /// Forgets everything (a new episode) and chooses the target on the next frame by
    /// `selection`. Errors on a non-finite point or a box that is not finite with positive area.
    pub fn reset(&mut self, selection: TargetSelection) -> Result<()> {
        match selection {
            TargetSelection::Box { extent: b, .. } if !b.is_valid() => {
                return Err(VisionError::BadGrid(format!(
                    "selection box {b:?} is not a finite box of positive area"
                )))
            }
            TargetSelection::Box {
                disparity_px: Some(d),
                ..
            } if !d.is_finite() => {
                return Err(VisionError::BadGrid(format!(
                    "selection disparity {d} is not finite"
                )))
            }
            TargetSelection::Point { x, y } if !(x.is_finite() && y.is_finite()) => {
                return Err(VisionError::BadGrid(format!(
                    "selection point ({x}, {y}) is not finite"
                )))
            }
            _ => {}
        }
        self.selection = Some(selection);
        self.state = TrackState::Unselected;
        self.model = None;
        self.prev = None;
        self.prev_target_clusters.clear();
        self.lost_in_view = false;
        self.last_appearance = None;
        Ok(())
    }

    /// Processes one frame of this camera. Errors on slices of the wrong length, a zero image
    /// width or an infinite disparity; the tracker is then unchanged.
    pub fn update(&mut self, input: &TrackInput<'_>) -> Result<TrackFrame> {
        let n = input.grid.len();
        for (what, len) in [
            ("stereo", input.stereo.len()),
            ("disparity", input.disparity.len()),
            ("motion", input.motion.map_or(n, |m| m.len())),
        ] {
            if len != n {
                return Err(VisionError::BadGrid(format!(
                    "{what}: {len} entries for a grid of {n} cells"
                )));
            }
        }
        if input.image_width == 0 || n == 0 {
            return Err(VisionError::BadGrid("empty grid or image width 0".into()));
        }
        if let Some(p) = &self.prev {
            if (p.cols, p.rows) != (input.grid.cols, input.grid.rows) {
                return Err(VisionError::BadGrid(format!(
                    "grid changed from {}x{} to {}x{} cells; reset the tracker first",
                    p.cols, p.rows, input.grid.cols, input.grid.rows
                )));
            }
        }
        let frame = match (self.state, self.model.is_some()) {
            (TrackState::Unselected, _) | (_, false) => self.select(input)?,
            (TrackState::Lost(side), true) => self.reacquire(input, side)?,
            _ => self.track(input)?,
        };
        self.state = frame.state;
        self.last_appearance = frame.appearance();
        self.prev = Some(frame.segmentation.clone());
        self.prev_target_clusters = frame.target_clusters.clone();
        Ok(frame)
    }

    fn empty_frame(&self, segmentation: Segmentation, seeds: Vec<Vector3<f64>>) -> TrackFrame {
        TrackFrame {
            state: self.state,
            segmentation,
            seeds,
            prediction: None,
            target: None,
            target_clusters: Vec::new(),
            neighbours: Vec::new(),
            split: false,
            merged: false,
            occlusion: None,
        }
    }

    /// Clusters the cells whose stereo match is valid and not mismatched (a valid match with a
    /// high SAD is no trustworthy depth).
    fn segment(&self, input: &TrackInput<'_>, seeds: &[Vector3<f64>]) -> Result<Segmentation> {
        let ratio = self.config.occlusion.stereo_sad_ratio;
        let trusted: Vec<f32> = input
            .disparity
            .iter()
            .zip(input.stereo)
            .map(|(&d, s)| {
                if stereo_mismatched(s, ratio) {
                    f32::NAN
                } else {
                    d
                }
            })
            .collect();
        self.segmenter
            .segment(input.grid.cols, input.grid.rows, &trusted, seeds)
    }

    fn select(&mut self, input: &TrackInput<'_>) -> Result<TrackFrame> {
        let seg = self.segment(input, &[])?;
        let mut frame = self.empty_frame(seg, Vec::new());
        frame.state = TrackState::Unselected;
        let Some(selection) = self.selection else {
            return Ok(frame);
        };
        let seg = &frame.segmentation;
        let cols = input.grid.cols;
        let dp = |k: usize| seg.clusters[k].disparity_px(&self.config.segment);
        let (clusters, cells, extent) = match selection {
            TargetSelection::Box {
                extent: b,
                disparity_px: hint,
            } => {
                let mut inside = vec![0usize; seg.clusters.len()];
                for (i, l) in seg.labels.iter().enumerate() {
                    if let Some(k) = l {
                        if b.holds_cell(i % cols, i / cols) {
                            inside[*k] += 1;
                        }
                    }
                }
                // Cells inside, weighted by the fraction of the region inside: a region that
                // mostly lies outside the box (an occluder crossing it) is not the target.
                let score =
                    |k: usize| inside[k] as f64 * inside[k] as f64 / seg.clusters[k].count as f64;
                let candidates = (0..inside.len()).filter(|&k| inside[k] > 0);
                let best = match hint {
                    Some(d) => candidates
                        .filter(|&k| (dp(k) - d).abs() <= self.config.depth_gate_px)
                        .min_by(|&a, &b| (dp(a) - d).abs().total_cmp(&(dp(b) - d).abs())),
                    None => candidates.max_by(|&a, &b| {
                        score(a).total_cmp(&score(b)).then(dp(a).total_cmp(&dp(b)))
                    }),
                };
                let Some(best) = best else {
                    return match hint {
                        // Hidden at the start: the operator's box and depth stand for it.
                        Some(d) => self.carry_unseen_box(input, frame, b, d),
                        None => Ok(frame),
                    };
                };
                let ks: Vec<usize> = (0..inside.len())
                    .filter(|&k| {
                        inside[k] > 0 && (dp(k) - dp(best)).abs() <= self.config.depth_gate_px
                    })
                    .collect();
                let cells = cells_in(seg, &ks, |c, r| b.holds_cell(c, r));
                (ks, cells, Some(b))
            }
            TargetSelection::Point { x, y } => {
                let mut best: Option<(f64, usize)> = None;
                for (i, l) in seg.labels.iter().enumerate() {
                    if let Some(k) = l {
                        let (cx, cy) = ((i % cols) as f64 + 0.5, (i / cols) as f64 + 0.5);
                        let d2 = (cx - x).powi(2) + (cy - y).powi(2);
                        if best.is_none_or(|(b, _)| d2 < b) {
                            best = Some((d2, *k));
                        }
                    }
                }
                let Some((_, k)) = best else {
                    return Ok(frame);
                };
                (vec![k], cells_in(seg, &[k], |_, _| true), None)
            }
            TargetSelection::Nearest => {
                let best = (0..seg.clusters.len())
                    .filter(|&k| seg.clusters[k].count >= self.config.min_target_cells)
                    .max_by(|&a, &b| dp(a).total_cmp(&dp(b)));
                let Some(k) = best else {
                    return Ok(frame);
                };
                (vec![k], cells_in(seg, &[k], |_, _| true), None)
            }
        };
        let Some(extent) = extent.or_else(|| bbox(cols, &cells)) else {
            return Ok(frame);
        };
        frame.target_clusters = clusters;
        self.finish_visible(input, &mut frame, cells, extent, None, true)?;
        Ok(frame)
    }

    /// The mean feature (in F) of the given cells, which are all valid, and the target's
    /// disparity (px): the median of theirs
    /// (the mean is pulled down by the cells on the target's outline, which mix in the
    /// background; measured on `benches/state_accuracy.py`, the median raised the disparity
    /// agreement 95.9 → 96.2 % on seed 0 and 92.9 → 93.6 % on seed 1).
    fn cells_mean(&self, input: &TrackInput<'_>, cells: &[bool]) -> (Vector3<f64>, f64) {
        let cols = input.grid.cols;
        let mut sum = Vector3::zeros();
        let mut disparities = Vec::new();
        for (i, _) in cells.iter().enumerate().filter(|(_, c)| **c) {
            let d = input.disparity[i] as f64;
            sum += self.config.segment.feature(i % cols, i / cols, d);
            disparities.push(d);
        }
        let mean = sum / f64::max(disparities.len() as f64, 1.0);
        let median =
            median(&mut disparities).unwrap_or(mean[2] * self.config.segment.disparity_scale);
        (mean, median)
    }

    /// Mean motion in cells `(dx, dy)` of the previous frame's cells selected by `pick`, over
    /// the cells whose motion match is valid and not mismatched.
    fn mean_motion(
        &self,
        input: &TrackInput<'_>,
        pick: impl Fn(usize) -> bool,
    ) -> Option<(f64, f64)> {
        let motion = input.motion?;
        let b = input.grid.block as f64;
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (i, m) in motion.iter().enumerate() {
            if pick(i)
                && m.reason == Reason::Valid
                && !motion_mismatched(m, self.config.occlusion.motion_sad_ratio)
            {
                sx += m.dx as f64 / b;
                sy += m.dy as f64 / b;
                n += 1;
            }
        }
        (n > 0).then(|| (sx / n as f64, sy / n as f64))
    }

    /// Seeds for the neighbours: last frame's non-target clusters moved by their mean motion.
    fn neighbour_seeds(&self, input: &TrackInput<'_>) -> Vec<Vector3<f64>> {
        let Some(prev) = &self.prev else {
            return Vec::new();
        };
        let mut seeds = Vec::new();
        for (k, c) in prev.clusters.iter().enumerate() {
            if self.prev_target_clusters.contains(&k) {
                continue;
            }
            let (dx, dy) = self
                .mean_motion(input, |i| prev.labels[i] == Some(k))
                .unwrap_or((0.0, 0.0));
            seeds.push(c.mean + Vector3::new(dx, dy, 0.0));
        }
        seeds
    }

    /// The prediction: while visible, the model's own velocity plus the robot's turn, its image
    /// part blended with the mean motion of the target's cells; while occluded, with the turn
    /// known, the target holds still in the world and only the turn moves it (its disparity
    /// holds too: a depth velocity extrapolated over many hidden frames drifts far), else the
    /// velocity stays frozen at the last sight.
    fn predict(&self, input: &TrackInput<'_>, model: &Model) -> Prediction {
        let ego = input.ego_shift_cells.unwrap_or(0.0);
        let mut v = model.velocity;
        let mut motion = None;
        if matches!(self.state, TrackState::Occluded(_)) && input.ego_shift_cells.is_some() {
            v = [0.0, 0.0, 0.0];
        }
        v[0] += ego;
        if self.state == TrackState::Visible {
            if let Some((mx, my)) = self.mean_motion(input, |i| model.cells[i]) {
                v = self.blend(v, mx, my);
                motion = Some([mx, my]);
            }
        }
        let scale = self.config.segment.disparity_scale;
        // Out of sight the turn moves the extent exactly (each edge by its own amount, see
        // `turned_x`), after the camera's step has moved it (see `stepped`); in
        // sight the measured motion already holds both.
        let mut approach = 1.0;
        let extent = if self.state == TrackState::Visible {
            model.extent.shifted(v[0], v[1])
        } else {
            let mut from = model.extent;
            if matches!(self.state, TrackState::Occluded(_)) {
                (from, approach) = self.stepped(input, model.extent, model.disparity_px);
            }
            self.turned(input, from).shifted(v[0] - ego, v[1])
        };
        v[2] += model.disparity_px * (approach - 1.0);
        let dx = extent.centre().0 - model.extent.centre().0;
        Prediction {
            extent,
            mean: model.mean + Vector3::new(dx, v[1], v[2] / scale),
            disparity_px: model.disparity_px + v[2],
            velocity: v,
            motion,
        }
    }

    /// A still target's extent after this frame's step of the camera, and the factor `k`: at
    /// depth `Z = f·B / disparity` and image offset `u − cx` (lateral position
    /// `X = (u − cx)·Z / f`), a step `[right, forward]` leaves it `Z' = Z − forward·cos(tilt)`
    /// deep and `X − right` to the side, so its columns go to `cx + f·(X − right) / Z'`, its
    /// rows' offsets from the principal point and its disparity grow by `k = Z / Z'` (at most
    /// [`MAX_APPROACH`]). `k = 1`, the extent unchanged, without the rig, the step or a positive
    /// disparity.
    fn stepped(&self, input: &TrackInput<'_>, b: CellBox, disparity_px: f64) -> (CellBox, f64) {
        let (Some(r), Some([right, forward])) = (self.config.rig, input.ego_step_m) else {
            return (b, 1.0);
        };
        if !(disparity_px.is_finite() && disparity_px > 0.0) || (right == 0.0 && forward == 0.0) {
            return (b, 1.0);
        }
        let z = r.focal_px * r.baseline_m / disparity_px;
        let k = (z / (z - forward * r.tilt_rad.cos()).max(1e-6))
            .clamp(1.0 / MAX_APPROACH, MAX_APPROACH);
        let g = input.grid;
        let bl = g.block as f64;
        let cx = (r.centre_x_px - g.margin_x as f64) / bl;
        let cy = (r.centre_y_px - g.margin_y as f64) / bl;
        // The sideways step in cells at the target's depth, before the approach scales it.
        let side = r.focal_px * right / z / bl;
        let column = |x: f64| cx + (x - cx - side) * k;
        let out = CellBox {
            x0: column(b.x0),
            y0: cy + (b.y0 - cy) * k,
            x1: column(b.x1),
            y1: cy + (b.y1 - cy) * k,
        };
        (out, k)
    }

    /// Where column `x` (cells) of a point that holds still in the world lies after this
    /// frame's turn: with the rig known, the exact image motion of a rotation about the optical
    /// centre, `cx + f·tan(atan((u − cx)/f) + atan(ego/f))` (a point near the image's side
    /// moves up to a third more than one in the centre), else `x + ego`; `x` without a turn.
    fn turned_x(&self, input: &TrackInput<'_>, x: f64) -> f64 {
        let Some(ego) = input.ego_shift_cells else {
            return x;
        };
        let Some(r) = self.config.rig else {
            return x + ego;
        };
        let g = input.grid;
        let (b, m, f) = (g.block as f64, g.margin_x as f64, r.focal_px);
        let angle = ((m + x * b - r.centre_x_px) / f).atan() + (ego * b / f).atan();
        // Turned past the side of the camera: far outside the image on that side.
        let angle = angle.clamp(-1.5, 1.5);
        (r.centre_x_px + f * angle.tan() - m) / b
    }

    /// The box moved by this frame's turn ([`Self::turned_x`] of both side edges). A box that
    /// the turn would squeeze to nothing (turned past the camera's side) keeps its width.
    fn turned(&self, input: &TrackInput<'_>, b: CellBox) -> CellBox {
        let t = CellBox {
            x0: self.turned_x(input, b.x0),
            x1: self.turned_x(input, b.x1),
            ..b
        };
        if t.is_valid() && t.width() > 1e-3 {
            t
        } else {
            let c = b.centre().0;
            b.shifted(self.turned_x(input, c) - c, 0.0)
        }
    }

    /// The part of an image velocity that is the target's own: without this frame's turn.
    fn own(input: &TrackInput<'_>, v: [f64; 3]) -> [f64; 3] {
        [v[0] - input.ego_shift_cells.unwrap_or(0.0), v[1], v[2]]
    }

    fn blend(&self, v: [f64; 3], mx: f64, my: f64) -> [f64; 3] {
        let w = self.config.motion_weight;
        [w * mx + (1.0 - w) * v[0], w * my + (1.0 - w) * v[1], v[2]]
    }

    fn track(&mut self, input: &TrackInput<'_>) -> Result<TrackFrame> {
        let mut model = self.model.clone().expect("track needs a model");
        // The remembered centres as they would lie in this frame: the turn moved them all.
        for h in model.history.iter_mut() {
            h[0] = self.turned_x(input, h[0]);
        }
        let pred = self.predict(input, &model);
        let mut seeds = vec![pred.mean];
        seeds.extend(self.neighbour_seeds(input));
        let seg = self.segment(input, &seeds)?;
        let mut frame = self.empty_frame(seg, seeds);
        frame.prediction = Some(pred);
        let gate = pred.extent.dilated(self.config.gate_cells);
        let (clusters, cells, merged) =
            self.find_target(&frame.segmentation, input, &gate, pred.disparity_px);
        frame.split = clusters.len() > 1
            || components(input.grid.cols, &cells) > 1
            || frame
                .segmentation
                .clusters
                .iter()
                .enumerate()
                .any(|(k, c)| c.seed == Some(0) && !clusters.contains(&k));
        frame.merged = merged;
        frame.target_clusters = clusters;
        let cols = input.grid.cols;
        let Some(obs) = bbox(cols, &cells) else {
            return self.carry(input, frame, pred, model);
        };
        let (_, d) = self.cells_mean(input, &cells);
        let (extent, measured) = self.update_extent(input, &cells, obs, pred.extent, d)?;
        let cells_only = self.occlusion_input(input, &cells, extent, d);
        if judge(&self.config.occlusion, &cells_only)?.matched == 0 {
            return self.carry(input, frame, pred, model);
        }
        self.finish_visible(input, &mut frame, cells, extent, Some(model), measured)?;
        Ok(frame)
    }

    /// The new extent, and whether its horizontal place was measured (not hidden on both sides,
    /// where it is the prediction and says nothing new about the velocity). The new extent from the box `obs` around the visible target cells. On each side where
    /// the visible cells touch a hidden cell ([`hidden_cells`]) or the grid's edge, the target
    /// may go on out of sight: there the extent keeps the remembered size (`prev`, the
    /// prediction) and is anchored to the visible edge on the other side; hidden on both sides,
    /// it is the prediction.
    fn update_extent(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        obs: CellBox,
        prev: CellBox,
        disparity_px: f64,
    ) -> Result<(CellBox, bool)> {
        let t = self.touching(input, cells, prev, disparity_px)?;
        // Where a side is hidden the visible part cannot be wider than the whole: cells beyond
        // the remembered size are taken for mixed cells at the hidden edge.
        let span = |lo: f64, hi: f64, plo: f64, phi: f64, at_lo: bool, at_hi: bool| {
            let size = phi - plo;
            match (at_lo, at_hi) {
                (false, false) => (lo, hi),
                (true, false) => (hi - size, hi),
                (false, true) => (lo, lo + size),
                // Hidden on both sides: the predicted place.
                (true, true) => (plo, phi),
            }
        };
        let (x0, x1) = span(obs.x0, obs.x1, prev.x0, prev.x1, t[0], t[1]);
        let (y0, y1) = span(obs.y0, obs.y1, prev.y0, prev.y1, t[2], t[3]);
        Ok((CellBox { x0, y0, x1, y1 }, !(t[0] && t[1])))
    }

    /// Whether the target cells come within `touch_cells` of a hidden cell ([`hidden_cells`]) or
    /// the grid edge on their [left, right, top, bottom], looking along each row (left, right)
    /// and column (top, bottom).
    fn touching(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        extent: CellBox,
        disparity_px: f64,
    ) -> Result<[bool; 4]> {
        let (cols, rows) = (input.grid.cols, input.grid.rows);
        let hidden = hidden_cells(
            &self.config.occlusion,
            &self.occlusion_input(input, cells, extent, disparity_px),
        )?;
        let reach = self.config.touch_cells;
        // Whether, going `k = 1..=reach` steps before `lo` / after `hi` along a line of `len`
        // cells, the grid ends or a hidden cell comes.
        let before =
            |lo: usize, at: &dyn Fn(usize) -> bool| (1..=reach).any(|k| k > lo || at(lo - k));
        let after = |hi: usize, len: usize, at: &dyn Fn(usize) -> bool| {
            (1..=reach).any(|k| hi + k >= len || at(hi + k))
        };
        let mut t = [false; 4];
        for r in 0..rows {
            let row: Vec<usize> = (0..cols).filter(|&c| cells[r * cols + c]).collect();
            if let (Some(&lo), Some(&hi)) = (row.first(), row.last()) {
                let at = |c: usize| hidden[r * cols + c];
                t[0] |= before(lo, &at);
                t[1] |= after(hi, cols, &at);
            }
        }
        for c in 0..cols {
            let col: Vec<usize> = (0..rows).filter(|&r| cells[r * cols + c]).collect();
            if let (Some(&lo), Some(&hi)) = (col.first(), col.last()) {
                let at = |r: usize| hidden[r * cols + c];
                t[2] |= before(lo, &at);
                t[3] |= after(hi, rows, &at);
            }
        }
        Ok(t)
    }

    /// The target clusters (mean disparity within the depth gate, with cells in `gate`), their
    /// cells inside `gate`, and whether one of them lies mostly outside the gate (a merge).
    fn find_target(
        &self,
        seg: &Segmentation,
        input: &TrackInput<'_>,
        gate: &CellBox,
        disparity_px: f64,
    ) -> (Vec<usize>, Vec<bool>, bool) {
        let cols = input.grid.cols;
        let mut inside = vec![0usize; seg.clusters.len()];
        for (i, l) in seg.labels.iter().enumerate() {
            if let Some(k) = l {
                if gate.holds_cell(i % cols, i / cols) {
                    inside[*k] += 1;
                }
            }
        }
        let ks: Vec<usize> = (0..seg.clusters.len())
            .filter(|&k| {
                inside[k] > 0
                    && (seg.clusters[k].disparity_px(&self.config.segment) - disparity_px).abs()
                        <= self.config.depth_gate_px
            })
            .collect();
        let merged = ks.iter().any(|&k| 2 * inside[k] < seg.clusters[k].count);
        let cells = cells_in(seg, &ks, |c, r| gate.holds_cell(c, r));
        (ks, cells, merged)
    }

    /// The judgment's input; the previous target cells (and so the motion) count only when the
    /// target was visible in the previous frame.
    fn occlusion_input<'a>(
        &'a self,
        input: &TrackInput<'a>,
        cells: &'a [bool],
        extent: CellBox,
        disparity_px: f64,
    ) -> OcclusionInput<'a> {
        let prev = match (self.state, &self.model) {
            (TrackState::Visible, Some(m)) => Some(m.cells.as_slice()),
            _ => None,
        };
        OcclusionInput {
            grid: input.grid,
            image_width: input.image_width,
            stereo: input.stereo,
            disparity: input.disparity,
            motion: prev.and(input.motion),
            prev_target: prev,
            target: cells,
            extent,
            target_disparity_px: disparity_px,
            centre_column: None,
            visible_columns: None,
            images: None,
            pixels: None,
            vanishing: self.config.rig.and_then(|r| {
                let g = input.grid;
                let b = g.block as f64;
                r.vanishing_row_px().map(|v| {
                    [
                        (r.centre_x_px - g.margin_x as f64) / b,
                        (v - g.margin_y as f64) / b,
                    ]
                })
            }),
        }
    }

    /// The extent with its bottom on the floor row of the target's disparity, when the rig is
    /// known (see [`TrackerConfig::rig`]) and that row lies below the extent's top.
    fn grounded(&self, input: &TrackInput<'_>, extent: CellBox, disparity_px: f64) -> CellBox {
        let g = input.grid;
        let floor = self
            .config
            .rig
            .and_then(|r| r.floor_row_px(disparity_px))
            .map(|v| (v - g.margin_y as f64) / g.block as f64);
        match floor {
            Some(y1) if y1 > extent.y0 => CellBox { y1, ..extent },
            _ => extent,
        }
    }

    fn judge(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        extent: CellBox,
        disparity_px: f64,
        measure: bool,
    ) -> Result<OcclusionResult> {
        let mut oi = self.occlusion_input(input, cells, extent, disparity_px);
        if measure {
            oi.visible_columns = self.measured_columns(input, cells, extent, disparity_px);
            oi.centre_column = oi.visible_columns.map(|(a, z)| (a + z) * 0.5);
        }
        // The images serve only the full judgment (the occluder's pixel columns and the pixel
        // evidence), not the cells-only checks that share this input.
        oi.images = input.images;
        oi.pixels = Self::pixel_evidence(input, extent, disparity_px);
        judge(&self.config.occlusion, &oi)
    }

    /// The pixels' evidence over the extent ([`pixel_visibility`]), when the images are given.
    fn pixel_evidence(
        input: &TrackInput<'_>,
        extent: CellBox,
        disparity_px: f64,
    ) -> Option<PixelVisibility> {
        let (reference, tmpl, search) = input.images?;
        let g = input.grid;
        let (b, mx, my) = (g.block as f64, g.margin_x as f64, g.margin_y as f64);
        let q = PixelQuery {
            reference,
            rect: [
                mx + extent.x0 * b,
                my + extent.y0 * b,
                mx + extent.x1 * b,
                my + extent.y1 * b,
            ],
            disparity_px,
        };
        pixel_visibility(&tmpl, &search, &q)
    }

    /// The visible target's columns `[first, last)` (cells) measured at pixel resolution over
    /// the rows of its cells, searched within two cells of the extent (a near pole's cells often
    /// cover only its middle) ([`target_columns`]); `None` without images or target cells, or
    /// when the measured columns miss the extent.
    fn measured_columns(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        extent: CellBox,
        disparity_px: f64,
    ) -> Option<(f64, f64)> {
        let (reference, tmpl, search) = input.images?;
        let g = input.grid;
        let rows = cells
            .iter()
            .enumerate()
            .filter(|(_, c)| **c)
            .map(|(i, _)| i / g.cols);
        let (r0, r1) = rows.fold(None, |acc: Option<(usize, usize)>, r| {
            Some(acc.map_or((r, r), |(a, b)| (a.min(r), b.max(r))))
        })?;
        let b = g.block as f64;
        let px = |x: f64| (g.margin_x as f64 + x * b).round() as i64;
        let q = ColumnQuery {
            reference,
            rows: (g.margin_y + r0 * g.block, g.margin_y + (r1 + 1) * g.block),
            cols: (px(extent.x0 - 2.0), px(extent.x1 + 2.0)),
            disparity_px,
        };
        let (a, z) = target_columns(&tmpl, &search, &q)?;
        let (a, z) = ((a - g.margin_x as f64) / b, (z - g.margin_x as f64) / b);
        (z > extent.x0 && a < extent.x1).then_some((a, z))
    }

    /// Ends a frame in which target cells were found: updates the model and judges the occlusion.
    fn finish_visible(
        &mut self,
        input: &TrackInput<'_>,
        frame: &mut TrackFrame,
        cells: Vec<bool>,
        extent: CellBox,
        old: Option<Model>,
        measured: bool,
    ) -> Result<()> {
        let (mean, d) = self.cells_mean(input, &cells);
        let extent = self.grounded(input, extent, d);
        let occlusion = self.judge(input, &cells, extent, d, true)?;
        let (cx, cy) = extent.centre();
        let mut history = old.map(|m| m.history).unwrap_or_default();
        push(&mut history, [cx, cy, d], self.config.history);
        let mut velocity = slope(&history);
        if let Some([mx, my]) = frame.prediction.and_then(|p| p.motion) {
            let [ox, oy, _] = Self::own(input, [mx, my, 0.0]);
            velocity = self.blend(velocity, ox, oy);
        }
        if let (false, Some(p)) = (measured, frame.prediction) {
            velocity = Self::own(input, p.velocity);
        }
        let model = Model {
            extent,
            mean,
            disparity_px: d,
            cells,
            history,
            velocity,
        };
        frame.state = TrackState::Visible;
        self.fill_frame(input, frame, &model, occlusion);
        self.model = Some(model);
        Ok(())
    }

    /// Ends a frame with no target cell: the prediction carries the target, or it is lost.
    /// A boxed target that no region matches (completely hidden when chosen): carried from the
    /// box and the operator's disparity, standing still, as a completely occluded target.
    fn carry_unseen_box(
        &mut self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        extent: CellBox,
        disparity_px: f64,
    ) -> Result<TrackFrame> {
        let (cx, cy) = extent.centre();
        let mean = Vector3::new(cx, cy, disparity_px / self.config.segment.disparity_scale);
        let pred = Prediction {
            extent,
            mean,
            disparity_px,
            velocity: [0.0; 3],
            motion: None,
        };
        let model = Model {
            extent,
            mean,
            disparity_px,
            cells: vec![false; input.grid.len()],
            history: VecDeque::new(),
            velocity: [0.0; 3],
        };
        frame.prediction = Some(pred);
        self.carry(input, frame, pred, model)
    }

    fn carry(
        &mut self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        pred: Prediction,
        old: Model,
    ) -> Result<TrackFrame> {
        let frames = match self.state {
            TrackState::Occluded(k) => k + 1,
            _ => 1,
        };
        let (cx, cy) = pred.extent.centre();
        let cols = input.grid.cols as f64;
        let out_of_view = !pred.extent.in_view(input.grid.cols, input.grid.rows);
        self.lost_in_view = !out_of_view && frames > self.config.max_occluded_frames;
        frame.state = if out_of_view || frames > self.config.max_occluded_frames {
            TrackState::Lost(if cx < cols / 2.0 {
                Side::Left
            } else {
                Side::Right
            })
        } else {
            TrackState::Occluded(frames)
        };
        let mut history = old.history;
        push(
            &mut history,
            [cx, cy, pred.disparity_px],
            self.config.history,
        );
        let model = Model {
            extent: self.grounded(input, pred.extent, pred.disparity_px),
            mean: pred.mean,
            disparity_px: pred.disparity_px,
            cells: vec![false; input.grid.len()],
            history,
            velocity: Self::own(input, pred.velocity),
        };
        frame.target_clusters.clear();
        let mut occlusion =
            self.judge(input, &model.cells, model.extent, model.disparity_px, false)?;
        // No target cell found, but nothing seen hiding it either (no occluder, no mismatch
        // next to one): the paper's judgment has no evidence of an occlusion, so a target seen
        // in the last frame keeps its appearance (its cells were lost to a coarse grid at the
        // image's edge, or to a thin visible sliver).
        if let (Appearance::CompletelyOccluded, Some(last)) =
            (occlusion.appearance, self.last_appearance)
        {
            if last != Appearance::CompletelyOccluded
                && occlusion.mismatched + occlusion.occluder == 0
            {
                occlusion.appearance = last;
            }
        }
        self.fill_frame(input, &mut frame, &model, occlusion);
        self.model = Some(model);
        Ok(frame)
    }

    /// Fills the target, neighbours and occlusion of a frame (target and occlusion are dropped
    /// when the frame ends lost).
    fn fill_frame(
        &self,
        input: &TrackInput<'_>,
        frame: &mut TrackFrame,
        model: &Model,
        occlusion: OcclusionResult,
    ) {
        let cols = input.grid.cols;
        let ring = model.extent.dilated(1.0);
        let seg = &frame.segmentation;
        let mut neighbours = Vec::new();
        for (i, l) in seg.labels.iter().enumerate() {
            if let Some(k) = *l {
                if !frame.target_clusters.contains(&k)
                    && !neighbours.contains(&k)
                    && ring.holds_cell(i % cols, i / cols)
                {
                    neighbours.push(k);
                }
            }
        }
        neighbours.sort_unstable();
        frame.neighbours = neighbours;
        if let TrackState::Lost(_) = frame.state {
            return;
        }
        frame.target = Some(TargetRegion {
            extent: model.extent,
            mean: model.mean,
            disparity_px: model.disparity_px,
            count: model.cells.iter().filter(|c| **c).count(),
            cells: model.cells.clone(),
            velocity: model.velocity,
        });
        frame.occlusion = Some(occlusion);
    }

    /// Looks for a lost target at its last extent moved into the image on its side.
    fn reacquire(&mut self, input: &TrackInput<'_>, side: Side) -> Result<TrackFrame> {
        let model = self.model.clone().expect("reacquire needs a model");
        let seeds = self.neighbour_seeds(input);
        let seg = self.segment(input, &seeds)?;
        let mut frame = self.empty_frame(seg, seeds);
        frame.state = TrackState::Lost(side);
        let cols = input.grid.cols as f64;
        // The lost target holds still in the world: the robot's motion carries its extent (a
        // step back brings it towards the image, a turn sweeps it along).
        let (nearer, k) = self.stepped(input, model.extent, model.disparity_px);
        let e = self.turned(input, nearer);
        let model = Model {
            extent: e,
            disparity_px: model.disparity_px * k,
            ..model
        };
        // Where the known motion leaves it wholly outside the image, a region at the edge is
        // something else (0.5 to 4 cells of slack measured the same or worse).
        let far_out = e.x1 < 0.0 || e.x0 > cols;
        let probe = match side {
            Side::Left if e.x0 < 0.0 => e.shifted(-e.x0, 0.0),
            Side::Right if e.x1 > cols => e.shifted(cols - e.x1, 0.0),
            _ => e,
        };
        // After a loss the place is less sure than while tracking: a wider gate.
        let gate = probe.dilated(self.config.gate_cells + 2.0);
        let (clusters, cells, _) =
            self.find_target(&frame.segmentation, input, &gate, model.disparity_px);
        let count = cells.iter().filter(|c| **c).count();
        let found = bbox(input.grid.cols, &cells).filter(|_| {
            count >= self.config.min_target_cells && !(far_out && input.ego_shift_cells.is_some())
        });
        let in_view = e.in_view(input.grid.cols, input.grid.rows);
        if found.is_none() && in_view && !self.lost_in_view {
            // Back in view but hidden: carried as completely occluded again.
            let (cx, cy) = e.centre();
            let pred = Prediction {
                extent: e,
                mean: Vector3::new(cx, cy, model.mean[2]),
                disparity_px: model.disparity_px,
                velocity: [0.0, 0.0, 0.0],
                motion: None,
            };
            frame.prediction = Some(pred);
            return self.carry(input, frame, pred, model);
        }
        let Some(obs) = found else {
            // Still lost: remember where the turn took it, and which side it now lies on.
            let (cx, _) = e.centre();
            if e.x1 <= 0.0 || e.x0 >= cols {
                frame.state = TrackState::Lost(if cx < cols / 2.0 {
                    Side::Left
                } else {
                    Side::Right
                });
            }
            self.model = Some(model);
            return Ok(frame);
        };
        frame.target_clusters = clusters;
        // A fresh start: no velocity memory across the loss.
        let old = Model {
            history: VecDeque::new(),
            ..model
        };
        self.finish_visible(input, &mut frame, cells, obs, Some(old), true)?;
        Ok(frame)
    }
}

fn cells_in(seg: &Segmentation, ks: &[usize], keep: impl Fn(usize, usize) -> bool) -> Vec<bool> {
    seg.labels
        .iter()
        .enumerate()
        .map(|(i, l)| l.is_some_and(|k| ks.contains(&k)) && keep(i % seg.cols, i / seg.cols))
        .collect()
}

/// Number of 4-connected components of the marked cells.
fn components(cols: usize, cells: &[bool]) -> usize {
    let mut seen = vec![false; cells.len()];
    let mut count = 0;
    for start in 0..cells.len() {
        if !cells[start] || seen[start] {
            continue;
        }
        count += 1;
        seen[start] = true;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let (c, r) = (i % cols, i / cols);
            let mut visit = |j: usize| {
                if cells[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if c > 0 {
                visit(i - 1);
            }
            if c + 1 < cols {
                visit(i + 1);
            }
            if r > 0 {
                visit(i - cols);
            }
            if i + cols < cells.len() {
                visit(i + cols);
            }
        }
    }
    count
}

fn bbox(cols: usize, cells: &[bool]) -> Option<CellBox> {
    CellBox::around_cells(
        cols,
        cells
            .iter()
            .enumerate()
            .filter(|(_, c)| **c)
            .map(|(i, _)| i),
    )
}

fn push(history: &mut VecDeque<[f64; 3]>, v: [f64; 3], len: usize) {
    history.push_back(v);
    while history.len() > len {
        history.pop_front();
    }
}

/// Least-squares slope per frame of each component over the history (0 with fewer than 2).
fn slope(history: &VecDeque<[f64; 3]>) -> [f64; 3] {
    let m = history.len();
    if m < 2 {
        return [0.0; 3];
    }
    let tm = (m - 1) as f64 / 2.0;
    let den: f64 = (0..m).map(|t| (t as f64 - tm).powi(2)).sum();
    let mut out = [0.0; 3];
    for (a, o) in out.iter_mut().enumerate() {
        let mean = history.iter().map(|h| h[a]).sum::<f64>() / m as f64;
        *o = history
            .iter()
            .enumerate()
            .map(|(t, h)| (t as f64 - tm) * (h[a] - mean))
            .sum::<f64>()
            / den;
    }
    out
}

/// The median of the finite values (sorted in place), or `None` when there are none.
fn median(values: &mut Vec<f64>) -> Option<f64> {
    values.retain(|v| v.is_finite());
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_finite_values() {
        assert_eq!(median(&mut vec![3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut vec![4.0, 1.0, f64::NAN, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&mut vec![f64::NAN]), None);
        assert_eq!(median(&mut Vec::new()), None);
    }

    const COLS: usize = 16;
    const ROWS: usize = 10;
    const BG: f32 = 10.0;
    const TD: f32 = 30.0;
    const OD: f32 = 50.0;

    fn grid() -> Grid {
        Grid {
            cols: COLS,
            rows: ROWS,
            block: 16,
            margin_x: 0,
            margin_y: 0,
        }
    }

    fn cell(d: f32) -> CellMatch {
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

    /// A frame: far background, a 4×4 target at `TD` px with its left edge at `x0` cells (a cell
    /// belongs to it when its centre lies in `[x0, x0 + 4)`), rows 3..7, and an occluder at `OD`
    /// over columns `occ` and rows 2..9.
    struct Frame {
        stereo: Vec<CellMatch>,
        disparity: Vec<f32>,
        target: Vec<bool>,
    }

    fn frame(x0: f64, occ: Option<(usize, usize)>) -> Frame {
        let n = COLS * ROWS;
        let mut f = Frame {
            stereo: Vec::new(),
            disparity: vec![BG; n],
            target: vec![false; n],
        };
        for i in 0..n {
            let (c, r) = (i % COLS, i / COLS);
            let x = c as f64 + 0.5;
            if x >= x0 && x < x0 + 4.0 && (3..7).contains(&r) {
                f.disparity[i] = TD;
                f.target[i] = true;
            }
            if occ.is_some_and(|(a, b)| (a..b).contains(&c)) && (2..9).contains(&r) {
                f.disparity[i] = OD;
                f.target[i] = false;
            }
        }
        f.stereo = f.disparity.iter().map(|&d| cell(d)).collect();
        f
    }

    /// Motion cells of the previous frame: target cells moved by `dx` pixels, the rest still.
    fn motion(prev: &Frame, dx: i32) -> Vec<CellMatch> {
        prev.target
            .iter()
            .map(|&t| CellMatch {
                dx: if t { dx } else { 0 },
                ..cell(0.0)
            })
            .collect()
    }

    fn input<'a>(f: &'a Frame, motion: Option<&'a [CellMatch]>) -> TrackInput<'a> {
        TrackInput {
            grid: grid(),
            image_width: 256,
            stereo: &f.stereo,
            disparity: &f.disparity,
            motion,
            ego_shift_cells: None,
            ego_step_m: None,
            images: None,
        }
    }

    fn tracker() -> RegionTracker {
        RegionTracker::new(TrackerConfig::DEFAULT).unwrap()
    }

    /// A tracker given the operator's box around the target of `frame(1.0, _)`.
    fn boxed_tracker() -> RegionTracker {
        let mut t = tracker();
        t.reset(TargetSelection::Box {
            extent: CellBox {
                x0: 1.0,
                y0: 3.0,
                x1: 5.0,
                y1: 7.0,
            },
            disparity_px: None,
        })
        .unwrap();
        t
    }

    fn run_through_occlusion(with_motion: bool) {
        let mut t = boxed_tracker();
        let occ = Some((7, 13));
        let mut prev: Option<Frame> = None;
        let mut seen = Vec::new();
        for step in 0..=22 {
            let x0 = 1.0 + 0.5 * step as f64;
            let f = frame(x0, occ);
            let m = prev.as_ref().map(|p| motion(p, 8));
            let m = if with_motion { m.as_deref() } else { None };
            let out = t.update(&input(&f, m)).unwrap();
            let target = out.target.as_ref().expect("tracked throughout");
            let (cx, _) = target.extent.centre();
            assert!(
                (cx - (x0 + 2.0)).abs() <= 1.0,
                "step {step}: extent centre {cx}, truth {}",
                x0 + 2.0
            );
            assert!((target.disparity_px - TD as f64).abs() < 1.0);
            // The truth: how many target cells are visible and hidden, by side.
            let visible = f.target.iter().filter(|v| **v).count();
            let want = match (visible, step) {
                (0, _) => Appearance::CompletelyOccluded,
                (16, _) => Appearance::NoOcclusion,
                (_, s) if s < 12 => Appearance::RightOccluded,
                _ => Appearance::LeftOccluded,
            };
            assert_eq!(out.appearance(), Some(want), "step {step} (x0 {x0})");
            let want_state = if visible == 0 {
                TrackState::Occluded(1)
            } else {
                TrackState::Visible
            };
            assert_eq!(
                std::mem::discriminant(&out.state),
                std::mem::discriminant(&want_state),
                "step {step}"
            );
            seen.push(out.appearance().unwrap());
            prev = Some(f);
        }
        for a in [
            Appearance::NoOcclusion,
            Appearance::RightOccluded,
            Appearance::CompletelyOccluded,
            Appearance::LeftOccluded,
        ] {
            assert!(seen.contains(&a), "{a:?} never seen: {seen:?}");
        }
    }

    #[test]
    fn a_target_lost_to_mismatches_with_nothing_in_front_keeps_its_appearance() {
        // Three frames of the plain target, then `last`.
        let after_three_plain_frames = |last: &Frame| {
            let mut t = boxed_tracker();
            for _ in 0..3 {
                let out = t.update(&input(&frame(1.0, None), None)).unwrap();
                assert_eq!(out.appearance(), Some(Appearance::NoOcclusion));
            }
            t.update(&input(last, None)).unwrap()
        };
        // The target's cells all fail to match, and nothing nearer stands in front.
        let mut f = frame(1.0, None);
        for (i, &on) in f.target.iter().enumerate() {
            if on {
                f.stereo[i].reason = Reason::NotUnique;
                f.disparity[i] = f32::NAN;
            }
        }
        let out = after_three_plain_frames(&f);
        assert_eq!(out.state, TrackState::Occluded(1));
        assert_eq!(out.appearance(), Some(Appearance::NoOcclusion));
        // With a nearer region over it the same loss is a complete occlusion.
        let out = after_three_plain_frames(&frame(1.0, Some((0, 6))));
        assert_eq!(out.state, TrackState::Occluded(1));
        assert_eq!(out.appearance(), Some(Appearance::CompletelyOccluded));
    }

    #[test]
    fn linear_motion_through_a_full_occlusion_and_out_the_other_side() {
        run_through_occlusion(false);
    }

    #[test]
    fn the_same_helped_by_motion_vectors() {
        run_through_occlusion(true);
    }

    /// A tracker that knows the paper's rig, reset to the nearest region.
    fn rig_tracker() -> RegionTracker {
        let mut t = RegionTracker::new(TrackerConfig {
            rig: Some(Rig::paper()),
            ..TrackerConfig::DEFAULT
        })
        .unwrap();
        t.reset(TargetSelection::Nearest).unwrap();
        t
    }

    #[test]
    fn with_the_rig_known_a_hidden_target_near_the_side_moves_more_with_the_turn() {
        let rig = Rig::paper();
        let mut t = rig_tracker();
        t.update(&input(&frame(11.0, None), None)).unwrap();
        // Hidden, the robot standing; then it turns so that the image centre moves one cell
        // right.
        let f = frame(11.0, Some((8, 16)));
        let out = t.update(&input(&f, None).with_ego_shift(0.0)).unwrap();
        assert_eq!(out.target.unwrap().extent.x0, 11.0);
        let out = t.update(&input(&f, None).with_ego_shift(1.0)).unwrap();
        assert_eq!(out.state, TrackState::Occluded(2));
        let e = out.target.unwrap().extent;
        let f_px = rig.focal_px;
        let turn = (16.0 / f_px).atan();
        let moved =
            |x: f64| (128.0 + f_px * (((x * 16.0 - 128.0) / f_px).atan() + turn).tan()) / 16.0;
        assert!((e.x0 - moved(11.0)).abs() < 1e-9 && (e.x1 - moved(15.0)).abs() < 1e-9);
        // More than the centre's one cell: 1.06 cells for the edge 48 px right of the centre,
        // 1.3 for the one at 112 px.
        assert!(e.x0 - 11.0 > 1.05 && e.x1 - 15.0 > 1.25, "{e:?}");
    }

    #[test]
    fn with_the_rig_known_driving_on_brings_a_hidden_target_nearer() {
        let rig = Rig::paper();
        let mut t = rig_tracker();
        // Seen right of the centre (columns 11..15), then hidden behind a wide occluder while
        // the robot stands, then while it drives 0.2 m a frame.
        t.update(&input(&frame(11.0, None), None)).unwrap();
        let f = frame(11.0, Some((8, 16)));
        let still = t
            .update(&input(&f, None).with_ego_step([0.0, 0.0]))
            .unwrap();
        let d0 = still.target.as_ref().unwrap().disparity_px;
        let e0 = still.target.unwrap().extent;
        assert!((d0 - TD as f64).abs() < 1e-9, "{d0}");
        let out = t
            .update(&input(&f, None).with_ego_step([0.0, 0.2]))
            .unwrap();
        assert_eq!(out.state, TrackState::Occluded(2));
        let z = rig.focal_px * rig.baseline_m / d0;
        let k = z / (z - 0.2 * rig.tilt_rad.cos());
        let target = out.target.unwrap();
        assert!(
            (target.disparity_px - d0 * k).abs() < 1e-6,
            "{} {}",
            target.disparity_px,
            d0 * k
        );
        // Its columns move away from the image centre (column 8) by the same factor.
        let e = target.extent;
        assert!((e.x0 - (8.0 + (e0.x0 - 8.0) * k)).abs() < 1e-6, "{e:?}");
        assert!((e.x1 - (8.0 + (e0.x1 - 8.0) * k)).abs() < 1e-6, "{e:?}");
        // A step of 0.1 m to the right moves it left by f · 0.1 / Z (then scaled as above, by 1
        // for a sideways step).
        let before = e;
        let out = t
            .update(&input(&f, None).with_ego_step([0.1, 0.0]))
            .unwrap();
        let e = out.target.unwrap().extent;
        let z = rig.focal_px * rig.baseline_m / (d0 * k);
        let shift = rig.focal_px * 0.1 / z / 16.0;
        assert!(
            (before.x0 - e.x0 - shift).abs() < 1e-6,
            "{before:?} {e:?} {shift}"
        );
        assert!(
            (before.x1 - e.x1 - shift).abs() < 1e-6,
            "{before:?} {e:?} {shift}"
        );
        // Without the rig the forward motion is not used.
        let mut plain = tracker();
        plain.reset(TargetSelection::Nearest).unwrap();
        plain.update(&input(&frame(11.0, None), None)).unwrap();
        plain.update(&input(&f, None)).unwrap();
        let out = plain
            .update(&input(&f, None).with_ego_step([0.0, 0.2]))
            .unwrap();
        assert_eq!(out.target.unwrap().disparity_px, d0);
    }

    #[test]
    fn a_hidden_target_moves_with_the_turn_and_stops_when_the_turn_stops() {
        let mut t = tracker();
        t.reset(TargetSelection::Nearest).unwrap();
        t.update(&input(&frame(2.0, None), None)).unwrap();
        // Hidden behind a wide occluder; the robot turns (the scene moves 1 cell right a frame)
        // for two frames, then stands still for three.
        let mut centres = Vec::new();
        for ego in [1.0, 1.0, 0.0, 0.0, 0.0] {
            let f = frame(2.0, Some((0, 12)));
            let out = t.update(&input(&f, None).with_ego_shift(ego)).unwrap();
            assert!(
                matches!(out.state, TrackState::Occluded(_)),
                "{:?}",
                out.state
            );
            centres.push(out.target.unwrap().extent.centre().0);
        }
        assert_eq!(centres, vec![5.0, 6.0, 6.0, 6.0, 6.0]);
    }

    #[test]
    fn the_turn_is_not_taken_for_the_targets_own_motion() {
        // A still target seen while the robot turns: it moves 1 cell right a frame in the image,
        // all of it the turn. When the turn stops the prediction stops too.
        let mut t = tracker();
        t.reset(TargetSelection::Nearest).unwrap();
        for step in 0..4 {
            let f = frame(2.0 + step as f64, None);
            let ego = if step == 0 { 0.0 } else { 1.0 };
            t.update(&input(&f, None).with_ego_shift(ego)).unwrap();
        }
        let out = t
            .update(&input(&frame(5.0, None), None).with_ego_shift(0.0))
            .unwrap();
        let p = out.prediction.unwrap();
        assert!(p.velocity[0].abs() < 1e-9, "{:?}", p.velocity);
        assert_eq!(out.target.unwrap().extent.centre().0, 7.0);
    }

    #[test]
    fn leaving_the_image_is_lost_into_that_side() {
        let mut t = tracker();
        t.reset(TargetSelection::Nearest).unwrap();
        let mut last = TrackState::Unselected;
        for step in 0..20 {
            let f = frame(9.0 + 0.5 * step as f64, None);
            last = t.update(&input(&f, None)).unwrap().state;
            if let TrackState::Lost(_) = last {
                break;
            }
        }
        assert_eq!(last, TrackState::Lost(Side::Right));
        assert_eq!(
            t.update(&input(&frame(30.0, None), None)).unwrap().view(),
            TargetView::Lost(Side::Right)
        );
        // It comes back at the right edge and is found again.
        let f = frame(13.0, None);
        let out = t.update(&input(&f, None)).unwrap();
        assert_eq!(out.state, TrackState::Visible);
        assert_eq!(out.target.unwrap().count, 12);
    }

    #[test]
    fn with_the_motion_known_a_lost_target_is_found_only_where_the_motion_brings_it() {
        let lost_right = || {
            let mut t = rig_tracker();
            t.update(&input(&frame(11.0, None), None)).unwrap();
            // The robot turns left: the scene moves right, 3 then 4 cells, and the target
            // leaves on the right.
            t.update(&input(&frame(14.0, None), None).with_ego_shift(3.0))
                .unwrap();
            let out = t
                .update(&input(&frame(30.0, None), None).with_ego_shift(4.0))
                .unwrap();
            assert_eq!(out.state, TrackState::Lost(Side::Right));
            t
        };
        // Standing still, a region of the target's depth shows at the right edge: the target is
        // far outside the image where the motion left it, so that is something else.
        let mut t = lost_right();
        let edge = frame(13.0, None);
        let out = t.update(&input(&edge, None).with_ego_shift(0.0)).unwrap();
        assert_eq!(out.state, TrackState::Lost(Side::Right));
        // Backing up 0.8 m brings it towards the image's centre, into view and farther (its
        // disparity 30 → 20 px): found there.
        let mut t = lost_right();
        let mut behind = frame(14.0, None);
        for (d, &is_target) in behind.disparity.iter_mut().zip(&behind.target) {
            if is_target {
                *d = 20.0;
            }
        }
        behind.stereo = behind.disparity.iter().map(|&d| cell(d)).collect();
        let back = input(&behind, None)
            .with_ego_shift(0.0)
            .with_ego_step([0.0, -0.8]);
        let out = t.update(&back).unwrap();
        assert_eq!(out.state, TrackState::Visible, "{:?}", out.target);
        // Without the motion (unknown) the edge is probed as before.
        let mut t = lost_right();
        assert_eq!(
            t.update(&input(&edge, None)).unwrap().state,
            TrackState::Visible
        );
    }

    #[test]
    fn occluded_too_long_is_lost_by_the_half_it_was_in() {
        let cfg = TrackerConfig {
            max_occluded_frames: 3,
            ..TrackerConfig::DEFAULT
        };
        let mut t = RegionTracker::new(cfg).unwrap();
        t.reset(TargetSelection::Point { x: 3.5, y: 4.5 }).unwrap();
        let out = t.update(&input(&frame(2.0, None), None)).unwrap();
        assert_eq!(out.state, TrackState::Visible);
        let hidden = frame(2.0, Some((1, 7)));
        let states: Vec<TrackState> = (0..5)
            .map(|_| t.update(&input(&hidden, None)).unwrap().state)
            .collect();
        assert_eq!(
            states,
            vec![
                TrackState::Occluded(1),
                TrackState::Occluded(2),
                TrackState::Occluded(3),
                TrackState::Lost(Side::Left),
                TrackState::Lost(Side::Left),
            ]
        );
    }

    #[test]
    fn selection_by_box_point_and_nearest() {
        // Target at 30 px (cols 2..6) and a nearer box at 50 px (cols 10..13).
        let f = frame(2.0, Some((10, 13)));
        let mut t = tracker();
        t.reset(TargetSelection::Box {
            extent: CellBox::from_pixels(&grid(), 32.0, 48.0, 96.0, 112.0),
            disparity_px: None,
        })
        .unwrap();
        let out = t.update(&input(&f, None)).unwrap();
        let target = out.target.unwrap();
        assert_eq!(target.cells, f.target);
        assert_eq!(
            target.extent,
            CellBox {
                x0: 2.0,
                y0: 3.0,
                x1: 6.0,
                y1: 7.0
            }
        );
        t.reset(TargetSelection::Point { x: 4.0, y: 5.0 }).unwrap();
        let target = t.update(&input(&f, None)).unwrap().target.unwrap();
        assert_eq!(target.cells, f.target);
        t.reset(TargetSelection::Nearest).unwrap();
        let target = t.update(&input(&f, None)).unwrap().target.unwrap();
        assert!((target.disparity_px - OD as f64).abs() < 1e-6);
        assert_eq!(target.count, 21);
    }

    #[test]
    fn box_selection_behind_an_occluder_crossing_the_box() {
        // The target (cols 2..6 at 30 px) shows only column 2; a pole at cols 3..6 covers the
        // rest and most of the operator's box.
        let f = frame(2.0, Some((3, 6)));
        let extent = CellBox {
            x0: 2.0,
            y0: 3.0,
            x1: 6.0,
            y1: 7.0,
        };
        let mut t = tracker();
        t.reset(TargetSelection::Box {
            extent,
            disparity_px: None,
        })
        .unwrap();
        let out = t.update(&input(&f, None)).unwrap();
        assert!((out.target.unwrap().disparity_px - OD as f64).abs() < 1e-6);
        t.reset(TargetSelection::Box {
            extent,
            disparity_px: Some(31.0),
        })
        .unwrap();
        let out = t.update(&input(&f, None)).unwrap();
        let target = out.target.unwrap();
        assert!((target.disparity_px - TD as f64).abs() < 1e-6);
        assert_eq!(target.count, 4);
        assert_eq!(target.extent, extent);
        assert_eq!(out.occlusion.unwrap().appearance, Appearance::RightOccluded);
    }

    #[test]
    fn unselected_until_the_choice_finds_a_region() {
        let mut t = tracker();
        let f = frame(2.0, None);
        let out = t.update(&input(&f, None)).unwrap();
        assert_eq!(out.state, TrackState::Unselected);
        assert!(out.target.is_none() && out.occlusion.is_none());
        t.reset(TargetSelection::Nearest).unwrap();
        let mut blank = frame(2.0, None);
        blank.disparity = vec![f32::NAN; COLS * ROWS];
        for c in &mut blank.stereo {
            c.reason = Reason::LowTexture;
        }
        assert_eq!(
            t.update(&input(&blank, None)).unwrap().state,
            TrackState::Unselected
        );
        assert_eq!(
            t.update(&input(&f, None)).unwrap().state,
            TrackState::Visible
        );
    }

    #[test]
    fn a_pole_in_front_splits_the_target() {
        let mut t = tracker();
        t.reset(TargetSelection::Nearest).unwrap();
        let wide = |occ: Option<(usize, usize)>| {
            let mut f = frame(3.0, occ);
            for r in 3..7 {
                for c in 7..9 {
                    f.disparity[r * COLS + c] = TD;
                    f.target[r * COLS + c] = true;
                }
            }
            f.stereo = f.disparity.iter().map(|&d| cell(d)).collect();
            f
        };
        // A 6-wide target (cols 3..9); then a pole at cols 5..7 cuts it in two.
        t.update(&input(&wide(None), None)).unwrap();
        let out = t.update(&input(&wide(Some((5, 7))), None)).unwrap();
        assert!(out.split, "{:?}", out.segmentation.clusters);
        let target = out.target.unwrap();
        assert_eq!(target.count, 16);
        assert_eq!(
            target.extent,
            CellBox {
                x0: 3.0,
                y0: 3.0,
                x1: 9.0,
                y1: 7.0
            }
        );
        assert_eq!(out.occlusion.unwrap().occluder, 8);
    }

    #[test]
    fn a_merge_with_a_region_at_the_same_depth_keeps_the_target_in_its_gate() {
        let mut t = tracker();
        t.reset(TargetSelection::Point { x: 5.0, y: 5.0 }).unwrap();
        t.update(&input(&frame(4.0, None), None)).unwrap();
        // A wide region at the target's depth now touches it on the right.
        let mut f = frame(4.0, None);
        for r in 3..7 {
            for c in 8..16 {
                f.disparity[r * COLS + c] = TD;
            }
        }
        f.stereo = f.disparity.iter().map(|&d| cell(d)).collect();
        let out = t.update(&input(&f, None)).unwrap();
        assert!(out.merged);
        let target = out.target.unwrap();
        assert!(target.count <= 20, "{}", target.count);
        assert!(target.extent.x1 <= 9.0);
    }

    #[test]
    fn bad_input_is_an_error_and_leaves_the_tracker_unchanged() {
        let mut t = tracker();
        t.reset(TargetSelection::Nearest).unwrap();
        let f = frame(2.0, None);
        let mut i = input(&f, None);
        i.disparity = &f.disparity[1..];
        assert!(matches!(t.update(&i), Err(VisionError::BadGrid(_))));
        let short = vec![cell(0.0); 3];
        assert!(matches!(
            t.update(&input(&f, Some(&short))),
            Err(VisionError::BadGrid(_))
        ));
        let mut i = input(&f, None);
        i.image_width = 0;
        assert!(t.update(&i).is_err());
        let mut inf = frame(2.0, None);
        inf.disparity[0] = f32::INFINITY;
        assert!(t.update(&input(&inf, None)).is_err());
        assert_eq!(t.state(), TrackState::Unselected);
        assert_eq!(
            t.update(&input(&f, None)).unwrap().state,
            TrackState::Visible
        );
        let nan_box = CellBox {
            x0: f64::NAN,
            y0: 0.0,
            x1: 1.0,
            y1: 1.0,
        };
        assert!(t
            .reset(TargetSelection::Box {
                extent: nan_box,
                disparity_px: None
            })
            .is_err());
        let unit = CellBox {
            x0: 0.0,
            y0: 0.0,
            x1: 1.0,
            y1: 1.0,
        };
        assert!(t
            .reset(TargetSelection::Box {
                extent: unit,
                disparity_px: Some(f64::NAN)
            })
            .is_err());
        assert!(t
            .reset(TargetSelection::Point {
                x: f64::INFINITY,
                y: 0.0
            })
            .is_err());
        for c in [
            TrackerConfig {
                history: 1,
                ..TrackerConfig::DEFAULT
            },
            TrackerConfig {
                motion_weight: 1.5,
                ..TrackerConfig::DEFAULT
            },
            TrackerConfig {
                depth_gate_px: f64::NAN,
                ..TrackerConfig::DEFAULT
            },
            TrackerConfig {
                min_target_cells: 0,
                ..TrackerConfig::DEFAULT
            },
        ] {
            assert!(matches!(
                RegionTracker::new(c),
                Err(VisionError::InvalidConfig { .. })
            ));
        }
    }

    #[test]
    fn a_changed_grid_is_an_error_until_reset() {
        let mut t = tracker();
        t.reset(TargetSelection::Nearest).unwrap();
        let f = frame(2.0, None);
        t.update(&input(&f, None)).unwrap();
        let small = Grid { cols: 8, ..grid() };
        let i = TrackInput {
            grid: small,
            image_width: 128,
            stereo: &f.stereo[..80],
            disparity: &f.disparity[..80],
            motion: None,
            ego_shift_cells: None,
            ego_step_m: None,
            images: None,
        };
        assert!(matches!(t.update(&i), Err(VisionError::BadGrid(_))));
        t.reset(TargetSelection::Nearest).unwrap();
        assert!(t.update(&i).is_ok());
    }

    #[test]
    fn selections_from_pixels() {
        let g = Grid {
            margin_y: 40,
            ..grid()
        };
        assert_eq!(
            TargetSelection::pixel_point(&g, 40.0, 72.0),
            TargetSelection::Point { x: 2.5, y: 2.0 }
        );
        assert_eq!(
            TargetSelection::pixel_box(&g, [16.0, 40.0, 48.0, 72.0], Some(20.0)),
            TargetSelection::Box {
                extent: CellBox {
                    x0: 1.0,
                    y0: 0.0,
                    x1: 3.0,
                    y1: 2.0
                },
                disparity_px: Some(20.0)
            }
        );
    }

    fn noise(x: i64, y: i64, seed: u64) -> u8 {
        crate::synthetic::value_noise(x, y, seed) as u8
    }

    /// A 256×240 image: a far background (disparity 8), a square at x 80..180, y 60..180
    /// (disparity 24) and a pole 40 px wide at `pole_x` (disparity 40) in front of both. The
    /// right image shifts each layer left by its disparity.
    fn rendered(pole_x: i64, right: bool) -> Vec<u8> {
        let (far, near, pole) = if right { (8, 24, 40) } else { (0, 0, 0) };
        let mut v = Vec::with_capacity(256 * 240);
        for y in 0..240i64 {
            for x in 0..256i64 {
                v.push(
                    if (pole_x - pole..pole_x + 40 - pole).contains(&x) && y >= 30 {
                        noise(x + pole - pole_x, y, 3)
                    } else if (80 - near..180 - near).contains(&x) && (60..180).contains(&y) {
                        noise(x + near, y, 2)
                    } else {
                        noise(x + far, y, 1)
                    },
                );
            }
        }
        v
    }

    #[test]
    fn a_pole_sweeping_across_a_rendered_target_with_the_real_matchers() {
        use crate::{GrayImage, Kernel, MotionConfig, MotionMatcher, StereoConfig, StereoMatcher};
        let stereo = StereoMatcher::new(StereoConfig::PAPER, Kernel::Scalar).unwrap();
        let motion = MotionMatcher::new(MotionConfig::PAPER, Kernel::Scalar).unwrap();
        let mut t = tracker();
        let mut prev: Option<Vec<u8>> = None;
        let mut seen = Vec::new();
        for f in 0..10 {
            let pole_x = -40 + 28 * f as i64;
            let (l, r) = (rendered(pole_x, false), rendered(pole_x, true));
            let li = GrayImage::new("left", &l, 256, 240).unwrap();
            let ri = GrayImage::new("right", &r, 256, 240).unwrap();
            let s = stereo.match_both(&li, &ri).unwrap();
            if f == 0 {
                let g = s.left.fine.grid;
                t.reset(TargetSelection::pixel_box(
                    &g,
                    [80.0, 60.0, 180.0, 180.0],
                    Some(24.0),
                ))
                .unwrap();
            }
            let m = prev.as_ref().map(|p| {
                let pi = GrayImage::new("prev", p, 256, 240).unwrap();
                motion.match_frames(&pi, &li, None).unwrap()
            });
            let d = s.left.disparity();
            let out = t.update(&TrackInput::new(&s.left, &d, m.as_ref())).unwrap();
            assert_eq!(out.state, TrackState::Visible, "frame {f}");
            assert!(matches!(out.view(), TargetView::Seen { .. }));
            let target = out.target.as_ref().unwrap();
            assert!((target.disparity_px - 24.0).abs() < 1.0, "frame {f}");
            assert!((target.extent.centre().0 - 8.125).abs() < 1.0, "frame {f}");
            // The truth as Python's oracle has it: hidden pixels of the square's columns
            // 80..180 left and right of its centre 130; not occluded at >= 95 % visible.
            let (lo, hi) = (pole_x.max(80), (pole_x + 40).min(180));
            let (left, right) = ((130.min(hi) - lo).max(0), (hi - 130.max(lo)).max(0));
            let want = match (left, right) {
                (l, r) if l + r <= 5 => Appearance::NoOcclusion,
                (l, r) if r > l => Appearance::RightOccluded,
                _ => Appearance::LeftOccluded,
            };
            seen.push((f, out.appearance().unwrap(), want));
            prev = Some(l);
        }
        let wrong: Vec<_> = seen.iter().filter(|(_, got, want)| got != want).collect();
        assert!(wrong.is_empty(), "disagreements: {wrong:?} of {seen:?}");
    }

    #[test]
    fn slope_is_the_least_squares_velocity() {
        let h = VecDeque::from([[1.0, 0.0, 30.0], [1.5, 0.0, 31.0], [2.0, 0.0, 32.0]]);
        assert_eq!(slope(&h), [0.5, 0.0, 1.0]);
        assert_eq!(slope(&VecDeque::from([[1.0, 2.0, 3.0]])), [0.0; 3]);
    }
}
