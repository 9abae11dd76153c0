//! Tests of a lost target carried on the floor and taken back by its appearance and depth, on
//! hand-made grids drawn from a still pole's true place: a drive past it between two turns, an
//! obstacle at the edge where it should come back, a nearer region there; and the rows of a
//! pole cut by the grid's top.

use super::*;
use crate::matching::block::CellMatch;
use crate::rig::Rig;
use crate::test_support::{grid, matched_cell, COLS, ROWS};

/// The paper's rig without tilt, so that the test's projection is plain `f·x/z`.
fn level_rig() -> Rig {
    Rig {
        tilt_rad: 0.0,
        ..Rig::paper()
    }
}

/// A grid frame: far background at 8 px, and boxes `(x0, y0, x1, y1, disparity)` in cells
/// (a cell is drawn when its centre lies inside), later ones in front.
struct Frame {
    stereo: Vec<CellMatch>,
    disparity: Vec<f32>,
}

fn draw(boxes: &[(f64, f64, f64, f64, f32)]) -> Frame {
    draw_on(8.0, boxes)
}

/// [`draw`] on a background at `background` px.
fn draw_on(background: f32, boxes: &[(f64, f64, f64, f64, f32)]) -> Frame {
    let n = COLS * ROWS;
    let mut disparity = vec![background; n];
    for (i, v) in disparity.iter_mut().enumerate() {
        let (x, y) = ((i % COLS) as f64 + 0.5, (i / COLS) as f64 + 0.5);
        for &(x0, y0, x1, y1, d) in boxes {
            if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
                *v = d;
            }
        }
    }
    Frame {
        stereo: disparity.iter().map(|&d| matched_cell(d)).collect(),
        disparity,
    }
}

fn input(f: &Frame, ego_cells: f64, step: [f64; 2]) -> TrackInput<'_> {
    TrackInput {
        grid: grid(),
        image_width: 256,
        stereo: &f.stereo,
        disparity: &f.disparity,
        motion: None,
        ego_shift_cells: None,
        ego_step_m: None,
        images: None,
    }
    .with_ego_shift(ego_cells)
    .with_ego_step(step)
}

fn tracker(rig: Rig) -> RegionTracker {
    let mut t = RegionTracker::new(TrackerConfig {
        rig: Some(rig),
        ..TrackerConfig::DEFAULT
    })
    .unwrap();
    t.reset(TargetSelection::Nearest).unwrap();
    t
}

/// A pole 0.46 m wide whose top is 0.52 m and bottom 0.06 m above the optical centre, at
/// `(x, z)` (m, right and ahead of the level camera): its box in cells and its disparity, or
/// `None` when no cell centre of it is in the grid.
fn pole(r: &Rig, x: f64, z: f64) -> Option<(f64, f64, f64, f64, f32)> {
    if z <= 0.05 {
        return None;
    }
    let col = |x: f64| (r.centre_x_px + r.focal_px * x / z) / 16.0;
    let row = |below: f64| (r.centre_y_px + r.focal_px * below / z) / 16.0;
    let b = (col(x - 0.23), row(-0.52), col(x + 0.23), row(-0.06));
    let d = (r.focal_px * r.baseline_m / z) as f32;
    let drawn = draw(&[(b.0, b.1, b.2, b.3, d)]);
    drawn
        .disparity
        .contains(&d)
        .then_some((b.0, b.1, b.2, b.3, d))
}

#[test]
fn a_target_passed_while_lost_is_found_where_the_drive_and_the_turns_put_it() {
    let r = level_rig();
    let mut t = tracker(r);
    // The pole 0.35 m right and 1.6 m ahead; the camera turns left 0.2 rad a frame (the scene
    // moves right) for 6 frames, drives on 0.1 m a frame for 10, then turns right.
    let (mut x, mut z) = (0.35, 1.6);
    let first = draw(&[pole(&r, x, z).unwrap()]);
    assert_eq!(
        t.update(&input(&first, 0.0, [0.0, 0.0])).unwrap().state,
        TrackState::Visible
    );
    let ego = |turn: f64| r.focal_px * f64::tan(turn) / 16.0;
    let mut moves: Vec<(f64, [f64; 2])> = vec![(0.2, [0.0, 0.0]); 6];
    moves.extend(vec![(0.0, [0.0, 0.1]); 10]);
    moves.extend(vec![(-0.2, [0.0, 0.0]); 12]);
    let (mut lost, mut back, mut followed) = (0, None, 0);
    for (n, &(turn, step)) in moves.iter().enumerate() {
        // The still pole in the new camera frame: the step taken off, then the turn.
        let (px, pz) = (x - step[0], z - step[1]);
        (x, z) = (
            px * turn.cos() + pz * turn.sin(),
            pz * turn.cos() - px * turn.sin(),
        );
        let truth = pole(&r, x, z);
        let f = draw(&truth.into_iter().collect::<Vec<_>>());
        let out = t.update(&input(&f, ego(turn), step)).unwrap();
        match truth {
            None if !matches!(out.state, TrackState::Occluded(_)) => {
                // Out of view, on the right all the way: passed on the right, it stays there.
                assert_eq!(
                    out.state,
                    TrackState::Lost(Side::Right),
                    "frame {n}, ({x}, {z})"
                );
                lost += 1;
            }
            Some(b) if lost > 0 => {
                let at = *back.get_or_insert(n);
                if out.state == TrackState::Visible {
                    let e = out.target.unwrap().extent;
                    let centre = 0.5 * (b.0 + b.2).clamp(0.0, 2.0 * COLS as f64);
                    assert!(
                        (e.centre().0 - centre).abs() < 2.5,
                        "frame {n}: {e:?} {b:?}"
                    );
                    followed += 1;
                } else {
                    assert!(n < at + 2, "frame {n}: not taken back ({:?})", out.state);
                }
            }
            _ => {}
        }
    }
    // Lost through the drive (it ends behind the camera on the right) and found again.
    assert!(lost >= 14, "{lost} frames lost");
    assert!(back.is_some() && followed >= 3, "{back:?} {followed}");
}

/// Lost to the right by turning left, then turned back so that its carried place re-enters at
/// the right edge, where `stand_in` stands instead of it: the states of the frames after the
/// re-entry.
fn back_at_the_edge(stand_in: (f64, f64, f64, f64, f32)) -> Vec<TrackState> {
    // A tall pole 2 cells wide at the centre, 30 px.
    back_at_the_edge_of(8.0, (7.0, 1.0, 9.0, 9.0, 30.0f32), stand_in)
}

/// [`back_at_the_edge`] of `target` on a background at `background` px.
fn back_at_the_edge_of(
    background: f32,
    target: (f64, f64, f64, f64, f32),
    stand_in: (f64, f64, f64, f64, f32),
) -> Vec<TrackState> {
    let draw = |boxes: &[(f64, f64, f64, f64, f32)]| draw_on(background, boxes);
    let r = level_rig();
    let mut t = tracker(r);
    t.update(&input(&draw(&[target]), 0.0, [0.0, 0.0])).unwrap();
    let mut states = Vec::new();
    // 4 cells a frame to the right for 3 frames: lost to the right.
    for _ in 0..3 {
        let out = t.update(&input(&draw(&[]), 4.0, [0.0, 0.0])).unwrap();
        states.push(out.state);
    }
    assert!(
        matches!(states.last(), Some(TrackState::Lost(Side::Right))),
        "{states:?}"
    );
    // Back by 2 cells a frame: its place re-enters at the right edge, the stand-in there.
    let mut after = Vec::new();
    for _ in 0..4 {
        let out = t
            .update(&input(&draw(&[stand_in]), -2.0, [0.0, 0.0]))
            .unwrap();
        after.push(out.state);
    }
    after
}

#[test]
fn a_low_wide_obstacle_at_the_edge_is_not_taken_for_the_target() {
    // A box as deep as the target (1 px nearer), low (rows 6..10) and 5 cells wide.
    let states = back_at_the_edge((11.0, 6.0, 16.0, 10.0, 31.0));
    assert!(
        states.iter().all(|s| *s != TrackState::Visible),
        "{states:?}"
    );
    // A region like the target in the same place is taken back.
    let states = back_at_the_edge((13.0, 1.0, 15.0, 9.0, 30.0));
    assert!(states.contains(&TrackState::Visible), "{states:?}");
}

#[test]
fn a_hidden_target_carried_as_a_short_box_is_taken_back_whole() {
    // A tall pole (rows 1..9) at 30 px, hidden for two frames by a wide box nearer (40 px).
    let r = level_rig();
    let mut t = tracker(r);
    let target = (7.0, 1.0, 9.0, 9.0, 30.0f32);
    assert_eq!(
        t.update(&input(&draw(&[target]), 0.0, [0.0, 0.0]))
            .unwrap()
            .state,
        TrackState::Visible
    );
    let hidden = draw(&[target, (4.0, 0.0, 12.0, 10.0, 40.0)]);
    for _ in 0..2 {
        let out = t.update(&input(&hidden, 0.0, [0.0, 0.0])).unwrap();
        assert!(matches!(out.state, TrackState::Occluded(_)), "{out:?}");
    }
    // The carried box as a cut view leaves it: only its bottom rows (a target last seen with
    // its top hidden, or at the image's edge).
    let model = t.model.as_mut().unwrap();
    model.extent.y0 = 7.0;
    model.floor = None;
    // It shows whole again: taken back as the whole pole from its top (2 × 8 cells), not as
    // the rows of the carried box (which look lower than the target and would be refused).
    let out = t.update(&input(&draw(&[target]), 0.0, [0.0, 0.0])).unwrap();
    assert_eq!(out.state, TrackState::Visible);
    assert_eq!(out.target.unwrap().count, 16);
}

#[test]
fn a_nearer_region_where_a_far_target_comes_back_is_not_taken_for_it() {
    // A far pole (12 px, 3.1 m) lost and turned back to the right edge (where its carried
    // point's disparity is 13.8 px: the edge's ray is 30° off the axis), where a region of its
    // shape stands 1.4 times nearer (19.5 px): within the depth gate (6 px), but not at the
    // carried point's depth (paper-15: an obstacle taken back at 1.4 times the target's
    // disparity).
    let target = (7.0, 1.0, 9.0, 9.0, 12.0f32);
    let states = back_at_the_edge_of(2.0, target, (13.0, 1.0, 15.0, 9.0, 19.5));
    assert!(
        states.iter().all(|s| *s != TrackState::Visible),
        "{states:?}"
    );
    // Near the carried depth it is taken back.
    let states = back_at_the_edge_of(2.0, target, (13.0, 1.0, 15.0, 9.0, 14.0));
    assert!(states.contains(&TrackState::Visible), "{states:?}");
}

#[test]
fn a_pole_cut_by_the_grid_top_keeps_its_top_row() {
    // With the tilted rig the extent's bottom is the floor row (11.7 cells at 30 px, below the
    // grid). A pole from the grid's top (its top hidden there) whose visible cells end at row 6
    // (its foot hidden by nothing the judgment sees): the top keeps its row. Anchored to the
    // visible bottom with the grounded height, it rose 5.7 cells a frame.
    let r = Rig::paper();
    let mut t = tracker(r);
    let f = draw(&[(7.0, 0.0, 9.0, 6.0, 30.0)]);
    for n in 0..20 {
        let out = t.update(&input(&f, 0.0, [0.0, 0.0])).unwrap();
        assert_eq!(out.state, TrackState::Visible, "frame {n}");
        let e = out.target.unwrap().extent;
        assert!(e.y0 > -1.0 && e.y0 <= 0.0, "frame {n}: {e:?}");
        assert!(
            (e.y1 - r.floor_row_px(30.0).unwrap() / 16.0).abs() < 1e-9,
            "{e:?}"
        );
    }
}
