//! Criterion benches of the visual behaviours after matching, at the paper's sizes (16×10 fine
//! cells on 256×240): MDL segmentation of one disparity grid, and the per-frame work of the
//! paper's loop after the matchers — tracking (segmentation with seeds, target update) and the
//! occlusion judgment for both cameras of one frame pair.
//!
//! Run: `cargo bench -p sketch_vision --bench visual`.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use sketch_vision::synthetic::value_noise as noise;
use sketch_vision::{
    CellBox, GrayImage, Kernel, MotionConfig, MotionMatcher, RegionTracker, SegmentConfig,
    Segmenter, StereoConfig, StereoMatcher, TargetSelection, TrackInput, TrackerConfig,
};
use std::hint::black_box;

const W: usize = 256;
const H: usize = 240;

/// A far background (disparity `far`), a square at x 80..180, y 60..180 (disparity `near`) and a
/// nearer pole at x 150..190, y 40..240 (disparity `pole`) hiding the square's right part.
/// `motion` moves the square and the background to the right.
fn scene(far: i64, near: i64, pole: i64, motion: i64) -> Vec<u8> {
    let mut v = vec![0u8; W * H];
    for y in 0..H as i64 {
        for x in 0..W as i64 {
            let t = if (150 - pole..190 - pole).contains(&x) && y >= 40 {
                noise(x + pole, y, 3)
            } else if (80 - near..180 - near).contains(&(x - motion)) && (60..180).contains(&y) {
                noise(x + near - motion, y, 2)
            } else {
                noise(x + far - motion, y, 1)
            };
            v[(y as usize) * W + x as usize] = t as u8;
        }
    }
    v
}

fn bench_visual(c: &mut Criterion) {
    // Frame t and t+1 for both cameras (right image = left shifted by each layer's disparity).
    let frames: Vec<Vec<u8>> = vec![
        scene(0, 0, 0, 0),
        scene(8, 24, 40, 0),
        scene(0, 0, 0, 3),
        scene(8, 24, 40, 3),
    ];
    let img = |i: usize| GrayImage::new("frame", &frames[i], W, H).unwrap();
    let stereo = StereoMatcher::new(StereoConfig::PAPER, Kernel::auto()).unwrap();
    let motion = MotionMatcher::new(MotionConfig::PAPER, Kernel::auto()).unwrap();
    let s0 = stereo.match_both(&img(0), &img(1)).unwrap();
    let s1 = stereo.match_both(&img(2), &img(3)).unwrap();
    let ml = motion.match_frames(&img(0), &img(2), None).unwrap();
    let mr = motion.match_frames(&img(1), &img(3), None).unwrap();
    let (d0l, d0r) = (s0.left.disparity(), s0.right.disparity());
    let (d1l, d1r) = (s1.left.disparity(), s1.right.disparity());

    // The operator's box and the square's disparity: the pole hides the square's right part.
    let mut left = RegionTracker::new(TrackerConfig::DEFAULT).unwrap();
    let mut right = left.clone();
    let grid = s0.left.fine.grid;
    let select = |x0: f64, x1: f64| TargetSelection::Box {
        extent: CellBox::from_pixels(&grid, x0, 60.0, x1, 180.0),
        disparity_px: Some(24.0),
    };
    left.reset(select(80.0, 180.0)).unwrap();
    right.reset(select(56.0, 156.0)).unwrap();
    left.update(&TrackInput::new(&s0.left, &d0l, None)).unwrap();
    right
        .update(&TrackInput::new(&s0.right, &d0r, None))
        .unwrap();
    let in_l = TrackInput::new(&s1.left, &d1l, Some(&ml));
    let in_r = TrackInput::new(&s1.right, &d1r, Some(&mr));

    let mut group = c.benchmark_group("visual");
    let seg = Segmenter::new(SegmentConfig::DEFAULT).unwrap();
    group.bench_function("segment_one_grid", |b| {
        b.iter(|| seg.segment(16, 10, black_box(&d1l), &[]).unwrap())
    });
    group.bench_function("track_and_judge_frame_pair", |b| {
        b.iter_batched(
            || (left.clone(), right.clone()),
            |(mut l, mut r)| {
                let a = l.update(black_box(&in_l)).unwrap();
                let b = r.update(black_box(&in_r)).unwrap();
                (a, b)
            },
            BatchSize::SmallInput,
        )
    });
    group.finish();
    for (name, t, i) in [("left", &left, &in_l), ("right", &right, &in_r)] {
        let out = t.clone().update(i).unwrap();
        eprintln!(
            "{name} camera: {} clusters, state {:?}, appearance {:?}, target {:?}",
            out.segmentation.clusters.len(),
            out.state,
            out.appearance(),
            out.target.map(|t| (t.extent, t.disparity_px)),
        );
    }
}

criterion_group!(benches, bench_visual);
criterion_main!(benches);
