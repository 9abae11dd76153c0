//! Stage 1, matching (paper §3.1): SAD block matching of a stereo pair (coarse to fine, both
//! reference images, the left–right check) and of one camera's consecutive frames. The exact
//! definition of the matchers is `docs/matching.md` at the repository root.
//!
//! - [`image`]: the borrowed grey image and the 2×2 downsampling;
//! - [`kernel`]: the SAD scan, scalar and SIMD (bit-identical);
//! - [`prefilter`]: the optional x-Sobel prefilter of the stereo pair;
//! - [`block`]: one level of grid matching and its per-cell result;
//! - [`stereo`]: the stereo matcher;
//! - [`lr`]: its left–right check;
//! - [`dy_rule`]: its frame-wide rule on the vertical displacement;
//! - [`rematch`]: its second look at the cells a periodic texture misled;
//! - [`motion`]: the motion matcher.

pub mod block;
pub mod dy_rule;
pub mod image;
pub mod kernel;
pub mod lr;
pub mod motion;
pub mod prefilter;
pub mod rematch;
pub mod stereo;
