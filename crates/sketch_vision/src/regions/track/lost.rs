//! Hidden and lost targets: a target with no cell found in step 3 is carried by
//! its prediction as completely occluded, or lost into a side; a lost target is looked for
//! again where the robot's motion brings it back.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::identify::bbox;
use super::predict::push;
use super::{Followed, Model, Prediction, RegionTracker, TrackFrame, TrackInput, TrackState};
use crate::cell_box::CellBox;
use crate::status::Side;

impl RegionTracker {
    /// A boxed target that no region matches (completely hidden when chosen): carried from the
    /// box and the operator's disparity, standing still, as a completely occluded target.
    pub(super) fn carry_unseen_box(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        extent: CellBox,
        disparity_px: f64,
    ) -> Followed {
        let (cx, cy) = extent.centre();
        let mean = Vector3::new(cx, cy, disparity_px / self.config.segment.disparity_scale);
        let pred = Prediction {
            extent,
            mean,
            disparity_px,
            velocity: [0.0; 3],
            motion: None,
        };
        let model = Model {
            extent,
            mean,
            disparity_px,
            cells: vec![false; input.grid.len()],
            history: VecDeque::new(),
            velocity: [0.0; 3],
        };
        frame.prediction = Some(pred);
        self.carry(input, frame, pred, model)
    }

    /// Ends a frame with no target cell: the prediction carries the target (completely
    /// occluded), or it is lost, out of view or after too long hidden.
    pub(super) fn carry(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        pred: Prediction,
        old: Model,
    ) -> Followed {
        let frames = match self.state {
            TrackState::Occluded(k) => k + 1,
            _ => 1,
        };
        let (cx, cy) = pred.extent.centre();
        let cols = input.grid.cols as f64;
        let out_of_view = !pred.extent.in_view(input.grid.cols, input.grid.rows);
        let lost_in_view = !out_of_view && frames > self.config.max_occluded_frames;
        frame.state = if out_of_view || frames > self.config.max_occluded_frames {
            TrackState::Lost(if cx < cols / 2.0 {
                Side::Left
            } else {
                Side::Right
            })
        } else {
            TrackState::Occluded(frames)
        };
        let mut history = old.history;
        push(
            &mut history,
            [cx, cy, pred.disparity_px],
            self.config.history,
        );
        let model = Model {
            extent: self.grounded(input, pred.extent, pred.disparity_px),
            mean: pred.mean,
            disparity_px: pred.disparity_px,
            cells: vec![false; input.grid.len()],
            history,
            velocity: Self::own(input, pred.velocity),
        };
        frame.target_clusters.clear();
        // Judged on the carried extent, with the last appearance kept where the judgment finds
        // no evidence of an occlusion (see `RegionTracker::conclude`).
        let ask = self.ask(
            input,
            model.cells.clone(),
            model.extent,
            model.disparity_px,
            false,
            true,
        );
        self.fill_frame(input, &mut frame, &model);
        Followed {
            frame,
            model: Some(model),
            lost_in_view: Some(lost_in_view),
            ask: Some(ask),
        }
    }

    /// Looks for a lost target at its last extent moved into the image on its side.
    pub(super) fn reacquire(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        side: Side,
        model: Model,
    ) -> Followed {
        frame.state = TrackState::Lost(side);
        let cols = input.grid.cols as f64;
        // The lost target holds still in the world: the robot's motion carries its extent (a
        // step back brings it towards the image, a turn sweeps it along).
        let (nearer, k) = self.stepped(input, model.extent, model.disparity_px);
        let e = self.turned(input, nearer);
        let model = Model {
            extent: e,
            disparity_px: model.disparity_px * k,
            ..model
        };
        // Where the known motion leaves it wholly outside the image, a region at the edge is
        // something else (0.5 to 4 cells of slack measured the same or worse).
        let far_out = e.x1 < 0.0 || e.x0 > cols;
        let probe = match side {
            Side::Left if e.x0 < 0.0 => e.shifted(-e.x0, 0.0),
            Side::Right if e.x1 > cols => e.shifted(cols - e.x1, 0.0),
            _ => e,
        };
        // After a loss the place is less sure than while tracking: a wider gate.
        let gate = probe.dilated(self.config.gate_cells + 2.0);
        let (clusters, cells, _) =
            self.find_target(&frame.segmentation, input, &gate, model.disparity_px);
        let count = cells.iter().filter(|c| **c).count();
        let found = bbox(input.grid.cols, &cells).filter(|_| {
            count >= self.config.min_target_cells && !(far_out && input.ego_shift_cells.is_some())
        });
        let in_view = e.in_view(input.grid.cols, input.grid.rows);
        if found.is_none() && in_view && !self.lost_in_view {
            // Back in view but hidden: carried as completely occluded again.
            let (cx, cy) = e.centre();
            let pred = Prediction {
                extent: e,
                mean: Vector3::new(cx, cy, model.mean[2]),
                disparity_px: model.disparity_px,
                velocity: [0.0, 0.0, 0.0],
                motion: None,
            };
            frame.prediction = Some(pred);
            return self.carry(input, frame, pred, model);
        }
        let Some(obs) = found else {
            // Still lost: remember where the turn took it, and which side it now lies on.
            let (cx, _) = e.centre();
            if e.x1 <= 0.0 || e.x0 >= cols {
                frame.state = TrackState::Lost(if cx < cols / 2.0 {
                    Side::Left
                } else {
                    Side::Right
                });
            }
            return Followed {
                frame,
                model: Some(model),
                lost_in_view: None,
                ask: None,
            };
        };
        frame.target_clusters = clusters;
        // A fresh start: no velocity memory across the loss.
        let old = Model {
            history: VecDeque::new(),
            ..model
        };
        self.finish_visible(input, frame, cells, obs, Some(old), true)
    }
}
