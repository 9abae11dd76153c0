//! Criterion benches of the matchers at the paper's sizes (256×240 fine, 128×120 coarse), for the
//! scalar and the SIMD kernel. `frame_loop` is the per-frame matching work of the paper's loop:
//! coarse + fine stereo in both directions plus motion for both cameras; `stereo_both_xsobel`
//! is both directions with the x-Sobel prefilter (its cost over `stereo_both_directions`).
//! `stereo_both_print` is both directions on a scene with a patch of a print that repeats along
//! a diagonal, where the re-match (on in the defaults) matches a third of the cells again:
//! `stereo_both_print_no_rematch` is the same with `rematch` off, in the same run.
//!
//! Run: `cargo bench -p sketch_vision --bench matchers` (the stereo rows alone:
//! `cargo bench -p sketch_vision --bench matchers -- stereo_both`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sketch_vision::{
    downsample_2x2, simd_available, GrayImage, Kernel, MotionConfig, MotionMatcher, Prefilter,
    Reference, StereoConfig, StereoMatcher,
};
use std::hint::black_box;

const W: usize = 256;
const H: usize = 240;

/// A band-limited texture with a near square in front of a far background, so that the
/// matchers see two disparities (8 and 24 px) like a real scene.
fn scene(shift_far: i64, shift_near: i64, motion: i64) -> Vec<u8> {
    let mut v = vec![0u8; W * H];
    for y in 0..H as i64 {
        for x in 0..W as i64 {
            let near = (80..180).contains(&x) && (60..180).contains(&y);
            let xs = if near { x + shift_near } else { x + shift_far } + motion;
            let (xf, yf) = (xs as f64, y as f64);
            let t = if near {
                128.0 + 70.0 * (0.31 * xf + 0.17 * yf).sin() * (0.23 * yf).cos()
            } else {
                128.0 + 60.0 * (0.21 * xf - 0.13 * yf).sin() + 30.0 * (0.41 * yf + 0.05 * xf).cos()
            };
            v[(y as usize) * W + x as usize] = t.clamp(0.0, 255.0) as u8;
        }
    }
    v
}

/// `scene(8, 8, 0)` for the left image and `scene(8, 8, 12)`-like for the right, with a patch
/// (x 40..220, y 40..200 of the left) of a hashed texture periodic under (20, 6) px only, at
/// disparity 12: the coarse cells inside it take the repeat 6 rows up.
fn print_pair() -> (Vec<u8>, Vec<u8>) {
    let hash = |x: usize, y: usize| {
        let mut h = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        (h >> 56) as u8
    };
    let print = |x: usize, y: usize| hash((x + 400 - 20 * (y / 6) % 400) % 400, y % 6);
    let base = scene(0, 0, 0);
    let (mut l, mut r) = (base.clone(), vec![0u8; W * H]);
    for y in 0..H {
        for x in 0..W {
            r[y * W + x] = base[y * W + (x + 12).min(W - 1)];
        }
    }
    for y in 40..200 {
        for x in 40..220 {
            l[y * W + x] = print(x, y);
            r[y * W + x - 12] = print(x, y);
        }
    }
    (l, r)
}

fn kernels() -> Vec<(&'static str, Kernel)> {
    let mut k = vec![("scalar", Kernel::Scalar)];
    if simd_available() {
        k.push(("simd", Kernel::Simd));
    }
    k
}

fn bench_matchers(c: &mut Criterion) {
    let left = scene(0, 0, 0);
    let right = scene(8, 24, 0);
    let left_next = scene(0, 0, 3);
    let right_next = scene(8, 24, 3);
    let l = GrayImage::new("left", &left, W, H).unwrap();
    let r = GrayImage::new("right", &right, W, H).unwrap();
    let ln = GrayImage::new("left", &left_next, W, H).unwrap();
    let rn = GrayImage::new("right", &right_next, W, H).unwrap();
    let (cl, cr) = (downsample_2x2(&l), downsample_2x2(&r));
    let cli = GrayImage::new("coarse_left", &cl, W / 2, H / 2).unwrap();
    let cri = GrayImage::new("coarse_right", &cr, W / 2, H / 2).unwrap();

    let mut group = c.benchmark_group("matchers");
    for (name, kernel) in kernels() {
        let stereo = StereoMatcher::new(StereoConfig::PAPER, kernel).unwrap();
        let motion = MotionMatcher::new(MotionConfig::PAPER, kernel).unwrap();
        let coarse = stereo.match_coarse(&cli, &cri, Reference::Left).unwrap();
        group.bench_function(BenchmarkId::new("coarse_stereo", name), |b| {
            b.iter(|| stereo.match_coarse(black_box(&cli), black_box(&cri), Reference::Left))
        });
        group.bench_function(BenchmarkId::new("fine_stereo", name), |b| {
            b.iter(|| stereo.match_fine(black_box(&l), black_box(&r), &coarse, Reference::Left))
        });
        group.bench_function(BenchmarkId::new("stereo_both_directions", name), |b| {
            b.iter(|| stereo.match_both(black_box(&l), black_box(&r)))
        });
        let sobel = StereoMatcher::new(
            StereoConfig {
                prefilter: Prefilter::XSobel,
                ..StereoConfig::PAPER
            },
            kernel,
        )
        .unwrap();
        group.bench_function(BenchmarkId::new("stereo_both_xsobel", name), |b| {
            b.iter(|| sobel.match_both(black_box(&l), black_box(&r)))
        });
        let (pl, pr) = print_pair();
        let pli = GrayImage::new("left", &pl, W, H).unwrap();
        let pri = GrayImage::new("right", &pr, W, H).unwrap();
        group.bench_function(BenchmarkId::new("stereo_both_print", name), |b| {
            b.iter(|| stereo.match_both(black_box(&pli), black_box(&pri)))
        });
        let no_rematch = StereoMatcher::new(
            StereoConfig {
                rematch: false,
                ..StereoConfig::PAPER
            },
            kernel,
        )
        .unwrap();
        group.bench_function(
            BenchmarkId::new("stereo_both_print_no_rematch", name),
            |b| b.iter(|| no_rematch.match_both(black_box(&pli), black_box(&pri))),
        );
        group.bench_function(BenchmarkId::new("motion", name), |b| {
            b.iter(|| motion.match_frames(black_box(&l), black_box(&ln), None))
        });
        group.bench_function(BenchmarkId::new("frame_loop", name), |b| {
            b.iter(|| {
                let s = stereo.match_both(black_box(&ln), black_box(&rn)).unwrap();
                let ml = motion
                    .match_frames(black_box(&l), black_box(&ln), None)
                    .unwrap();
                let mr = motion
                    .match_frames(black_box(&r), black_box(&rn), None)
                    .unwrap();
                (s, ml, mr)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_matchers);
criterion_main!(benches);
