//! Motion vectors (paper §3.2.2): the block matcher between consecutive frames of one camera, at
//! every cell, with each window centred on an offset the tracker predicts.

use super::block::{
    match_grid, GridMatch, Images, LevelConfig, LevelJob, Rules, Thresholds, UniquenessSpan, Window,
};
use super::image::{same_shape, GrayImage};
use super::kernel::Kernel;
use crate::error::{Result, VisionError};

/// The largest predicted offset (px, either axis, inclusive) a motion window may be centred on:
/// the one bound of every prediction, [`MotionMatcher::match_frames`]'s and the pipeline's
/// `ego_shift_px`. Far beyond any image width, it only keeps the integer arithmetic of the
/// window placement small.
pub const MAX_OFFSET_PX: f64 = 4096.0;

/// Motion matcher settings. [`MotionConfig::PAPER`] holds the paper's sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionConfig {
    /// Grid and search area (paper: 16×10 cells of 16 px, search 32×24).
    pub level: LevelConfig,
    /// Validity thresholds.
    pub thresholds: Thresholds,
    /// Spread the cells over all cores.
    pub parallel: bool,
}

impl MotionConfig {
    /// The paper's sizes with this project's default thresholds.
    pub const PAPER: MotionConfig = MotionConfig {
        level: LevelConfig {
            cols: 16,
            rows: 10,
            block: 16,
            search_w: 32,
            search_h: 24,
        },
        thresholds: Thresholds {
            min_texture: 3.0,
            uniqueness: 0.95,
        },
        parallel: false,
    };

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.level.validate("motion")?;
        self.thresholds.validate()
    }
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self::PAPER
    }
}

/// The motion matcher. Holds no per-frame state: the caller keeps the previous frame.
#[derive(Debug, Clone)]
pub struct MotionMatcher {
    config: MotionConfig,
    kernel: Kernel,
}

impl MotionMatcher {
    /// A matcher with a validated config and a kernel.
    pub fn new(config: MotionConfig, kernel: Kernel) -> Result<Self> {
        config.validate()?;
        if kernel == Kernel::Simd && !crate::matching::kernel::simd_available() {
            return Err(VisionError::SimdUnavailable);
        }
        Ok(Self { config, kernel })
    }

    /// The config.
    pub fn config(&self) -> &MotionConfig {
        &self.config
    }

    /// Matches the cells of `prev` in `curr`. `predicted`, when given, holds one `[dx, dy]` per
    /// cell (row-major); each is rounded half away from zero and centres that cell's window.
    pub fn match_frames(
        &self,
        prev: &GrayImage<'_>,
        curr: &GrayImage<'_>,
        predicted: Option<&[[f64; 2]]>,
    ) -> Result<GridMatch> {
        same_shape(("prev", prev), ("curr", curr))?;
        let level = &self.config.level;
        level.check_fits("prev", "motion", prev.width(), prev.height())?;
        let grid = level.grid(prev.width(), prev.height());
        let mut centres = vec![(0i64, 0i64); grid.len()];
        if let Some(p) = predicted {
            if p.len() != grid.len() {
                return Err(VisionError::BadPrediction(format!(
                    "{} entries given, the grid has {} cells ({}x{})",
                    p.len(),
                    grid.len(),
                    grid.rows,
                    grid.cols
                )));
            }
            let limit = MAX_OFFSET_PX;
            for (c, [dx, dy]) in centres.iter_mut().zip(p) {
                if !(dx.is_finite() && dy.is_finite() && dx.abs() <= limit && dy.abs() <= limit) {
                    return Err(VisionError::BadPrediction(format!(
                        "offset ({dx}, {dy}) is not finite or beyond ±{limit} pixels"
                    )));
                }
                *c = (dx.round() as i64, dy.round() as i64);
            }
        }
        let (nx, ny) = level.counts();
        let cols = grid.cols;
        let window = |col: usize, row: usize| {
            let (cx, cy) = centres[row * cols + col];
            Window::centred(cx, cy, nx, ny)
        };
        Ok(match_grid(
            &LevelJob {
                kernel: self.kernel,
                grid,
                window: &window,
                rules: Rules {
                    thresholds: self.config.thresholds,
                    span: UniquenessSpan::DxDy,
                    reject_cut_edge: false,
                    low_texture_uniqueness: 0.0,
                    subpixel: None,
                },
                parallel: self.config.parallel,
            },
            Images::plain(prev, curr),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::block::Reason;

    fn frame(w: usize, h: usize, sx: i64, sy: i64) -> Vec<u8> {
        let mut v = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let (xf, yf) = ((x as i64 - sx) as f64, (y as i64 - sy) as f64);
                let t = 128.0
                    + 60.0 * (0.5 * xf + 0.2 * yf).sin()
                    + 50.0 * (0.37 * yf - 0.3 * xf).cos();
                v[y * w + x] = t.clamp(0.0, 255.0) as u8;
            }
        }
        v
    }

    #[test]
    fn finds_a_global_shift_and_follows_a_prediction() {
        let (w, h) = (256, 240);
        let prev = frame(w, h, 0, 0);
        let curr = frame(w, h, 5, -3);
        let p = GrayImage::new("prev", &prev, w, h).unwrap();
        let c = GrayImage::new("curr", &curr, w, h).unwrap();
        let m = MotionMatcher::new(MotionConfig::PAPER, Kernel::auto()).unwrap();
        let r = m.match_frames(&p, &c, None).unwrap();
        let cell = r.cell(8, 5);
        assert_eq!(
            (cell.dx, cell.dy, cell.min_sad, cell.reason),
            (5, -3, 0, Reason::Valid)
        );

        // A shift of 14 px is beyond the ±8 window; a prediction of 12 brings it in.
        let far = frame(w, h, 14, 0);
        let f = GrayImage::new("curr", &far, w, h).unwrap();
        let pred = vec![[12.4f64, 0.0]; 160];
        let r = m.match_frames(&p, &f, Some(&pred)).unwrap();
        let cell = r.cell(8, 5);
        assert_eq!((cell.dx, cell.dy, cell.min_sad), (14, 0, 0));
    }

    #[test]
    fn bad_predictions_are_errors() {
        let img = vec![0u8; 256 * 240];
        let i = GrayImage::new("prev", &img, 256, 240).unwrap();
        let m = MotionMatcher::new(MotionConfig::PAPER, Kernel::Scalar).unwrap();
        assert!(matches!(
            m.match_frames(&i, &i, Some(&[[0.0, 0.0]; 3])),
            Err(VisionError::BadPrediction(_))
        ));
        let mut pred = vec![[0.0f64, 0.0]; 160];
        pred[7][1] = f64::NAN;
        assert!(matches!(
            m.match_frames(&i, &i, Some(&pred)),
            Err(VisionError::BadPrediction(_))
        ));
    }
}
