//! The target's extent (step 4 of the tracker): the box around its visible cells, keeping its
//! remembered size on the sides where it may go on out of sight, and its bottom on the floor
//! when the rig is known.

use super::{RegionTracker, TrackInput};
use crate::cell_box::CellBox;
use crate::error::Result;
use crate::occlusion::hidden_cells;

impl RegionTracker {
    /// The new extent, and whether its horizontal place was measured (not hidden on both sides,
    /// where it is the prediction and says nothing new about the velocity). The new extent from
    /// the box `obs` around the visible target cells. On each side where the visible cells touch
    /// a hidden cell ([`hidden_cells`]) or the grid's edge, the target may go on out of sight:
    /// there the extent keeps the remembered size (`prev`, the prediction) and is anchored to the
    /// visible edge on the other side; hidden on both sides, it is the prediction. With the rig
    /// a hidden top keeps the predicted top row instead (the bottom is the floor row).
    pub(super) fn update_extent(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        obs: CellBox,
        prev: CellBox,
        disparity_px: f64,
    ) -> Result<(CellBox, bool)> {
        let t = self.touching(input, cells, prev, disparity_px)?;
        // Where a side is hidden the visible part cannot be wider than the whole: cells beyond
        // the remembered size are taken for mixed cells at the hidden edge.
        let span = |lo: f64, hi: f64, plo: f64, phi: f64, at_lo: bool, at_hi: bool| {
            let size = phi - plo;
            match (at_lo, at_hi) {
                (false, false) => (lo, hi),
                (true, false) => (hi - size, hi),
                (false, true) => (lo, lo + size),
                // Hidden on both sides: the predicted place.
                (true, true) => (plo, phi),
            }
        };
        // The remembered width is the target's own width at this depth and bearing where it
        // is known ([`Self::own_width_cells`]), not the last extent's: a box made from a
        // target seen only in part (taken back one cell wide at the image's edge) kept its
        // width while the target came into view (paper-10: one cell, 16 px, of a target
        // 49 px wide, for every frame after it came back).
        let (px0, px1) = match self.own_width_cells(input, disparity_px, 0.5 * (obs.x0 + obs.x1)) {
            Some(w) => {
                let c = match (t[0], t[1]) {
                    (true, false) => obs.x1 - 0.5 * w,
                    (false, true) => obs.x0 + 0.5 * w,
                    _ => 0.5 * (prev.x0 + prev.x1),
                };
                (c - 0.5 * w, c + 0.5 * w)
            }
            None => (prev.x0, prev.x1),
        };
        let (x0, x1) = span(obs.x0, obs.x1, px0, px1, t[0], t[1]);
        let (y0, y1) = match (self.config.rig, t[2], t[3]) {
            // With the rig the bottom is the floor row ([`Self::grounded`]), not the lowest
            // visible cell: a hidden top keeps its predicted row. Anchored to the visible bottom
            // with the grounded height, the top rose by the gap to the floor row every frame
            // (y0 −7 664 px on paper-15, −185 000 px on paper-10 while carried).
            (Some(_), true, false) => (prev.y0.min(obs.y0), obs.y1),
            _ => span(obs.y0, obs.y1, prev.y0, prev.y1, t[2], t[3]),
        };
        Ok((CellBox { x0, y0, x1, y1 }, !(t[0] && t[1])))
    }

    /// The target's own width in the image (cells) at disparity `d` with its centre at column
    /// `centre` (cells), from the width learned when it was chosen ([`super::signature`]),
    /// when that and the rig are known: a round pole's silhouette spans `f·w / (Z·cos θ)` px at
    /// depth `Z` along the axis and bearing `θ` (1.08 times its width on the axis at 22°).
    pub(super) fn own_width_cells(
        &self,
        input: &TrackInput<'_>,
        d: f64,
        centre: f64,
    ) -> Option<f64> {
        let (w, r) = (self.signature?.width_m?, self.config.rig?);
        if !(d.is_finite() && d > 0.0) {
            return None;
        }
        let g = input.grid;
        let b = g.block as f64;
        let z = r.focal_px * r.baseline_m / d;
        let tan = (g.margin_x as f64 + centre * b - r.centre_x_px) / r.focal_px;
        Some(w * r.focal_px * tan.hypot(1.0) / z / b)
    }

    /// Whether the target cells come within `touch_cells` of a hidden cell ([`hidden_cells`]) or
    /// the grid edge on their [left, right, top, bottom], looking along each row (left, right)
    /// and column (top, bottom).
    pub(super) fn touching(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        extent: CellBox,
        disparity_px: f64,
    ) -> Result<[bool; 4]> {
        let (cols, rows) = (input.grid.cols, input.grid.rows);
        let hidden = hidden_cells(
            &self.config.occlusion,
            &self.occlusion_input(input, cells, extent, disparity_px),
        )?;
        let reach = self.config.touch_cells;
        // Whether, going `k = 1..=reach` steps before `lo` / after `hi` along a line of `len`
        // cells, the grid ends or a hidden cell comes.
        let before =
            |lo: usize, at: &dyn Fn(usize) -> bool| (1..=reach).any(|k| k > lo || at(lo - k));
        let after = |hi: usize, len: usize, at: &dyn Fn(usize) -> bool| {
            (1..=reach).any(|k| hi + k >= len || at(hi + k))
        };
        let mut t = [false; 4];
        for r in 0..rows {
            let row: Vec<usize> = (0..cols).filter(|&c| cells[r * cols + c]).collect();
            if let (Some(&lo), Some(&hi)) = (row.first(), row.last()) {
                let at = |c: usize| hidden[r * cols + c];
                t[0] |= before(lo, &at);
                t[1] |= after(hi, cols, &at);
            }
        }
        for c in 0..cols {
            let col: Vec<usize> = (0..rows).filter(|&r| cells[r * cols + c]).collect();
            if let (Some(&lo), Some(&hi)) = (col.first(), col.last()) {
                let at = |r: usize| hidden[r * cols + c];
                t[2] |= before(lo, &at);
                t[3] |= after(hi, rows, &at);
            }
        }
        Ok(t)
    }

    /// The extent with its bottom on the floor row of the target's disparity, when the rig is
    /// known (see [`TrackerConfig::rig`]) and that row lies below the extent's top.
    pub(super) fn grounded(
        &self,
        input: &TrackInput<'_>,
        extent: CellBox,
        disparity_px: f64,
    ) -> CellBox {
        let g = input.grid;
        let floor = self
            .config
            .rig
            .and_then(|r| r.floor_row_px(disparity_px))
            .map(|v| (v - g.margin_y as f64) / g.block as f64);
        match floor {
            Some(y1) if y1 > extent.y0 => CellBox { y1, ..extent },
            _ => extent,
        }
    }
}
