//! A target out of sight as a point on the floor: where it stands in the camera's level frame,
//! carried by the odometry (the cameras' step and turn) through any number of turns, and
//! projected back into the image while it lies in front.
//!
//! Image columns cannot hold a target beside or behind the robot, and a bearing alone is not
//! moved by driving (a target passed on the left stays on the left, but its bearing grows
//! from 30° to 150°). A point `(x, z)` on the floor, right and ahead of the camera, is moved
//! exactly by both: the step `[right, forward]` (in the previous pose's frame) is taken off,
//! then the turn rotates it.

use crate::cell_box::CellBox;
use crate::matching::block::Grid;
use crate::rig::Rig;
use crate::status::Side;

/// The odometry's drift per metre of step and per radian of turn (as a share of the point's
/// range): how fast the position's uncertainty grows. A wheel base's encoders drift a few per
/// cent; the simulator's odometry is exact, so these only widen the search on a real base.
const STEP_DRIFT: f64 = 0.05;
const TURN_DRIFT: f64 = 0.03;

/// How far (as a share of its depth) a region taken back for a carried point may stand from
/// it, besides one standard deviation of the point's position: the disparity measured where
/// the target was last seen (cut by the image's edge or an occluder, its outline cells mixed)
/// and where it shows again. An obstacle in front of the target's place stands nearer: at 20 %
/// the box before a target lost while backing up was taken back for it at 1.2-1.4 times the
/// point's disparity (paper-28 with R = -0.2 seed 0's policy, then tracked into a false goal),
/// and at 10 % none of the default policies' vision-mode episodes changed
/// (docs/vision-accuracy.md, "An obstacle taken back for the target").
const DEPTH_SLACK: f64 = 0.1;

/// The widest bearing (radians) at which image columns still hold a point: beyond it the
/// target is placed far outside the image on its side (the clamp of the tracker's
/// `turned_x`).
pub(super) const FRONT_RAD: f64 = 1.5;

/// A still target on the floor, in the camera's level frame (metres; `x` right, `z` ahead,
/// heights below the optical centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct FloorPoint {
    /// Right of the camera.
    pub x: f64,
    /// Ahead of the camera, horizontally.
    pub z: f64,
    /// Its left and right edges `[x, z]`, moved as points too: a turn moves an edge near the
    /// image's side more than the centre, as it moves the rays.
    pub edges: [[f64; 2]; 2],
    /// Below the optical centre: the extent's top, its centre row's point and its bottom.
    pub top: f64,
    pub centre: f64,
    pub bottom: f64,
    /// The position's standard deviation: the extent's half cell when it was last seen, grown
    /// by the odometry's drift since.
    pub sd: f64,
    /// The unit ray `[x, z]` along which its face and edges were placed (when it was made, or
    /// by [`Self::placed_round`]), turned with the camera since.
    pub view: [f64; 2],
}

/// Rows in the camera's image of a point `depth` ahead (horizontally) and `below` the optical
/// centre, for the rig's tilt: `(z_cam, y_cam)` of the point.
fn camera_yz(r: &Rig, ahead: f64, below: f64) -> (f64, f64) {
    let (s, c) = r.tilt_rad.sin_cos();
    (ahead * c + below * s, below * c - ahead * s)
}

/// The lean of an upright target's outline in the tilted cameras, over the rows it covers in
/// the image: vertical lines meet at the row `v` below the image ([`Rig::vanishing_row_px`]),
/// so a point of an upright edge at column `u` in row `y_c` lies at `cx + (u − cx)·(v − y)/(v −
/// y_c)` in row `y`; beside the optical axis the top leans outward and the bottom inward. The
/// oracle's span of the target is the first and last column over all its rows in the image:
/// at the image's side (30°) the silhouette's hull is 13–18 px wider than its centre row's
/// columns (paper-00: 229–298 px against 237–288), so a target that re-enters the image shows
/// its top or bottom corner first.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lean {
    /// Principal point column and the vanishing row (cells); `None` without tilt.
    cx: f64,
    v: Option<f64>,
    /// The factors `(v − y)/(v − y_c)` at the top and bottom rows in the image.
    top: f64,
    bottom: f64,
}

impl Lean {
    /// The lean between rows `y0` and `y1` (cells; clipped to the image's rows) of an outline
    /// whose columns are given at row `centre` (cells).
    pub fn new(r: &Rig, g: &Grid, y0: f64, y1: f64, centre: f64) -> Self {
        let b = g.block as f64;
        let cx = (r.centre_x_px - g.margin_x as f64) / b;
        let v = r.vanishing_row_px().map(|v| (v - g.margin_y as f64) / b);
        // The image's rows in cells: the grid's rows and its margins.
        let (lo, hi) = (
            -(g.margin_y as f64) / b,
            (g.rows * g.block + g.margin_y) as f64 / b,
        );
        let (a, z) = (y0.max(lo), y1.min(hi));
        let (top, bottom) = match v {
            Some(v) if a < z && v > z && v > centre => {
                ((v - a) / (v - centre), (v - z) / (v - centre))
            }
            _ => (1.0, 1.0),
        };
        Self { cx, v, top, bottom }
    }

    /// The first and last column over the rows of an upright outline whose edges lie at
    /// columns `x0`, `x1` in the centre row.
    pub fn hull(&self, x0: f64, x1: f64) -> [f64; 2] {
        let at = |x: f64, k: f64| self.cx + (x - self.cx) * k;
        [
            at(x0, self.top).min(at(x0, self.bottom)),
            at(x1, self.top).max(at(x1, self.bottom)),
        ]
    }

    /// The inverse of [`Self::hull`]: the centre row's edges of an outline whose first and last
    /// column over its rows are `x0`, `x1`.
    pub fn upright(&self, x0: f64, x1: f64) -> [f64; 2] {
        if self.v.is_none() {
            return [x0, x1];
        }
        // Right of the principal point the first column is the bottom's, the last the top's
        // (the factors are positive, the top's at least 1 and the bottom's at most 1).
        let back = |x: f64, k: f64| self.cx + (x - self.cx) / k;
        let first = if x0 >= self.cx { self.bottom } else { self.top };
        let last = if x1 >= self.cx { self.top } else { self.bottom };
        [back(x0, first), back(x1, last)]
    }
}

/// `v` scaled to unit length (`[0, 1]` for a zero vector).
fn unit([x, z]: [f64; 2]) -> [f64; 2] {
    let n = x.hypot(z);
    if n > 0.0 {
        [x / n, z / n]
    } else {
        [0.0, 1.0]
    }
}

impl FloorPoint {
    /// The point of a target seen (or predicted) at `extent` with disparity `d`: its centre
    /// column and row give the ray, the disparity the depth `Z = f·B/d` along the optical axis.
    /// `None` for a disparity that is not positive and finite.
    pub fn from_extent(r: &Rig, g: &Grid, extent: CellBox, d: f64) -> Option<Self> {
        Self::from_extent_topped(r, g, extent, d, extent.y0)
    }

    /// [`Self::from_extent`] of a target whose top lies at row `top_row` (cells) or higher:
    /// the extent's own top when that is higher. The ray and the depth are still the measured
    /// extent's (its disparity was measured there); the top and the centre row are those of the
    /// extent reaching up to `top_row`. An extent made from the few cells of the target's bottom
    /// that showed (cut by the image's edge, its upper cells lost to the background mix) is one
    /// cell tall at the floor: its point then projected below the image, at the depth of the
    /// target's bottom, while the target filled the image (paper-48 with seed 1's policy, lost
    /// in view for 25 primitives, then touched).
    pub fn from_extent_topped(
        r: &Rig,
        g: &Grid,
        extent: CellBox,
        d: f64,
        top_row: f64,
    ) -> Option<Self> {
        if !(d.is_finite() && d > 0.0 && extent.is_valid() && top_row.is_finite()) {
            return None;
        }
        let (b, f) = (g.block as f64, r.focal_px);
        let (s, c) = r.tilt_rad.sin_cos();
        let z_cam = f * r.baseline_m / d;
        let xn = |x: f64| (g.margin_x as f64 + x * b - r.centre_x_px) / f;
        let yn = |y: f64| (g.margin_y as f64 + y * b - r.centre_y_px) / f;
        let (_, cy) = extent.centre();
        // The extent's columns are the silhouette's first and last over its rows in the image
        // (as [`Self::projected`] gives them): its edges at the centre row lie inward of them
        // where the tilted cameras lean the pole.
        let [x0, x1] = Lean::new(r, g, extent.y0, extent.y1, cy).upright(extent.x0, extent.x1);
        let cx = 0.5 * (x0 + x1);
        let ahead = z_cam * (c - yn(cy) * s);
        // The rays through the top and bottom rows meet the target's upright axis `ahead` away.
        let below = |y: f64| ahead * (s + yn(y) * c) / (c - yn(y) * s).max(1e-3);
        let y0 = extent.y0.min(top_row);
        let centre = if y0 < extent.y0 {
            below(0.5 * (y0 + extent.y1))
        } else {
            z_cam * (s + yn(cy) * c)
        };
        Some(Self {
            x: xn(cx) * z_cam,
            z: ahead,
            edges: [[xn(x0) * z_cam, ahead], [xn(x1) * z_cam, ahead]],
            top: below(y0),
            centre,
            bottom: below(extent.y1),
            sd: 0.5 * b * z_cam / f,
            view: unit([xn(cx) * z_cam, ahead]),
        })
    }

    /// The point after the camera stepped `[right, forward]` (m, in its previous pose's frame)
    /// and then turned so that the scene moved `turn` radians to the right: moved rigidly, its
    /// face and edges as they were placed.
    pub fn moved(self, [right, forward]: [f64; 2], turn: f64) -> Self {
        let (s, c) = turn.sin_cos();
        let point = |[x, z]: [f64; 2]| {
            let (x, z) = (x - right, z - forward);
            [x * c + z * s, z * c - x * s]
        };
        let [x, z] = point([self.x, self.z]);
        let range = x.hypot(z);
        let [vx, vz] = self.view;
        Self {
            x,
            z,
            edges: self.edges.map(point),
            sd: self.sd + STEP_DRIFT * right.hypot(forward) + TURN_DRIFT * turn.abs() * range,
            view: [vx * c + vz * s, vz * c - vx * s],
            ..self
        }
    }

    /// This point as the camera would see it from where it now stands: its face and edges
    /// placed again across the ray to its axis. The target is upright and round (the paper's
    /// pole), so what the camera sees of it depends on where the camera stands: its face,
    /// towards the camera, and its silhouette's edges across the ray. Its axis, half its width
    /// behind the face along the ray the face was placed along ([`Self::round`]), stands
    /// still, and [`Self::moved`] moves the face and edges rigidly around it, as they were
    /// seen from where the point was made: a robot that drove past the target and turned back
    /// (the right camera's bearing to it from −34° through −118° to −26°, paper-72 with seed
    /// 2's policy) had the edges nearly along the ray, the projection 0.7 cells wide against
    /// the target's 2.9, and the old face, now on the target's side 0.1 m off its axis, as its
    /// centre. Placed again, the face and the edges lie across the ray to the axis, at the
    /// offsets across the ray they had.
    pub fn placed_round(self) -> Self {
        let rigid = self;
        let Some((axis, across)) = rigid.round() else {
            return rigid;
        };
        let [ax, az] = axis;
        let range = ax.hypot(az);
        let radius = 0.5 * (across[0] + across[1]);
        if range <= radius + 1e-6 {
            return rigid;
        }
        // The unit ray to the axis, and the unit across it to the right.
        let (ux, uz) = (ax / range, az / range);
        let (nx, nz) = (uz, -ux);
        let (fx, fz) = (ax - radius * ux, az - radius * uz);
        Self {
            x: fx,
            z: fz,
            edges: [
                [fx - across[0] * nx, fz - across[0] * nz],
                [fx + across[1] * nx, fz + across[1] * nz],
            ],
            view: [ux, uz],
            ..rigid
        }
    }

    /// Its axis `[x, z]` and its edges' offsets across the ray it was placed along (left,
    /// right; m): the face pushed back along that ray by half the width its edges span across
    /// it. `None` with no width across the ray.
    fn round(&self) -> Option<([f64; 2], [f64; 2])> {
        let [ux, uz] = self.view;
        let (nx, nz) = (uz, -ux);
        let across = |[ex, ez]: [f64; 2]| (ex - self.x) * nx + (ez - self.z) * nz;
        let (left, right) = (-across(self.edges[0]), across(self.edges[1]));
        let radius = 0.5 * (left + right);
        (radius.is_finite() && radius > 0.0).then(|| {
            (
                [self.x + radius * ux, self.z + radius * uz],
                [left.max(0.0), right.max(0.0)],
            )
        })
    }

    /// Half its width (m).
    fn half_width(&self) -> f64 {
        let [[lx, lz], [rx, rz]] = self.edges;
        0.5 * (rx - lx).hypot(rz - lz)
    }

    /// Its bearing from the camera's heading (radians, positive to the right, in (−π, π]).
    pub fn bearing(&self) -> f64 {
        self.x.atan2(self.z)
    }

    /// The side towards which the shorter turn brings it back: the side its `x` points to
    /// (the oracle's rule, which flips once the target passes behind the robot).
    pub fn side(&self) -> Side {
        if self.bearing() < 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    }

    /// Its extent (cells) and disparity (px) in the image, while it lies in front of the camera
    /// (within [`FRONT_RAD`] of the heading): the exact projection of its width, and of its rows
    /// at its depth within the field of view (beside the image, at its range's depth at the
    /// image's edge); its columns are the silhouette's first and last over the rows it covers in
    /// the image, which the tilted cameras lean ([`Lean`]), as the oracle's span of the target's
    /// projection. Beyond, `None`.
    pub fn projected(&self, r: &Rig, g: &Grid) -> Option<(CellBox, f64)> {
        if self.z <= 0.0 || self.bearing().abs() >= FRONT_RAD {
            return None;
        }
        let (b, f) = (g.block as f64, r.focal_px);
        let (z_cam, _) = camera_yz(r, self.z, self.centre);
        if z_cam <= 1e-3 {
            return None;
        }
        let column = |[x, z]: [f64; 2]| {
            let (zc, _) = camera_yz(r, z, self.centre);
            (zc > 1e-3).then(|| (r.centre_x_px + f * x / zc - g.margin_x as f64) / b)
        };
        // The rows at the depth it has where it stands in the field of view, and beside the
        // image at the depth it re-enters with (its range at the image's edge): the exact rows
        // of a point beside the camera go to infinity as its depth along the axis goes to zero,
        // and a carried extent kept them (y0 −185 000 px on paper-10 after a full turn).
        let edge = (r.centre_x_px / f).atan();
        let ahead = self.z.max(self.x.hypot(self.z) * edge.cos());
        let row = |below: f64| {
            let (zc, yc) = camera_yz(r, ahead, below);
            (r.centre_y_px + f * yc / zc.max(1e-3) - g.margin_y as f64) / b
        };
        let (y0, y1) = (row(self.top), row(self.bottom));
        // The row of the edges' columns: the centre's (the edges stand at its depth).
        let (_, yc) = camera_yz(r, self.z, self.centre);
        let centre_row = (r.centre_y_px + f * yc / z_cam - g.margin_y as f64) / b;
        let [x0, x1] = Lean::new(r, g, y0, y1, centre_row)
            .hull(column(self.edges[0])?, column(self.edges[1])?);
        let e = CellBox { x0, y0, x1, y1 };
        e.is_valid().then(|| (e, f * r.baseline_m / z_cam))
    }

    /// Its extent beside or behind the camera: `rows` kept, the width at its range, placed at
    /// the column of its bearing clamped to [`FRONT_RAD`] (far outside the image on its side);
    /// with the disparity at its range.
    pub fn beyond(&self, r: &Rig, g: &Grid, rows: CellBox) -> (CellBox, f64) {
        let (b, f) = (g.block as f64, r.focal_px);
        let range = self.x.hypot(self.z).max(0.05);
        let a = self.bearing().clamp(-FRONT_RAD, FRONT_RAD);
        let centre = (r.centre_x_px + f * a.tan() - g.margin_x as f64) / b;
        let half = (self.half_width() * f / range / b).max(0.5);
        let e = CellBox {
            x0: centre - half,
            x1: centre + half,
            ..rows
        };
        (e, f * r.baseline_m / range)
    }

    /// Whether a region at disparity `d` (px) may be this point, expected at disparity
    /// `expected` (its projection's): their depths within [`DEPTH_SLACK`] plus one standard
    /// deviation of the point's position, as a ratio (a near obstacle taken for a far target
    /// is off by a factor, not by a fixed number of pixels). Without two positive disparities,
    /// true.
    pub fn admits_depth(&self, r: &Rig, expected: f64, d: f64) -> bool {
        if !(expected.is_finite() && expected > 0.0 && d.is_finite() && d > 0.0) {
            return true;
        }
        let depth = r.focal_px * r.baseline_m / expected;
        (d / expected).ln().abs() <= DEPTH_SLACK.ln_1p() + self.sd / depth
    }

    /// The position's uncertainty in cells at the image distance of a target with disparity
    /// `d` (px).
    pub fn sd_cells(&self, r: &Rig, g: &Grid, d: f64) -> f64 {
        let z_cam = r.focal_px * r.baseline_m / d.max(1e-3);
        self.sd * r.focal_px / z_cam / g.block as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::grid;

    fn seen() -> (Rig, Grid, CellBox, f64) {
        let e = CellBox {
            x0: 11.0,
            y0: 1.0,
            x1: 13.0,
            y1: 8.0,
        };
        (Rig::paper(), grid(), e, 20.0)
    }

    #[test]
    fn a_point_projects_back_to_where_it_was_seen() {
        let (r, g, e, d) = seen();
        let p = FloorPoint::from_extent(&r, &g, e, d).unwrap();
        let (back, db) = p.projected(&r, &g).unwrap();
        assert!((db - d).abs() < 1e-9, "{db}");
        for (a, b) in [
            (back.x0, e.x0),
            (back.x1, e.x1),
            (back.y0, e.y0),
            (back.y1, e.y1),
        ] {
            assert!((a - b).abs() < 1e-9, "{back:?} {e:?}");
        }
        assert!(p.x > 0.0 && p.z > 0.0 && p.top < p.centre && p.centre < p.bottom);
        assert_eq!(FloorPoint::from_extent(&r, &g, e, 0.0), None);
        assert_eq!(FloorPoint::from_extent(&r, &g, e, f64::NAN), None);
    }

    #[test]
    fn a_point_made_from_a_targets_bottom_cell_keeps_its_own_top() {
        // The target seen whole over rows 1..8 (disparity 20 at its centre row), and the same
        // target seen by its bottom cell alone (rows 7..8, the disparity of that row on its
        // axis): with its own top the second point stands where the first does, so it
        // projects over the target's rows at the target's disparity, not one cell tall at its
        // bottom's depth.
        let (r, g, e, d) = seen();
        let whole = FloorPoint::from_extent(&r, &g, e, d).unwrap();
        let (s, c) = r.tilt_rad.sin_cos();
        let yn = |y: f64| (g.margin_y as f64 + y * g.block as f64 - r.centre_y_px) / r.focal_px;
        let bottom = CellBox { y0: 7.0, ..e };
        let d_bottom = r.focal_px * r.baseline_m * (c - yn(7.5) * s) / whole.z;
        let alone = FloorPoint::from_extent(&r, &g, bottom, d_bottom).unwrap();
        let (low, d_low) = alone.projected(&r, &g).unwrap();
        assert!(low.y0 > 6.9 && d_low < 0.97 * d, "{low:?} {d_low}");
        let topped = FloorPoint::from_extent_topped(&r, &g, bottom, d_bottom, e.y0).unwrap();
        // (Its columns are the bottom cell's, which the lean moves: not compared.)
        for (a, b) in [
            (topped.z, whole.z),
            (topped.top, whole.top),
            (topped.centre, whole.centre),
            (topped.bottom, whole.bottom),
        ] {
            assert!((a - b).abs() < 1e-9, "{topped:?} {whole:?}");
        }
        let (back, db) = topped.projected(&r, &g).unwrap();
        assert!(
            (db - d).abs() < 1e-9 && (back.y0 - e.y0).abs() < 1e-9,
            "{back:?} {db}"
        );
        // A top lower than the extent's own changes nothing.
        assert_eq!(
            FloorPoint::from_extent_topped(&r, &g, e, d, 5.0),
            FloorPoint::from_extent(&r, &g, e, d)
        );
    }

    #[test]
    fn driving_past_a_target_keeps_its_side_and_a_full_turn_brings_it_back() {
        let (r, g, e, d) = seen();
        let p = FloorPoint::from_extent(&r, &g, e, d).unwrap();
        // Driving on past it: it ends behind on the right, its bearing beyond 90°.
        let mut q = p;
        for _ in 0..40 {
            q = q.moved([0.0, 0.1], 0.0);
        }
        assert!(q.z < 0.0 && q.bearing() > std::f64::consts::FRAC_PI_2);
        assert_eq!(q.side(), Side::Right);
        assert_eq!(q.projected(&r, &g), None);
        let (far, _) = q.beyond(&r, &g, e);
        assert!(far.x0 > g.cols as f64, "{far:?}");
        // A full turn in 24 steps returns it where it was; the uncertainty grew on the way.
        let mut t = p;
        for _ in 0..24 {
            t = t.moved([0.0, 0.0], std::f64::consts::TAU / 24.0);
        }
        assert!((t.x - p.x).abs() < 1e-9 && (t.z - p.z).abs() < 1e-9);
        assert!(t.sd > p.sd);
        // A turn that puts it just past the back flips the side (the shorter way back).
        let half = p.moved([0.0, 0.0], std::f64::consts::PI - p.bearing() + 0.05);
        assert_eq!(half.side(), Side::Left);
    }

    #[test]
    fn a_round_target_shows_its_face_and_width_from_where_the_robot_drove_to() {
        // A pole of radius 0.1 m, its axis 1.26 m left and 1.88 m ahead (paper-72's right
        // camera at its start, seed 2's policy), made into a point as `from_extent` makes one:
        // its face, and its silhouette's edges across the optical axis at the face's depth.
        // The robot drives 2.5 m on past it and turns 1.6 rad back to the left, which brings
        // it 1.4 m away at 24° to the left. Seen from there its face is another point of its
        // surface and its silhouette spans 2·asin(R / D); carried rigidly, the old face lies
        // 0.1 m to its side and the edges have turned past the ray.
        let radius = 0.1;
        let seen_from_here = |[ax, az]: [f64; 2]| {
            let d = ax.hypot(az);
            let (bearing, half) = (ax.atan2(az), (radius / d).asin());
            let face = [ax - radius * ax / d, az - radius * az / d];
            let z = face[1];
            FloorPoint {
                x: face[0],
                z,
                edges: [
                    [z * (bearing - half).tan(), z],
                    [z * (bearing + half).tan(), z],
                ],
                top: -0.5,
                centre: 0.0,
                bottom: 0.55,
                sd: 0.01,
                view: unit(face),
            }
        };
        let mut axis = [-1.262, 1.878];
        let mut p = seen_from_here(axis);
        let mut carry = |step: [f64; 2], turn: f64, axis: &mut [f64; 2]| {
            p = p.moved(step, turn);
            let (s, c) = turn.sin_cos();
            let (x, z) = (axis[0] - step[0], axis[1] - step[1]);
            *axis = [x * c + z * s, z * c - x * s];
        };
        for _ in 0..83 {
            carry([0.0, 0.03], 0.0, &mut axis);
        }
        for _ in 0..8 {
            carry([0.0, 0.0], 0.2, &mut axis);
        }
        let want = seen_from_here(axis);
        assert!(want.bearing() < -0.3 && want.bearing() > -0.5, "{want:?}");
        let span = |q: &FloorPoint| {
            let a = |[x, z]: [f64; 2]| x.atan2(z);
            (a(q.edges[0]), a(q.edges[1]))
        };
        // Moved rigidly: the old face 0.1 m off, the edges turned past the ray (the left one
        // now right of the right one).
        let (l, r) = span(&p);
        assert!((p.x - want.x).hypot(p.z - want.z) > 0.08, "{p:?}");
        assert!(r < l, "{:?}", (l, r));
        // Placed again from here (after the moves, or after each: the axis is the same).
        let placed = p.placed_round();
        assert_eq!(placed.sd, p.sd);
        assert!(
            (placed.x - want.x).hypot(placed.z - want.z) < 0.01,
            "face {placed:?} against {want:?}"
        );
        let ((l, r), (wl, wr)) = (span(&placed), span(&want));
        assert!(
            (l - wl).abs() < 0.01 && (r - wr).abs() < 0.01,
            "edges {:?} against {:?}",
            (l, r),
            (wl, wr)
        );
    }

    #[test]
    fn a_point_beside_the_camera_keeps_the_rows_of_its_range() {
        // Seen 1.9 m ahead, then turned until it lies 83° to the right: its depth along the
        // optical axis is 0.2 m there, and the exact rows of its top 0.5 m above the cameras
        // would lie 45 cells above the image. It re-enters with the rows of its range.
        let (r, g, e, d) = seen();
        let p = FloorPoint::from_extent(&r, &g, e, d).unwrap();
        let beside = p.moved([0.0, 0.0], 1.45 - p.bearing());
        assert!(beside.z < 0.25 * p.z, "{beside:?}");
        let (b, _) = beside.projected(&r, &g).unwrap();
        assert!(b.x0 > g.cols as f64, "{b:?}");
        // At the image's edge (30°) the range's depth is 0.87 of it: rows within 15 % of the
        // centre row's offsets.
        for (row, was) in [(b.y0, e.y0), (b.y1, e.y1)] {
            let cy = (r.centre_y_px - g.margin_y as f64) / g.block as f64;
            assert!(
                (row - cy).abs() <= 1.2 * (was - cy).abs() + 0.5,
                "{b:?} {e:?}"
            );
        }
    }

    #[test]
    fn a_point_at_the_images_side_spans_the_silhouette_its_lean_gives_it() {
        // A pole 0.24 m wide, 1.15 m tall on the floor (its top 0.5 m above the cameras, its
        // bottom 0.55 m below), 2 m away at 28° to the right of the tilted cameras: its outline
        // leans outward at the top and inward at the bottom, so its first and last column over
        // its rows lie ~5 px outside its centre row's (the oracle's span is over all rows).
        let r = Rig::paper();
        let g = Grid {
            margin_y: 40,
            ..grid()
        };
        let (s, c) = r.tilt_rad.sin_cos();
        let column = |x: f64, z: f64, below: f64| {
            (r.centre_x_px + r.focal_px * x / (z * c + below * s)) / g.block as f64
        };
        let (range, bearing, hw) = (2.0, 28f64.to_radians(), 0.12);
        let (x, z) = (range * bearing.sin(), range * bearing.cos());
        // The edges across the ray, as a round pole's silhouette.
        let edges = [
            [x - hw * z / range, z + hw * x / range],
            [x + hw * z / range, z - hw * x / range],
        ];
        let p = FloorPoint {
            x,
            z,
            edges,
            top: -0.5,
            centre: 0.0,
            bottom: 0.55,
            sd: 0.01,
            view: unit([x, z]),
        };
        let (e, _) = p.projected(&r, &g).unwrap();
        let cols = |[ex, ez]: [f64; 2]| [column(ex, ez, -0.5), column(ex, ez, 0.55)];
        let [l, rr] = [cols(edges[0]), cols(edges[1])];
        let (first, last) = (l[0].min(l[1]), rr[0].max(rr[1]));
        assert!((e.x0 - first).abs() < 0.03, "{} {first}", e.x0);
        assert!((e.x1 - last).abs() < 0.03, "{} {last}", e.x1);
        // The centre row's columns are well inside.
        let (mid0, mid1) = (
            column(edges[0][0], edges[0][1], 0.0),
            column(edges[1][0], edges[1][1], 0.0),
        );
        assert!(
            mid0 - e.x0 > 0.25 && e.x1 - mid1 > 0.25,
            "{e:?} {mid0} {mid1}"
        );
    }
}
