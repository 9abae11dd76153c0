//! The whole per-frame visual behaviour of one robot in one call: stereo in both directions,
//! motion per camera, segmentation, tracking, occlusion judgment, per-image status and the
//! stereo-pair state (paper §3 and §4.2). Stateful: it keeps the previous frames and one region
//! tracker per camera; [`VisualPipeline::reset`] starts an episode. [`VisualPipeline::step`]
//! calls the stages in the loop's order, one call each.
//!
//! Longer than 700 lines for a reason: about 550 lines of code (the stages in order and the
//! checks of every argument that crosses the binding), then the pipeline's own tests.

use std::time::Instant;

use crate::cell_box::CellBox;
use crate::error::{Result, VisionError};
use crate::matching::block::{GridMatch, LevelConfig, UniquenessSpan};
use crate::matching::image::GrayImage;
use crate::matching::kernel::Kernel;
use crate::matching::motion::{MotionConfig, MotionMatcher, MAX_OFFSET_PX};
use crate::matching::prefilter::Prefilter;
use crate::matching::stereo::{LrRule, StereoConfig, StereoMatch, StereoMatcher};
use crate::occlusion;
use crate::occlusion::pair::side_from_other;
use crate::regions::segment::{trusted_disparity, Segmenter};
use crate::regions::track::{
    RegionTracker, TargetSelection, TargetView, TrackFrame, TrackInput, TrackerConfig,
};
use crate::status::{state_id, Position, StatusThresholds, TargetStatus};

/// How the operator names the target at the start of an episode, in pixels of the fine image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PixelSelection {
    /// A box `[x0, x1) × [y0, y1)` around the target, with its disparity in fine pixels when
    /// known (a simulator's ground truth knows it; it makes the choice robust).
    Box {
        /// `[x0, y0, x1, y1]` in pixels.
        rect: [f64; 4],
        /// The target's disparity, if known.
        disparity_px: Option<f64>,
    },
    /// A pixel on the target.
    Point {
        /// Column.
        x: f64,
        /// Row.
        y: f64,
    },
    /// The nearest region (largest disparity).
    Nearest,
}

/// Everything the pipeline can be tuned by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PipelineConfig {
    /// The stereo matcher.
    pub stereo: StereoConfig,
    /// The motion matcher.
    pub motion: MotionConfig,
    /// The region tracker, with the segmentation and occlusion judgment configs it carries.
    pub tracker: TrackerConfig,
    /// Position and disparity cut points, shared with the simulator's oracle.
    pub status: StatusThresholds,
    /// Largest global horizontal image shift (px) looked for between frames to centre the motion
    /// windows, so that a turning robot (tens of pixels a frame) is still tracked. 0 turns the
    /// search off. Larger follows faster turns; at most half the image width is used.
    pub max_global_shift_px: usize,
    /// The width (px) of every image the pipeline is given (paper: 256). The grids are placed
    /// on it, and the target boxes and disparity hints of [`VisualPipeline::reset`] are
    /// bounded by it; an image of another size is refused by [`VisualPipeline::step`].
    pub image_width: usize,
    /// The height (px) of every image (paper: 240); see [`Self::image_width`].
    pub image_height: usize,
}

/// The largest step (m, either component, inclusive) of `ego_step_m` in one frame: ten times
/// a robot's top speed over a whole second, so that only nonsense is refused.
pub const MAX_EGO_STEP_M: f64 = 10.0;

impl PipelineConfig {
    /// The paper's matcher sizes and the default tracker and thresholds.
    pub const DEFAULT: PipelineConfig = PipelineConfig {
        stereo: Self::NEAR_STEREO,
        motion: MotionConfig::PAPER,
        // Carried longer than the tracker's own default: the robot's turns are compensated by
        // the global shift, and the paper's scenario hides the target for seconds.
        tracker: TrackerConfig {
            max_occluded_frames: 40,
            ..TrackerConfig::DEFAULT
        },
        status: StatusThresholds::DEFAULT,
        max_global_shift_px: 64,
        image_width: 256,
        image_height: 240,
    };

    /// The paper's stereo sizes with a coarse search of 96 instead of 64 coarse px (disparities
    /// up to 160 fine px instead of 96, a depth of 0.24 m instead of 0.39 m with the
    /// simulator's rig): the goal state has the target 0.2–0.6 m ahead, where the paper's range
    /// leaves it unmatched and called completely occluded. Measured with
    /// `benches/state_accuracy.py`: whole status 72.5 → 73.1 %, appearance 73.7 → 74.7 %.
    ///
    /// Its matching rules are plain SAD, the 3×3 uniqueness span, the centre's cell for the
    /// left–right check, a best on a cut edge kept and no frame-wide dy rule, not the matcher's real-texture defaults:
    /// the occlusion judgment takes failed matches as evidence, and on the rendered scenes
    /// the pipeline's accuracy bench lost by those defaults (`docs/matching.md`).
    pub const NEAR_STEREO: StereoConfig = StereoConfig {
        coarse: LevelConfig {
            search_w: 96,
            ..StereoConfig::PAPER.coarse
        },
        uniqueness_span: UniquenessSpan::DxDy,
        reject_cut_edge: false,
        low_texture_uniqueness: 0.0,
        lr_rule: LrRule::Centre,
        max_dy_from_median: 0.0,
        rematch: false,
        prefilter: Prefilter::None,
        ..StereoConfig::PAPER
    };

    /// Checks every part, that stereo and motion use the same fine grid (the tracker joins
    /// them cell by cell), and that the image size holds every level's grid and search area
    /// (the coarse level's at half the size), so that a config that cannot match fails here
    /// rather than on every frame.
    pub fn validate(&self) -> Result<()> {
        self.stereo.validate()?;
        self.motion.validate()?;
        self.tracker.validate()?;
        self.status.validate()?;
        let (f, m) = (self.stereo.fine, self.motion.level);
        if (f.cols, f.rows, f.block) != (m.cols, m.rows, m.block) {
            return Err(VisionError::InvalidConfig {
                field: "motion grid",
                value: format!("{}x{} cells of {} px", m.cols, m.rows, m.block),
                why: "must equal the fine stereo grid",
            });
        }
        if self.max_global_shift_px > 1024 {
            return Err(VisionError::InvalidConfig {
                field: "max_global_shift_px",
                value: self.max_global_shift_px.to_string(),
                why: "must be 0..=1024",
            });
        }
        let (w, h) = (self.image_width, self.image_height);
        for (field, v) in [("image_width", w), ("image_height", h)] {
            if v == 0 {
                return Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    why: "must be > 0",
                });
            }
        }
        let what = "the configured image (image_width x image_height)";
        self.stereo.fine.check_fits(what, "fine", w, h)?;
        self.stereo
            .coarse
            .check_fits(what, "coarse", w / 2, h / 2)?;
        self.motion.level.check_fits(what, "motion", w, h)?;
        Ok(())
    }
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One camera's part of a frame.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraOutput {
    /// Stereo with this camera's image as the reference (after the LR check).
    pub stereo: StereoMatch,
    /// Its fine disparities (px, NaN where invalid).
    pub disparity: Vec<f32>,
    /// Motion previous → current (`None` on an episode's first frame).
    pub motion: Option<GridMatch>,
    /// The horizontal shift that centred the motion windows.
    pub global_shift_px: i64,
    /// Segmentation, target, prediction and occlusion judgment.
    pub track: TrackFrame,
    /// The target status (`None` while no target is chosen).
    pub status: Option<TargetStatus>,
}

/// Wall-clock seconds spent in each stage of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Coarse-to-fine stereo, both directions, with the LR check.
    pub stereo: f64,
    /// Global shift and motion matching of both cameras.
    pub motion: f64,
    /// Segmentation, tracking and occlusion of both cameras.
    pub tracking: f64,
    /// The whole step.
    pub total: f64,
}

/// The result of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct PipelineOutput {
    /// Frames since the last reset, this one included.
    pub frame: u64,
    /// Left camera, then right camera.
    pub cameras: [CameraOutput; 2],
    /// The stereo-pair state, when both statuses exist.
    pub state_id: Option<usize>,
    /// Stage times.
    pub times: StageTimes,
}

/// The stateful visual pipeline of one robot.
#[derive(Debug, Clone)]
pub struct VisualPipeline {
    config: PipelineConfig,
    stereo: StereoMatcher,
    motion: MotionMatcher,
    /// The clustering of both cameras (the trackers' segmentation config).
    segmenter: Segmenter,
    trackers: [RegionTracker; 2],
    /// Selections waiting for the first frame (which fixes the grid).
    pending: Option<[PixelSelection; 2]>,
    /// The previous frame's images, of the configured size.
    prev: Option<[Vec<u8>; 2]>,
    /// Each camera's position class in the previous frame, while the target was seen (the
    /// position's hysteresis, [`StatusThresholds::position_after`]).
    positions: [Option<Position>; 2],
    frame: u64,
}

impl VisualPipeline {
    /// A pipeline with a validated config. Call [`Self::reset`] before the first frame.
    pub fn new(config: PipelineConfig, kernel: Kernel) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            stereo: StereoMatcher::new(config.stereo, kernel)?,
            motion: MotionMatcher::new(config.motion, kernel)?,
            segmenter: Segmenter::new(config.tracker.segment)?,
            trackers: [
                RegionTracker::new(config.tracker)?,
                RegionTracker::new(config.tracker)?,
            ],
            config,
            pending: None,
            prev: None,
            positions: [None, None],
            frame: 0,
        })
    }

    /// The config.
    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Frames since the last reset.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// Starts an episode: forgets the previous frames and the targets, and chooses the target of
    /// each camera on the next frame. A box `[x0, y0, x1, y1]` must lie within the configured
    /// image, at least a pixel wide and high: `0 <= x0`, `x0 + 1 <= x1 <= image_width`, and
    /// the same for `y` with `image_height` (so it is finite, ordered and of an area that the
    /// cells still hold: a box of 1e-300 px would be none), its disparity in
    /// `0..=image_width`; a point
    /// within `[0, image_width) × [0, image_height)`. Anything else is refused with a
    /// [`VisionError::InvalidArgument`] naming `left`, `right`, `left_disparity_px` or
    /// `right_disparity_px`, and nothing changes: a box far outside the image or an absurd
    /// disparity would otherwise reach the tracker, whose work grows with the disparity.
    pub fn reset(&mut self, left: PixelSelection, right: PixelSelection) -> Result<()> {
        let size = (self.config.image_width, self.config.image_height);
        check_selection(["left", "left_disparity_px"], &left, size)?;
        check_selection(["right", "right_disparity_px"], &right, size)?;
        self.pending = Some([left, right]);
        self.prev = None;
        self.positions = [None, None];
        self.frame = 0;
        Ok(())
    }

    /// Runs every stage on one stereo pair of the configured size. On an error (bad images or
    /// odometry) nothing changes.
    ///
    /// `ego_shift_px` is how far the robot's own turn since the previous frame moved the static
    /// scene right in the image (about `focal · yaw change`, from odometry or the commanded
    /// wheel speeds). It centres the motion windows and carries a target that is out of sight.
    /// When `None`, it is estimated from the images ([`global_shift`]), which fails on a view
    /// without texture.
    pub fn step(
        &mut self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        ego_shift_px: Option<f64>,
    ) -> Result<PipelineOutput> {
        self.step_with_odometry(left, right, ego_shift_px, None)
    }

    /// [`Self::step`] with the cameras' step too: `ego_step_m` is how far (m) the rig moved
    /// since the previous frame (odometry), `[right, forward]` in the ground plane of its
    /// previous pose. With the rig known it moves a hidden or lost target as a point that holds
    /// still ([`TrackInput::ego_step_m`]); `None` holds its disparity and position.
    ///
    /// `ego_shift_px` must be finite and within ±[`MAX_OFFSET_PX`] (inclusive), each component of
    /// `ego_step_m` finite and within ±[`MAX_EGO_STEP_M`] (inclusive); both images must be
    /// `image_width × image_height`.
    pub fn step_with_odometry(
        &mut self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        ego_shift_px: Option<f64>,
        ego_step_m: Option<[f64; 2]>,
    ) -> Result<PipelineOutput> {
        // The same bound as the motion matcher's, checked here once: the rounded shift becomes
        // every cell's predicted offset, which the matcher then always accepts.
        if let Some(e) = ego_shift_px {
            if !(e.is_finite() && e.abs() <= MAX_OFFSET_PX) {
                return Err(VisionError::InvalidArgument {
                    name: "ego_shift_px",
                    value: e.to_string(),
                    why: format!("must be finite and within ±{MAX_OFFSET_PX} px"),
                });
            }
        }
        if let Some(m) = ego_step_m {
            if !m.iter().all(|v| v.is_finite() && v.abs() <= MAX_EGO_STEP_M) {
                return Err(VisionError::InvalidArgument {
                    name: "ego_step_m",
                    value: format!("({}, {})", m[0], m[1]),
                    why: format!("each must be finite and within ±{MAX_EGO_STEP_M} m"),
                });
            }
        }
        let start = Instant::now();
        let size = (left.width(), left.height());
        let want = (self.config.image_width, self.config.image_height);
        for (name, img) in [("left", left), ("right", right)] {
            if (img.width(), img.height()) != want {
                return Err(VisionError::ShapeMismatch {
                    first: name,
                    w1: img.width(),
                    h1: img.height(),
                    second: "the pipeline's image_width x image_height",
                    w2: want.0,
                    h2: want.1,
                });
            }
        }
        if self.pending.is_none() && self.prev.is_none() {
            return Err(VisionError::InvalidConfig {
                field: "target selection",
                value: "none".into(),
                why: "call reset() with a target selection before the first frame",
            });
        }
        let pair = self.stereo.match_both(left, right)?;
        let t_stereo = start.elapsed().as_secs_f64();

        let images = [left, right];
        let mut motion: [Option<GridMatch>; 2] = [None, None];
        let mut shifts = [0i64; 2];
        if let Some(prev) = &self.prev {
            let grid = pair.left.fine.grid;
            for k in 0..2 {
                let p = GrayImage::new("previous frame", &prev[k], size.0, size.1)?;
                shifts[k] = match ego_shift_px {
                    Some(e) => e.round() as i64,
                    None => global_shift(
                        &p,
                        images[k],
                        grid.margin_y,
                        grid.rows * grid.block,
                        self.config.max_global_shift_px,
                    ),
                };
                let predicted = vec![[shifts[k] as f64, 0.0]; grid.len()];
                motion[k] = Some(self.motion.match_frames(&p, images[k], Some(&predicted))?);
            }
        }
        let t_motion = start.elapsed().as_secs_f64();

        // From here on nothing can fail on input: commit the new state.
        if let Some(selections) = self.pending.take() {
            let grid = pair.left.fine.grid;
            for (tracker, sel) in self.trackers.iter_mut().zip(selections) {
                tracker.reset(to_cells(&grid, sel))?;
            }
        }
        let stereo = [pair.left, pair.right];
        let mut cameras = Vec::with_capacity(2);
        for (k, stereo) in stereo.into_iter().enumerate() {
            let disparity = stereo.disparity();
            // The tracker carries an out-of-sight target by the exact turn (the rounded shift
            // only centres the motion windows), and by this camera's own step: a turn moves
            // the two cameras differently about the rig's centre.
            let shift = ego_shift_px.unwrap_or(shifts[k] as f64);
            let ego = shift / stereo.fine.grid.block as f64;
            let step = match (ego_step_m, self.config.tracker.rig) {
                (Some(s), Some(r)) => {
                    let offset = if k == 0 { -0.5 } else { 0.5 } * r.baseline_m;
                    Some(camera_step(s, (shift / r.focal_px).atan(), offset))
                }
                (s, _) => s,
            };
            let (tmpl, search) = if k == 0 {
                (*left, *right)
            } else {
                (*right, *left)
            };
            let input = TrackInput::new(&stereo, &disparity, motion[k].as_ref())
                .with_ego_shift(ego)
                .with_ego_step(step.unwrap_or([f64::NAN; 2]))
                .with_images(stereo.reference, tmpl, search);
            // Regions: the tracker's prediction seeds the clustering of the trusted cells, in
            // which it then identifies the target and updates its extent (or carries it).
            let occlusion_config = self.config.tracker.occlusion;
            let expected = self.trackers[k].expect(&input)?;
            let trusted = trusted_disparity(
                &disparity,
                &stereo.fine.cells,
                occlusion_config.stereo_sad_ratio,
            );
            let grid = stereo.fine.grid;
            let segmentation =
                self.segmenter
                    .segment(grid.cols, grid.rows, &trusted, &expected.seeds)?;
            let followed = self.trackers[k].follow(&input, expected, segmentation)?;
            // Occlusion: judged on the target's updated extent.
            let occlusion = followed
                .occlusion_input(&input)
                .map(|oi| occlusion::judge(&occlusion_config, &oi))
                .transpose()?;
            let track = self.trackers[k].conclude(followed, occlusion);
            // Status: the appearance with the position and disparity classes.
            let status = self.status_of(&track, self.positions[k]);
            self.positions[k] = match status {
                Some(TargetStatus::Seen { position, .. }) => Some(position),
                _ => None,
            };
            cameras.push(CameraOutput {
                stereo,
                disparity,
                motion: motion[k].take(),
                global_shift_px: shifts[k],
                track,
                status,
            });
        }
        let t_track = start.elapsed().as_secs_f64();
        let mut cameras: [CameraOutput; 2] = cameras
            .try_into()
            .map_err(|_| VisionError::BadGrid("two cameras expected".into()))?;
        // A partial occlusion's side without evidence in one image, from the other's occluder.
        let sides = match (&cameras[0].track.occlusion, &cameras[1].track.occlusion) {
            (Some(l), Some(r)) => [side_from_other(l, r), side_from_other(r, l)],
            _ => [None, None],
        };
        for (camera, side) in cameras.iter_mut().zip(sides) {
            if let (Some(side), Some(o)) = (side, camera.track.occlusion.as_mut()) {
                o.appearance = side;
                if let Some(TargetStatus::Seen { appearance, .. }) = camera.status.as_mut() {
                    *appearance = side;
                }
            }
        }
        let state_id = match (cameras[0].status, cameras[1].status) {
            (Some(l), Some(r)) => Some(state_id(l, r)),
            _ => None,
        };
        self.prev = Some([left.data().to_vec(), right.data().to_vec()]);
        self.frame += 1;
        Ok(PipelineOutput {
            frame: self.frame,
            cameras,
            state_id,
            times: StageTimes {
                stereo: t_stereo,
                motion: t_motion - t_stereo,
                tracking: t_track - t_motion,
                total: start.elapsed().as_secs_f64(),
            },
        })
    }

    fn status_of(&self, track: &TrackFrame, previous: Option<Position>) -> Option<TargetStatus> {
        match track.view() {
            TargetView::Unselected => None,
            TargetView::Lost(side) => Some(TargetStatus::Lost(side)),
            TargetView::Seen {
                appearance,
                position_fraction,
                disparity_px,
            } => Some(TargetStatus::Seen {
                appearance,
                position: self
                    .config
                    .status
                    .position_after(position_fraction, 1.0, previous),
                disparity: self.config.status.disparity(disparity_px),
            }),
        }
    }
}

/// Checks one camera's selection against the image size; `names` are the camera's box and
/// disparity arguments, for the error.
fn check_selection(
    names: [&'static str; 2],
    s: &PixelSelection,
    (w, h): (usize, usize),
) -> Result<()> {
    let (wf, hf) = (w as f64, h as f64);
    // At least a pixel between the edges, so that the box in cells (a 16th of that) keeps a
    // positive size. Written so that NaN fails every comparison.
    let ordered = |a: f64, b: f64, max: f64| 0.0 <= a && a + 1.0 <= b && b <= max;
    match *s {
        PixelSelection::Box { rect, disparity_px } => {
            let [x0, y0, x1, y1] = rect;
            if !(ordered(x0, x1, wf) && ordered(y0, y1, hf)) {
                return Err(VisionError::InvalidArgument {
                    name: names[0],
                    value: format!("({x0}, {y0}, {x1}, {y1})"),
                    why: format!(
                        "a box (x0, y0, x1, y1) needs 0 <= x0, x0 + 1 <= x1 <= {w} and 0 <= y0, \
                         y0 + 1 <= y1 <= {h}: at least a pixel wide and high, within the {w}x{h} \
                         image"
                    ),
                });
            }
            if let Some(d) = disparity_px {
                if !(0.0..=wf).contains(&d) {
                    return Err(VisionError::InvalidArgument {
                        name: names[1],
                        value: d.to_string(),
                        why: format!("must be finite and within 0..={w} px, the image width"),
                    });
                }
            }
        }
        PixelSelection::Point { x, y } => {
            if !((0.0..wf).contains(&x) && (0.0..hf).contains(&y)) {
                return Err(VisionError::InvalidArgument {
                    name: names[0],
                    value: format!("({x}, {y})"),
                    why: format!("a point needs 0 <= x < {w} and 0 <= y < {h}"),
                });
            }
        }
        PixelSelection::Nearest => {}
    }
    Ok(())
}

/// The step `[right, forward]` (m, in its previous pose's frame) of a camera `offset_m` to the
/// right of the rig's centre, when the centre stepped `rig_step` and the rig then turned so
/// that the scene moved `turn` radians right: the centre's step, plus where the turn took the
/// camera's offset (rotated back by the turn), less the offset.
fn camera_step(rig_step: [f64; 2], turn: f64, offset_m: f64) -> [f64; 2] {
    let (s, c) = turn.sin_cos();
    [
        rig_step[0] - offset_m + offset_m * c,
        rig_step[1] + offset_m * s,
    ]
}

fn to_cells(grid: &crate::matching::block::Grid, s: PixelSelection) -> TargetSelection {
    match s {
        PixelSelection::Box { rect, disparity_px } => TargetSelection::Box {
            extent: CellBox::from_pixels(grid, rect[0], rect[1], rect[2], rect[3]),
            disparity_px,
        },
        PixelSelection::Point { x, y } => TargetSelection::pixel_point(grid, x, y),
        PixelSelection::Nearest => TargetSelection::Nearest,
    }
}

/// The horizontal shift `s` (|s| ≤ `max`, at most half the width) that best maps `prev` onto
/// `curr` (`curr[x] ≈ prev[x − s]`), judged by the mean absolute difference of the column means
/// of the grid's band of rows. A turning robot shifts the whole image; centring the motion
/// windows on this shift keeps them on the scene. Ties go to the smaller |s|; 0 when `max` is 0.
pub fn global_shift(
    prev: &GrayImage<'_>,
    curr: &GrayImage<'_>,
    y0: usize,
    rows: usize,
    max: usize,
) -> i64 {
    let w = prev.width();
    let max = max.min(w / 2) as i64;
    if max == 0 {
        return 0;
    }
    let profile = |img: &GrayImage<'_>| -> Vec<i64> {
        let mut p = vec![0i64; w];
        for y in y0..(y0 + rows).min(img.height()) {
            for (acc, &v) in p.iter_mut().zip(&img.data()[y * w..(y + 1) * w]) {
                *acc += i64::from(v);
            }
        }
        p
    };
    let (a, b) = (profile(prev), profile(curr));
    let mut best = (f64::INFINITY, 0i64);
    for m in 0..=max {
        for s in if m == 0 { vec![0] } else { vec![-m, m] } {
            let lo = s.max(0) as usize;
            let hi = (w as i64 + s.min(0)) as usize;
            let sum: i64 = (lo..hi)
                .map(|x| (b[x] - a[(x as i64 - s) as usize]).abs())
                .sum();
            let cost = sum as f64 / (hi - lo) as f64;
            if cost < best.0 {
                best = (cost, s);
            }
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::status::Appearance;
    use crate::status::{DisparityClass, Position};

    const W: usize = 256;
    const H: usize = 240;

    /// A far textured wall (disparity 8) with a near textured box (disparity `d`) whose left
    /// edge is at `box_x` in the left image; the whole scene shifted right by `pan`.
    fn scene(box_x: i64, d: i64, pan: i64) -> (Vec<u8>, Vec<u8>) {
        let tex = crate::test_support::texture;
        let mut l = vec![0u8; W * H];
        let mut r = vec![0u8; W * H];
        for y in 0..H as i64 {
            for x in 0..W as i64 {
                for (img, disp_sign) in [(&mut l, 0i64), (&mut r, 1)] {
                    let xs = x - pan;
                    let in_box = (xs + disp_sign * d) >= box_x
                        && (xs + disp_sign * d) < box_x + 64
                        && (70..190).contains(&y);
                    let v = if in_box {
                        tex(xs + disp_sign * d + 1000, y)
                    } else if y < 190 {
                        tex(xs + disp_sign * 8, y + 500)
                    } else {
                        100
                    };
                    img[(y as usize) * W + x as usize] = v;
                }
            }
        }
        (l, r)
    }

    fn run(p: &mut VisualPipeline, box_x: i64, pan: i64) -> PipelineOutput {
        let (l, r) = scene(box_x, 30, pan);
        let li = GrayImage::new("left", &l, W, H).unwrap();
        let ri = GrayImage::new("right", &r, W, H).unwrap();
        p.step(&li, &ri, None).unwrap()
    }

    #[test]
    fn a_near_box_ahead_is_seen_unoccluded_in_the_centre() {
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::auto()).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        // Box centres 144 (left image) and 114 (right, 30 px disparity): both in the centre band.
        let out = run(&mut p, 112, 0);
        let expect = TargetStatus::Seen {
            appearance: Appearance::NoOcclusion,
            position: Position::Centre,
            disparity: DisparityClass::Middle,
        };
        assert_eq!(
            out.cameras[0].status,
            Some(expect),
            "{:?}",
            out.cameras[0].track.occlusion
        );
        assert_eq!(out.cameras[1].status, Some(expect));
        assert_eq!(out.state_id, Some(state_id(expect, expect)));
        assert_eq!(out.frame, 1);
        assert!(out.cameras[0].motion.is_none());
        assert!(out.times.total >= out.times.stereo);
    }

    #[test]
    fn the_position_keeps_its_class_within_the_band_past_a_cut_point() {
        // The box's left-image centre moves from 144 (centre class) to just past the right cut
        // (0.6 · 256 = 153.6 px) and on. Within the band (3.07 px) the class stays centre, as
        // the oracle's does (`StatusConfig.position`); a fresh pipeline there says right; past
        // the band the class changes in that frame, not later.
        let config = PipelineConfig::DEFAULT;
        let band = config.status.position_band * W as f64;
        let cut = config.status.right_min * W as f64;
        let left_position = |out: &PipelineOutput| match out.cameras[0].status {
            Some(TargetStatus::Seen { position, .. }) => position,
            other => panic!("{other:?}"),
        };
        let column = |out: &PipelineOutput| {
            out.cameras[0]
                .track
                .occlusion
                .as_ref()
                .unwrap()
                .centre_column_px
        };
        let mut p = VisualPipeline::new(config, Kernel::auto()).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        let first = run(&mut p, 112, 0);
        assert_eq!(left_position(&first), Position::Centre);
        let inside = run(&mut p, 122, 0);
        let c = column(&inside);
        assert!((cut..cut + band).contains(&c), "{c}");
        assert_eq!(left_position(&inside), Position::Centre, "{c}");
        let mut fresh = VisualPipeline::new(config, Kernel::auto()).unwrap();
        fresh
            .reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        let alone = run(&mut fresh, 122, 0);
        assert_eq!(column(&alone), c);
        assert_eq!(left_position(&alone), Position::Right);
        let past = run(&mut p, 130, 0);
        assert!(column(&past) >= cut + band, "{}", column(&past));
        assert_eq!(left_position(&past), Position::Right);
        // And back: within the band below the cut the class stays right.
        let back = run(&mut p, 120, 0);
        let c = column(&back);
        assert!((cut - band..cut).contains(&c), "{c}");
        assert_eq!(left_position(&back), Position::Right, "{c}");
    }

    #[test]
    fn the_position_is_measured_finer_than_the_cells() {
        // The box spans x 100..164 (centre 132), across cell edges: the pixel columns that match
        // at its disparity find its centre closer than the cell extent does.
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::auto()).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        let out = run(&mut p, 100, 0);
        let o = out.cameras[0].track.occlusion.as_ref().unwrap();
        let e = out.cameras[0].track.target.as_ref().unwrap().extent;
        let cells = e.centre().0 * 16.0;
        assert!(
            (o.centre_column_px - 132.0).abs() <= 3.0,
            "{} {e:?}",
            o.centre_column_px
        );
        assert!(
            (o.centre_column_px - 132.0).abs() < (cells - 132.0).abs(),
            "{cells}"
        );
    }

    #[test]
    fn a_panning_view_is_followed_by_the_global_shift() {
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::auto()).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        run(&mut p, 96, 0);
        let out = run(&mut p, 96, 30);
        assert_eq!(out.cameras[0].global_shift_px, 30);
        let m = out.cameras[0].motion.as_ref().unwrap();
        // Box cells (rows 2..=8 hold y 72..183; columns 8..10 hold the shifted box) move by 30.
        let c = m.cell(9, 5);
        assert_eq!((c.dx, c.dy), (30, 0));
        assert!(c.valid());
        assert!(matches!(
            out.cameras[0].status,
            Some(TargetStatus::Seen { .. })
        ));
    }

    #[test]
    fn global_shift_finds_a_known_pan_and_zero_for_none() {
        let (a, _) = scene(96, 30, 0);
        let (b, _) = scene(96, 30, -17);
        let ai = GrayImage::new("a", &a, W, H).unwrap();
        let bi = GrayImage::new("b", &b, W, H).unwrap();
        assert_eq!(global_shift(&ai, &bi, 40, 160, 64), -17);
        assert_eq!(global_shift(&ai, &ai, 40, 160, 64), 0);
        assert_eq!(global_shift(&ai, &bi, 40, 160, 0), 0);
    }

    #[test]
    fn errors_leave_the_pipeline_unchanged() {
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::Scalar).unwrap();
        let (l, r) = scene(96, 30, 0);
        let li = GrayImage::new("left", &l, W, H).unwrap();
        let ri = GrayImage::new("right", &r, W, H).unwrap();
        // No reset yet.
        assert!(p.step(&li, &ri, None).is_err());
        assert!(p
            .reset(
                PixelSelection::Box {
                    rect: [10.0, 10.0, 5.0, 20.0],
                    disparity_px: None
                },
                PixelSelection::Nearest
            )
            .is_err());
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        p.step(&li, &ri, None).unwrap();
        let small = vec![0u8; 200 * 200];
        let s = GrayImage::new("left", &small, 200, 200).unwrap();
        assert!(matches!(
            p.step(&s, &s, None),
            Err(VisionError::ShapeMismatch { .. })
        ));
        assert!(matches!(
            p.step(&li, &ri, Some(f64::NAN)),
            Err(VisionError::InvalidArgument {
                name: "ego_shift_px",
                ..
            })
        ));
        for step in [[0.0, f64::INFINITY], [11.0, 0.0]] {
            assert!(matches!(
                p.step_with_odometry(&li, &ri, None, Some(step)),
                Err(VisionError::InvalidArgument {
                    name: "ego_step_m",
                    ..
                })
            ));
        }
        assert_eq!(p.frame(), 1);
        let out = p.step(&li, &ri, None).unwrap();
        assert_eq!(out.frame, 2);
        assert!(out.cameras[1].motion.is_some());
    }

    fn boxed(rect: [f64; 4], disparity_px: Option<f64>) -> PixelSelection {
        PixelSelection::Box { rect, disparity_px }
    }

    /// The name in an `InvalidArgument`, or a panic naming what came instead.
    fn argument(r: Result<()>) -> &'static str {
        match r {
            Err(VisionError::InvalidArgument { name, .. }) => name,
            other => panic!("expected an invalid argument, got {other:?}"),
        }
    }

    #[test]
    fn boxes_and_hints_outside_the_image_are_refused_by_name() {
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::Scalar).unwrap();
        let n = PixelSelection::Nearest;
        let big = 1e20;
        for rect in [
            [-big, -big, big, big],
            [-1.0, 0.0, 10.0, 10.0],
            [0.0, 0.0, 257.0, 10.0],
            [0.0, 0.0, 10.0, 241.0],
            [10.0, 0.0, 10.0, 10.0],
            [10.0, 0.0, 10.5, 10.0],
            [0.0, 0.0, 5e-324, 5e-324],
            [0.0, f64::NAN, 10.0, 10.0],
            [0.0, 0.0, f64::INFINITY, 10.0],
        ] {
            assert_eq!(argument(p.reset(boxed(rect, None), n)), "left", "{rect:?}");
            assert_eq!(argument(p.reset(n, boxed(rect, None))), "right", "{rect:?}");
        }
        let inside = [0.0, 0.0, 256.0, 240.0];
        for d in [1e10, -1.0, 257.0, f64::NAN, f64::INFINITY] {
            let r = p.reset(boxed(inside, Some(d)), n);
            assert_eq!(argument(r), "left_disparity_px", "{d}");
            let r = p.reset(n, boxed(inside, Some(d)));
            assert_eq!(argument(r), "right_disparity_px", "{d}");
        }
        for (x, y) in [(256.0, 0.0), (0.0, 240.0), (-0.5, 3.0), (f64::NAN, 1.0)] {
            let r = p.reset(PixelSelection::Point { x, y }, n);
            assert_eq!(argument(r), "left", "{x} {y}");
        }
        // The edges are inside; nothing refused left a selection behind.
        p.reset(boxed(inside, Some(0.0)), boxed(inside, Some(256.0)))
            .unwrap();
        p.reset(PixelSelection::Point { x: 255.9, y: 0.0 }, n)
            .unwrap();
    }

    #[test]
    fn each_camera_steps_by_its_own_offset_in_a_turn() {
        // A half turn in place about the rig's centre: a camera 0.1 m right of it ends 0.1 m
        // left of where it started, no farther ahead.
        let s = camera_step([0.0, 0.0], std::f64::consts::PI, 0.1);
        assert!((s[0] + 0.2).abs() < 1e-12 && s[1].abs() < 1e-12, "{s:?}");
        // A small turn left (the scene moves right) brings the right camera forward, the left
        // one back; without a turn each steps as the centre.
        let right = camera_step([0.0, 0.05], 0.2, 0.085);
        let left = camera_step([0.0, 0.05], 0.2, -0.085);
        assert!(right[1] > 0.05 && left[1] < 0.05);
        let still = camera_step([0.01, 0.05], 0.0, 0.085);
        assert!((still[0] - 0.01).abs() < 1e-12 && (still[1] - 0.05).abs() < 1e-12);
    }

    #[test]
    fn the_ego_shift_bound_is_the_motion_matchers_own() {
        // ±4096 is accepted on the first frame and on the later ones, where it centres the
        // motion windows (before, the step took 4096 and the matcher then refused it).
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::Scalar).unwrap();
        let (l, r) = scene(96, 30, 0);
        let li = GrayImage::new("left", &l, W, H).unwrap();
        let ri = GrayImage::new("right", &r, W, H).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        for e in [MAX_OFFSET_PX, -MAX_OFFSET_PX, MAX_OFFSET_PX] {
            let out = p.step(&li, &ri, Some(e)).unwrap();
            assert_eq!(
                out.cameras[0].global_shift_px,
                if out.frame == 1 { 0 } else { e as i64 }
            );
        }
        let beyond = MAX_OFFSET_PX + 0.5;
        for e in [beyond, -beyond] {
            assert!(matches!(
                p.step(&li, &ri, Some(e)),
                Err(VisionError::InvalidArgument {
                    name: "ego_shift_px",
                    ..
                })
            ));
        }
        let edge = [MAX_EGO_STEP_M, -MAX_EGO_STEP_M];
        p.step_with_odometry(&li, &ri, None, Some(edge)).unwrap();
        assert_eq!(p.frame(), 4);
    }

    #[test]
    fn images_of_another_size_than_the_configured_one_are_refused() {
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, Kernel::Scalar).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        let (l, r) = scene(96, 30, 0);
        let li = GrayImage::new("left", &l, W, H).unwrap();
        let ri = GrayImage::new("right", &r, W, H).unwrap();
        // Larger images hold the grids too; they are refused all the same, on the first frame.
        let big = vec![0u8; 2 * W * 2 * H];
        let bi = GrayImage::new("left", &big, 2 * W, 2 * H).unwrap();
        let one = [7u8];
        let oi = GrayImage::new("right", &one, 1, 1).unwrap();
        for (a, b, name, size) in [
            (&bi, &bi, "left", (2 * W, 2 * H)),
            (&li, &bi, "right", (2 * W, 2 * H)),
            (&oi, &oi, "left", (1, 1)),
            (&li, &oi, "right", (1, 1)),
        ] {
            match p.step(a, b, None) {
                Err(e @ VisionError::ShapeMismatch { .. }) => {
                    let msg = e.to_string();
                    assert!(msg.contains(name), "{msg}");
                    assert!(msg.contains(&format!("{}x{}", size.0, size.1)), "{msg}");
                    assert!(msg.contains("256x240"), "{msg}");
                }
                other => panic!("{other:?}"),
            }
        }
        assert_eq!(p.frame(), 0);
        p.step(&li, &ri, None).unwrap();
        // A pipeline configured for the larger size takes it.
        let cfg = PipelineConfig {
            image_width: 2 * W,
            image_height: 2 * H,
            ..PipelineConfig::DEFAULT
        };
        let mut q = VisualPipeline::new(cfg, Kernel::Scalar).unwrap();
        q.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        q.step(&bi, &bi, None).unwrap();
    }

    #[test]
    fn an_image_size_that_cannot_hold_the_levels_is_refused_at_construction() {
        for (w, h, field) in [(0, 240, "image_width"), (256, 0, "image_height")] {
            let cfg = PipelineConfig {
                image_width: w,
                image_height: h,
                ..PipelineConfig::DEFAULT
            };
            assert!(matches!(
                VisualPipeline::new(cfg, Kernel::Scalar),
                Err(VisionError::InvalidConfig { field: f, .. }) if f == field
            ));
        }
        // 200 px hold no 16 cells of 16 px; at half of 256 px no coarse search 200 px wide.
        let wide = StereoConfig {
            coarse: LevelConfig {
                search_w: 200,
                ..StereoConfig::PAPER.coarse
            },
            ..StereoConfig::PAPER
        };
        for (w, h, stereo, level) in [
            (200, 240, StereoConfig::PAPER, "fine"),
            (1, 1, StereoConfig::PAPER, "fine"),
            (256, 240, wide, "coarse"),
        ] {
            let cfg = PipelineConfig {
                image_width: w,
                image_height: h,
                stereo,
                ..PipelineConfig::DEFAULT
            };
            match VisualPipeline::new(cfg, Kernel::Scalar) {
                Err(VisionError::TooSmall { level: l, .. }) => assert_eq!(l, level, "{w}x{h}"),
                other => panic!("{w}x{h}: {other:?}"),
            }
        }
    }

    #[test]
    fn mismatched_grids_are_rejected() {
        let mut cfg = PipelineConfig::DEFAULT;
        cfg.motion.level.cols = 8;
        assert!(matches!(
            VisualPipeline::new(cfg, Kernel::Scalar),
            Err(VisionError::InvalidConfig {
                field: "motion grid",
                ..
            })
        ));
    }
}
