//! The image columns a vertical prism spans: the oracle's exact target and obstacle spans.
//!
//! The part of the prism in front of the camera and between the image's top and bottom rows
//! is the prism cut by three half-spaces of the camera frame. Its leftmost and rightmost
//! columns are those of its vertices (a column `u = u0 + f x / z` is a linear-fractional
//! function, extreme at a vertex of a convex cut, and a non-convex footprint spans its hull's
//! columns), and the cut's vertices all lie on the prism's faces cut one plane at a time, so
//! each face polygon is clipped (Sutherland–Hodgman) and the columns are read off what is
//! left. This replaced a numpy version with the same result that cost a third of a training's
//! CPU time (small-array overhead on every frame with the target in view).

/// What the projection needs of one camera of the rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnCamera {
    /// Focal length (px).
    pub focal: f64,
    /// Principal point (continuous px).
    pub u0: f64,
    /// Principal point row (continuous px).
    pub v0: f64,
    /// Image width (px): the spans are clipped to `[0, width]`.
    pub width: f64,
    /// Image height (px): the top and bottom rows bound the cut.
    pub height: f64,
    /// Downward tilt of the optical axis (radians).
    pub tilt: f64,
    /// Height of the optical centre above the floor (m).
    pub mount_height: f64,
    /// Nearest camera depth (m) kept: points closer are behind the image plane for our purpose.
    pub near: f64,
}

/// The camera's pose in the top view: optical centre and unit forward direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnPose {
    /// Optical centre (m).
    pub origin: [f64; 2],
    /// Unit forward direction.
    pub forward: [f64; 2],
}

type Point = [f64; 3];

fn side(p: &Point, plane: &(Point, f64)) -> f64 {
    let (n, offset) = plane;
    p[0] * n[0] + p[1] * n[1] + p[2] * n[2] - offset
}

/// `poly` cut to the half-space `n·p >= offset`, into `out` (cleared first).
fn clip(poly: &[Point], plane: &(Point, f64), out: &mut Vec<Point>) {
    out.clear();
    let n = poly.len();
    for i in 0..n {
        let a = poly[i];
        let b = poly[(i + 1) % n];
        let (sa, sb) = (side(&a, plane), side(&b, plane));
        if sa >= 0.0 {
            out.push(a);
        }
        if (sa >= 0.0) != (sb >= 0.0) {
            // From the inside point towards the outside one, as the numpy version computes it.
            let (p, q, sp, sq) = if sa >= 0.0 {
                (a, b, sa, sb)
            } else {
                (b, a, sb, sa)
            };
            let t = sp / (sp - sq);
            out.push([
                p[0] + t * (q[0] - p[0]),
                p[1] + t * (q[1] - p[1]),
                p[2] + t * (q[2] - p[2]),
            ]);
        }
    }
}

/// First and last column (continuous px, clipped to the image width) of the in-image part of
/// the vertical prism over `corners` (top view, m; any order around the footprint, repeated
/// corners allowed) from the floor up to `prism_height`; `None` when no part of it is in view.
pub fn prism_columns(
    corners: &[[f64; 2]],
    prism_height: f64,
    pose: &ColumnPose,
    cam: &ColumnCamera,
) -> Option<(f64, f64)> {
    if corners.is_empty() {
        return None;
    }
    let (sin_t, cos_t) = cam.tilt.sin_cos();
    let [fx, fy] = pose.forward;
    let [ox, oy] = pose.origin;
    // Camera frame: x right, y down, z forward (the numpy version's formulas).
    let point = |c: &[f64; 2], z_world: f64| -> Point {
        let (rx, ry) = (c[0] - ox, c[1] - oy);
        let fwd = rx * fx + ry * fy;
        let up = z_world - cam.mount_height;
        [
            rx * fy - ry * fx,
            -(sin_t * fwd + cos_t * up),
            cos_t * fwd - sin_t * up,
        ]
    };
    let bottom: Vec<Point> = corners.iter().map(|c| point(c, 0.0)).collect();
    let top: Vec<Point> = corners.iter().map(|c| point(c, prism_height)).collect();
    // In front of the camera, below the image's top row, above its bottom row.
    let planes: [(Point, f64); 3] = [
        ([0.0, 0.0, 1.0], cam.near),
        ([0.0, cam.focal, cam.v0], 0.0),
        ([0.0, -cam.focal, cam.height - cam.v0], 0.0),
    ];
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    let mut take = |pts: &[Point]| {
        for p in pts {
            let u = cam.u0 + cam.focal * p[0] / p[2];
            lo = lo.min(u);
            hi = hi.max(u);
        }
    };
    let all_inside = bottom
        .iter()
        .chain(&top)
        .all(|p| planes.iter().all(|plane| side(p, plane) >= 0.0));
    if all_inside {
        take(&bottom);
        take(&top);
    } else {
        let n = corners.len();
        let (mut face, mut cut) = (Vec::with_capacity(2 * n + 6), Vec::with_capacity(2 * n + 6));
        let mut clip_face = |polygon: &[Point], take: &mut dyn FnMut(&[Point])| {
            face.clear();
            face.extend_from_slice(polygon);
            for plane in &planes {
                clip(&face, plane, &mut cut);
                std::mem::swap(&mut face, &mut cut);
                if face.is_empty() {
                    return;
                }
            }
            take(&face);
        };
        clip_face(&bottom, &mut take);
        clip_face(&top, &mut take);
        for i in 0..n {
            let j = (i + 1) % n;
            clip_face(&[bottom[i], bottom[j], top[j], top[i]], &mut take);
        }
    }
    if lo > hi {
        return None;
    }
    let (lo, hi) = (lo.max(0.0), hi.min(cam.width));
    (lo < hi).then_some((lo, hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera() -> ColumnCamera {
        ColumnCamera {
            focal: 221.7,
            u0: 128.0,
            v0: 120.0,
            width: 256.0,
            height: 240.0,
            tilt: 10f64.to_radians(),
            mount_height: 0.6,
            near: 0.01,
        }
    }

    fn square(cx: f64, cy: f64, half: f64) -> Vec<[f64; 2]> {
        vec![
            [cx - half, cy - half],
            [cx + half, cy - half],
            [cx + half, cy + half],
            [cx - half, cy + half],
        ]
    }

    const AHEAD: ColumnPose = ColumnPose {
        origin: [0.0, 0.0],
        forward: [1.0, 0.0],
    };

    #[test]
    fn a_box_straight_ahead_is_centred_and_as_wide_as_its_projection() {
        let cam = camera();
        let (lo, hi) = prism_columns(&square(2.0, 0.0, 0.1), 1.0, &AHEAD, &cam).unwrap();
        assert!(((lo + hi) / 2.0 - cam.u0).abs() < 1e-9, "{lo} {hi}");
        // The nearest face (x = 1.9) sets the width: depth along the optical axis at the
        // image's bottom row is at most 1.9 / cos(tilt) of the way, so at least f*0.2/1.93.
        assert!(hi - lo > cam.focal * 0.2 / 1.93 && hi - lo < cam.focal * 0.2 / 1.8);
    }

    #[test]
    fn a_box_behind_the_camera_or_off_to_the_side_is_out_of_view() {
        let cam = camera();
        assert_eq!(
            prism_columns(&square(-2.0, 0.0, 0.1), 1.0, &AHEAD, &cam),
            None
        );
        assert_eq!(
            prism_columns(&square(0.5, 3.0, 0.1), 1.0, &AHEAD, &cam),
            None
        );
        assert_eq!(prism_columns(&[], 1.0, &AHEAD, &cam), None);
    }

    #[test]
    fn a_box_reaching_behind_the_camera_is_cut_at_the_near_plane_and_the_image_edge() {
        let cam = camera();
        // From 0.5 m behind to 2 m ahead, off to the left: its far end is in view, its near
        // end leaves through the left edge.
        let corners = [[-0.5, 0.3], [2.0, 0.3], [2.0, 0.5], [-0.5, 0.5]];
        let (lo, hi) = prism_columns(&corners, 1.0, &AHEAD, &cam).unwrap();
        assert_eq!(lo, 0.0);
        let far = cam.u0 - cam.focal * 0.3 / 2.0; // the far near-side corner's column, roughly
        assert!(
            hi > 0.0 && hi < cam.u0 && (hi - far).abs() < 15.0,
            "{hi} vs {far}"
        );
    }

    #[test]
    fn a_low_box_under_the_image_is_out_of_view_and_a_tall_one_is_cut_at_the_rows() {
        let cam = camera();
        // Right under the camera: below the bottom row (the view reaches the floor at ~1.4 m).
        assert_eq!(
            prism_columns(&square(0.3, 0.0, 0.05), 0.1, &AHEAD, &cam),
            None
        );
        // A wall-like slab 0.5 m ahead: wider than the image, clipped to it.
        let slab = [[0.5, -3.0], [0.6, -3.0], [0.6, 3.0], [0.5, 3.0]];
        assert_eq!(prism_columns(&slab, 2.0, &AHEAD, &cam), Some((0.0, 256.0)));
    }

    #[test]
    fn repeated_corners_change_nothing() {
        let cam = camera();
        let mut padded = square(1.5, 0.4, 0.2);
        padded.push(padded[0]);
        padded.push(padded[0]);
        let pose = ColumnPose {
            origin: [0.1, -0.2],
            forward: [0.8, 0.6],
        };
        assert_eq!(
            prism_columns(&padded, 0.7, &pose, &cam),
            prism_columns(&square(1.5, 0.4, 0.2), 0.7, &pose, &cam)
        );
    }
}
