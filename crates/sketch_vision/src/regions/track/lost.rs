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
            bearing: None,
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
            bearing: None,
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

    /// Looks for a lost target at its last extent moved into the image on its side: with the
    /// rig and the turn known, the side its carried bearing points to (the shorter turn back,
    /// the oracle's rule) and the edge it re-enters from, whichever that is.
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
        let (e, bearing) = match self.carried_bearing(input, &model, nearer) {
            Some((e, b)) => (e, Some(b)),
            None => (self.turned(input, nearer), None),
        };
        let model = Model {
            extent: e,
            disparity_px: model.disparity_px * k,
            bearing,
            ..model
        };
        if let Some(b) = bearing {
            frame.state = TrackState::Lost(if b < 0.0 { Side::Left } else { Side::Right });
        }
        // Where the known motion leaves it wholly outside the image, a region at the edge is
        // something else (0.5 to 4 cells of slack measured the same or worse).
        let far_out = e.x1 < 0.0 || e.x0 > cols;
        // Probed at the edge the extent lies beyond: with a carried bearing that is the edge it
        // re-enters from, which after a turn past the back is not the one it left through.
        let probe = match (bearing, side) {
            (Some(_), _) | (None, Side::Left) if e.x0 < 0.0 => e.shifted(-e.x0, 0.0),
            (Some(_), _) | (None, Side::Right) if e.x1 > cols => e.shifted(cols - e.x1, 0.0),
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
                bearing: None,
                ..model
            };
            return self.carry(input, frame, pred, model);
        }
        let Some(obs) = found else {
            // Still lost: remember where the turn took it, and which side it now lies on.
            let (cx, _) = e.centre();
            if bearing.is_none() && (e.x1 <= 0.0 || e.x0 >= cols) {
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
            bearing: None,
            ..model
        };
        self.finish_visible(input, frame, cells, obs, Some(old), true)
    }

    /// A lost target's extent and bearing after this frame's turn, with the rig and the turn
    /// known (`None` otherwise): the bearing (radians from the optical axis, positive to the
    /// right) grows by the turn's angle `atan(ego / f)` and is wrapped to (−π, π], so that it
    /// holds through any number of revolutions. In front of the camera (within
    /// [`FRONT_RAD`] both before and after the turn) the extent moves exactly as
    /// [`Self::turned`] moves it, and `nearer` (after the camera's step) gives the bearing;
    /// beyond, where image columns cannot hold it, the extent keeps its width and is placed
    /// at the column of the bearing clamped to [`FRONT_RAD`] (wholly outside the image on that
    /// side), as [`Self::turned_x`] does.
    fn carried_bearing(
        &self,
        input: &TrackInput<'_>,
        old: &Model,
        nearer: CellBox,
    ) -> Option<(CellBox, f64)> {
        let r = self.config.rig?;
        let ego = input.ego_shift_cells?;
        let g = input.grid;
        let (b, m, f) = (g.block as f64, g.margin_x as f64, r.focal_px);
        let angle = |x: f64| ((m + x * b - r.centre_x_px) / f).atan();
        let column = |a: f64| (r.centre_x_px + f * a.clamp(-FRONT_RAD, FRONT_RAD).tan() - m) / b;
        let before = match old.bearing {
            Some(a) if a.abs() >= FRONT_RAD => a,
            _ => angle(nearer.centre().0),
        };
        let after = wrap_angle(before + (ego * b / f).atan());
        if before.abs() < FRONT_RAD && after.abs() < FRONT_RAD {
            let e = self.turned(input, nearer);
            return Some((e, angle(e.centre().0)));
        }
        let e = nearer.shifted(column(after) - nearer.centre().0, 0.0);
        Some((e, after))
    }
}

/// The widest bearing (radians) at which image columns still hold a point: the clamp of
/// [`RegionTracker::turned_x`], beyond which a point lies far outside the image.
const FRONT_RAD: f64 = 1.5;

/// `a` wrapped to (−π, π].
fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}
