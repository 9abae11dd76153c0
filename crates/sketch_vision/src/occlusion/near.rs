//! The target's columns out to its silhouette at near range.
//!
//! [`target_columns`] finds the run of columns that match at the target's disparity (within
//! its own band, ±6 %). Half a metre away an octagon's facets at the silhouette lie 20–25 %
//! deeper than its front, match no better there than anywhere, and the run stops short of
//! them, unevenly on the two sides (the facet turned towards the camera lies off its centre):
//! the run's midpoint was off the silhouette's by ±5–10 px in both images alike, where the
//! goal window is ~20 px wide. So the run is widened, one column at a time outward from each
//! end, over the columns that still show texture (a plain background or floor shows only
//! sensor noise in its rows) and do not match clearly better at a disparity outside the
//! target's flank range (another textured surface, nearer or farther, stops it).

use super::columns::{target_columns, ColumnQuery, OWN_BAND};
use crate::matching::image::GrayImage;
use crate::matching::stereo::Reference;

/// Rows `y` and `y + ROW_STEP` are compared for a column's texture, every `ROW_STEP` rows.
const ROW_STEP: usize = 2;
/// A column shows texture when its mean vertical difference exceeds the band's noise level by
/// this factor (noise: a low quantile over the searched columns outside the run; a plain
/// background's columns give 3.0–3.5 grey levels, the target's 5–35 with the simulator's
/// texture).
const TEXTURE_FACTOR: f64 = 1.5;
/// The noise level is this quantile of the searched columns outside the run.
const NOISE_QUANTILE: f64 = 0.2;
/// No widening when the noise level is above this (grey levels): no plain surface beside the
/// target to tell its flank from.
const NOISE_MAX: f64 = 8.0;
/// The flank's disparities: from this fraction of the target's up to its own band's top.
const FLANK_LOW: f64 = 0.6;
/// A column belongs to another surface when its best cost outside the flank range is below
/// this fraction of its best cost within it.
const OTHER_RATIO: f64 = 0.8;
/// Half-width (px) of the horizontal window over which a column's costs are summed.
const SMOOTH: i64 = 2;
/// Each end moves out by at most this fraction of the run's width, past the searched columns
/// too (the tracker's extent may lag the target by a cell or two, and the run with it).
const MAX_WIDEN: f64 = 0.75;

/// The target's columns `[first, last + 1)` in pixels: [`target_columns`]' run, widened at
/// each end to the target's silhouette (see the module text), within the image but not only
/// within `q.cols`. `None` as [`target_columns`].
pub fn silhouette_columns(
    tmpl: &GrayImage<'_>,
    search: &GrayImage<'_>,
    q: &ColumnQuery,
) -> Option<(f64, f64)> {
    let (a, z) = target_columns(tmpl, search, q)?;
    let (w, h) = (tmpl.width() as i64, tmpl.height());
    let (y0, y1) = (q.rows.0.min(h), q.rows.1.min(h));
    let (a, z) = (a as i64, z as i64);
    let max = ((z - a) as f64 * MAX_WIDEN).round() as i64;
    let (x0, x1) = ((a - max).max(0), (z + max).min(w));
    if y1 < y0 + 2 * ROW_STEP || x1 <= x0 {
        return Some((a as f64, z as f64));
    }
    let t = tmpl.data();
    let wu = w as usize;
    let texture: Vec<f64> = (x0..x1)
        .map(|x| {
            let (mut sum, mut n) = (0u32, 0u32);
            for y in (y0..y1 - ROW_STEP).step_by(ROW_STEP) {
                let i = y * wu + x as usize;
                sum += u32::from(t[i].abs_diff(t[i + ROW_STEP * wu]));
                n += 1;
            }
            f64::from(sum) / f64::from(n.max(1))
        })
        .collect();
    let mut outside: Vec<f64> = (x0..x1)
        .filter(|x| !(a..z).contains(x))
        .map(|x| texture[(x - x0) as usize])
        .collect();
    if outside.len() < 4 {
        return Some((a as f64, z as f64));
    }
    outside.sort_by(f64::total_cmp);
    let noise = outside[((outside.len() - 1) as f64 * NOISE_QUANTILE) as usize];
    if noise > NOISE_MAX {
        return Some((a as f64, z as f64));
    }
    let textured = |x: i64| texture[(x - x0) as usize] > TEXTURE_FACTOR * noise;
    let flank = Flank::new(tmpl, search, q, (y0, y1));
    let mut first = a;
    while first > x0 && textured(first - 1) && !flank.other(first - 1) {
        first -= 1;
    }
    let mut last = z;
    while last < x1 && textured(last) && !flank.other(last) {
        last += 1;
    }
    Some((first as f64, last as f64))
}

/// The stereo check of a candidate flank column.
struct Flank<'a> {
    t: &'a [u8],
    s: &'a [u8],
    w: i64,
    rows: (usize, usize),
    sign: i64,
    /// The flank's disparities `[lo, hi]` (px).
    lo: i64,
    hi: i64,
    /// The largest disparity looked at.
    max: i64,
}

impl<'a> Flank<'a> {
    fn new(
        tmpl: &GrayImage<'a>,
        search: &GrayImage<'a>,
        q: &ColumnQuery,
        rows: (usize, usize),
    ) -> Self {
        let d = q.disparity_px;
        let hi = (d * (1.0 + OWN_BAND)).ceil() as i64 + 1;
        Flank {
            t: tmpl.data(),
            s: search.data(),
            w: tmpl.width() as i64,
            rows,
            sign: match q.reference {
                Reference::Left => -1,
                Reference::Right => 1,
            },
            lo: (d * FLANK_LOW).floor() as i64,
            hi,
            max: hi + (d * 0.6).ceil() as i64 + 8,
        }
    }

    /// The summed cost of the columns `x ± SMOOTH` at disparity `delta`, `None` where a
    /// searched column falls outside the image.
    fn cost(&self, x: i64, delta: i64) -> Option<u32> {
        let (lo, hi) = (x - SMOOTH, x + SMOOTH + 1);
        let shift = self.sign * delta;
        if lo < 0 || hi > self.w || lo + shift < 0 || hi + shift > self.w {
            return None;
        }
        let wu = self.w as usize;
        let mut sum = 0u32;
        for y in (self.rows.0..self.rows.1).step_by(ROW_STEP) {
            let ta = y * wu + lo as usize;
            let sa = (y * wu) as i64 + lo + shift;
            let tr = &self.t[ta..ta + (hi - lo) as usize];
            let sr = &self.s[sa as usize..sa as usize + (hi - lo) as usize];
            sum += tr
                .iter()
                .zip(sr)
                .map(|(&p, &r)| u32::from(p.abs_diff(r)))
                .sum::<u32>();
        }
        Some(sum)
    }

    /// Whether column `x` matches clearly better outside the flank's disparities than within.
    fn other(&self, x: i64) -> bool {
        let best = |range: &mut dyn Iterator<Item = i64>| -> Option<u32> {
            range.filter_map(|delta| self.cost(x, delta)).min()
        };
        let Some(own) = best(&mut (self.lo..=self.hi)) else {
            return true;
        };
        let elsewhere = best(&mut (0..self.lo).chain(self.hi + 1..=self.max));
        elsewhere.is_some_and(|e| f64::from(e) < OTHER_RATIO * f64::from(own))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 160;
    const H: usize = 64;

    use crate::test_support::pixel_noise as noise;

    /// A textured target over columns `[a, b)` of the left image on a plain background (grey
    /// 90 with ±2 noise): its columns `[a, front)` at disparity `d_front`, the rest (its flank)
    /// at `d_flank`; `beside`: a textured surface at disparity 12 over `[b, b + 20)`.
    fn scene(a: i64, front: i64, b: i64, d_front: i64, d_flank: i64, beside: bool) -> [Vec<u8>; 2] {
        let bg = |x: i64, y: i64| 88 + noise(x + 7000, y) % 5;
        let mut l = vec![0u8; W * H];
        let mut r = vec![0u8; W * H];
        for y in 0..H as i64 {
            for x in 0..W as i64 {
                l[y as usize * W + x as usize] = bg(x, y);
                r[y as usize * W + x as usize] = bg(x + 3, y + 1);
            }
            let mut put = |x: i64, d: i64, v: u8| {
                l[y as usize * W + x as usize] = v;
                if x - d >= 0 {
                    r[y as usize * W + (x - d) as usize] = v;
                }
            };
            if beside {
                for x in b..b + 20 {
                    put(x, 12, noise(x + 3000, y));
                }
            }
            for x in a..b {
                put(x, if x < front { d_front } else { d_flank }, noise(x, y));
            }
        }
        [l, r]
    }

    /// The run and the widened columns.
    type Both = (Option<(f64, f64)>, Option<(f64, f64)>);

    fn columns(images: &[Vec<u8>; 2], d: f64) -> Both {
        columns_in(images, d, (40, 150))
    }

    fn columns_in(images: &[Vec<u8>; 2], d: f64, cols: (i64, i64)) -> Both {
        let li = GrayImage::new("l", &images[0], W, H).unwrap();
        let ri = GrayImage::new("r", &images[1], W, H).unwrap();
        let q = ColumnQuery {
            reference: Reference::Left,
            rows: (4, 60),
            cols,
            disparity_px: d,
        };
        (
            target_columns(&li, &ri, &q),
            silhouette_columns(&li, &ri, &q),
        )
    }

    #[test]
    fn a_deeper_flank_that_the_run_misses_is_taken_in() {
        // Front 70..110 at 40 px, flank 110..125 at 31 px (22 % deeper): the run stops at the
        // flank, the silhouette reaches its end.
        let images = scene(70, 110, 125, 40, 31, false);
        let (run, wide) = columns(&images, 40.0);
        let (run, wide) = (run.expect("run"), wide.expect("wide"));
        assert!(run.1 <= 113.0, "{run:?}");
        assert!(
            (wide.0 - 70.0).abs() <= 2.0 && (wide.1 - 125.0).abs() <= 2.0,
            "{wide:?}"
        );
    }

    #[test]
    fn the_flank_is_followed_past_the_searched_columns() {
        // The search starts at 95 (an extent that lags the target): the run starts there, the
        // silhouette 15 px left of it, at 80.
        let images = scene(80, 125, 125, 40, 40, false);
        let (run, wide) = columns_in(&images, 40.0, (95, 150));
        let (run, wide) = (run.expect("run"), wide.expect("wide"));
        assert!(run.0 >= 94.0, "{run:?}");
        assert!(
            (wide.0 - 80.0).abs() <= 2.0 && (wide.1 - 125.0).abs() <= 2.0,
            "{wide:?}"
        );
    }

    #[test]
    fn a_surface_beside_at_another_depth_and_the_plain_background_stop_it() {
        // The flank ends at 125, where a textured surface at 12 px begins: not taken in.
        let images = scene(70, 110, 125, 40, 31, true);
        let wide = columns(&images, 40.0).1.expect("wide");
        assert!((wide.1 - 125.0).abs() <= 2.0, "{wide:?}");
        // A target without a flank keeps the run (the plain background left and right).
        let images = scene(70, 125, 125, 40, 40, false);
        let (run, wide) = columns(&images, 40.0);
        let (run, wide) = (run.expect("run"), wide.expect("wide"));
        assert!((wide.0 - run.0).abs() <= 2.0 && (wide.1 - run.1).abs() <= 2.0);
        assert!(
            (wide.0 - 70.0).abs() <= 2.0 && (wide.1 - 125.0).abs() <= 2.0,
            "{wide:?}"
        );
    }
}
