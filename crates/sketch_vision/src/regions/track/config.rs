//! The tracker's settings and how the target is chosen at the start of an episode.

use crate::cell_box::CellBox;
use crate::error::{Result, VisionError};
use crate::matching::block::Grid;
use crate::occlusion::OcclusionConfig;
use crate::regions::segment::SegmentConfig;
use crate::rig::Rig;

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
