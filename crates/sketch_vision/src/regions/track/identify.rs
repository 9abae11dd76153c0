//! Identification (step 3 of the tracker): which clusters of this frame are the target, at the
//! start by the operator's selection, then by the predicted extent and depth; and the model
//! after a frame in which target cells were found.

use nalgebra::Vector3;

use super::predict::{push, slope};
use super::{Followed, Model, Prediction, RegionTracker, Signature, TargetRegion, TargetSelection};
use super::{TrackFrame, TrackInput, TrackState};
use crate::cell_box::CellBox;
use crate::error::Result;
use crate::occlusion::judge;
use crate::regions::segment::Segmentation;

impl RegionTracker {
    /// Chooses the target by the operator's selection (or as the nearest region) in this
    /// frame's clustering; until a choice succeeds the frame stays unselected.
    pub(super) fn select(&self, input: &TrackInput<'_>, mut frame: TrackFrame) -> Followed {
        frame.state = TrackState::Unselected;
        let Some(selection) = self.selection else {
            return Followed::unchanged(frame);
        };
        let seg = &frame.segmentation;
        let cols = input.grid.cols;
        let dp = |k: usize| seg.clusters[k].disparity_px(&self.config.segment);
        let (clusters, cells, extent) = match selection {
            TargetSelection::Box {
                extent: b,
                disparity_px: hint,
            } => {
                let mut inside = vec![0usize; seg.clusters.len()];
                for (i, l) in seg.labels.iter().enumerate() {
                    if let Some(k) = l {
                        if b.holds_cell(i % cols, i / cols) {
                            inside[*k] += 1;
                        }
                    }
                }
                // Cells inside, weighted by the fraction of the region inside: a region that
                // mostly lies outside the box (an occluder crossing it) is not the target.
                let score =
                    |k: usize| inside[k] as f64 * inside[k] as f64 / seg.clusters[k].count as f64;
                let candidates = (0..inside.len()).filter(|&k| inside[k] > 0);
                let best = match hint {
                    Some(d) => candidates
                        .filter(|&k| (dp(k) - d).abs() <= self.config.depth_gate_px)
                        .min_by(|&a, &b| (dp(a) - d).abs().total_cmp(&(dp(b) - d).abs())),
                    None => candidates.max_by(|&a, &b| {
                        score(a).total_cmp(&score(b)).then(dp(a).total_cmp(&dp(b)))
                    }),
                };
                let Some(best) = best else {
                    return match hint {
                        // Hidden at the start: the operator's box and depth stand for it.
                        Some(d) => self.carry_unseen_box(input, frame, b, d),
                        None => Followed::unchanged(frame),
                    };
                };
                let ks: Vec<usize> = (0..inside.len())
                    .filter(|&k| {
                        inside[k] > 0 && (dp(k) - dp(best)).abs() <= self.config.depth_gate_px
                    })
                    .collect();
                let cells = cells_in(seg, &ks, |c, r| b.holds_cell(c, r));
                (ks, cells, Some(b))
            }
            TargetSelection::Point { x, y } => {
                let mut best: Option<(f64, usize)> = None;
                for (i, l) in seg.labels.iter().enumerate() {
                    if let Some(k) = l {
                        let (cx, cy) = ((i % cols) as f64 + 0.5, (i / cols) as f64 + 0.5);
                        let d2 = (cx - x).powi(2) + (cy - y).powi(2);
                        if best.is_none_or(|(b, _)| d2 < b) {
                            best = Some((d2, *k));
                        }
                    }
                }
                let Some((_, k)) = best else {
                    return Followed::unchanged(frame);
                };
                (vec![k], cells_in(seg, &[k], |_, _| true), None)
            }
            TargetSelection::Nearest => {
                let best = (0..seg.clusters.len())
                    .filter(|&k| seg.clusters[k].count >= self.config.min_target_cells)
                    .max_by(|&a, &b| dp(a).total_cmp(&dp(b)));
                let Some(k) = best else {
                    return Followed::unchanged(frame);
                };
                (vec![k], cells_in(seg, &[k], |_, _| true), None)
            }
        };
        let Some(extent) = extent.or_else(|| bbox(cols, &cells)) else {
            return Followed::unchanged(frame);
        };
        frame.target_clusters = clusters;
        // The operator's box is the target's whole unoccluded extent: where it lies clear of
        // the grid's sides its width and top are the target's own (`Signature::boxed`).
        let mut followed = self.finish_visible(input, frame, cells, extent, None, true);
        if matches!(selection, TargetSelection::Box { .. }) {
            followed.signature = followed.signature.map(|s| s.with_box(extent, cols));
        }
        followed
    }

    /// Finds the predicted target in this frame's clustering and updates its extent; carries
    /// it when none of its cells is found.
    pub(super) fn track(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        pred: Prediction,
        model: Model,
    ) -> Result<Followed> {
        let mut gate = pred.extent.dilated(self.config.gate_cells);
        if matches!(self.state, TrackState::Occluded(_)) {
            gate = full_height(gate, input.grid.rows);
        }
        let (clusters, cells, merged) =
            self.find_target(&frame.segmentation, input, &gate, pred.disparity_px);
        frame.split = clusters.len() > 1
            || components(input.grid.cols, &cells) > 1
            || frame
                .segmentation
                .clusters
                .iter()
                .enumerate()
                .any(|(k, c)| c.seed == Some(0) && !clusters.contains(&k));
        frame.merged = merged;
        frame.target_clusters = clusters;
        let cols = input.grid.cols;
        let Some(obs) = bbox(cols, &cells) else {
            return Ok(self.carry_moved(input, frame, pred, model));
        };
        let (_, d) = self.cells_mean(input, &cells);
        // A completely hidden target that shows again must look like itself and stand where it
        // is carried: a region at the occluder's edge or one that stands where it hid (or in
        // front of it) is something else.
        if matches!(self.state, TrackState::Occluded(_))
            && !(self.looks_like_target(input, &cells, obs, d)
                && self.at_floor_depth(self.floor_after(input, &model), pred.disparity_px, d))
        {
            frame.target_clusters.clear();
            return Ok(self.carry_moved(input, frame, pred, model));
        }
        let (extent, measured) = self.update_extent(input, &cells, obs, pred.extent, d)?;
        let cells_only = self.occlusion_input(input, &cells, extent, d);
        if judge(&self.config.occlusion, &cells_only)?.matched == 0 {
            return Ok(self.carry_moved(input, frame, pred, model));
        }
        Ok(self.finish_visible(input, frame, cells, extent, Some(model), measured))
    }

    /// The target clusters (mean disparity within the depth gate, with cells in `gate`), their
    /// cells inside `gate`, and whether one of them lies mostly outside the gate (a merge).
    pub(super) fn find_target(
        &self,
        seg: &Segmentation,
        input: &TrackInput<'_>,
        gate: &CellBox,
        disparity_px: f64,
    ) -> (Vec<usize>, Vec<bool>, bool) {
        let cols = input.grid.cols;
        let mut inside = vec![0usize; seg.clusters.len()];
        for (i, l) in seg.labels.iter().enumerate() {
            if let Some(k) = l {
                if gate.holds_cell(i % cols, i / cols) {
                    inside[*k] += 1;
                }
            }
        }
        let ks: Vec<usize> = (0..seg.clusters.len())
            .filter(|&k| {
                inside[k] > 0
                    && (seg.clusters[k].disparity_px(&self.config.segment) - disparity_px).abs()
                        <= self.config.depth_gate_px
            })
            .collect();
        let merged = ks.iter().any(|&k| 2 * inside[k] < seg.clusters[k].count);
        let cells = cells_in(seg, &ks, |c, r| gate.holds_cell(c, r));
        (ks, cells, merged)
    }

    /// Whether the found cells (their box `found`, disparity `d`) look like the target chosen
    /// at reset ([`Signature::admits`]); true before anything was learned.
    pub(super) fn looks_like_target(
        &self,
        input: &TrackInput<'_>,
        cells: &[bool],
        found: CellBox,
        d: f64,
    ) -> bool {
        self.signature
            .is_none_or(|s| s.admits(self.config.rig, input, cells, found, d))
    }

    /// The mean feature (in F) of the given cells, which are all valid, and the target's
    /// disparity (px): the median of theirs
    /// (the mean is pulled down by the cells on the target's outline, which mix in the
    /// background; measured on `benches/state_accuracy.py`, the median raised the disparity
    /// agreement 95.9 → 96.2 % on seed 0 and 92.9 → 93.6 % on seed 1).
    pub(super) fn cells_mean(&self, input: &TrackInput<'_>, cells: &[bool]) -> (Vector3<f64>, f64) {
        let cols = input.grid.cols;
        let mut sum = Vector3::zeros();
        let mut disparities = Vec::new();
        for (i, _) in cells.iter().enumerate().filter(|(_, c)| **c) {
            let d = input.disparity[i] as f64;
            sum += self.config.segment.feature(i % cols, i / cols, d);
            disparities.push(d);
        }
        let mean = sum / f64::max(disparities.len() as f64, 1.0);
        let median =
            median(&mut disparities).unwrap_or(mean[2] * self.config.segment.disparity_scale);
        (mean, median)
    }

    /// Ends a frame in which target cells were found: the updated model, and the occlusion
    /// judgment it asks for.
    pub(super) fn finish_visible(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        cells: Vec<bool>,
        extent: CellBox,
        old: Option<Model>,
        measured: bool,
    ) -> Followed {
        let (mean, d) = self.cells_mean(input, &cells);
        let extent = self.grounded(input, extent, d);
        let ask = self.ask(input, cells.clone(), extent, d, true, false);
        let (cx, cy) = extent.centre();
        let mut history = old.map(|m| m.history).unwrap_or_default();
        push(&mut history, [cx, cy, d], self.config.history);
        let mut velocity = slope(&history);
        if let Some([mx, my]) = frame.prediction.and_then(|p| p.motion) {
            let [ox, oy, _] = Self::own(input, [mx, my, 0.0]);
            velocity = self.blend(velocity, ox, oy);
        }
        if let (false, Some(p)) = (measured, frame.prediction) {
            velocity = Self::own(input, p.velocity);
        }
        let model = Model {
            extent,
            mean,
            disparity_px: d,
            cells,
            history,
            velocity,
            floor: None,
            sighted: None,
        };
        frame.state = TrackState::Visible;
        self.fill_frame(input, &mut frame, &model);
        // What it looks like when first seen confirms its take-backs later; until it has been
        // seen in plain view, each sighting offers its signature again (`conclude` takes it
        // where the judgment finds no occlusion).
        let signature = self
            .signature
            .is_none_or(|s| !s.plain)
            .then(|| Signature::learn(self.config.rig, input, &model.cells, model.extent, d));
        Followed {
            frame,
            model: Some(model),
            lost_in_view: None,
            ask: Some(ask),
            signature,
        }
    }

    /// Fills the target and neighbours of a frame (the target is dropped when the frame ends
    /// lost; the occlusion is filled in by [`RegionTracker::conclude`]).
    pub(super) fn fill_frame(&self, input: &TrackInput<'_>, frame: &mut TrackFrame, model: &Model) {
        let cols = input.grid.cols;
        let ring = model.extent.dilated(1.0);
        let seg = &frame.segmentation;
        let mut neighbours = Vec::new();
        for (i, l) in seg.labels.iter().enumerate() {
            if let Some(k) = *l {
                if !frame.target_clusters.contains(&k)
                    && !neighbours.contains(&k)
                    && ring.holds_cell(i % cols, i / cols)
                {
                    neighbours.push(k);
                }
            }
        }
        neighbours.sort_unstable();
        frame.neighbours = neighbours;
        if let TrackState::Lost(_) = frame.state {
            return;
        }
        frame.target = Some(TargetRegion {
            extent: model.extent,
            mean: model.mean,
            disparity_px: model.disparity_px,
            count: model.cells.iter().filter(|c| **c).count(),
            cells: model.cells.clone(),
            velocity: model.velocity,
        });
    }
}

/// A take-back's gate: `gate`'s columns over every row of the grid. A carried extent's rows
/// are only as good as the view it was carried from (a target last seen cut by an occluder or
/// by the image's edge leaves a short box), while the target is an upright pole: clipped to
/// those rows, the region found would look lower than the target and be refused
/// ([`Signature::admits`]), and the extent taken back would stay short.
pub(super) fn full_height(gate: CellBox, rows: usize) -> CellBox {
    CellBox {
        y0: gate.y0.min(0.0),
        y1: gate.y1.max(rows as f64),
        ..gate
    }
}

pub(super) fn cells_in(
    seg: &Segmentation,
    ks: &[usize],
    keep: impl Fn(usize, usize) -> bool,
) -> Vec<bool> {
    seg.labels
        .iter()
        .enumerate()
        .map(|(i, l)| l.is_some_and(|k| ks.contains(&k)) && keep(i % seg.cols, i / seg.cols))
        .collect()
}

/// Number of 4-connected components of the marked cells.
pub(super) fn components(cols: usize, cells: &[bool]) -> usize {
    let mut seen = vec![false; cells.len()];
    let mut count = 0;
    for start in 0..cells.len() {
        if !cells[start] || seen[start] {
            continue;
        }
        count += 1;
        seen[start] = true;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            let (c, r) = (i % cols, i / cols);
            let mut visit = |j: usize| {
                if cells[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if c > 0 {
                visit(i - 1);
            }
            if c + 1 < cols {
                visit(i + 1);
            }
            if r > 0 {
                visit(i - cols);
            }
            if i + cols < cells.len() {
                visit(i + cols);
            }
        }
    }
    count
}

pub(super) fn bbox(cols: usize, cells: &[bool]) -> Option<CellBox> {
    CellBox::around_cells(
        cols,
        cells
            .iter()
            .enumerate()
            .filter(|(_, c)| **c)
            .map(|(i, _)| i),
    )
}

/// The median of the finite values (sorted in place), or `None` when there are none.
pub(super) fn median(values: &mut Vec<f64>) -> Option<f64> {
    values.retain(|v| v.is_finite());
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}
