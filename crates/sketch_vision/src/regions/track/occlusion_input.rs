//! What the tracker hands the occlusion judgment ([`crate::occlusion`]): the target's cells and
//! extent in this frame, the previous frame's target cells (whose motion matches count), the
//! rig's vanishing point, and, with the images, the visible target's columns measured at pixel
//! resolution and the pixels' evidence over the extent.

use super::{RegionTracker, TrackInput, TrackState};
use crate::cell_box::CellBox;
use crate::occlusion::columns::ColumnQuery;
use crate::occlusion::near::silhouette_columns;
use crate::occlusion::pixels::{pixel_visibility, PixelQuery, PixelVisibility};
use crate::occlusion::OcclusionInput;

/// The judgment a frame asks for: on the target's cells and updated extent, or, when no target
/// cell was found, on the carried extent. Owned, so that the judgment can run after the
/// tracker's stage and before the tracker commits the frame ([`RegionTracker::conclude`]).
#[derive(Debug, Clone)]
pub(super) struct Ask {
    cells: Vec<bool>,
    extent: CellBox,
    disparity_px: f64,
    /// Measure the visible target's columns at pixel resolution (a visible target).
    measure: bool,
    /// No target cell was found (the target is carried): a judgment without evidence of an
    /// occlusion then keeps the last appearance, and a side named by the pixels alone (no
    /// nearer cell in or next to the extent, no hidden cell) is no occlusion for a near target
    /// carried from plain view or from out of sight (`RegionTracker::spans_the_pixel_band`).
    pub(super) carried: bool,
    prev_target: Option<Vec<bool>>,
    vanishing: Option<[f64; 2]>,
}

impl RegionTracker {
    /// The previous target cells, which count (and so the motion) only when the target was
    /// visible in the previous frame.
    fn prev_target(&self) -> Option<&[bool]> {
        match (self.state, &self.model) {
            (TrackState::Visible, Some(m)) => Some(m.cells.as_slice()),
            _ => None,
        }
    }

    /// Where the images of vertical lines meet (cells), with the rig known.
    fn vanishing(&self, input: &TrackInput<'_>) -> Option<[f64; 2]> {
        self.config.rig.and_then(|r| {
            let g = input.grid;
            let b = g.block as f64;
            r.vanishing_row_px().map(|v| {
                [
                    (r.centre_x_px - g.margin_x as f64) / b,
                    (v - g.margin_y as f64) / b,
                ]
            })
        })
    }

    /// The judgment's input from the cells alone (no images), for the tracker's own checks:
    /// which cells hide the target, whether any target cell is matched.
    pub(super) fn occlusion_input<'a>(
        &'a self,
        input: &TrackInput<'a>,
        cells: &'a [bool],
        extent: CellBox,
        disparity_px: f64,
    ) -> OcclusionInput<'a> {
        cells_input(
            input,
            self.prev_target(),
            cells,
            extent,
            disparity_px,
            self.vanishing(input),
        )
    }

    /// The judgment this frame asks for (see [`Ask`]).
    pub(super) fn ask(
        &self,
        input: &TrackInput<'_>,
        cells: Vec<bool>,
        extent: CellBox,
        disparity_px: f64,
        measure: bool,
        carried: bool,
    ) -> Ask {
        Ask {
            cells,
            extent,
            disparity_px,
            measure,
            carried,
            prev_target: self.prev_target().map(<[bool]>::to_vec),
            vanishing: self.vanishing(input),
        }
    }
}

impl Ask {
    /// The full judgment's input: the cells' input, with the images (for the occluder's pixel
    /// columns), the pixels' evidence and, for a visible target, its measured columns.
    pub(super) fn input<'a>(&'a self, input: &TrackInput<'a>) -> OcclusionInput<'a> {
        let mut oi = cells_input(
            input,
            self.prev_target.as_deref(),
            &self.cells,
            self.extent,
            self.disparity_px,
            self.vanishing,
        );
        if self.measure {
            oi.visible_columns =
                measured_columns(input, &self.cells, self.extent, self.disparity_px);
            oi.centre_column = oi.visible_columns.map(|(a, z)| (a + z) * 0.5);
        }
        // The images serve only the full judgment (the occluder's pixel columns and the pixel
        // evidence), not the cells-only checks that share this input.
        oi.images = input.images;
        oi.pixels = pixel_evidence(input, self.extent, self.disparity_px, self.vanishing);
        oi
    }
}

/// The judgment's input from the cells; the previous target cells (and so the motion) count
/// only when given.
fn cells_input<'a>(
    input: &TrackInput<'a>,
    prev: Option<&'a [bool]>,
    cells: &'a [bool],
    extent: CellBox,
    disparity_px: f64,
    vanishing: Option<[f64; 2]>,
) -> OcclusionInput<'a> {
    OcclusionInput {
        grid: input.grid,
        image_width: input.image_width,
        stereo: input.stereo,
        disparity: input.disparity,
        motion: prev.and(input.motion),
        prev_target: prev,
        target: cells,
        extent,
        target_disparity_px: disparity_px,
        centre_column: None,
        visible_columns: None,
        images: None,
        pixels: None,
        vanishing,
    }
}

/// The pixels' evidence over the extent ([`pixel_visibility`]), when the images are given;
/// `vanishing` (cells) is where vertical lines meet, for the disparity along the target's rows.
fn pixel_evidence(
    input: &TrackInput<'_>,
    extent: CellBox,
    disparity_px: f64,
    vanishing: Option<[f64; 2]>,
) -> Option<PixelVisibility> {
    let (reference, tmpl, search) = input.images?;
    let g = input.grid;
    let (b, mx, my) = (g.block as f64, g.margin_x as f64, g.margin_y as f64);
    let q = PixelQuery {
        reference,
        rect: [
            mx + extent.x0 * b,
            my + extent.y0 * b,
            mx + extent.x1 * b,
            my + extent.y1 * b,
        ],
        disparity_px,
        vanishing_row_px: vanishing.map(|[_, v]| my + v * b),
    };
    pixel_visibility(&tmpl, &search, &q)
}

/// The visible target's columns `[first, last)` (cells) measured at pixel resolution over
/// the rows of its cells, searched within two cells of the extent (a near pole's cells often
/// cover only its middle), out to its silhouette ([`silhouette_columns`]); `None` without images or target cells, or
/// when the measured columns miss the extent.
fn measured_columns(
    input: &TrackInput<'_>,
    cells: &[bool],
    extent: CellBox,
    disparity_px: f64,
) -> Option<(f64, f64)> {
    let (reference, tmpl, search) = input.images?;
    let g = input.grid;
    let rows = cells
        .iter()
        .enumerate()
        .filter(|(_, c)| **c)
        .map(|(i, _)| i / g.cols);
    let (r0, r1) = rows.fold(None, |acc: Option<(usize, usize)>, r| {
        Some(acc.map_or((r, r), |(a, b)| (a.min(r), b.max(r))))
    })?;
    let b = g.block as f64;
    let px = |x: f64| (g.margin_x as f64 + x * b).round() as i64;
    let q = ColumnQuery {
        reference,
        rows: (g.margin_y + r0 * g.block, g.margin_y + (r1 + 1) * g.block),
        cols: (px(extent.x0 - 2.0), px(extent.x1 + 2.0)),
        disparity_px,
    };
    let (a, z) = silhouette_columns(&tmpl, &search, &q)?;
    let (a, z) = ((a - g.margin_x as f64) / b, (z - g.margin_x as f64) / b);
    (z > extent.x0 && a < extent.x1).then_some((a, z))
}
