//! Stage 2, regions (paper §3.2): the cells of the disparity grid clustered into regions, and
//! the target region followed from frame to frame.
//!
//! - [`segment`]: ISODATA clustering with an MDL criterion over `(x, y, d)` of the cells;
//! - [`track`]: the region tracker, one per camera: prediction, identification, the target's
//!   extent, and a hidden or lost target carried by prediction.

pub mod segment;
pub mod track;
