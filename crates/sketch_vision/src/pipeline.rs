//! The whole per-frame visual behaviour of one robot in one call: stereo in both directions,
//! motion per camera, segmentation, tracking, occlusion judgment, per-image status and the
//! stereo-pair state (paper §3 and §4.2). Stateful: it keeps the previous frames and one region
//! tracker per camera; [`VisualPipeline::reset`] starts an episode. [`VisualPipeline::step`]
//! calls the stages in the loop's order, one call each.

use std::time::Instant;

use crate::cell_box::CellBox;
use crate::error::{Result, VisionError};
use crate::matching::block::{GridMatch, LevelConfig};
use crate::matching::image::GrayImage;
use crate::matching::kernel::Kernel;
use crate::matching::motion::{MotionConfig, MotionMatcher};
use crate::matching::stereo::{StereoConfig, StereoMatch, StereoMatcher};
use crate::occlusion;
use crate::regions::segment::{trusted_disparity, Segmenter};
use crate::regions::track::{
    RegionTracker, TargetSelection, TargetView, TrackFrame, TrackInput, TrackerConfig,
};
use crate::status::{state_id, StatusThresholds, TargetStatus};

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
}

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
    };

    /// The paper's stereo sizes with a coarse search of 96 instead of 64 coarse px (disparities
    /// up to 160 fine px instead of 96, a depth of 0.24 m instead of 0.39 m with the
    /// simulator's rig): the goal state has the target 0.2–0.6 m ahead, where the paper's range
    /// leaves it unmatched and called completely occluded. Measured with
    /// `benches/state_accuracy.py`: whole status 72.5 → 73.1 %, appearance 73.7 → 74.7 %.
    pub const NEAR_STEREO: StereoConfig = StereoConfig {
        coarse: LevelConfig {
            search_w: 96,
            ..StereoConfig::PAPER.coarse
        },
        ..StereoConfig::PAPER
    };

    /// Checks every part, and that stereo and motion use the same fine grid (the tracker joins
    /// them cell by cell).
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
    prev: Option<[Vec<u8>; 2]>,
    size: Option<(usize, usize)>,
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
            size: None,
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
    /// each camera on the next frame. A box must be finite with positive area.
    pub fn reset(&mut self, left: PixelSelection, right: PixelSelection) -> Result<()> {
        for s in [left, right] {
            check_selection(&s)?;
        }
        self.pending = Some([left, right]);
        self.prev = None;
        self.size = None;
        self.frame = 0;
        Ok(())
    }

    /// Runs every stage on one stereo pair. On an error (bad images) nothing changes.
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
    pub fn step_with_odometry(
        &mut self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        ego_shift_px: Option<f64>,
        ego_step_m: Option<[f64; 2]>,
    ) -> Result<PipelineOutput> {
        if let Some(e) = ego_shift_px {
            if !(e.is_finite() && e.abs() <= 4096.0) {
                return Err(VisionError::BadPrediction(format!(
                    "ego_shift_px {e} is not finite or beyond ±4096 pixels"
                )));
            }
        }
        if let Some(m) = ego_step_m {
            if !m.iter().all(|v| v.is_finite() && v.abs() <= 10.0) {
                return Err(VisionError::BadPrediction(format!(
                    "ego_step_m {m:?} is not finite or beyond ±10 m"
                )));
            }
        }
        let start = Instant::now();
        let size = (left.width(), left.height());
        if let Some(prev) = self.size {
            if prev != size {
                return Err(VisionError::ShapeMismatch {
                    first: "left",
                    w1: size.0,
                    h1: size.1,
                    second: "the episode's previous frames",
                    w2: prev.0,
                    h2: prev.1,
                });
            }
        }
        if self.pending.is_none() && self.size.is_none() {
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
            let ego = shifts[k] as f64 / stereo.fine.grid.block as f64;
            let (tmpl, search) = if k == 0 {
                (*left, *right)
            } else {
                (*right, *left)
            };
            let input = TrackInput::new(&stereo, &disparity, motion[k].as_ref())
                .with_ego_shift(ego)
                .with_ego_step(ego_step_m.unwrap_or([f64::NAN; 2]))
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
            let status = self.status_of(&track);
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
        let cameras: [CameraOutput; 2] = cameras
            .try_into()
            .map_err(|_| VisionError::BadGrid("two cameras expected".into()))?;
        let state_id = match (cameras[0].status, cameras[1].status) {
            (Some(l), Some(r)) => Some(state_id(l, r)),
            _ => None,
        };
        self.prev = Some([left.data().to_vec(), right.data().to_vec()]);
        self.size = Some(size);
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

    fn status_of(&self, track: &TrackFrame) -> Option<TargetStatus> {
        match track.view() {
            TargetView::Unselected => None,
            TargetView::Lost(side) => Some(TargetStatus::Lost(side)),
            TargetView::Seen {
                appearance,
                position_fraction,
                disparity_px,
            } => Some(TargetStatus::Seen {
                appearance,
                position: self.config.status.position(position_fraction, 1.0),
                disparity: self.config.status.disparity(disparity_px),
            }),
        }
    }
}

fn check_selection(s: &PixelSelection) -> Result<()> {
    let ok = match *s {
        PixelSelection::Box { rect, disparity_px } => {
            rect.iter().all(|v| v.is_finite())
                && rect[2] > rect[0]
                && rect[3] > rect[1]
                && disparity_px.is_none_or(f64::is_finite)
        }
        PixelSelection::Point { x, y } => x.is_finite() && y.is_finite(),
        PixelSelection::Nearest => true,
    };
    if ok {
        Ok(())
    } else {
        Err(VisionError::InvalidConfig {
            field: "target selection",
            value: format!("{s:?}"),
            why:
                "a box needs finite x0 < x1, y0 < y1 (and a finite disparity); a point finite x, y",
        })
    }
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
            Err(VisionError::BadPrediction(_))
        ));
        for step in [[0.0, f64::INFINITY], [11.0, 0.0]] {
            assert!(matches!(
                p.step_with_odometry(&li, &ri, None, Some(step)),
                Err(VisionError::BadPrediction(_))
            ));
        }
        assert_eq!(p.frame(), 1);
        let out = p.step(&li, &ri, None).unwrap();
        assert_eq!(out.frame, 2);
        assert!(out.cameras[1].motion.is_some());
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
