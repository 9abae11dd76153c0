//! The target's own appearance, learned when it is chosen, that confirms a take-back: a region
//! found where a lost or hidden target should come back is taken for it only when it looks
//! like it. The paper's target is a tall pole taller than every obstacle: its width and the
//! height of its top (on the floor, from the rig) and its grey level in this camera tell it
//! from an obstacle at the same depth that stands where it left.

use super::TrackInput;
use crate::cell_box::CellBox;
use crate::rig::Rig;

/// A region this many times wider than the target at its depth (after [`WIDTH_SLACK_CELLS`])
/// is something else.
const WIDTH_RATIO: f64 = 1.6;
/// Cells of slack on the width: a 16-px grid's outline cells.
const WIDTH_SLACK_CELLS: f64 = 1.5;
/// A region whose top lies this many cells below the target's top at its depth is lower than
/// the target (an obstacle); the top cell of the target may be lost to the background mix.
const TOP_SLACK_CELLS: f64 = 1.5;
/// The grey level of a region may differ from the target's by this factor: the faces the
/// camera sees are shaded by the light's direction (ambient 0.6 of the light), the outline
/// cells mix in the floor and the background.
const GREY_RATIO: f64 = 1.45;

/// What the target looked like when it was chosen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Signature {
    /// Its width (m), with the rig known.
    pub width_m: Option<f64>,
    /// The height of its top above the floor (m), with the rig known: its true top, or a lower
    /// bound where its extent reached the grid's top.
    pub top_m: Option<f64>,
    /// The mean grey level of its cells in this camera's image, with the images given.
    pub grey: Option<f64>,
    /// Learned where the target was in plain view (judged not occluded, clear of the grid's
    /// sides). A target chosen partly hidden gives its cells the occluder's grey along the
    /// occluder's edge and a part of its width: the held-out layouts' own starts put the
    /// target behind an obstacle (19-55 % visible), and a grey learned there (48 against
    /// its 74 in plain view, paper-99 with seed 1's policy; 125 against 85 on paper-15)
    /// refused every take-back after the target was lost, while it filled the image. Until
    /// then its width and grey are not its own (a part of its width, the occluder's grey) and
    /// do not count against a take-back; its top, the floor point's depth and the gates do.
    pub plain: bool,
    /// Its width and top are the operator's box's ([`super::TargetSelection::Box`], the
    /// target's whole unoccluded extent), which lay clear of the grid's sides: they are the
    /// target's own however little of it showed, and a sighting in plain view replaces the
    /// grey alone ([`Self::replaced_by`]).
    pub boxed: bool,
}

/// Horizontal distance (m) to the floor point at the depth of disparity `d` (`rig.rs`).
fn ahead(r: &Rig, d: f64) -> f64 {
    let (s, c) = r.tilt_rad.sin_cos();
    let z = r.focal_px * r.baseline_m / d;
    (z - r.height_m * s) / c
}

/// The target's size and top at the depth of disparity `d`.
fn sizes(r: &Rig, input: &TrackInput<'_>, extent: CellBox, d: f64) -> Option<(f64, f64)> {
    if !(d.is_finite() && d > 0.0) {
        return None;
    }
    let g = input.grid;
    let (b, f) = (g.block as f64, r.focal_px);
    let (s, c) = r.tilt_rad.sin_cos();
    let dist = ahead(r, d);
    let yn = (g.margin_y as f64 + extent.y0 * b - r.centre_y_px) / f;
    let below = dist * (s + yn * c) / (c - yn * s).max(1e-3);
    let width = extent.width() * b * (r.focal_px * r.baseline_m / d) / f;
    Some((width, r.height_m - below))
}

/// The mean grey level of the marked cells' pixels in this camera's image.
fn grey(input: &TrackInput<'_>, cells: &[bool]) -> Option<f64> {
    let (_, img, _) = input.images.as_ref()?;
    let g = input.grid;
    let (w, data) = (img.width(), img.data());
    let (mut sum, mut n) = (0u64, 0u64);
    for (i, _) in cells.iter().enumerate().filter(|(_, c)| **c) {
        let (x0, y0) = (
            g.margin_x + (i % g.cols) * g.block,
            g.margin_y + (i / g.cols) * g.block,
        );
        for y in y0..(y0 + g.block).min(img.height()) {
            let row = &data[y * w..y * w + w];
            for &p in &row[x0.min(w)..(x0 + g.block).min(w)] {
                sum += p as u64;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum as f64 / n as f64)
}

impl Signature {
    /// The signature of the target chosen at `extent` (cells) with cells `cells` and
    /// disparity `d`.
    pub fn learn(
        rig: Option<Rig>,
        input: &TrackInput<'_>,
        cells: &[bool],
        extent: CellBox,
        d: f64,
    ) -> Self {
        let s = rig.and_then(|r| sizes(&r, input, extent, d));
        Self {
            width_m: s.map(|s| s.0),
            top_m: s.map(|s| s.1),
            grey: grey(input, cells),
            plain: false,
            boxed: false,
        }
    }

    /// This signature as learned from the operator's box `extent` ([`Self::boxed`] where the
    /// box lies clear of the grid's sides and the width could be measured).
    pub fn with_box(self, extent: CellBox, cols: usize) -> Self {
        Self {
            boxed: self.width_m.is_some() && extent.clear_of_sides(cols),
            ..self
        }
    }

    /// The signature after a sighting in plain view that learned `learned`: `learned`, but
    /// where this one's width and top are the operator's box's ([`Self::boxed`]) it keeps
    /// them. A sighting judged plain can show a part of the target: taken back by the one
    /// column of its cells that matched at its flank (the rest not unique or left-right
    /// inconsistent across its faces), it is a one-cell box. That box's width (0.077 m against
    /// the box's 0.238, paper-13's right image with seed 1's policy at primitive 104) became
    /// the target's own: the extent was anchored to it, one cell wide, at every frame the
    /// target's cells touched a hidden cell, the gate dropped its front, the disparity measured
    /// on its flank lagged the target's by 10-15 %, and, carried with it, the target's own front
    /// was read as its occluder.
    pub fn replaced_by(self, learned: Self) -> Self {
        if self.boxed {
            Self {
                width_m: self.width_m,
                top_m: self.top_m,
                boxed: true,
                ..learned
            }
        } else {
            learned
        }
    }

    /// The row (cells, of this grid) of the target's top at the depth of disparity `d`, with
    /// the rig and its top known.
    fn top_row(&self, r: &Rig, input: &TrackInput<'_>, d: f64) -> Option<f64> {
        let top = self.top_m?;
        if !(d.is_finite() && d > 0.0) {
            return None;
        }
        let g = input.grid;
        let (s, c) = r.tilt_rad.sin_cos();
        let dist = ahead(r, d);
        let below = r.height_m - top;
        let (zc, yc) = (dist * c + below * s, below * c - dist * s);
        (zc > 1e-3)
            .then(|| (r.centre_y_px + r.focal_px * yc / zc - g.margin_y as f64) / g.block as f64)
    }

    /// The row of the target's top at the depth of disparity `d`, no higher than the grid's
    /// top, where a box whose top is row `y0` lies more than [`TOP_SLACK_CELLS`] below it
    /// (the box is then lower than the target); `None` where it does not or cannot be told.
    pub fn top_above(&self, r: &Rig, input: &TrackInput<'_>, y0: f64, d: f64) -> Option<f64> {
        let row = self.top_row(r, input, d)?.max(0.0);
        (y0 > row + TOP_SLACK_CELLS).then_some(row)
    }

    /// Whether the region of cells `cells` (their box `found`, disparity `d`) may be the
    /// target: not much wider than it at that depth, its top not much lower than the target's
    /// there, its grey level within [`GREY_RATIO`]. What cannot be measured (no rig, no
    /// images, a width and grey not learned in plain view) does not count against it.
    pub fn admits(
        &self,
        rig: Option<Rig>,
        input: &TrackInput<'_>,
        cells: &[bool],
        found: CellBox,
        d: f64,
    ) -> bool {
        let g = input.grid;
        let b = g.block as f64;
        if let (Some(r), true) = (rig, d.is_finite() && d > 0.0) {
            let z = r.focal_px * r.baseline_m / d;
            if let (Some(w), true) = (self.width_m, self.plain) {
                let cells_wide = w * r.focal_px / z / b;
                if found.width() > WIDTH_RATIO * cells_wide + WIDTH_SLACK_CELLS {
                    return false;
                }
            }
            if self.top_above(&r, input, found.y0, d).is_some() {
                return false;
            }
        }
        match (self.grey, grey(input, cells)) {
            (Some(want), Some(got)) if self.plain && want > 0.0 && got > 0.0 => {
                let ratio = got / want;
                (1.0 / GREY_RATIO..=GREY_RATIO).contains(&ratio)
            }
            _ => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Signature;

    fn signature(width_m: f64, top_m: f64, grey: f64, boxed: bool) -> Signature {
        Signature {
            width_m: Some(width_m),
            top_m: Some(top_m),
            grey: Some(grey),
            plain: false,
            boxed,
        }
    }

    #[test]
    fn a_sighting_in_plain_view_keeps_the_operators_width_and_top() {
        // paper-13's right image with seed 1's policy: the one column taken back at the
        // target's flank, judged plain, 0.077 m wide against the operator's box's 0.238.
        let one_column = Signature {
            plain: true,
            ..signature(0.077, 0.9, 80.0, false)
        };
        let kept = signature(0.238, 1.1, 120.0, true).replaced_by(one_column);
        assert_eq!(kept.width_m, Some(0.238));
        assert_eq!(kept.top_m, Some(1.1));
        // The grey and the plain view are the sighting's: the box's cells were hidden.
        assert_eq!(kept.grey, Some(80.0));
        assert!(kept.plain && kept.boxed);
        // Learned from the cells (no box, or a box cut by the grid's side), it is replaced.
        let replaced = signature(0.1, 1.0, 120.0, false).replaced_by(one_column);
        assert_eq!(replaced, one_column);
    }
}
