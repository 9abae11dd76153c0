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
//! 2. **re-clusters** the frame ([`Segmenter::segment`] of [`trusted_disparity`]: the cells
//!    with a valid stereo match that is not mismatched in the sense of [`crate::occlusion`])
//!    with the predicted means (target first, then the neighbours) as initial clusters;
//! 3. **identifies** the target: the clusters whose mean disparity is within `depth_gate_px` of
//!    the predicted one and that have cells in the predicted extent grown by `gate_cells`; the
//!    target's cells are their cells inside that gate. Several such clusters, or target cells in
//!    several connected pieces, mean the target was split (their union is the target); a cluster
//!    with most of its cells outside the gate means it merged with another region (only its part
//!    inside the gate is the target);
//! 4. **updates** the extent: it is the box around the target cells, except on the sides where
//!    those cells come within `touch_cells` of a hidden cell (a valid nearer one, or a
//!    mismatched one next to it) or of the grid's edge: there the target may go on out of
//!    sight, so the box keeps its remembered width (height) and is anchored to the visible edge
//!    on the other side (hidden on both sides, it is centred on the predicted box). The width is
//!    the target's own at its depth and bearing where it was learned with the rig
//!    ([`RegionTracker::own_width_cells`]), else the predicted box's. When no target cell is
//!    matched the extent is the prediction (complete occlusion);
//! 5. **judges** the occlusion ([`crate::occlusion::judge()`]) on the updated extent.
//!
//! Steps 1, 3 and 4 are the tracker's; the pipeline runs the five in order, one call each
//! ([`RegionTracker::expect`], the segmentation, [`RegionTracker::follow`], the judgment,
//! [`RegionTracker::conclude`]), and [`RegionTracker::update`] runs the same five for one
//! camera. The submodules hold one subject each: `predict` (step 1), `identify` (step 3),
//! `extent` (step 4), `occlusion_input` (what step 5 is given), `lost` (a hidden or lost
//! target), `floor` (its point on the floor), `signature` (its appearance, for a take-back).
//!
//! The target is **lost** into the left or the right when no target cell is found and it is out
//! of view — carried on the floor (below), when its point's projection reaches no more than
//! 2 px into the image ([`CellBox::reaches_into`]; the projection is the silhouette's first and
//! last column over the rows it covers in the image, which the tilted cameras lean: the
//! oracle's definition on the oracle's sampling); without the rig or the turn, when no more
//! than a quarter of the predicted extent is in the grid ([`CellBox::in_view`]) — or when it stayed completely occluded for more than `max_occluded_frames` frames
//! with no sight of it (no cell, and no part of it in the judgment's pixels: a target whose
//! cells all fail at an occluder's edge is still in view); the side is the half of the image
//! that holds the predicted centre. (A target cut by the image edge stays visible, as in Python's oracle, which calls a
//! target lost only when no pixel of it is in the image.) A lost target is looked for again, each
//! frame, at its last extent moved into the image on the side it was lost to. With the rig and
//! the turn known, a hidden or lost target is a still **point on the floor** (`floor`: its place
//! in the camera's level frame, its edges and rows, and the uncertainty the odometry's drift
//! adds; made, when a visible target goes out of sight, from the columns the judgment measured
//! at pixel resolution, widened to the target's own width at its depth and bearing where part
//! of it may be out of sight), moved each frame by the camera's step ([`TrackInput::ego_step_m`]) and turn through any
//! number of revolutions and projected back into the image while in front: the lost side is the
//! side its `x` points to, the side towards which the shorter turn brings the target back (the
//! oracle's rule, which flips once the target passes behind the robot; a target passed while
//! driving stays on its side), and the target is looked for at whichever edge its projection
//! re-enters from. A region at the image's edge is taken for it only once that projection
//! reaches the image (before, it is an obstacle standing where the target left), and a region
//! found where a lost or hidden target comes back is taken for it only when it looks like the
//! target chosen at reset (`signature`: not much wider than it at that depth, its top not much
//! lower, its grey level near) and, carried on the floor, stands at the point's depth
//! (`floor`, `FloorPoint::admits_depth`).
//!
//! Coordinates are cells (see [`CellBox`]); the target is chosen at [`RegionTracker::reset`] by a
//! box or a point in cell coordinates ([`TargetSelection::pixel_box`] and
//! [`TargetSelection::pixel_point`] convert pixels) or as the nearest region. Until a choice
//! succeeds the tracker is [`TrackState::Unselected`] and retries on each frame.

mod config;
mod extent;
mod floor;
mod frame;
mod identify;
mod lost;
mod occlusion_input;
mod predict;
mod signature;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_lost;

use std::collections::VecDeque;

use nalgebra::Vector3;

pub use config::{TargetSelection, TrackerConfig};
pub use frame::{Prediction, TargetRegion, TargetView, TrackFrame, TrackInput, TrackState};

use crate::cell_box::CellBox;
use crate::error::{Result, VisionError};
use crate::occlusion::columns::OWN_BAND;
use crate::occlusion::{judge, OcclusionInput, OcclusionResult};
use crate::regions::segment::{trusted_disparity, Segmentation, Segmenter};
use crate::status::{Appearance, Side};
use floor::FloorPoint;
use occlusion_input::Ask;
use signature::Signature;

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
    /// While lost with the rig and the turn known: the target as a point on the floor
    /// ([`floor::FloorPoint`]), carried by the odometry through any number of turns; image
    /// columns cannot hold a target beside or behind the robot. `None` while visible or
    /// hidden, and without the rig or the turn.
    floor: Option<FloorPoint>,
    /// While visible: the columns (cells) the judgment measured its visible part over at pixel
    /// resolution, and its hidden cells left and right of its centre; a floor point made when it
    /// goes out of sight starts from them ([`RegionTracker::sighted`]), not from the cell box.
    sighted: Option<((f64, f64), [f64; 2])>,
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
    /// The target's own appearance, learned when it was chosen: it confirms a take-back.
    signature: Option<Signature>,
    /// Frames in a row the target was carried with no sight of it: no target cell, and no
    /// part of it seen by the occlusion judgment's pixel evidence. A target whose cells all
    /// fail at an occluder's edge (its top above a box, a sliver beside it) is still in view:
    /// only [`TrackerConfig::max_occluded_frames`] unseen frames lose it.
    unseen: u32,
}

/// What the tracker expects of a frame before looking at it ([`RegionTracker::expect`]): the
/// seeds of its clustering and, while tracking, the prediction.
#[derive(Debug, Clone)]
pub struct Expectation {
    /// Initial cluster means for the segmentation (the target's predicted mean first while
    /// tracking, then the neighbours' moved by their motion); empty while choosing the target.
    pub seeds: Vec<Vector3<f64>>,
    /// The prediction, while a visible or hidden target is tracked.
    pub prediction: Option<Prediction>,
    route: Route,
}

/// Which way the frame goes, with the model it starts from.
#[derive(Debug, Clone)]
enum Route {
    /// Choose the target (none chosen yet, or the choice found no region so far).
    Select,
    /// Look for a lost target.
    Reacquire { side: Side, model: Box<Model> },
    /// Follow a visible or hidden target: the model with its history moved by the turn.
    Track {
        model: Box<Model>,
        prediction: Prediction,
    },
}

/// A frame the tracker has followed but not committed ([`RegionTracker::follow`]): the frame
/// without its occlusion judgment, the judgment it asks for
/// ([`Followed::occlusion_input`]), and the tracker's next memory.
#[derive(Debug, Clone)]
pub struct Followed {
    frame: TrackFrame,
    /// The next model (`None`: unchanged).
    model: Option<Model>,
    /// The next "lost while in view" flag (`None`: unchanged).
    lost_in_view: Option<bool>,
    /// The judgment asked for (`None`: none, the target is unselected or still lost).
    ask: Option<Ask>,
    /// The signature learned on this frame (`None`: unchanged).
    signature: Option<Signature>,
}

impl Followed {
    fn unchanged(frame: TrackFrame) -> Self {
        Self {
            frame,
            model: None,
            lost_in_view: None,
            ask: None,
            signature: None,
        }
    }

    /// The input of this frame's occlusion judgment ([`crate::occlusion::judge()`] with the
    /// tracker's [`TrackerConfig::occlusion`]), given the same `input` as the tracker; `None`
    /// when there is no target to judge.
    pub fn occlusion_input<'a>(&'a self, input: &TrackInput<'a>) -> Option<OcclusionInput<'a>> {
        self.ask.as_ref().map(|a| a.input(input))
    }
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
            signature: None,
            unseen: 0,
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
        self.signature = None;
        self.unseen = 0;
        Ok(())
    }

    /// Processes one frame of this camera: the five steps of the module text, as the pipeline
    /// runs them. Errors on slices of the wrong length, a zero image width or an infinite
    /// disparity; the tracker is then unchanged.
    pub fn update(&mut self, input: &TrackInput<'_>) -> Result<TrackFrame> {
        let expected = self.expect(input)?;
        let trusted = trusted_disparity(
            input.disparity,
            input.stereo,
            self.config.occlusion.stereo_sad_ratio,
        );
        let segmentation =
            self.segmenter
                .segment(input.grid.cols, input.grid.rows, &trusted, &expected.seeds)?;
        let followed = self.follow(input, expected, segmentation)?;
        let occlusion = followed
            .occlusion_input(input)
            .map(|oi| judge(&self.config.occlusion, &oi))
            .transpose()?;
        Ok(self.conclude(followed, occlusion))
    }

    /// Step 1: the prediction of this frame and the seeds of its clustering. Errors on slices
    /// of the wrong length, a zero image width or a grid other than the previous frame's.
    pub fn expect(&self, input: &TrackInput<'_>) -> Result<Expectation> {
        self.check(input)?;
        Ok(match (self.state, &self.model) {
            (TrackState::Unselected, _) | (_, None) => Expectation {
                seeds: Vec::new(),
                prediction: None,
                route: Route::Select,
            },
            (TrackState::Lost(side), Some(model)) => Expectation {
                seeds: self.neighbour_seeds(input),
                prediction: None,
                route: Route::Reacquire {
                    side,
                    model: Box::new(model.clone()),
                },
            },
            (_, Some(model)) => {
                let mut model = model.clone();
                // The remembered centres as they would lie in this frame: the turn moved them all.
                for h in model.history.iter_mut() {
                    h[0] = self.turned_x(input, h[0]);
                }
                let prediction = self.predict(input, &model);
                let mut seeds = vec![prediction.mean];
                seeds.extend(self.neighbour_seeds(input));
                Expectation {
                    seeds,
                    prediction: Some(prediction),
                    route: Route::Track {
                        model: Box::new(model),
                        prediction,
                    },
                }
            }
        })
    }

    /// Steps 3 and 4 on this frame's clustering (seeded by `expected.seeds`): the target
    /// identified, its extent updated, or the target carried or lost; nothing is committed
    /// until [`Self::conclude`]. `input` and `expected` must be this frame's, as given to and
    /// returned by [`Self::expect`]. Errors as [`Self::expect`], on a clustering of another
    /// grid, and when the cells-only judgment of the target fails.
    pub fn follow(
        &self,
        input: &TrackInput<'_>,
        expected: Expectation,
        segmentation: Segmentation,
    ) -> Result<Followed> {
        self.check(input)?;
        let g = input.grid;
        if (segmentation.cols, segmentation.rows) != (g.cols, g.rows)
            || segmentation.labels.len() != g.len()
        {
            return Err(VisionError::BadGrid(format!(
                "a clustering of {}x{} cells for a grid of {}x{}",
                segmentation.cols, segmentation.rows, g.cols, g.rows
            )));
        }
        let mut frame = self.empty_frame(segmentation, expected.seeds);
        Ok(match expected.route {
            Route::Select => self.select(input, frame),
            Route::Reacquire { side, model } => self.reacquire(input, frame, side, *model),
            Route::Track { model, prediction } => {
                frame.prediction = Some(prediction);
                self.track(input, frame, prediction, *model)?
            }
        })
    }

    /// Commits a followed frame with its occlusion judgment (step 5's result, `None` when
    /// [`Followed::occlusion_input`] was `None`) and returns it.
    pub fn conclude(
        &mut self,
        followed: Followed,
        occlusion: Option<OcclusionResult>,
    ) -> TrackFrame {
        let Followed {
            mut frame,
            model,
            lost_in_view,
            ask,
            signature,
        } = followed;
        let carried = ask.as_ref().is_some_and(|a| a.carried);
        // Seen in this frame: by its cells, or, carried, by the judgment's pixels.
        let mut seen = matches!(frame.state, TrackState::Visible);
        if let Some(mut occlusion) = occlusion {
            seen |= occlusion.appearance != Appearance::CompletelyOccluded;
            // No target cell found, but nothing seen hiding it either (no occluder, no mismatch
            // next to one): the paper's judgment has no evidence of an occlusion, so a target
            // seen in the last frame keeps its appearance (its cells were lost to a coarse grid
            // at the image's edge, or to a thin visible sliver).
            // Carried hidden into the band without stereo partners, with no evidence either way
            // there: it stays hidden (the band's "no evidence is no occlusion" is for a target
            // that comes back into view there, not for one carried behind an occluder: paper-09
            // read not occluded behind its box at the right image's edge, a limit cycle).
            if carried
                && occlusion.plain_in_band
                && self.last_appearance == Some(Appearance::CompletelyOccluded)
            {
                occlusion.appearance = Appearance::CompletelyOccluded;
            }
            if let (true, Appearance::CompletelyOccluded, Some(last)) =
                (carried, occlusion.appearance, self.last_appearance)
            {
                if last != Appearance::CompletelyOccluded
                    && occlusion.mismatched + occlusion.occluder == 0
                {
                    occlusion.appearance = last;
                }
            }
            // Carried from plain view or from out of sight, the pixels seeing part of the target
            // and the cells no occluder at all (no nearer cell in or next to the extent, no
            // hidden cell), near enough that its own disparities, front to flanks, span more
            // than the band the pixels are compared in ([`Self::spans_the_pixel_band`]): the
            // pixels that fail at the carried disparity are then its own, nothing there hides
            // it. A target 0.6 m ahead at the image's edge loses its cells (not unique, left-right
            // inconsistent) and was read occluded on one side while in plain view, turning back
            // and forth between that and lost for hundreds of primitives (paper-27 with R = -0.1's
            // seed 0 policy). One carried from an occlusion keeps the pixels' verdict, and so does
            // a farther one (its occluder's cells fail in the band without stereo partners, the
            // default policies' paper-45 and 64: read plain behind it 2 m away).
            if carried
                && matches!(
                    occlusion.appearance,
                    Appearance::LeftOccluded | Appearance::RightOccluded
                )
                && occlusion.matched + occlusion.mismatched + occlusion.occluder == 0
                && !occlusion.neighbour_matched
                && (matches!(self.state, TrackState::Lost(_))
                    || self.last_appearance == Some(Appearance::NoOcclusion))
                && self.spans_the_pixel_band(occlusion.disparity_px)
            {
                occlusion.appearance = Appearance::NoOcclusion;
            }
            if !matches!(frame.state, TrackState::Lost(_)) {
                frame.occlusion = Some(occlusion);
            }
        }
        if let Some(mut model) = model {
            model.sighted = match (frame.state, &frame.occlusion) {
                (TrackState::Visible, Some(o)) => o
                    .visible_columns
                    .map(|c| (c, [o.hidden_left, o.hidden_right])),
                _ => None,
            };
            self.model = Some(model);
        }
        if let Some(lost_in_view) = lost_in_view {
            self.lost_in_view = lost_in_view;
        }
        if let Some(mut learned) = signature {
            // The first sighting's, replaced once by the first in plain view: not occluded and
            // clear of the grid's sides (a target cut by the image's edge shows part of its
            // width); a width and top from the operator's box stay (`Signature::replaced_by`).
            learned.plain = matches!(frame.state, TrackState::Visible)
                && frame
                    .occlusion
                    .as_ref()
                    .is_some_and(|o| o.appearance == Appearance::NoOcclusion)
                && frame
                    .target
                    .as_ref()
                    .is_some_and(|t| t.extent.clear_of_sides(frame.segmentation.cols));
            self.signature = match self.signature {
                None => Some(learned),
                Some(old) if learned.plain => Some(old.replaced_by(learned)),
                old => old,
            };
        }
        self.unseen = match frame.state {
            TrackState::Occluded(_) if !seen => self.unseen + 1,
            _ => 0,
        };
        self.state = frame.state;
        self.last_appearance = frame.appearance();
        self.prev = Some(frame.segmentation.clone());
        self.prev_target_clusters = frame.target_clusters.clone();
        frame
    }

    /// Whether the target at disparity `d` (px) is near enough that its own disparities, from
    /// its front to its flanks half its width deeper, span more than the band the pixels'
    /// evidence compares it in (±[`OWN_BAND`]): with its width learned with the rig, half of it
    /// over the depth above twice the band, nearer than about 1 m for a target 0.24 m wide.
    /// There the target's own pixels fail at one disparity. `false` without the rig or the
    /// width.
    fn spans_the_pixel_band(&self, d: f64) -> bool {
        match (self.signature.and_then(|s| s.width_m), self.config.rig) {
            (Some(w), Some(r)) if d.is_finite() && d > 0.0 => {
                let z = r.focal_px * r.baseline_m / d;
                0.5 * w / z > 2.0 * OWN_BAND
            }
            _ => false,
        }
    }

    /// Checks one frame's input against the grid and the previous frame.
    fn check(&self, input: &TrackInput<'_>) -> Result<()> {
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
        Ok(())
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
}
