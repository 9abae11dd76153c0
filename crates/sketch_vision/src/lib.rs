//! The native vision core of stereo-sketch (Nakamura & Asada, "Stereo Sketch"): the paper's
//! "visual behaviours". Pure Rust; the Python binding lives in the `sketch_py` crate.
//!
//! Images cross in as row-major `&[u8]` plus width and height ([`GrayImage`]). The exact
//! definition of the matchers is `docs/matching.md` at the repository root.

#![warn(missing_docs)]

pub mod block;
pub mod columns;
pub mod error;
pub mod image;
pub mod kernel;
pub mod motion;
pub mod occlusion;
pub mod pipeline;
pub mod pixels;
pub mod rig;
pub mod segment;
pub mod state;
pub mod stereo;
pub mod synthetic;
pub mod track;

pub use block::{
    CellMatch, Grid, GridMatch, LevelConfig, Reason, SubpixelFit, Thresholds, Window, NO_SAD,
};
pub use error::{Result, VisionError};
pub use image::{downsample_2x2, GrayImage};
pub use kernel::{simd_available, Kernel};
pub use motion::{MotionConfig, MotionMatcher};
pub use occlusion::{
    Appearance, CellBox, CellJudgement, OcclusionConfig, OcclusionInput, OcclusionResult,
};
pub use rig::Rig;
pub use segment::{Cluster, SegmentConfig, Segmentation, Segmenter};
pub use stereo::{Reference, StereoConfig, StereoMatch, StereoMatcher, StereoPairMatch};
pub use track::{
    Prediction, RegionTracker, Side, TargetRegion, TargetSelection, TargetView, TrackFrame,
    TrackInput, TrackState, TrackerConfig,
};
