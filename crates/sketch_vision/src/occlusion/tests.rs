//! Tests of the occlusion stage: the cell judgment, the occluder's reach and the pixel-level
//! refinements, on hand-made grids and on rendered pairs.

use super::judge::*;
use crate::cell_box::CellBox;
use crate::error::VisionError;
use crate::matching::block::{CellMatch, Reason, NO_SAD};
use crate::matching::image::GrayImage;
use crate::matching::stereo::Reference;
use crate::status::Appearance;
use crate::test_support::{grid, matched_cell, COLS, ROWS};

/// A well-matched cell at the target's disparity.
fn good() -> CellMatch {
    matched_cell(30.0)
}
/// A scene: background at 10 px everywhere, the target at 30 px over `target` (c0, c1, r0,
/// r1), an occluder at 50 px over `occ`, and the given cells mismatched (high SAD).
struct Scene {
    stereo: Vec<CellMatch>,
    disparity: Vec<f32>,
    target: Vec<bool>,
}

fn rect(i: usize, r: (usize, usize, usize, usize)) -> bool {
    let (c, row) = (i % COLS, i / COLS);
    (r.0..r.1).contains(&c) && (r.2..r.3).contains(&row)
}

fn scene(
    target: (usize, usize, usize, usize),
    occ: Option<(usize, usize, usize, usize)>,
    bad: &[usize],
) -> Scene {
    let n = COLS * ROWS;
    let mut s = Scene {
        stereo: vec![good(); n],
        disparity: vec![10.0; n],
        target: vec![false; n],
    };
    for i in 0..n {
        if rect(i, target) {
            s.disparity[i] = 30.0;
            s.target[i] = true;
        }
        if occ.is_some_and(|o| rect(i, o)) {
            s.disparity[i] = 50.0;
            s.target[i] = false;
        }
        if bad.contains(&i) {
            s.stereo[i].min_sad = 3000;
            s.target[i] = false;
        }
    }
    s
}

fn input<'a>(s: &'a Scene, extent: CellBox) -> OcclusionInput<'a> {
    OcclusionInput {
        grid: grid(),
        image_width: 256,
        stereo: &s.stereo,
        disparity: &s.disparity,
        motion: None,
        prev_target: None,
        target: &s.target,
        extent,
        target_disparity_px: 30.0,
        centre_column: None,
        visible_columns: None,
        images: None,
        vanishing: None,
        pixels: None,
    }
}

const EXTENT: CellBox = CellBox {
    x0: 6.0,
    y0: 3.0,
    x1: 10.0,
    y1: 7.0,
};

fn judge_default(s: &Scene, extent: CellBox) -> OcclusionResult {
    judge(&OcclusionConfig::DEFAULT, &input(s, extent)).unwrap()
}

#[test]
fn fully_visible_target_is_not_occluded() {
    let s = scene((6, 10, 3, 7), None, &[]);
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::NoOcclusion);
    assert_eq!(r.matched, 16);
    assert_eq!(r.visible_fraction, 1.0);
    assert_eq!(r.centre_column_px, 128.0);
    assert_eq!(r.position_fraction, 0.5);
    assert_eq!(r.disparity_px, 30.0);
    assert_eq!(r.cells[3 * COLS + 6], CellJudgement::Matched);
    assert_eq!(r.cells[0], CellJudgement::Outside);
}

#[test]
fn occluder_over_the_left_part_is_left_occlusion() {
    // A nearer box covers columns 6..8 of the target 6..10.
    let s = scene((6, 10, 3, 7), Some((4, 8, 3, 7)), &[]);
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::LeftOccluded);
    assert_eq!((r.matched, r.occluder), (8, 8));
    assert_eq!((r.hidden_left, r.hidden_right), (8.0, 0.0));
    assert!(r.neighbour_matched);
    assert_eq!(r.cells[3 * COLS + 6], CellJudgement::Occluder);
}

#[test]
fn mismatched_right_edge_next_to_a_matched_occluder_is_right_occlusion() {
    // The occluder lies right of the extent; the target's right column is mismatched.
    let bad: Vec<usize> = (3..7).map(|r| r * COLS + 9).collect();
    let s = scene((6, 10, 3, 7), Some((10, 13, 3, 7)), &bad);
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::RightOccluded);
    assert_eq!((r.matched, r.mismatched, r.occluder), (12, 4, 0));
    assert!(r.neighbour_matched);
}

#[test]
fn mismatch_without_a_matched_neighbour_is_not_an_occlusion() {
    let bad: Vec<usize> = (3..7).map(|r| r * COLS + 9).collect();
    let s = scene((6, 10, 3, 7), None, &bad);
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::NoOcclusion);
    let any = OcclusionConfig {
        need_matched_neighbour: false,
        ..OcclusionConfig::DEFAULT
    };
    let r = judge(&any, &input(&s, EXTENT)).unwrap();
    assert_eq!(r.appearance, Appearance::RightOccluded);
}

#[test]
fn outline_mismatches_against_the_background_hide_nothing() {
    // The target's right column is mismatched (mixed with the background); an occluder
    // covers its left column. Only the left side is hidden.
    let bad: Vec<usize> = (3..7).map(|r| r * COLS + 9).collect();
    let s = scene((6, 10, 3, 7), Some((4, 7, 3, 7)), &bad);
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::LeftOccluded);
    assert_eq!((r.matched, r.occluder, r.mismatched), (8, 4, 0));
    assert_eq!(r.cells[3 * COLS + 9], CellJudgement::Boundary);
    let h = hidden_cells(&OcclusionConfig::DEFAULT, &input(&s, EXTENT)).unwrap();
    assert!(h[3 * COLS + 5] && h[3 * COLS + 6] && !h[3 * COLS + 9] && !h[3 * COLS + 7]);
}

#[test]
fn mismatch_reach_limits_how_far_an_occluder_hides() {
    // Two mismatched columns (8, 9) between the target (6..8) and an occluder at 10..13.
    let bad: Vec<usize> = (3..7).flat_map(|r| [r * COLS + 8, r * COLS + 9]).collect();
    let s = scene((6, 10, 3, 7), Some((10, 13, 3, 7)), &bad);
    let narrow = OcclusionConfig {
        mismatch_reach: 1,
        ..OcclusionConfig::DEFAULT
    };
    let r = judge(&narrow, &input(&s, EXTENT)).unwrap();
    assert_eq!((r.matched, r.mismatched), (8, 4));
    assert_eq!(r.cells[3 * COLS + 8], CellJudgement::Boundary);
    let r = judge_default(&s, EXTENT);
    assert_eq!((r.matched, r.mismatched), (8, 8));
    assert_eq!(r.appearance, Appearance::RightOccluded);
}

#[test]
fn neighbours_of_corner_and_inner_cells() {
    let mut v: Vec<usize> = neighbours8(0, 4, 3).collect();
    v.sort_unstable();
    assert_eq!(v, vec![1, 4, 5]);
    assert_eq!(neighbours8(5, 4, 3).count(), 8);
    assert_eq!(neighbours8(11, 4, 3).count(), 3);
}

#[test]
fn no_matched_cell_is_complete_occlusion() {
    let s = scene((6, 10, 3, 7), Some((5, 11, 2, 8)), &[]);
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::CompletelyOccluded);
    assert_eq!(r.matched, 0);
    assert_eq!(r.occluder, 16);
}

#[test]
fn background_showing_through_does_not_hide_the_target() {
    // A round-ish target: the extent's corners show the far background.
    let mut s = scene((6, 10, 3, 7), None, &[]);
    for i in [3 * COLS + 6, 3 * COLS + 9, 6 * COLS + 6, 6 * COLS + 9] {
        s.disparity[i] = 10.0;
        s.target[i] = false;
    }
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.appearance, Appearance::NoOcclusion);
    assert_eq!(r.cells[3 * COLS + 6], CellJudgement::Background);
}

#[test]
fn a_bottom_strip_tie_counts_as_left() {
    // A low obstacle hides the bottom row evenly on both sides of the centre.
    let s = scene((6, 10, 3, 7), Some((0, 16, 6, 10)), &[]);
    let r = judge_default(&s, EXTENT);
    assert_eq!((r.hidden_left, r.hidden_right), (2.0, 2.0));
    assert_eq!(r.appearance, Appearance::LeftOccluded);
}

#[test]
fn motion_mismatch_of_previous_target_cells_counts() {
    let s = scene((6, 10, 3, 7), Some((3, 6, 3, 7)), &[]);
    let mut motion = vec![good(); COLS * ROWS];
    let mut prev = vec![false; COLS * ROWS];
    for r in 3..7 {
        motion[r * COLS + 6].min_sad = 3500;
        prev[r * COLS + 6] = true;
        motion[r * COLS + 7].reason = Reason::NotUnique;
        motion[r * COLS + 7].min_sad = NO_SAD; // not a previous target cell: ignored
    }
    let mut inp = input(&s, EXTENT);
    inp.motion = Some(&motion);
    inp.prev_target = Some(&prev);
    let r = judge(&OcclusionConfig::DEFAULT, &inp).unwrap();
    assert_eq!(r.appearance, Appearance::LeftOccluded);
    assert_eq!((r.matched, r.mismatched), (12, 4));
}

#[test]
fn a_stereo_failure_with_a_good_motion_match_is_still_matched() {
    // Column 7 fails in stereo (half-occluded for the other camera) but the motion matcher
    // finds the previous target texture there: matched, not hidden.
    let bad: Vec<usize> = (3..7).map(|r| r * COLS + 7).collect();
    let mut s = scene((6, 10, 3, 7), Some((8, 12, 2, 9)), &bad);
    for &i in &bad {
        s.stereo[i].reason = Reason::LrInconsistent;
    }
    let motion = vec![good(); COLS * ROWS];
    let prev: Vec<bool> = (0..COLS * ROWS).map(|i| rect(i, (6, 10, 3, 7))).collect();
    let mut inp = input(&s, EXTENT);
    inp.motion = Some(&motion);
    inp.prev_target = Some(&prev);
    let r = judge(&OcclusionConfig::DEFAULT, &inp).unwrap();
    assert_eq!(r.cells[3 * COLS + 7], CellJudgement::Matched);
    assert_eq!((r.matched, r.occluder, r.mismatched), (8, 8, 0));
    // Without motion the same cells are mismatched next to the occluder.
    let r = judge_default(&s, EXTENT);
    assert_eq!((r.matched, r.occluder, r.mismatched), (4, 8, 4));
}

#[test]
fn low_texture_cells_are_unknown() {
    let mut s = scene((6, 10, 3, 7), None, &[]);
    s.stereo[4 * COLS + 7].reason = Reason::LowTexture;
    s.disparity[4 * COLS + 7] = f32::NAN;
    s.target[4 * COLS + 7] = false;
    let r = judge_default(&s, EXTENT);
    assert_eq!(r.cells[4 * COLS + 7], CellJudgement::Unknown);
    assert_eq!(r.appearance, Appearance::NoOcclusion);
}

#[test]
fn bad_input_is_an_error() {
    let s = scene((6, 10, 3, 7), None, &[]);
    let c = OcclusionConfig::DEFAULT;
    let mut i = input(&s, EXTENT);
    i.target = &s.target[1..];
    assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
    let mut i = input(&s, EXTENT);
    i.extent = CellBox {
        x0: 3.0,
        y0: 0.0,
        x1: 3.0,
        y1: 1.0,
    };
    assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
    let mut i = input(&s, EXTENT);
    i.target_disparity_px = f64::NAN;
    assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
    let mut i = input(&s, EXTENT);
    i.image_width = 0;
    assert!(matches!(judge(&c, &i), Err(VisionError::BadGrid(_))));
    let bad = OcclusionConfig {
        complete_max_visible: 0.96,
        ..OcclusionConfig::DEFAULT
    };
    assert!(bad.validate().is_err());
    let bad = OcclusionConfig {
        stereo_sad_ratio: -1.0,
        ..OcclusionConfig::DEFAULT
    };
    assert!(bad.validate().is_err());
}

/// A pole one cell wide in column 6, its bottom two rows behind a low nearer box over
/// columns `box_cols`, with the given vanishing point.
fn hidden_bottom(box_cols: (usize, usize), vanishing: Option<[f64; 2]>) -> OcclusionResult {
    let s = scene((6, 7, 2, 6), Some((box_cols.0, box_cols.1, 6, 8)), &[]);
    let extent = CellBox {
        x0: 6.0,
        y0: 2.0,
        x1: 7.0,
        y1: 8.0,
    };
    let mut i = input(&s, extent);
    i.vanishing = vanishing;
    judge(&OcclusionConfig::DEFAULT, &i).unwrap()
}

#[test]
fn a_hidden_bottom_strip_is_on_the_side_its_occluder_reaches_farther() {
    // The box reaches 3 cells past the pole on the left and 1 on the right: left occluded,
    // and the other way round; with or without leaning columns (the lean decides which
    // half of the pole holds more hidden pixels, not where the box is).
    for v in [None, Some([8.0, 80.0]), Some([2.0, 80.0])] {
        let left = hidden_bottom((3, 8), v);
        assert_eq!((left.matched, left.occluder), (4, 2));
        assert_eq!(left.occluder_reach, Some([3.0, 1.0]));
        assert_eq!(left.appearance, Appearance::LeftOccluded, "{left:?}");
        assert!((left.visible_fraction - 4.0 / 6.0).abs() < 0.05);
        let right = hidden_bottom((5, 10), v);
        assert_eq!(right.occluder_reach, Some([1.0, 3.0]));
        assert_eq!(right.appearance, Appearance::RightOccluded, "{right:?}");
    }
    // Evenly: a tie, called left as in Python.
    assert_eq!(
        hidden_bottom((5, 8), None).appearance,
        Appearance::LeftOccluded
    );
}

#[test]
fn the_reach_stops_where_the_occluder_meets_another_region_at_another_depth() {
    // The box of `hidden_bottom` over columns 3..8 at disparity 50, and beside it a nearer
    // one over columns 8..14 at 70: the box still reaches 3 cells left and 1 right.
    let mut s = scene((6, 7, 2, 6), Some((3, 8, 6, 8)), &[]);
    for row in 6..8 {
        for col in 8..14 {
            s.disparity[row * COLS + col] = 70.0;
        }
    }
    let extent = CellBox {
        x0: 6.0,
        y0: 2.0,
        x1: 7.0,
        y1: 8.0,
    };
    let r = judge(&OcclusionConfig::DEFAULT, &input(&s, extent)).unwrap();
    assert_eq!(r.occluder_reach, Some([3.0, 1.0]));
    assert_eq!(r.appearance, Appearance::LeftOccluded);
}

#[test]
fn the_reach_counts_the_whole_connected_occluder_not_only_its_cells_in_the_extent() {
    // A pole two cells wide; a low box hides the bottom of its left column only, so the
    // hidden cells lie left, but the box runs on below the pole and far to its right: it
    // reaches farther right.
    let mut s = scene((3, 5, 2, 8), Some((2, 4, 6, 8)), &[]);
    let box_cells = (8..10).flat_map(|r| (2..12).map(move |c| (r, c)));
    for (row, col) in box_cells.chain((6..8).flat_map(|r| (5..12).map(move |c| (r, c)))) {
        s.disparity[row * COLS + col] = 50.0;
    }
    let extent = CellBox {
        x0: 3.0,
        y0: 2.0,
        x1: 5.0,
        y1: 8.0,
    };
    let r = judge(&OcclusionConfig::DEFAULT, &input(&s, extent)).unwrap();
    assert!(r.hidden_left > 0.0, "{r:?}");
    assert_eq!(r.occluder_reach, Some([1.0, 7.0]));
    assert_eq!(r.appearance, Appearance::RightOccluded);
}

/// A 256×160 stereo pair (grid 16×10 of 16 px): a textured pole at disparity 30 over
/// left-image columns [96, 128) and rows [32, 128), and in front of its bottom a textured
/// box at disparity 50 over left columns `[box_x.0, box_x.1)` and rows [96, 128); the
/// background is plain.
fn box_pair(box_x: (i64, i64)) -> (Vec<u8>, Vec<u8>) {
    let (w, h) = (256i64, 160i64);
    let surface = |x_left: i64, y: i64| -> u8 {
        if (box_x.0..box_x.1).contains(&x_left) && (96..128).contains(&y) {
            crate::synthetic::value_noise(x_left, y, 7).round() as u8
        } else if (96..128).contains(&x_left) && (32..128).contains(&y) {
            crate::synthetic::value_noise(x_left, y, 3).round() as u8
        } else {
            120
        }
    };
    let mut l = vec![0u8; (w * h) as usize];
    let mut r = vec![0u8; (w * h) as usize];
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            l[i] = surface(x, y);
            // The right image shows at x the nearest surface whose left column is x + d.
            let in_box = (box_x.0..box_x.1).contains(&(x + 50)) && (96..128).contains(&y);
            let in_pole = (96..128).contains(&(x + 30)) && (32..128).contains(&y);
            r[i] = if in_box {
                surface(x + 50, y)
            } else if in_pole {
                surface(x + 30, y)
            } else {
                120
            };
        }
    }
    (l, r)
}

/// The pole of [`box_pair`] (cells 6..8) judged with the box's cells `box_cells` nearer,
/// with the images or without.
fn judge_box(box_x: (i64, i64), box_cells: (usize, usize), images: bool) -> OcclusionResult {
    let (l, r) = box_pair(box_x);
    let s = scene((6, 8, 2, 6), Some((box_cells.0, box_cells.1, 6, 8)), &[]);
    let extent = CellBox {
        x0: 6.0,
        y0: 2.0,
        x1: 8.0,
        y1: 8.0,
    };
    let mut i = input(&s, extent);
    let (li, ri) = (
        GrayImage::new("left", &l, 256, 160).unwrap(),
        GrayImage::new("right", &r, 256, 160).unwrap(),
    );
    if images {
        i.images = Some((Reference::Left, li, ri));
    }
    judge(&OcclusionConfig::DEFAULT, &i).unwrap()
}

#[test]
fn with_the_images_the_occluders_reach_is_measured_to_the_pixel() {
    // The box covers left columns [76, 166): its cells 4..10 reach 2 cells past the pole
    // either way (a tie, left), its pixels 1.25 cells left and 2.4 right.
    let cells = judge_box((76, 166), (4, 10), false);
    assert_eq!(cells.occluder_reach, Some([2.0, 2.0]));
    assert_eq!(cells.appearance, Appearance::LeftOccluded);
    let pixels = judge_box((76, 166), (4, 10), true);
    let [l, r] = pixels.occluder_reach.unwrap();
    assert!((l - 1.25).abs() < 0.2 && (r - 2.375).abs() < 0.2, "{l} {r}");
    assert_eq!(pixels.appearance, Appearance::RightOccluded);
}

#[test]
fn an_occluder_reaching_the_band_without_stereo_partners_runs_on_as_far_as_its_texture() {
    // The box covers left columns [20, 176); the left image's first 50 columns have no
    // partner in the right image at its disparity, so its pixels match from column 50 only
    // (2.9 cells past the pole against 3 on the right); reaching that band, it runs on as far
    // as its texture in the left image: to column 20, 4.75 cells left, left occluded (as the
    // oracle, 4.75 against 3).
    let r = judge_box((20, 176), (4, 11), true);
    let [left, right] = r.occluder_reach.unwrap();
    assert!((left - 4.75).abs() < 0.2, "{left}");
    assert!((right - 3.0).abs() < 0.2, "{right}");
    assert_eq!(r.appearance, Appearance::LeftOccluded);
}

#[test]
fn an_occluder_ending_inside_the_band_is_not_taken_to_the_image_edge() {
    // The box covers left columns [44, 200): 3.25 cells past the pole on the left, 4.5 on the
    // right, right occluded. Its pixels match from column 50 (the band's edge); taken to the
    // image's edge it would reach 6 cells left and read left occluded.
    let r = judge_box((44, 200), (4, 12), true);
    let [left, right] = r.occluder_reach.unwrap();
    assert!((left - 3.25).abs() < 0.3, "{left}");
    assert!((right - 4.5).abs() < 0.2, "{right}");
    assert_eq!(r.appearance, Appearance::RightOccluded);
}

#[test]
fn a_measured_centre_is_the_position_but_not_the_split() {
    // Hidden on the right; the measured centre (of the visible part) lies left of the
    // extent's, but the hidden cells are still split at the extent's centre.
    let s = scene((6, 8, 3, 7), Some((8, 12, 2, 9)), &[]);
    let mut i = input(&s, EXTENT);
    i.centre_column = Some(7.0);
    let r = judge(&OcclusionConfig::DEFAULT, &i).unwrap();
    assert_eq!(r.centre_column_px, 7.0 * 16.0);
    assert_eq!(r.appearance, Appearance::RightOccluded);
    assert_eq!((r.hidden_left, r.hidden_right), (0.0, 8.0));
}

#[test]
fn the_grid_margins_count_through_the_first_and_last_rows() {
    // A pole from above the image's top to row 3, visible in rows 0..2 and hidden by a
    // nearer box in row 2; the grid starts 2 cells below the image's top, which the
    // extent reaches: row 0 stands for those rows too (visible 4 of 5 rows, not 2 of 3).
    let s = scene((6, 7, 0, 2), Some((5, 8, 2, 3)), &[]);
    let extent = CellBox {
        x0: 6.0,
        y0: -2.0,
        x1: 7.0,
        y1: 3.0,
    };
    let mut i = input(&s, extent);
    i.grid.margin_y = 32;
    let r = judge(&OcclusionConfig::DEFAULT, &i).unwrap();
    assert!(
        (r.visible_fraction - 4.0 / 5.0).abs() < 1e-9,
        "{}",
        r.visible_fraction
    );
    i.grid.margin_y = 0;
    let r = judge(&OcclusionConfig::DEFAULT, &i).unwrap();
    assert!(
        (r.visible_fraction - 2.0 / 3.0).abs() < 1e-9,
        "{}",
        r.visible_fraction
    );
}
