//! The one error type of the vision core. Every fallible entry point returns it; nothing panics on
//! bad input.

use thiserror::Error;

/// What went wrong, worded so that a caller can act on it.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum VisionError {
    /// A buffer's length does not equal `width * height`, or a size is zero.
    #[error("{what}: buffer of {len} bytes does not hold a {width}x{height} image")]
    BadBuffer {
        /// Which image.
        what: &'static str,
        /// The buffer length.
        len: usize,
        /// The stated width.
        width: usize,
        /// The stated height.
        height: usize,
    },
    /// The image is empty (zero width or height).
    #[error("{what}: image is empty ({width}x{height})")]
    Empty {
        /// Which image.
        what: &'static str,
        /// Its width.
        width: usize,
        /// Its height.
        height: usize,
    },
    /// The two images of a pair differ in size.
    #[error("shape mismatch: {first} is {w1}x{h1} but {second} is {w2}x{h2}")]
    ShapeMismatch {
        /// Name of the first image.
        first: &'static str,
        /// Width of the first image.
        w1: usize,
        /// Height of the first image.
        h1: usize,
        /// Name of the second image.
        second: &'static str,
        /// Width of the second image.
        w2: usize,
        /// Height of the second image.
        h2: usize,
    },
    /// The image cannot hold the grid or the search area of a level.
    #[error("image too small: {what} is {width}x{height} but the {level} level needs at least {need_w}x{need_h} ({why})")]
    TooSmall {
        /// Which image.
        what: &'static str,
        /// Which level (coarse, fine, motion).
        level: &'static str,
        /// The image width.
        width: usize,
        /// The image height.
        height: usize,
        /// The width needed.
        need_w: usize,
        /// The height needed.
        need_h: usize,
        /// Grid or search area.
        why: &'static str,
    },
    /// A configuration value is out of its range.
    #[error("invalid config: {field} = {value} ({why})")]
    InvalidConfig {
        /// The field name.
        field: &'static str,
        /// The offending value, printed.
        value: String,
        /// The allowed range.
        why: &'static str,
    },
    /// An argument of a call (a target box, a disparity hint, odometry) is out of its range in
    /// image terms; the message names the argument as the caller spelled it.
    #[error("invalid argument: {name} = {value} ({why})")]
    InvalidArgument {
        /// The argument's name.
        name: &'static str,
        /// The offending value, printed.
        value: String,
        /// The allowed range.
        why: String,
    },
    /// The per-cell prediction has the wrong number of entries or a non-finite value.
    #[error("predicted offsets: {0}")]
    BadPrediction(String),
    /// A grid-shaped input (disparities, cell masks, seeds, matches) of segmentation, tracking
    /// or occlusion judgment has the wrong size or a non-finite value.
    #[error("bad grid input: {0}")]
    BadGrid(String),
    /// The requested SIMD kernel is not supported by this CPU.
    #[error("kernel 'simd' requested but this CPU has no supported SIMD extension (AVX2)")]
    SimdUnavailable,
}

/// Shorthand for results of the vision core.
pub type Result<T> = std::result::Result<T, VisionError>;
