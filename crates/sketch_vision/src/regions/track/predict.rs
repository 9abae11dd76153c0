//! Prediction (step 1 of the tracker): where the target and its neighbours will be in this
//! frame, from the target's velocity, the motion vectors and the robot's own motion.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::floor::FRONT_RAD;
use super::{Model, Prediction, RegionTracker, TrackInput, TrackState};
use crate::cell_box::CellBox;
use crate::matching::block::Reason;
use crate::occlusion::motion_mismatched;

/// The most a hidden target's disparity may grow (or shrink) in one frame from the forward
/// motion ([`TrackInput::ego_step_m`]): a step into the target itself would make it infinite.
const MAX_APPROACH: f64 = 1.5;

impl RegionTracker {
    /// Mean motion in cells `(dx, dy)` of the previous frame's cells selected by `pick`, over
    /// the cells whose motion match is valid and not mismatched.
    pub(super) fn mean_motion(
        &self,
        input: &TrackInput<'_>,
        pick: impl Fn(usize) -> bool,
    ) -> Option<(f64, f64)> {
        let motion = input.motion?;
        let b = input.grid.block as f64;
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (i, m) in motion.iter().enumerate() {
            if pick(i)
                && m.reason == Reason::Valid
                && !motion_mismatched(m, self.config.occlusion.motion_sad_ratio)
            {
                sx += m.dx as f64 / b;
                sy += m.dy as f64 / b;
                n += 1;
            }
        }
        (n > 0).then(|| (sx / n as f64, sy / n as f64))
    }

    /// Seeds for the neighbours: last frame's non-target clusters moved by their mean motion.
    pub(super) fn neighbour_seeds(&self, input: &TrackInput<'_>) -> Vec<Vector3<f64>> {
        let Some(prev) = &self.prev else {
            return Vec::new();
        };
        let mut seeds = Vec::new();
        for (k, c) in prev.clusters.iter().enumerate() {
            if self.prev_target_clusters.contains(&k) {
                continue;
            }
            let (dx, dy) = self
                .mean_motion(input, |i| prev.labels[i] == Some(k))
                .unwrap_or((0.0, 0.0));
            seeds.push(c.mean + Vector3::new(dx, dy, 0.0));
        }
        seeds
    }

    /// The prediction: while visible, the model's own velocity plus the robot's turn, its image
    /// part blended with the mean motion of the target's cells; while occluded, with the turn
    /// known, the target holds still in the world and only the turn moves it (its disparity
    /// holds too: a depth velocity extrapolated over many hidden frames drifts far), else the
    /// velocity stays frozen at the last sight.
    pub(super) fn predict(&self, input: &TrackInput<'_>, model: &Model) -> Prediction {
        let ego = input.ego_shift_cells.unwrap_or(0.0);
        let mut v = model.velocity;
        let mut motion = None;
        if matches!(self.state, TrackState::Occluded(_)) && input.ego_shift_cells.is_some() {
            v = [0.0, 0.0, 0.0];
        }
        v[0] += ego;
        if self.state == TrackState::Visible {
            if let Some((mx, my)) = self.mean_motion(input, |i| model.cells[i]) {
                v = self.blend(v, mx, my);
                motion = Some([mx, my]);
            }
        }
        let scale = self.config.segment.disparity_scale;
        // Out of sight the turn moves the extent exactly (each edge by its own amount, see
        // `turned_x`), after the camera's step has moved it (see `stepped`); in
        // sight the measured motion already holds both.
        let mut approach = 1.0;
        // A hidden target with the odometry known is a still point on the floor: the step and
        // the turn move it exactly (see `floor`).
        let floor = match (self.state, self.config.rig) {
            (TrackState::Occluded(_), Some(r)) => self
                .floor_after(input, model)
                .and_then(|p| p.projected(&r, &input.grid)),
            _ => None,
        };
        let extent = if let Some((e, d)) = floor {
            approach = d / model.disparity_px;
            e
        } else if self.state == TrackState::Visible {
            model.extent.shifted(v[0], v[1])
        } else {
            let mut from = model.extent;
            if matches!(self.state, TrackState::Occluded(_)) {
                (from, approach) = self.stepped(input, model.extent, model.disparity_px);
            }
            self.turned(input, from).shifted(v[0] - ego, v[1])
        };
        v[2] += model.disparity_px * (approach - 1.0);
        let dx = extent.centre().0 - model.extent.centre().0;
        Prediction {
            extent,
            mean: model.mean + Vector3::new(dx, v[1], v[2] / scale),
            disparity_px: model.disparity_px + v[2],
            velocity: v,
            motion,
        }
    }

    /// A still target's extent after this frame's step of the camera, and the factor `k`: at
    /// depth `Z = f·B / disparity` and image offset `u − cx` (lateral position
    /// `X = (u − cx)·Z / f`), a step `[right, forward]` leaves it `Z' = Z − forward·cos(tilt)`
    /// deep and `X − right` to the side, so its columns go to `cx + f·(X − right) / Z'`, its
    /// rows' offsets from the principal point and its disparity grow by `k = Z / Z'` (at most
    /// [`MAX_APPROACH`]). `k = 1`, the extent unchanged, without the rig, the step or a positive
    /// disparity.
    pub(super) fn stepped(
        &self,
        input: &TrackInput<'_>,
        b: CellBox,
        disparity_px: f64,
    ) -> (CellBox, f64) {
        let (Some(r), Some([right, forward])) = (self.config.rig, input.ego_step_m) else {
            return (b, 1.0);
        };
        if !(disparity_px.is_finite() && disparity_px > 0.0) || (right == 0.0 && forward == 0.0) {
            return (b, 1.0);
        }
        let z = r.focal_px * r.baseline_m / disparity_px;
        let k = (z / (z - forward * r.tilt_rad.cos()).max(1e-6))
            .clamp(1.0 / MAX_APPROACH, MAX_APPROACH);
        let g = input.grid;
        let bl = g.block as f64;
        let cx = (r.centre_x_px - g.margin_x as f64) / bl;
        let cy = (r.centre_y_px - g.margin_y as f64) / bl;
        // The sideways step in cells at the target's depth, before the approach scales it.
        let side = r.focal_px * right / z / bl;
        let column = |x: f64| cx + (x - cx - side) * k;
        let out = CellBox {
            x0: column(b.x0),
            y0: cy + (b.y0 - cy) * k,
            x1: column(b.x1),
            y1: cy + (b.y1 - cy) * k,
        };
        (out, k)
    }

    /// Where column `x` (cells) of a point that holds still in the world lies after this
    /// frame's turn: with the rig known, the exact image motion of a rotation about the optical
    /// centre, `cx + f·tan(atan((u − cx)/f) + atan(ego/f))` (a point near the image's side
    /// moves up to a third more than one in the centre), else `x + ego`; `x` without a turn.
    pub(super) fn turned_x(&self, input: &TrackInput<'_>, x: f64) -> f64 {
        let Some(ego) = input.ego_shift_cells else {
            return x;
        };
        let Some(r) = self.config.rig else {
            return x + ego;
        };
        let g = input.grid;
        let (b, m, f) = (g.block as f64, g.margin_x as f64, r.focal_px);
        let angle = ((m + x * b - r.centre_x_px) / f).atan() + (ego * b / f).atan();
        // Turned past the side of the camera: far outside the image on that side.
        let angle = angle.clamp(-FRONT_RAD, FRONT_RAD);
        (r.centre_x_px + f * angle.tan() - m) / b
    }

    /// The box moved by this frame's turn ([`Self::turned_x`] of both side edges). A box that
    /// the turn would squeeze to nothing (turned past the camera's side) keeps its width.
    pub(super) fn turned(&self, input: &TrackInput<'_>, b: CellBox) -> CellBox {
        let t = CellBox {
            x0: self.turned_x(input, b.x0),
            x1: self.turned_x(input, b.x1),
            ..b
        };
        if t.is_valid() && t.width() > 1e-3 {
            t
        } else {
            let c = b.centre().0;
            b.shifted(self.turned_x(input, c) - c, 0.0)
        }
    }

    /// The part of an image velocity that is the target's own: without this frame's turn.
    pub(super) fn own(input: &TrackInput<'_>, v: [f64; 3]) -> [f64; 3] {
        [v[0] - input.ego_shift_cells.unwrap_or(0.0), v[1], v[2]]
    }

    pub(super) fn blend(&self, v: [f64; 3], mx: f64, my: f64) -> [f64; 3] {
        let w = self.config.motion_weight;
        [w * mx + (1.0 - w) * v[0], w * my + (1.0 - w) * v[1], v[2]]
    }
}

pub(super) fn push(history: &mut VecDeque<[f64; 3]>, v: [f64; 3], len: usize) {
    history.push_back(v);
    while history.len() > len {
        history.pop_front();
    }
}

/// Least-squares slope per frame of each component over the history (0 with fewer than 2).
pub(super) fn slope(history: &VecDeque<[f64; 3]>) -> [f64; 3] {
    let m = history.len();
    if m < 2 {
        return [0.0; 3];
    }
    let tm = (m - 1) as f64 / 2.0;
    let den: f64 = (0..m).map(|t| (t as f64 - tm).powi(2)).sum();
    let mut out = [0.0; 3];
    for (a, o) in out.iter_mut().enumerate() {
        let mean = history.iter().map(|h| h[a]).sum::<f64>() / m as f64;
        *o = history
            .iter()
            .enumerate()
            .map(|(t, h)| (t as f64 - tm) * (h[a] - mean))
            .sum::<f64>()
            / den;
    }
    out
}
