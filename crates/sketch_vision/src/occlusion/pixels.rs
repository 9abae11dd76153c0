//! How much of the target's extent shows the target, judged pixel by pixel from the images.
//!
//! The cell judgment ([`crate::occlusion`]) sees a pole 20–30 px wide in one or two 16-px
//! cells. When part of it is hidden, or it stands at the image's edge, the cells that hold its
//! visible part also hold the occluder or the background, so their stereo match fails and the
//! cells say "completely occluded" although the target is in plain view. The images still show
//! it: a textured pixel of the visible target matches the other image at the target's own
//! disparity (a 5×5 window's mean absolute difference far below the window's own texture),
//! while a textured pixel of an occluder does not. The floor and the background are plain, so
//! a pixel without texture is neither. [`PixelVisibility::refine`] uses the counts to correct
//! the cells' verdict where they are too coarse.
//!
//! With the cameras tilted down, an upright target's disparity is not one number: it falls
//! linearly towards the row where the images of vertical lines meet (below the image),
//! `d(y) = d · (v − y) / (v − y_mid)` with `d` at the middle row `y_mid` of the box's in-image
//! part. Over a 160-px tall target at 24 px that is 2 px, more than the ±6 % band the pixels
//! are compared in: without it the top of a target showing above a low box failed to match
//! and was counted hidden (the oracle 15–22 % visible, the pixels 2 %: completely occluded).

use crate::matching::image::GrayImage;
use crate::matching::stereo::Reference;
use crate::occlusion::columns::OWN_BAND;
use crate::status::Appearance;

/// Half-size (px) of the square window compared at each judged pixel.
pub(super) const RADIUS: i64 = 2;
/// Every this many rows and columns of the box a pixel is judged (the counts are ratios).
const STEP: usize = 2;
/// A pixel is textured when the window's mean absolute deviation from its mean exceeds this
/// (grey levels; the renderer's noise on the plain floor stays below it).
pub(super) const TEXTURE_MIN: f64 = 6.0;
/// A textured pixel shows the target when its best mean absolute difference within the
/// target's disparity band is below this fraction of its texture.
const MATCH_MAX: f64 = 0.4;
/// It shows something else (hides the target) when that difference is above this fraction.
const MISMATCH_MIN: f64 = 1.0;

/// Above this pixel-visible fraction a target the cells call completely occluded is seen.
const SEEN_MIN: f64 = 0.03;
/// ... and that many pixels at least show it.
const SEEN_MIN_PIXELS: u32 = 4;
/// Such a target is not occluded from this fraction on, else partly occluded.
const NO_OCCLUSION_MIN: f64 = 0.7;
/// Below this fraction a target the cells call not occluded is partly occluded.
const PARTIAL_MAX: f64 = 0.5;
/// A partial verdict from the pixels needs the hidden pixels this far (a fraction of the box's
/// width or height) from the visible ones.
const APART: f64 = 0.35;
/// A nearer region whose columns come within this many cells of both of the target's edges
/// (or reach past them) spans the target ([`PixelVisibility::refine`]).
const SPAN_SLACK_CELLS: f64 = 1.0;

/// Where to look: a box of the template image and the target's disparity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelQuery {
    /// Which image holds the templates (the other is searched).
    pub reference: Reference,
    /// The box `[x0, y0, x1, y1)` in pixels; clipped to the image.
    pub rect: [f64; 4],
    /// The target's disparity (px), at the middle row of the box's in-image part.
    pub disparity_px: f64,
    /// The row (px) where the images of vertical lines meet ([`crate::rig::Rig::vanishing_row_px`]),
    /// below the image for cameras tilted down: the disparity along an upright target falls
    /// linearly towards it (see the module text). `None`: the same disparity in every row.
    pub vanishing_row_px: Option<f64>,
}

impl PixelQuery {
    /// The target's disparity (px) in image row `y` (see [`Self::vanishing_row_px`]); the query's
    /// own where the vanishing row is not below `y` and the middle row `y_mid`.
    fn disparity_at(&self, y: f64, y_mid: f64) -> f64 {
        match self.vanishing_row_px {
            Some(v) if v.is_finite() && v > y && v > y_mid => {
                self.disparity_px * (v - y) / (v - y_mid)
            }
            _ => self.disparity_px,
        }
    }
}

/// The counts of judged pixels in the box (every second row and column).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelVisibility {
    /// Textured pixels that match at the target's disparity.
    pub visible: u32,
    /// Textured pixels that do not.
    pub hidden: u32,
    /// Mean column and row (px) of the visible pixels (NaN when none).
    pub visible_at: [f64; 2],
    /// Mean column and row (px) of the hidden pixels (NaN when none).
    pub hidden_at: [f64; 2],
    /// Width and height (px) of the judged part of the box.
    pub size: [f64; 2],
}

impl PixelVisibility {
    /// `visible / (visible + hidden)`, or `None` when no textured pixel was judged.
    pub fn fraction(&self) -> Option<f64> {
        let n = self.visible + self.hidden;
        (n > 0).then(|| f64::from(self.visible) / f64::from(n))
    }

    /// Whether the hidden pixels lie apart from the visible ones, on one side or below them
    /// (their means at least 0.35 of the box's width or height apart), as an occluder's
    /// do; the target's own failed matches lie scattered among its visible pixels.
    pub fn hidden_apart(&self) -> bool {
        let [vx, vy] = self.visible_at;
        let [hx, hy] = self.hidden_at;
        let [w, h] = self.size;
        ((hx - vx).abs() / w).max((hy - vy).abs() / h) >= APART
    }

    /// The appearance after the pixels' evidence: a target the cells call completely occluded
    /// is seen when enough pixels show it (not occluded, or, when the hidden pixels lie apart
    /// from the visible ones ([`Self::hidden_apart`]), occluded on the side the occluder's
    /// reach gives, or without one the cells' hidden counts, else on the side where the hidden
    /// pixels lie); a target the cells call not
    /// occluded is partly occluded when most of its textured pixels do not show it and those
    /// lie apart. Partial verdicts of the cells stand: their side comes from the leaning
    /// extent, which the pixel means cannot see.
    ///
    /// `reach` is the cells' [`OcclusionResult::occluder_reach`](super::OcclusionResult):
    /// a nearer region that spans the target's columns (within a cell of both edges, or past
    /// them) while the pixels see part of the target but not most of it hides a strip across
    /// the whole target — a low obstacle in front of a far, thin pole, whose every cell mixes
    /// the two, and whose hidden pixels are the obstacle's own texture spread over the box, not
    /// apart — so the target is partly occluded, on the side the obstacle reaches farther (the
    /// oracle's rule), not seen whole.
    pub fn refine(
        &self,
        cells: Appearance,
        hidden_left: f64,
        hidden_right: f64,
        reach: Option<[f64; 2]>,
    ) -> Appearance {
        let Some(f) = self.fraction() else {
            return cells;
        };
        let spanning = reach.filter(|r| r.iter().all(|&x| x >= -SPAN_SLACK_CELLS));
        // The occluder's reach where the cells measured one (the oracle's rule; it is negative
        // where the occluder stops short of an edge, so its sum says nothing), else the hidden
        // cells' counts, else where the hidden pixels lie.
        let side = || {
            let right = match reach {
                Some([l, r]) => r > l,
                None if hidden_left + hidden_right > 0.0 => hidden_right > hidden_left,
                None => self.hidden_at[0] > self.visible_at[0],
            };
            if right {
                Appearance::RightOccluded
            } else {
                Appearance::LeftOccluded
            }
        };
        match cells {
            Appearance::CompletelyOccluded if f > SEEN_MIN && self.visible >= SEEN_MIN_PIXELS => {
                if f >= NO_OCCLUSION_MIN {
                    Appearance::NoOcclusion
                } else if let Some([l, r]) = spanning {
                    if r > l {
                        Appearance::RightOccluded
                    } else {
                        Appearance::LeftOccluded
                    }
                } else if !self.hidden_apart() {
                    Appearance::NoOcclusion
                } else {
                    side()
                }
            }
            Appearance::NoOcclusion
                if f < PARTIAL_MAX
                    && self.hidden > 0
                    && self.visible > 0
                    && self.hidden_apart() =>
            {
                side()
            }
            other => other,
        }
    }
}

/// Judges the pixels of the query's box (see the module text); `None` when the box holds no
/// pixel whose window fits in both images (in the other one at the target's disparity), or the
/// disparity is not finite.
pub fn pixel_visibility(
    tmpl: &GrayImage<'_>,
    search: &GrayImage<'_>,
    q: &PixelQuery,
) -> Option<PixelVisibility> {
    let (w, h) = (tmpl.width() as i64, tmpl.height() as i64);
    if !q.disparity_px.is_finite() || search.width() != tmpl.width() {
        return None;
    }
    let [x0, y0, x1, y1] = q.rect;
    if [x0, y0, x1, y1].iter().any(|v| !v.is_finite()) {
        return None;
    }
    let sign = match q.reference {
        Reference::Left => -1,
        Reference::Right => 1,
    };
    let [_, ry0, _, ry1] = q.rect;
    let y_mid = (ry0.max(0.0) + ry1.min(h as f64)) * 0.5;
    let y0 = (ry0.floor() as i64).max(RADIUS);
    let y1 = (ry1.ceil() as i64).min(h - RADIUS);
    if y0 >= y1 {
        return None;
    }
    // Each judged row's disparity and band (monotone in the row: the first and last rows bound
    // them all).
    let row_disparity = |y: i64| {
        let d = q.disparity_at(y as f64, y_mid).round() as i64;
        (d, (OWN_BAND * d as f64).round().max(0.0) as i64)
    };
    let (first, last) = (row_disparity(y0), row_disparity(y1 - 1));
    let d_max = first.0.max(last.0);
    let (k_lo, k_hi) = (
        (first.0 - first.1).min(last.0 - last.1),
        (first.0 + first.1).max(last.0 + last.1),
    );
    // Judged pixels: their window must lie in the template image, and in the search image at
    // the target's disparity. A pixel of the band along the edge without stereo partners (the
    // left image's first d columns, the right image's last d, with d its largest over the rows)
    // is no evidence: compared only at the smaller disparities that still fit, the target's own
    // texture there fails and would be counted hidden. (Where only part of the target's band
    // fits, the rest is searched: a tall near pole's disparity drifts along its height.)
    let x0 = (x0.floor() as i64).max(RADIUS).max(RADIUS - sign * d_max);
    let x1 = (x1.ceil() as i64)
        .min(w - RADIUS)
        .min(w - RADIUS - sign * d_max);
    if x0 >= x1 {
        return None;
    }
    // The padded box the windows cover, and its summed-area tables.
    let (px0, px1, py0, py1) = (x0 - RADIUS, x1 + RADIUS, y0 - RADIUS, y1 + RADIUS);
    let (bw, bh) = ((px1 - px0) as usize, (py1 - py0) as usize);
    let (t, s) = (tmpl.data(), search.data());
    let wu = w as usize;
    let side = (2 * RADIUS + 1) as usize;
    let area = (side * side) as u32;
    let row = bw + 1;
    let window_sum = |sat: &[u32], x: usize, y: usize| {
        // The window whose top-left is (x, y) in padded-box coordinates.
        sat[(y + side) * row + x + side] + sat[y * row + x]
            - sat[y * row + x + side]
            - sat[(y + side) * row + x]
    };
    // The judged rows whose band holds each disparity: one run of rows (the bands move
    // monotonically with the row), so each disparity's table covers only those rows' windows.
    let judged_rows: Vec<(i64, (i64, i64))> = (y0..y1)
        .step_by(STEP)
        .map(|y| (y, row_disparity(y)))
        .collect();
    let mut best: Vec<Option<u32>> = vec![None; bw * bh];
    let mut sat = vec![0u32; row * (bh + 1)];
    let mut diff = vec![0u32; bw];
    for dk in k_lo..=k_hi {
        let rows: Vec<i64> = judged_rows
            .iter()
            .filter(|(_, (d, band))| (dk - d).abs() <= *band)
            .map(|(y, _)| *y)
            .collect();
        let (Some(&ya), Some(&yb)) = (rows.first(), rows.last()) else {
            continue;
        };
        let shift = sign * dk;
        // Judged columns whose searched window lies in the search image.
        let (lo, hi) = ((RADIUS - shift).max(x0), (w - RADIUS - shift).min(x1));
        if lo >= hi {
            continue;
        }
        // Padded-box columns whose searched pixel exists: [a, z).
        let (a, z) = ((-shift).max(px0), (w - shift).min(px1));
        // Padded-box rows of those windows: the table starts (zero) at the first one's top.
        let (ra, rb) = ((ya - y0) as usize, (yb - y0) as usize + side);
        sat[ra * row..(ra + 1) * row].fill(0);
        for yy in ra..rb {
            let y = (py0 + yy as i64) as usize * wu;
            diff.fill(0);
            if a < z {
                let tr = &t[y + a as usize..y + z as usize];
                let sr = &s[y + (a + shift) as usize..y + (z + shift) as usize];
                for ((out, &p), &q) in diff[(a - px0) as usize..].iter_mut().zip(tr).zip(sr) {
                    *out = u32::from(p.abs_diff(q));
                }
            }
            let (above, here) = sat.split_at_mut((yy + 1) * row);
            let above = &above[yy * row..];
            let mut run = 0u32;
            for ((out, &up), &dv) in here[1..row].iter_mut().zip(&above[1..row]).zip(&diff) {
                run += dv;
                *out = up + run;
            }
        }
        for &y in &rows {
            for x in (x0..x1).step_by(STEP).filter(|x| (lo..hi).contains(x)) {
                let (xx, yy) = ((x - x0) as usize, (y - y0) as usize);
                let v = window_sum(&sat, xx, yy);
                let cell = &mut best[yy * bw + xx];
                *cell = Some(cell.map_or(v, |b| b.min(v)));
            }
        }
    }
    let mut out = PixelVisibility {
        visible: 0,
        hidden: 0,
        visible_at: [0.0; 2],
        hidden_at: [0.0; 2],
        size: [(x1 - x0) as f64, (y1 - y0) as f64],
    };
    for y in (y0..y1).step_by(STEP) {
        for x in (x0..x1).step_by(STEP) {
            let Some(cost) = best[(y - y0) as usize * bw + (x - x0) as usize] else {
                continue;
            };
            // The window's rows, and its mean absolute deviation times area² (integers).
            let rows = (y - RADIUS..=y + RADIUS).map(|v| {
                let i = v as usize * wu + (x - RADIUS) as usize;
                &t[i..i + side]
            });
            let sum: u32 = rows.clone().flatten().map(|&p| u32::from(p)).sum();
            let dev: u32 = rows
                .flatten()
                .map(|&p| (u32::from(p) * area).abs_diff(sum))
                .sum();
            let texture = f64::from(dev) / f64::from(area * area);
            if texture <= TEXTURE_MIN {
                continue;
            }
            let mean_diff = f64::from(cost) / f64::from(area);
            if mean_diff < MATCH_MAX * texture {
                out.visible += 1;
                out.visible_at[0] += x as f64;
                out.visible_at[1] += y as f64;
            } else if mean_diff > MISMATCH_MIN * texture {
                out.hidden += 1;
                out.hidden_at[0] += x as f64;
                out.hidden_at[1] += y as f64;
            }
        }
    }
    for v in out.visible_at.iter_mut() {
        *v /= f64::from(out.visible);
    }
    for v in out.hidden_at.iter_mut() {
        *v /= f64::from(out.hidden);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 128;
    const H: usize = 64;

    use crate::test_support::texture as noise;

    /// A textured pole over columns `[40, 70)` of the left image at disparity 10, in front of a
    /// plain background; columns `[a, 70)` of it are covered by a textured occluder at
    /// disparity 14 (none when `a >= 70`).
    fn pair(a: i64) -> (Vec<u8>, Vec<u8>) {
        let mut l = vec![120u8; W * H];
        let mut r = vec![120u8; W * H];
        // World texture coordinates: the pole's by its right-image column, the occluder's by
        // its own, so both images sample the same surfaces.
        for y in 0..H as i64 {
            for x in 0..W as i64 {
                let i = y as usize * W + x as usize;
                if (a..70).contains(&x) {
                    l[i] = noise(x - 14 + 9000, y);
                } else if (40..70).contains(&x) {
                    l[i] = noise(x - 10, y);
                }
                // Right image: the pole at x + 10 in the left, the occluder at x + 14.
                let (xl_pole, xl_occ) = (x + 10, x + 14);
                if (a..70).contains(&xl_occ) {
                    r[i] = noise(x + 9000, y);
                } else if (40..70).contains(&xl_pole) {
                    r[i] = noise(x, y);
                }
            }
        }
        (l, r)
    }

    /// The pole's box judged in a pair of images.
    fn judge_pair(l: &[u8], r: &[u8]) -> PixelVisibility {
        let (li, ri) = (
            GrayImage::new("left", l, W, H).unwrap(),
            GrayImage::new("right", r, W, H).unwrap(),
        );
        let q = PixelQuery {
            reference: Reference::Left,
            rect: [40.0, 8.0, 70.0, 56.0],
            disparity_px: 10.0,
            vanishing_row_px: None,
        };
        pixel_visibility(&li, &ri, &q).unwrap()
    }

    fn judge(a: i64) -> PixelVisibility {
        let (l, r) = pair(a);
        judge_pair(&l, &r)
    }

    /// The plain pole with every other 3-px band of it in the right image showing other
    /// texture: half its pixels fail, scattered across the whole pole.
    fn striped() -> PixelVisibility {
        let (l, mut r) = pair(70);
        for y in 0..H {
            for x in 30..60 {
                if (x / 3) % 2 == 0 {
                    r[y * W + x] = noise(x as i64 + 5000, y as i64);
                }
            }
        }
        judge_pair(&l, &r)
    }

    #[test]
    fn a_plain_view_of_the_target_is_all_visible() {
        let p = judge(70);
        assert!(p.visible > 100, "{p:?}");
        assert!(p.fraction().unwrap() > 0.95, "{p:?}");
    }

    #[test]
    fn an_occluded_right_half_is_hidden_on_the_right() {
        let p = judge(55);
        let f = p.fraction().unwrap();
        assert!((0.35..0.65).contains(&f), "{p:?}");
        assert!(p.hidden_at[0] > p.visible_at[0], "{p:?}");
        assert!(p.hidden_apart(), "{p:?}");
        // The cells call it completely occluded (too coarse): the pixels see its left half.
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, 0.0, 0.0, None),
            Appearance::RightOccluded
        );
        // The cells' side, when they have hidden cells, is kept.
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, 2.0, 1.0, None),
            Appearance::LeftOccluded
        );
    }

    #[test]
    fn failed_matches_scattered_over_the_target_are_no_occlusion() {
        // Half the pole's pixels fail, but across the whole pole, not on one side.
        let p = striped();
        let f = p.fraction().unwrap();
        assert!(
            f > SEEN_MIN && f < PARTIAL_MAX && p.visible >= SEEN_MIN_PIXELS,
            "{p:?}"
        );
        assert!(!p.hidden_apart(), "{p:?}");
        assert_eq!(
            p.refine(Appearance::NoOcclusion, 0.0, 0.0, None),
            Appearance::NoOcclusion
        );
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, 0.0, 0.0, None),
            Appearance::NoOcclusion
        );
    }

    #[test]
    fn a_nearer_region_spanning_the_target_makes_a_partial_occlusion_of_scattered_failures() {
        // Failures scattered over the pole (not apart), as a low obstacle's texture spread over
        // the box of a far, thin pole leaves them: with the cells' nearer region spanning the
        // pole's columns, it is partly occluded on the side that region reaches farther;
        // with one that stops short of an edge by more than a cell, it stays seen whole.
        let p = striped();
        assert!(
            !p.hidden_apart() && p.fraction().unwrap() < NO_OCCLUSION_MIN,
            "{p:?}"
        );
        let co = Appearance::CompletelyOccluded;
        assert_eq!(
            p.refine(co, 0.0, 0.0, Some([3.0, 0.4])),
            Appearance::LeftOccluded
        );
        assert_eq!(
            p.refine(co, 0.0, 0.0, Some([-0.5, 2.0])),
            Appearance::RightOccluded
        );
        assert_eq!(
            p.refine(co, 0.0, 0.0, Some([5.0, -1.5])),
            Appearance::NoOcclusion
        );
        // A plain view stays not occluded whatever the cells' reach.
        let seen = judge(70);
        assert_eq!(
            seen.refine(co, 0.0, 0.0, Some([3.0, 0.4])),
            Appearance::NoOcclusion
        );
    }

    #[test]
    fn a_fully_covered_target_stays_completely_occluded() {
        let p = judge(40);
        assert!(p.fraction().unwrap() < SEEN_MIN, "{p:?}");
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, 1.0, 1.0, None),
            Appearance::CompletelyOccluded
        );
    }

    #[test]
    fn a_target_the_cells_see_whole_is_called_occluded_only_when_the_pixels_say_so() {
        let seen = judge(70);
        assert_eq!(
            seen.refine(Appearance::NoOcclusion, 0.0, 0.0, None),
            Appearance::NoOcclusion
        );
        let mostly_hidden = judge(48);
        assert!(mostly_hidden.fraction().unwrap() < PARTIAL_MAX);
        assert_eq!(
            mostly_hidden.refine(Appearance::NoOcclusion, 0.0, 0.0, None),
            Appearance::RightOccluded
        );
        // Partial verdicts of the cells stand.
        assert_eq!(
            mostly_hidden.refine(Appearance::LeftOccluded, 0.0, 0.0, None),
            Appearance::LeftOccluded
        );
    }

    #[test]
    fn pixels_without_a_stereo_partner_at_the_targets_disparity_are_no_evidence() {
        // A textured pole over the left image's first 40 columns at disparity 30 (the right
        // image shows its last 10): its pixels left of column 30 have no partner there.
        // Compared only at the disparities that still fit, they failed and were counted
        // hidden; now they are not judged, and a box wholly in that band gives no evidence.
        let (mut l, mut r) = (vec![120u8; W * H], vec![120u8; W * H]);
        for y in 0..H as i64 {
            for x in 0..40 {
                l[y as usize * W + x as usize] = noise(x + 100, y);
                if x >= 30 {
                    r[y as usize * W + (x - 30) as usize] = noise(x + 100, y);
                }
            }
        }
        let (li, ri) = (
            GrayImage::new("left", &l, W, H).unwrap(),
            GrayImage::new("right", &r, W, H).unwrap(),
        );
        let q = |x1: f64| PixelQuery {
            reference: Reference::Left,
            rect: [0.0, 8.0, x1, 56.0],
            disparity_px: 30.0,
            vanishing_row_px: None,
        };
        let p = pixel_visibility(&li, &ri, &q(40.0)).unwrap();
        assert!(p.visible > 20 && p.hidden == 0, "{p:?}");
        assert_eq!(pixel_visibility(&li, &ri, &q(31.0)), None);
        // The right image as the template: its partners lie right of it, and the band is
        // along its right edge, which the pole's box does not reach.
        let q = PixelQuery {
            reference: Reference::Right,
            rect: [0.0, 8.0, 10.0, 56.0],
            disparity_px: 30.0,
            vanishing_row_px: None,
        };
        let p = pixel_visibility(&ri, &li, &q).unwrap();
        assert!(p.visible > 0 && p.hidden == 0, "{p:?}");
    }

    #[test]
    fn the_side_comes_from_the_occluders_reach_where_it_stops_short_of_an_edge() {
        // The right half hidden, but the cells' occluder reaches 0 cells past the target's left
        // edge and stops 1.7 cells short of its right edge: the oracle's rule says left. The
        // sum of the two is negative, which once sent the side to the pixels' means (right).
        let p = judge(55);
        assert!(p.hidden_apart(), "{p:?}");
        let reach = Some([0.0, -1.7]);
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, 0.0, -1.7, reach),
            Appearance::LeftOccluded
        );
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, -1.7, 0.0, Some([-1.7, 0.0])),
            Appearance::RightOccluded
        );
    }

    #[test]
    fn each_row_is_compared_at_its_own_disparity_under_tilted_cameras() {
        // A pole over columns [40, 70) of the left image whose disparity falls linearly towards
        // the row 96 where vertical lines meet (cameras tilted down): 20 px at the box's middle
        // row 32, 27.5 at its top, 12.5 at its bottom, far outside the ±6 % band around 20.
        let v = 96.0;
        let d = |y: i64| (20.0 * (v - y as f64) / (v - 32.0)).round() as i64;
        let mut l = vec![120u8; W * H];
        let mut r = vec![120u8; W * H];
        for y in 0..H as i64 {
            for x in 0..W as i64 {
                let i = y as usize * W + x as usize;
                if (40..70).contains(&x) {
                    l[i] = noise(x - d(y), y);
                }
                if (40..70).contains(&(x + d(y))) {
                    r[i] = noise(x, y);
                }
            }
        }
        let (li, ri) = (
            GrayImage::new("left", &l, W, H).unwrap(),
            GrayImage::new("right", &r, W, H).unwrap(),
        );
        let q = PixelQuery {
            reference: Reference::Left,
            rect: [40.0, 8.0, 70.0, 56.0],
            disparity_px: 20.0,
            vanishing_row_px: Some(v),
        };
        let p = pixel_visibility(&li, &ri, &q).unwrap();
        assert!(p.visible > 100 && p.fraction().unwrap() > 0.95, "{p:?}");
        // At one disparity for every row only the rows near the middle match.
        let flat = PixelQuery {
            vanishing_row_px: None,
            ..q
        };
        let p = pixel_visibility(&li, &ri, &flat).unwrap();
        assert!(p.fraction().unwrap() < 0.5, "{p:?}");
        // A vanishing row above the box (not a tilt down) is ignored.
        let above = PixelQuery {
            vanishing_row_px: Some(-10.0),
            ..q
        };
        assert_eq!(pixel_visibility(&li, &ri, &above), Some(p));
    }

    #[test]
    fn a_plain_box_or_a_bad_query_gives_no_evidence() {
        let l = vec![120u8; W * H];
        let li = GrayImage::new("left", &l, W, H).unwrap();
        let q = PixelQuery {
            reference: Reference::Left,
            rect: [40.0, 8.0, 70.0, 56.0],
            disparity_px: 10.0,
            vanishing_row_px: None,
        };
        let p = pixel_visibility(&li, &li, &q).unwrap();
        assert_eq!((p.visible, p.hidden, p.fraction()), (0, 0, None));
        assert_eq!(
            p.refine(Appearance::CompletelyOccluded, 0.0, 0.0, None),
            Appearance::CompletelyOccluded
        );
        let nan = PixelQuery {
            disparity_px: f64::NAN,
            ..q
        };
        assert!(pixel_visibility(&li, &li, &nan).is_none());
        let outside = PixelQuery {
            rect: [200.0, 8.0, 260.0, 56.0],
            ..q
        };
        assert!(pixel_visibility(&li, &li, &outside).is_none());
    }
}
