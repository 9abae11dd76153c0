//! A target in the band along one edge whose pixels have no stereo partner: the left image's
//! first `d` columns, the right image's last `d`, at the target's disparity `d`.
//!
//! There no cell of the target matches and no pixel can be compared with the other image, so
//! the cells say "completely occluded" for want of evidence, not because of any: a target
//! that comes back into the left image's left edge after a turn (the right image does not
//! see it yet) was called hidden there for every frame until it left the band. What could
//! hide it there is a nearer obstacle; its own band, at its larger disparity `D`, is wider,
//! so where it reaches out of that band it is matched as a nearer region beside its band's
//! edge; one too near to be matched at all leaves its cells beyond the band unresolved (not
//! unique, or left–right inconsistent) where an open view leaves them plain or matched. A
//! target in the band with no hidden cell, no pixel that fails, no nearer region in its rows
//! that reaches the band and no unresolved surface running on out of it is in plain view as
//! far as the images can tell ([`in_plain_view_in_band`]). A target only partly in the band
//! is the limit case: the band's pixels are no evidence ([`super::pixels`] judges none
//! without a partner at the target's disparity), and unresolved cells beyond the band whose
//! pixels match at the target's disparity are its own flank cut by the band's edge.

use super::judge::{Flags, OcclusionInput};
use super::pixels::{pixel_visibility, PixelQuery};
use crate::matching::block::Reason;
use crate::matching::stereo::Reference;

/// The share of the extent's in-image columns that must lie in the band.
const IN_BAND_MIN: f64 = 0.8;
/// How close (px) to its own band's edge a nearer cell must start (or end, in the right image)
/// to count as an obstacle that runs on into the band: the band slack of the occluder's reach,
/// plus a cell for the mixed cells at the obstacle's cut edge.
const NEARER_SLACK_PX: f64 = 8.0;
/// The cells beyond the band's inner edge (in the extent's rows) that must show an open view.
const BEYOND_CELLS: usize = 2;
/// They do not when at least this share of them is unresolved: a textured surface that runs on
/// out of the band unmatched (an obstacle nearer than the search reaches). On the closed-loop
/// bench's band frames, 0.5–0.7 kept every truly hidden target of the vision-driven kind.
const UNRESOLVED_MIN: f64 = 0.7;
/// Width (px) of the strip beyond the band whose pixels tell the target's own texture from a
/// nearer surface there ([`own_texture_beyond`]): a cell.
const OWN_STRIP_PX: f64 = 16.0;
/// The share of its textured pixels that must match at the target's disparity. On the
/// closed-loop bench a nearer obstacle there matched 0–0.16 (scripted paper-14, frames 62–66),
/// the target's own flank 0.35 (paper-02 at the left edge: its bottom rows drift off the
/// target's disparity at 0.8 m, the cameras being pitched).
const OWN_TEXTURE_MIN: f64 = 0.3;

/// `[a, z)` (px) of the band without stereo partners at disparity `d` in an image `width`
/// pixels wide, with `reference` as the template image.
pub(super) fn no_partner_band(reference: Reference, width: f64, d: f64) -> (f64, f64) {
    let d = d.clamp(0.0, width);
    match reference {
        Reference::Left => (0.0, d),
        Reference::Right => (width - d, width),
    }
}

/// Whether the target's extent lies in this image's no-partner band (at least
/// [`IN_BAND_MIN`] of its in-image columns) with no nearer cell in its rows that reaches its
/// own band (starts within a cell and [`NEARER_SLACK_PX`] of it), and the [`BEYOND_CELLS`]
/// cells beyond the band's inner edge not mostly unresolved: nothing seen could hide it there.
/// `false` without the images (the reference is unknown).
pub(super) fn in_plain_view_in_band(input: &OcclusionInput<'_>, f: &Flags) -> bool {
    let Some((reference, _, _)) = input.images else {
        return false;
    };
    let g = input.grid;
    let (b, mx) = (g.block as f64, g.margin_x as f64);
    let width = input.image_width as f64;
    let e = input.extent;
    let (x0, x1) = ((mx + e.x0 * b).max(0.0), (mx + e.x1 * b).min(width));
    if x1 <= x0 {
        return false;
    }
    let (a, z) = no_partner_band(reference, width, input.target_disparity_px);
    if (x1.min(z) - x0.max(a)).max(0.0) < IN_BAND_MIN * (x1 - x0) {
        return false;
    }
    let reaches_band = |i: usize| {
        let d = input.disparity[i] as f64;
        let (c0, c1) = (
            mx + (i % g.cols) as f64 * b,
            mx + (i % g.cols + 1) as f64 * b,
        );
        let (a, z) = no_partner_band(reference, width, d);
        match reference {
            Reference::Left => c0 <= z + NEARER_SLACK_PX + b,
            Reference::Right => c1 >= a - NEARER_SLACK_PX - b,
        }
    };
    let rows = (e.y0.floor().max(0.0) as usize)..(e.y1.ceil().clamp(0.0, g.rows as f64) as usize);
    let cells = |cols: std::ops::Range<usize>| {
        rows.clone()
            .flat_map(move |r| cols.clone().map(move |c| r * g.cols + c))
    };
    if cells(0..g.cols).any(|i| f.nearer[i] && reaches_band(i)) {
        return false;
    }
    // The cells beyond the band's inner edge (or the extent's, where it reaches farther).
    let cell = |px: f64| ((px - mx) / b).clamp(0.0, g.cols as f64);
    let beyond = match reference {
        Reference::Left => {
            let c0 = cell(x1.max(z)).floor() as usize;
            c0..(c0 + BEYOND_CELLS).min(g.cols)
        }
        Reference::Right => {
            let c1 = cell(x0.min(a)).ceil() as usize;
            c1.saturating_sub(BEYOND_CELLS)..c1
        }
    };
    let (mut unresolved, mut total) = (0usize, 0usize);
    for i in cells(beyond) {
        total += 1;
        unresolved += usize::from(matches!(
            input.stereo[i].reason,
            Reason::NotUnique | Reason::LrInconsistent
        ));
    }
    total == 0
        || (unresolved as f64) < UNRESOLVED_MIN * total as f64
        || own_texture_beyond(input, reference, (a, z))
}

/// Whether the textured pixels in the strip [`OWN_STRIP_PX`] wide just beyond the band's inner
/// edge `[a, z)` (in the extent's rows) mostly match at the target's disparity: the unresolved
/// cells there are the target itself running on out of the band (cut by the band's edge, its
/// cells mix the part without a partner with the rest), not a surface nearer than the search.
fn own_texture_beyond(
    input: &OcclusionInput<'_>,
    reference: Reference,
    (a, z): (f64, f64),
) -> bool {
    let Some((_, tmpl, search)) = input.images else {
        return false;
    };
    let g = input.grid;
    let (b, my) = (g.block as f64, g.margin_y as f64);
    let e = input.extent;
    let (x0, x1) = match reference {
        Reference::Left => (z, z + OWN_STRIP_PX),
        Reference::Right => (a - OWN_STRIP_PX, a),
    };
    let q = PixelQuery {
        reference,
        rect: [x0, my + e.y0 * b, x1, my + e.y1 * b],
        disparity_px: input.target_disparity_px,
        vanishing_row_px: input.vanishing.map(|[_, v]| my + v * b),
    };
    pixel_visibility(&tmpl, &search, &q)
        .and_then(|p| p.fraction())
        .is_some_and(|f| f >= OWN_TEXTURE_MIN)
}

#[cfg(test)]
mod tests {
    use crate::cell_box::CellBox;
    use crate::matching::block::{CellMatch, Reason};
    use crate::matching::image::GrayImage;
    use crate::matching::stereo::Reference;
    use crate::occlusion::{judge, OcclusionConfig, OcclusionInput};
    use crate::status::Appearance;
    use crate::test_support::{grid, matched_cell, COLS, ROWS};

    /// The cells of a target 1.5 cells wide at 24 px in the left image's first columns, as
    /// the stereo matcher leaves them: every cell of it fails (no partner), the background
    /// around is plain (low texture); optionally an obstacle at `d` px matched over columns
    /// `c0..c1` of the target's rows (its own band, `d` px, unmatched), or unresolved there
    /// (`d` NaN: too near for the search).
    fn judged(obstacle: Option<(f32, (usize, usize))>, reference: Reference) -> Appearance {
        let n = COLS * ROWS;
        let plain = CellMatch {
            reason: Reason::LowTexture,
            ..matched_cell(0.0)
        };
        let mut stereo = vec![plain; n];
        let mut disparity = vec![f32::NAN; n];
        let col = |c: usize| match reference {
            Reference::Left => c,
            Reference::Right => COLS - 1 - c,
        };
        for r in 1..9 {
            for c in 0..2 {
                stereo[r * COLS + col(c)] = CellMatch {
                    reason: Reason::LrInconsistent,
                    ..matched_cell(24.0)
                };
            }
        }
        if let Some((d, (c0, c1))) = obstacle {
            for r in 1..9 {
                for c in c0..c1 {
                    // NaN: unresolved (too near for the search).
                    stereo[r * COLS + col(c)] = if d.is_nan() {
                        CellMatch {
                            reason: Reason::NotUnique,
                            ..matched_cell(0.0)
                        }
                    } else {
                        matched_cell(d)
                    };
                    disparity[r * COLS + col(c)] = d;
                }
            }
        }
        let target = vec![false; n];
        let plain_image = vec![120u8; 256 * 160];
        let image = GrayImage::new("image", &plain_image, 256, 160).unwrap();
        let extent = match reference {
            Reference::Left => CellBox {
                x0: -0.5,
                y0: 1.0,
                x1: 1.0,
                y1: 9.0,
            },
            Reference::Right => CellBox {
                x0: COLS as f64 - 1.0,
                y0: 1.0,
                x1: COLS as f64 + 0.5,
                y1: 9.0,
            },
        };
        let input = OcclusionInput {
            grid: grid(),
            image_width: 256,
            stereo: &stereo,
            disparity: &disparity,
            motion: None,
            prev_target: None,
            target: &target,
            extent,
            target_disparity_px: 24.0,
            centre_column: None,
            visible_columns: None,
            images: Some((reference, image, image)),
            vanishing: None,
            pixels: None,
        };
        judge(&OcclusionConfig::DEFAULT, &input).unwrap().appearance
    }

    #[test]
    fn a_target_in_the_no_partner_band_with_nothing_to_hide_it_is_in_plain_view() {
        for reference in [Reference::Left, Reference::Right] {
            assert_eq!(
                judged(None, reference),
                Appearance::NoOcclusion,
                "{reference:?}"
            );
            // A nearer obstacle whose own band (48 px = 3 cells) ends where it is matched:
            // it may run on over the target, unseen: the cells' verdict stands.
            assert_eq!(
                judged(Some((48.0, (3, 6))), reference),
                Appearance::CompletelyOccluded,
                "{reference:?}"
            );
            // A surface too near to be matched, running on out of the band unresolved.
            assert_eq!(
                judged(Some((f32::NAN, (2, 5))), reference),
                Appearance::CompletelyOccluded,
                "{reference:?}"
            );
            // A nearer region far from its band's edge stops short of the target.
            assert_eq!(
                judged(Some((48.0, (8, 10))), reference),
                Appearance::NoOcclusion,
                "{reference:?}"
            );
        }
    }
}
