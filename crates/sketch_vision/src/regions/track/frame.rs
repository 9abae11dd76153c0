//! What goes into the tracker each frame and what comes out of it.

use nalgebra::Vector3;

use crate::cell_box::CellBox;
use crate::matching::block::{CellMatch, Grid, GridMatch};
use crate::matching::image::GrayImage;
use crate::matching::stereo::{Reference, StereoMatch};
use crate::occlusion::OcclusionResult;
use crate::regions::segment::Segmentation;
use crate::status::{Appearance, Side};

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
    /// ([`crate::occlusion::columns`]) for its position and the split of its hidden part into left and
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
