//! The target's columns at pixel resolution, from the images themselves.
//!
//! A 16-px grid puts a pole 20 px wide into one or two cells, so a position taken from cell
//! edges is off by up to half a cell and flips the left / centre / right class near the thirds.
//! Each pixel column of a band of rows is asked whether it matches the other image at the
//! target's disparity better than at any disparity a few pixels off: a column of the target
//! does; a column of a uniform background matches equally everywhere, and one of a textured
//! background at another depth matches elsewhere. The target's columns are the run of such
//! columns that holds the most of them.

use crate::matching::image::GrayImage;
use crate::matching::stereo::Reference;

/// Half-width (px) of the horizontal window over which the column costs are summed: single
/// columns are too noisy.
const SMOOTH: i64 = 2;
/// Disparities at least this far (px) beyond the target's own band count as "elsewhere".
const AWAY: i64 = 3;
/// How far (px) past "elsewhere" the offsets are looked at.
const BEYOND: i64 = 5;
/// The target's own disparities span this fraction of its mean either way: a near target's
/// sides lie deeper than its front (an octagon of radius 0.12 m half a metre away spans
/// 60–80 px), so its columns match a few pixels off the mean. [`crate::occlusion::pixels`] uses it too.
pub(crate) const OWN_BAND: f64 = 0.06;
/// Every this many rows of the band are summed (the cost grows with the band's area).
const ROW_STEP: usize = 2;
/// A column is the target's when its cost at the target's disparity is below this fraction of
/// its best cost elsewhere (1: any better; 0.7–0.9 gave worse positions on the accuracy bench).
const RATIO: f64 = 1.0;

/// Where to look, in pixels of the template image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColumnQuery {
    /// Which image holds the templates (the other is searched).
    pub reference: Reference,
    /// Rows `[y0, y1)` of the band (the target's visible rows).
    pub rows: (usize, usize),
    /// Columns `[x0, x1)` searched.
    pub cols: (i64, i64),
    /// The target's disparity (px).
    pub disparity_px: f64,
}

/// The target's columns `[first, last + 1)` in pixels (see the module text), or `None` when no
/// column qualifies, the disparity is not finite or the band is empty.
pub fn target_columns(
    tmpl: &GrayImage<'_>,
    search: &GrayImage<'_>,
    q: &ColumnQuery,
) -> Option<(f64, f64)> {
    let (w, h) = (tmpl.width() as i64, tmpl.height());
    let (y0, y1) = (q.rows.0.min(h), q.rows.1.min(h));
    if y0 >= y1 || !q.disparity_px.is_finite() || search.width() as i64 != w {
        return None;
    }
    let sign = match q.reference {
        Reference::Left => -1,
        Reference::Right => 1,
    };
    let d = q.disparity_px.round() as i64;
    let (x0, x1) = (q.cols.0.max(0), q.cols.1.min(w));
    if x0 >= x1 {
        return None;
    }
    let (t, s) = (tmpl.data(), search.data());
    let wu = w as usize;
    // cost[k][x - x0]: SAD of column x against the searched column x + sign·(d + k − reach),
    // `None` where that column is outside the image. Rows outside, columns inside: the inner
    // loop runs along contiguous pixels.
    let width = (x1 - x0) as usize;
    let band = (OWN_BAND * d as f64).round().max(0.0) as i64;
    let away = band + AWAY;
    let reach = away + BEYOND;
    let offsets = 2 * reach as usize + 1;
    let mut cost = vec![vec![None; width]; offsets];
    for (k, row) in cost.iter_mut().enumerate() {
        let shift = sign * (d + k as i64 - reach);
        // Columns j whose searched column x0 + j + shift lies in [0, w).
        let lo = (-shift - x0).clamp(0, width as i64) as usize;
        let hi = (w - shift - x0).clamp(0, width as i64) as usize;
        if lo >= hi {
            continue;
        }
        let mut sums = vec![0u32; hi - lo];
        for y in (y0..y1).step_by(ROW_STEP) {
            let ta = y * wu + (x0 as usize + lo);
            let sa = (y * wu) as i64 + x0 + lo as i64 + shift;
            let (tr, sr) = (
                &t[ta..ta + sums.len()],
                &s[sa as usize..sa as usize + sums.len()],
            );
            for ((acc, &a), &b) in sums.iter_mut().zip(tr).zip(sr) {
                *acc += u32::from(a.abs_diff(b));
            }
        }
        for (c, v) in row[lo..hi].iter_mut().zip(sums) {
            *c = Some(v);
        }
    }
    let smooth = |row: &[Option<u32>], j: usize| -> Option<u32> {
        let lo = j.saturating_sub(SMOOTH as usize);
        let hi = (j + SMOOTH as usize + 1).min(width);
        row[lo..hi].iter().copied().sum()
    };
    let on: Vec<bool> = (0..width)
        .map(|j| {
            let Some(here) = (0..offsets)
                .filter(|&k| (k as i64 - reach).abs() <= band)
                .filter_map(|k| smooth(&cost[k], j))
                .min()
            else {
                return false;
            };
            let elsewhere = (0..offsets)
                .filter(|&k| (k as i64 - reach).abs() >= away)
                .filter_map(|k| smooth(&cost[k], j))
                .min();
            elsewhere.is_some_and(|e| f64::from(here) < RATIO * f64::from(e))
        })
        .collect();
    // The longest run of target columns (a `false` past the end closes the last run).
    let mut best: Option<(usize, usize)> = None;
    let mut start = None;
    for (j, &is_on) in on.iter().chain(std::iter::once(&false)).enumerate() {
        match (is_on, start) {
            (true, None) => start = Some(j),
            (false, Some(a)) => {
                if best.is_none_or(|(b0, b1)| j - a > b1 - b0) {
                    best = Some((a, j));
                }
                start = None;
            }
            _ => {}
        }
    }
    best.map(|(a, b)| ((x0 + a as i64) as f64, (x0 + b as i64) as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: usize = 128;
    const H: usize = 64;

    use crate::test_support::pixel_noise as noise;

    /// A textured pole over columns `[a, b)` of the left image at disparity `d`, in front of a
    /// uniform or a textured background at disparity 4.
    fn pair(a: i64, b: i64, d: i64, textured_bg: bool) -> (Vec<u8>, Vec<u8>) {
        let mut l = vec![0u8; W * H];
        let mut r = vec![0u8; W * H];
        for y in 0..H as i64 {
            for x in 0..W as i64 {
                let bg = |xw: i64| {
                    if textured_bg {
                        noise(xw + 5000, y)
                    } else {
                        120
                    }
                };
                l[y as usize * W + x as usize] = if (a..b).contains(&x) {
                    noise(x, y)
                } else {
                    bg(x)
                };
                // The right image sees the pole d px further left, the background 4 px.
                let xl = x + d;
                r[y as usize * W + x as usize] = if (a..b).contains(&xl) {
                    noise(xl, y)
                } else {
                    bg(x + 4)
                };
            }
        }
        (l, r)
    }

    fn query(d: f64) -> ColumnQuery {
        ColumnQuery {
            reference: Reference::Left,
            rows: (8, 56),
            cols: (30, 100),
            disparity_px: d,
        }
    }

    #[test]
    fn a_near_target_whose_sides_lie_deeper_is_found_whole() {
        // A wide pole at disparity 40 in its left half and 37 in its right half (its right
        // side deeper, as an octagon's at close range); the measured mean is 38.5. Both halves
        // lie within the target's own band (6 %: ±2 px of 38), so the run covers the pole,
        // not only the half that matches the mean.
        let (a, b) = (50_i64, 110_i64);
        let mut l = vec![120u8; W * H];
        let mut r = vec![120u8; W * H];
        for y in 0..H as i64 {
            for x in 0..W as i64 {
                if (a..b).contains(&x) {
                    l[y as usize * W + x as usize] = noise(x, y);
                    let d = if x < 80 { 40 } else { 37 };
                    r[y as usize * W + (x - d) as usize] = noise(x, y);
                }
            }
        }
        let li = GrayImage::new("l", &l, W, H).unwrap();
        let ri = GrayImage::new("r", &r, W, H).unwrap();
        let q = ColumnQuery {
            cols: (40, 120),
            ..query(38.5)
        };
        let (x0, x1) = target_columns(&li, &ri, &q).expect("found");
        assert!(x0 <= 53.0 && x1 >= 107.0, "{x0}..{x1}");
    }

    #[test]
    fn finds_a_thin_pole_against_uniform_and_textured_backgrounds() {
        for textured in [false, true] {
            let (l, r) = pair(53, 73, 20, textured);
            let li = GrayImage::new("l", &l, W, H).unwrap();
            let ri = GrayImage::new("r", &r, W, H).unwrap();
            let (a, b) = target_columns(&li, &ri, &query(20.0)).expect("found");
            assert!(
                (a - 53.0).abs() <= 2.0 && (b - 73.0).abs() <= 2.0,
                "{textured}: {a}..{b}"
            );
        }
    }

    #[test]
    fn nothing_at_a_wrong_disparity_or_an_empty_band() {
        let (l, r) = pair(53, 73, 20, true);
        let li = GrayImage::new("l", &l, W, H).unwrap();
        let ri = GrayImage::new("r", &r, W, H).unwrap();
        // At 12 px neither the pole (20) nor the background (4) matches: no long run.
        let wrong = target_columns(&li, &ri, &query(12.0));
        assert!(wrong.is_none_or(|(a, b)| b - a < 6.0), "{wrong:?}");
        let mut q = query(20.0);
        q.rows = (10, 10);
        assert_eq!(target_columns(&li, &ri, &q), None);
        q = query(f64::NAN);
        assert_eq!(target_columns(&li, &ri, &q), None);
    }
}
