//! The native vision core of stereo-sketch (Nakamura & Asada, "Stereo Sketch"): the paper's
//! "visual behaviours". Pure Rust; the Python binding lives in the `sketch_py` crate.
//!
//! The modules follow the loop that [`pipeline::VisualPipeline::step`] runs on every stereo
//! pair, in this order:
//!
//! ```text
//!  stereo frames (L, R) at t, previous frames at t-1
//!   │
//!   ▼  matching     SAD stereo (coarse → fine, both references, LR check); motion per camera
//!   ▼  regions      segmentation of the disparity grid; the target tracked by prediction
//!   ▼  occlusion    which cells of the target's extent are hidden: its appearance
//!   ▼  status       appearance × position × disparity class (or lost to a side) per image,
//!                   and the stereo-pair state id
//! ```
//!
//! Beside the stages: [`cell_box`] (the cell geometry they share), [`rig`] (the cameras'
//! geometry), [`error`]. Images cross in as row-major `&[u8]` plus width and height
//! ([`GrayImage`]); the exact definition of the matchers is `docs/matching.md` at the
//! repository root.
//!
//! Dependencies run one way: `matching` knows none of the others; `occlusion` knows
//! `matching`, `cell_box` and `status`; `regions` knows those and `occlusion` (the tracker asks
//! the judgment's rules which cells are hidden to place the target's extent); `pipeline`
//! knows them all. No module knows `pipeline`.

#![warn(missing_docs)]

pub mod error;
pub mod rig;
pub mod synthetic;

pub mod matching;

pub mod cell_box;
pub mod status;

pub mod regions;

pub mod occlusion;

pub mod pipeline;

#[cfg(test)]
mod test_support;

pub use cell_box::CellBox;
pub use error::{Result, VisionError};
pub use matching::block::{
    CellMatch, Grid, GridMatch, LevelConfig, Reason, SubpixelFit, Thresholds, UniquenessSpan,
    Window, NO_SAD,
};
pub use matching::image::{downsample_2x2, GrayImage};
pub use matching::kernel::{simd_available, Kernel};
pub use matching::motion::{MotionConfig, MotionMatcher};
pub use matching::prefilter::Prefilter;
pub use matching::stereo::{
    LrRule, Reference, StereoConfig, StereoMatch, StereoMatcher, StereoPairMatch,
};
pub use occlusion::{CellJudgement, OcclusionConfig, OcclusionInput, OcclusionResult};
pub use pipeline::{PipelineConfig, PixelSelection, VisualPipeline};
pub use regions::segment::{Cluster, SegmentConfig, Segmentation, Segmenter};
pub use regions::track::{
    Prediction, RegionTracker, TargetRegion, TargetSelection, TargetView, TrackFrame, TrackInput,
    TrackState, TrackerConfig,
};
pub use rig::Rig;
pub use status::{Appearance, DisparityClass, Position, Side, StatusThresholds, TargetStatus};
