//! Stage 3, occlusion (paper §3.2.2): within the target's extent, which cells still show the
//! target and which are hidden by a nearer region, and from that the target's appearance in one
//! image.
//!
//! - [`mod@judge`]: the cell judgment and the appearance;
//! - [`band`]: a target in the edge band without stereo partners;
//! - `reach`: how far the occluder reaches past the target (the side of a partial occlusion);
//! - [`pixels`]: the pixels' evidence, which corrects what the 16-px cells are too coarse for;
//! - [`columns`]: a region's columns measured at pixel resolution;
//! - [`near`]: the target's columns widened to its silhouette (its deeper flanks at near range);
//! - [`pair`]: the side of a partial occlusion across the two images.

pub mod band;
pub mod columns;
pub mod judge;
pub mod near;
pub mod pair;
pub mod pixels;
mod reach;
#[cfg(test)]
mod tests;

pub use judge::{
    hidden_cells, judge, motion_mismatched, stereo_mismatched, CellJudgement, OcclusionConfig,
    OcclusionInput, OcclusionResult,
};
