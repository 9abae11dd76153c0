//! Hidden and lost targets: a target with no cell found in step 3 is carried by
//! its prediction as completely occluded, or lost into a side; a lost target is carried as a
//! point on the floor ([`FloorPoint`]) by the odometry and looked for again where the robot's
//! motion brings it back, and taken back only where the region found looks like it
//! ([`super::signature`]).

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::floor::FloorPoint;
use super::identify::{bbox, full_height};
use super::predict::push;
use super::TrackState;
use super::{Followed, Model, Prediction, RegionTracker, Signature, TrackFrame, TrackInput};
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
            floor: None,
            sighted: None,
        };
        frame.prediction = Some(pred);
        let floor = self
            .config
            .rig
            .and_then(|r| FloorPoint::from_extent(&r, &input.grid, extent, disparity_px));
        // The box is the target's whole unoccluded extent: its width and top are the target's
        // own where it lies clear of the grid's sides (`Signature::boxed`), learned here rather
        // than from the part of it that shows first (the own starts put it behind an obstacle).
        let signature =
            Signature::learn(self.config.rig, input, &model.cells, extent, disparity_px)
                .with_box(extent, input.grid.cols);
        Followed {
            signature: Some(signature),
            ..self.carry(input, frame, pred, model, floor)
        }
    }

    /// [`Self::carry`] of a target that was tracked in the last frame: its floor point moved
    /// by this frame's odometry ([`Self::floor_after`]).
    pub(super) fn carry_moved(
        &self,
        input: &TrackInput<'_>,
        frame: TrackFrame,
        pred: Prediction,
        old: Model,
    ) -> Followed {
        let floor = self.floor_after(input, &old);
        self.carry(input, frame, pred, old, floor)
    }

    /// Ends a frame with no target cell: the prediction carries the target (completely
    /// occluded), or it is lost, out of view or after too long hidden; `floor` is its floor
    /// point after this frame's motion, when known.
    pub(super) fn carry(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        pred: Prediction,
        old: Model,
        floor: Option<FloorPoint>,
    ) -> Followed {
        let frames = match self.state {
            TrackState::Occluded(k) => k + 1,
            _ => 1,
        };
        // Carried on the floor, the target is where its point projects, and in view while that
        // projection reaches into the image (the oracle's definition); beside or behind the
        // camera it is out of view.
        let (pred, out_of_view) = match self.floor_view(input, floor) {
            Some(Some((extent, _))) => (
                Prediction { extent, ..pred },
                !extent.reaches_into(&input.grid, input.image_width),
            ),
            Some(None) => (pred, true),
            None => (pred, !pred.extent.in_view(input.grid.cols, input.grid.rows)),
        };
        let (cx, cy) = pred.extent.centre();
        let cols = input.grid.cols as f64;
        // Lost in view only after too many frames with no sight of it at all (see
        // `RegionTracker::unseen`): a target seen in part by its pixels stays tracked.
        let unseen = match self.state {
            TrackState::Occluded(_) => self.unseen + 1,
            _ => 1,
        };
        let too_long = unseen > self.config.max_occluded_frames;
        let lost_in_view = !out_of_view && too_long;
        frame.state = if out_of_view || too_long {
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
            floor,
            sighted: None,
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
            signature: None,
        }
    }

    /// Looks for a lost target at its last extent moved into the image on its side: with the
    /// rig and the turn known, where its floor point projects (the side it lies on is the
    /// shorter turn back, the oracle's rule), probed at whichever edge it re-enters from; a
    /// region found there is taken for it only when it looks like it.
    pub(super) fn reacquire(
        &self,
        input: &TrackInput<'_>,
        mut frame: TrackFrame,
        side: Side,
        model: Model,
    ) -> Followed {
        frame.state = TrackState::Lost(side);
        let cols = input.grid.cols as f64;
        // The lost target holds still in the world: the robot's motion carries it (a step back
        // brings it towards the image, a turn sweeps it along).
        let (e, disparity_px, floor) = match self.carried_floor(input, &model) {
            Some((e, d, p)) => (e, d, Some(p)),
            None => {
                let (nearer, k) = self.stepped(input, model.extent, model.disparity_px);
                (self.turned(input, nearer), model.disparity_px * k, None)
            }
        };
        let model = Model {
            extent: e,
            disparity_px,
            floor,
            ..model
        };
        if let Some(p) = floor {
            frame.state = TrackState::Lost(p.side());
        }
        // Where it shows from here, as a round target (`FloorPoint::placed_round`): the point
        // moves its face and edges rigidly, as seen from where it was made, and a robot that
        // went round the target carries them along the ray and off its axis (paper-72 with
        // seed 2's policy: 1.4 cells left of the image, 0.7 cells wide against 2.9, while the
        // target stood in columns 5-47). Only the look for it uses it: the point carried
        // stays rigid, so no state changes while no region is found (the point placed again
        // for the state too, 4fe2289, brought slivers at the image's edge into view as carried
        // and occluded, and the policies looped: 275 successes against 298 over four
        // 100-layout sets, results/2026-12-21_own2_round_floor_point.patch).
        let seen = match (floor, self.config.rig) {
            (Some(p), Some(r)) => p
                .placed_round()
                .projected(&r, &input.grid)
                .map_or(e, |(s, _)| s),
            _ => e,
        };
        // Where the known motion leaves it wholly outside the image, a region at the edge is
        // something else (0.5 to 4 cells of slack measured the same or worse).
        let far_out = seen.x1 < 0.0 || seen.x0 > cols;
        // Probed at the edge the extent lies beyond: with a floor point that is the edge it
        // re-enters from, which after a turn past the back is not the one it left through.
        let probe = match (floor, side) {
            (Some(_), _) | (None, Side::Left) if seen.x0 < 0.0 => seen.shifted(-seen.x0, 0.0),
            (Some(_), _) | (None, Side::Right) if seen.x1 > cols => {
                seen.shifted(cols - seen.x1, 0.0)
            }
            _ => seen,
        };
        // After a loss the place is less sure than while tracking: a wider gate, wider still
        // by the odometry's drift (up to two cells).
        let drift = match (floor, self.config.rig) {
            (Some(p), Some(r)) => p.sd_cells(&r, &input.grid, disparity_px).min(2.0),
            _ => 0.0,
        };
        let gate = full_height(
            probe.dilated(self.config.gate_cells + 2.0 + drift),
            input.grid.rows,
        );
        let (clusters, cells, _) =
            self.find_target(&frame.segmentation, input, &gate, model.disparity_px);
        let count = cells.iter().filter(|c| **c).count();
        let found = bbox(input.grid.cols, &cells).filter(|&b| {
            let d = self.cells_mean(input, &cells).1;
            count >= self.config.min_target_cells
                && !(far_out && input.ego_shift_cells.is_some())
                && self.looks_like_target(input, &cells, b, d)
                && self.at_floor_depth(floor, disparity_px, d)
        });
        let in_view = match floor {
            Some(_) => e.reaches_into(&input.grid, input.image_width),
            None => e.in_view(input.grid.cols, input.grid.rows),
        };
        if found.is_none() && in_view && !self.lost_in_view {
            // Back in view but hidden: carried as completely occluded again.
            let (cx, cy) = e.centre();
            let pred = Prediction {
                extent: e,
                mean: Vector3::new(cx, cy, disparity_px / self.config.segment.disparity_scale),
                disparity_px,
                // Still in the world: its image velocity is the turn's alone (as `predict`
                // gives a hidden target), so that its own velocity (`Self::own`) is nil.
                velocity: [input.ego_shift_cells.unwrap_or(0.0), 0.0, 0.0],
                motion: None,
            };
            frame.prediction = Some(pred);
            // No velocity memory across the loss (as when it is found): the centres remembered
            // from before it would give a stale velocity once it shows.
            let model = Model {
                history: VecDeque::new(),
                ..model
            };
            return self.carry(input, frame, pred, model, floor);
        }
        let Some(obs) = found else {
            // Still lost: remember where the motion took it, and which side it now lies on.
            let (cx, _) = e.centre();
            if floor.is_none() && (e.x1 <= 0.0 || e.x0 >= cols) {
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
                signature: None,
            };
        };
        frame.target_clusters = clusters;
        // A fresh start: no velocity memory across the loss.
        let old = Model {
            history: VecDeque::new(),
            floor: None,
            ..model
        };
        self.finish_visible(input, frame, cells, obs, Some(old), true)
    }

    /// The extent a floor point is made from when a visible target goes out of sight: the last
    /// extent, with the columns the judgment measured its visible part over at pixel
    /// resolution where it measured them, widened to the target's own width at its depth
    /// (learned when it was chosen, [`super::signature`]) on the side where the rest of it may
    /// be out of sight: the image's edge, else the side of the centre with more hidden cells,
    /// else both sides. (Not the appearance's side: a low occluder hiding the target's bottom
    /// is named by the way it extends, not by where the target's columns are hidden.)
    /// The cell box loses the target's outline cells and lags it at the edge (paper-10 turning
    /// right: one cell, 16 px, of a target 57 px wide, its centre 6 px off), and a floor point
    /// made from it carries the error through every turn.
    pub(super) fn sighted(&self, input: &TrackInput<'_>, old: &Model) -> CellBox {
        let e = old.extent;
        let Some(((mut a, mut z), [hidden_left, hidden_right])) = old.sighted else {
            return e;
        };
        let g = input.grid;
        let b = g.block as f64;
        // Its width in the image at its depth and bearing.
        let Some(width) = self.own_width_cells(input, old.disparity_px, 0.5 * (a + z)) else {
            return CellBox { x0: a, x1: z, ..e };
        };
        let short = width - (z - a);
        if short > 0.0 {
            // The image's first and last column in cells, with a tenth of a cell of slack.
            let (first, last) = (
                -(g.margin_x as f64) / b + 0.1,
                (input.image_width - g.margin_x) as f64 / b - 0.1,
            );
            let (left, right) = if a <= first {
                (short, 0.0)
            } else if z >= last {
                (0.0, short)
            } else if hidden_left > hidden_right {
                (short, 0.0)
            } else if hidden_right > hidden_left {
                (0.0, short)
            } else {
                (0.5 * short, 0.5 * short)
            };
            (a, z) = (a - left, z + right);
        }
        CellBox { x0: a, x1: z, ..e }
    }

    /// The projection of a carried floor point (`Some(None)` beside or behind the camera), or
    /// `None` without a point or the rig.
    #[allow(clippy::option_option)]
    fn floor_view(
        &self,
        input: &TrackInput<'_>,
        floor: Option<FloorPoint>,
    ) -> Option<Option<(CellBox, f64)>> {
        let (p, r) = (floor?, self.config.rig?);
        Some(p.projected(&r, &input.grid))
    }

    /// Whether a region found at disparity `d` stands as deep as the carried floor point
    /// (expected at disparity `expected`, [`FloorPoint::admits_depth`]); true without a point
    /// or the rig. An obstacle in front of the target's place passed the depth gate (6 px, a
    /// third of a far target's disparity) and was taken back for it (paper-15 at 1.4 times the
    /// target's disparity, then tracked into a collision).
    pub(super) fn at_floor_depth(&self, floor: Option<FloorPoint>, expected: f64, d: f64) -> bool {
        match (floor, self.config.rig) {
            (Some(p), Some(r)) => p.admits_depth(&r, expected, d),
            _ => true,
        }
    }

    /// A lost target's extent, disparity and floor point after this frame's motion, with the
    /// rig and the turn known (`None` otherwise): the point (from the last extent when it was
    /// just lost) moved by the cameras' step (none when unknown) and turned by
    /// `atan(ego / f)`, projected into the image while in front of the camera; beyond, the
    /// extent keeps its rows and lies far outside the image on the point's side.
    fn carried_floor(
        &self,
        input: &TrackInput<'_>,
        old: &Model,
    ) -> Option<(CellBox, f64, FloorPoint)> {
        let r = self.config.rig?;
        let p = self.floor_after(input, old)?;
        let (e, d) = p
            .projected(&r, &input.grid)
            .unwrap_or_else(|| p.beyond(&r, &input.grid, old.extent));
        Some((e, d, p))
    }

    /// The floor point of a target out of sight after this frame's motion, with the rig and
    /// the turn known (`None` otherwise): the model's point, or the one of its extent when it
    /// was seen in the last frame (its disparity measured there), moved by the cameras' step
    /// (none when unknown) and turned by `atan(ego / f)`.
    pub(super) fn floor_after(&self, input: &TrackInput<'_>, old: &Model) -> Option<FloorPoint> {
        let r = self.config.rig?;
        let ego = input.ego_shift_cells?;
        let g = input.grid;
        let p = match old.floor {
            Some(p) => p,
            None => {
                let e = self.sighted(input, old);
                // Its top no lower than the target's own (within the grid, as a tracked extent
                // reaches it): a point made from its bottom cells alone stood one cell tall.
                let top = self
                    .signature
                    .and_then(|s| s.top_above(&r, input, e.y0, old.disparity_px))
                    .unwrap_or(e.y0);
                FloorPoint::from_extent_topped(&r, &g, e, old.disparity_px, top)?
            }
        };
        let turn = (ego * g.block as f64 / r.focal_px).atan();
        Some(p.moved(input.ego_step_m.unwrap_or([0.0, 0.0]), turn))
    }
}
