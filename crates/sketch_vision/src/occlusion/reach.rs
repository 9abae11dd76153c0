//! How far the nearer region that hides the target reaches past the target's columns
//! ([`OcclusionResult::occluder_reach`](super::OcclusionResult::occluder_reach)): the side of a
//! partial occlusion as the oracle names it (see [`super::judge`]).

use super::columns::{target_columns, ColumnQuery};
use super::judge::{neighbours8, CellJudgement, Flags, OcclusionInput};
use super::pixels::{RADIUS, TEXTURE_MIN};
use crate::matching::image::GrayImage;
use crate::matching::stereo::Reference;

/// Neighbouring cells of one occluder differ in disparity by at most this much (px), or by
/// [`CONTINUITY_FRACTION`] of it where that is more ([`occluder_reach`]).
const CONTINUITY_PX: f64 = 2.0;
/// See [`CONTINUITY_PX`].
const CONTINUITY_FRACTION: f64 = 0.1;

/// How close (px) to the edge band without stereo partners an occluder's columns must come to
/// be taken as running on to the image's edge ([`occluder_reach`]).
const BAND_SLACK_PX: f64 = 8.0;

/// A pixel column belongs to an occluder's textured run while at least this share of its
/// sampled pixels in the occluder's rows is textured ([`textured_run_end`]).
const RUN_TEXTURED_MIN: f64 = 0.5;
/// The run ends at the first of this many plain columns in a row (one plain column is a
/// smooth patch of the occluder's own texture).
const RUN_PLAIN_PX: i64 = 4;

/// [`OcclusionResult::occluder_reach`]: the nearer cells connected (8-neighbours, through
/// nearer cells and hidden mismatched ones) to the hidden cells of the extent, and how far their
/// columns reach past `[t0, t1)`, the target's columns. With the images, the occluder's columns
/// are its pixel columns over the rows it hides (the union of the runs found at its cells'
/// nearest, median and farthest disparity, within a cell of its cells' span), and an occluder
/// that reaches the edge band without stereo partners runs on as far as its texture does in
/// this image ([`textured_run_end`]): the background is plain.
pub(super) fn occluder_reach(
    input: &OcclusionInput<'_>,
    f: &Flags,
    cells: &[CellJudgement],
    t0: f64,
    t1: f64,
) -> Option<[f64; 2]> {
    let grid = input.grid;
    let (cols, rows) = (grid.cols, grid.rows);
    let hides = |j: CellJudgement| matches!(j, CellJudgement::Mismatched | CellJudgement::Occluder);
    let mut reached = vec![false; cells.len()];
    let mut stack: Vec<usize> = (0..cells.len()).filter(|&i| hides(cells[i])).collect();
    let hidden_rows = stack.iter().fold((rows, 0), |(a, b), &i| {
        (a.min(i / cols), b.max(i / cols + 1))
    });
    // The disparity each reached cell carries on: its own for a nearer cell, its
    // predecessor's for a mismatched one (NaN: none yet). A step to a nearer cell must keep
    // it within the tolerance, so an occluder does not run on into another one at another depth.
    let mut carried = vec![f64::NAN; cells.len()];
    for &i in &stack {
        reached[i] = true;
        if f.nearer[i] {
            carried[i] = input.disparity[i] as f64;
        }
    }
    let mut nearer = Vec::new();
    while let Some(i) = stack.pop() {
        if f.nearer[i] {
            nearer.push(i);
        }
        let d = carried[i];
        for j in neighbours8(i, cols, rows) {
            if reached[j] {
                continue;
            }
            if f.nearer[j] {
                let dj = input.disparity[j] as f64;
                if d.is_nan() || (dj - d).abs() <= CONTINUITY_PX.max(CONTINUITY_FRACTION * d) {
                    reached[j] = true;
                    carried[j] = dj;
                    stack.push(j);
                }
            } else if f.hidden[j] {
                reached[j] = true;
                carried[j] = d;
                stack.push(j);
            }
        }
    }
    let lo = nearer.iter().map(|&i| i % cols).min()?;
    let hi = nearer.iter().map(|&i| i % cols + 1).max()?;
    let (mut o0, mut o1) = (lo as f64, hi as f64);
    if let Some((reference, tmpl, search)) = input.images {
        // The occluder's rows beside the target's hidden part, else all of its rows.
        let in_rows = |i: &&usize| (hidden_rows.0..hidden_rows.1).contains(&(**i / cols));
        let beside: Vec<usize> = nearer.iter().filter(in_rows).copied().collect();
        let own = if beside.is_empty() { &nearer } else { &beside };
        let r0 = own.iter().map(|&i| i / cols).min()?;
        let r1 = own.iter().map(|&i| i / cols + 1).max()?;
        let mut d: Vec<f64> = own.iter().map(|&i| input.disparity[i] as f64).collect();
        d.sort_by(f64::total_cmp);
        let b = grid.block as f64;
        let px = |x: f64| (grid.margin_x as f64 + x * b).round() as i64;
        // At the cells' nearest, median and farthest disparity: a box seen at an angle shows
        // a side face whose disparity drifts away from its front's.
        let (mut a0, mut z0) = (f64::INFINITY, f64::NEG_INFINITY);
        for disparity_px in [d[0], d[d.len() / 2], d[d.len() - 1]] {
            let q = ColumnQuery {
                reference,
                rows: (
                    grid.margin_y + r0 * grid.block,
                    grid.margin_y + r1 * grid.block,
                ),
                cols: (px(o0 - 1.0), px(o1 + 1.0)),
                disparity_px,
            };
            if let Some((a, z)) = target_columns(&tmpl, &search, &q) {
                let (a, z) = (
                    (a - grid.margin_x as f64) / b,
                    (z - grid.margin_x as f64) / b,
                );
                if z > o0 && a < o1 {
                    (a0, z0) = (a0.min(a), z0.max(z));
                }
            }
        }
        if a0 < z0 {
            (o0, o1) = (a0, z0);
        }
        // The band along one edge whose pixels have no partner in the other image (the left
        // image's first d columns, the right image's last d) shows no disparity: an occluder
        // that reaches it may go on unseen by stereo. This image still shows it there: its
        // texture runs on to where the plain background starts (or to the edge).
        let near_px = d[d.len() - 1];
        let cell = |x: f64| (x - grid.margin_x as f64) / b;
        let width = input.image_width as f64;
        let rows = (
            grid.margin_y + r0 * grid.block,
            grid.margin_y + r1 * grid.block,
        );
        // Where the target's own columns lie on the way to the edge, the texture there may be
        // the target's: the occluder is taken to the edge, as before the texture rule.
        let from = |x: f64| (grid.margin_x as f64 + x * b).round() as i64;
        match reference {
            Reference::Left if o0 <= cell(near_px + BAND_SLACK_PX) => {
                let end = if t0 < o0 {
                    0.0
                } else {
                    textured_run_end(&tmpl, rows, from(o0), -1)
                };
                o0 = o0.min(cell(end))
            }
            Reference::Right if o1 >= cell(width - near_px - BAND_SLACK_PX) => {
                let end = if t1 > o1 {
                    width
                } else {
                    textured_run_end(&tmpl, rows, from(o1) - 1, 1)
                };
                o1 = o1.max(cell(end))
            }
            _ => {}
        }
    }
    Some([t0 - o0, o1 - t1])
}

/// Where the textured run of columns that holds column `from` (px) of `img` ends, going `step`
/// (+1: right, −1: left) over rows `[y0, y1)`: the edge (px) between its last textured column
/// and the first of [`RUN_PLAIN_PX`] plain ones, or the image's edge. A column is textured
/// when [`RUN_TEXTURED_MIN`] of its pixels (every other row) are ([`TEXTURE_MIN`], as the
/// pixel judgment's). An occluder nearer than half a metre has a no-partner band a third of
/// the image wide; taking every occluder that reaches it to the image's edge swapped left and
/// right occluded on 17 of the 200 first frames of the held-out own starts.
fn textured_run_end(img: &GrayImage<'_>, (y0, y1): (usize, usize), from: i64, step: i64) -> f64 {
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (y0, y1) = ((y0 as i64).max(RADIUS), (y1 as i64).min(h - RADIUS));
    let edge = if step > 0 { w as f64 } else { 0.0 };
    // No window fits an image this narrow or a band of rows this short.
    if y0 >= y1 || w <= 2 * RADIUS {
        return edge;
    }
    let textured = |x: i64| {
        let (mut n, mut t) = (0u32, 0u32);
        for y in (y0..y1).step_by(2) {
            n += 1;
            t += u32::from(window_texture(img, x, y) > TEXTURE_MIN);
        }
        f64::from(t) >= RUN_TEXTURED_MIN * f64::from(n)
    };
    let mut plain = 0;
    let mut x = from.clamp(RADIUS, w - 1 - RADIUS);
    while (RADIUS..w - RADIUS).contains(&x) {
        if textured(x) {
            plain = 0;
        } else {
            plain += 1;
            if plain == RUN_PLAIN_PX {
                // The first plain column of the run (right) or the one after it (left).
                let first = x - step * (RUN_PLAIN_PX - 1);
                return (if step > 0 { first } else { first + 1 }) as f64;
            }
        }
        x += step;
    }
    edge
}

/// The mean absolute deviation from its mean of the (2 [`RADIUS`] + 1)² window at `(x, y)`,
/// which must lie inside the image.
fn window_texture(img: &GrayImage<'_>, x: i64, y: i64) -> f64 {
    let (w, data) = (img.width(), img.data());
    let side = (2 * RADIUS + 1) as usize;
    let rows = (y - RADIUS..=y + RADIUS).map(|v| {
        let i = v as usize * w + (x - RADIUS) as usize;
        &data[i..i + side]
    });
    let n = (side * side) as f64;
    let mean = rows.clone().flatten().map(|&p| f64::from(p)).sum::<f64>() / n;
    rows.flatten()
        .map(|&p| (f64::from(p) - mean).abs())
        .sum::<f64>()
        / n
}
