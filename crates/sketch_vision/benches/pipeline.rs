//! Criterion bench of one `VisualPipeline::step` at the paper's sizes: stereo both ways, motion
//! for both cameras, segmentation, tracking, occlusion and state, on a panning two-depth scene.
//!
//! Run: `cargo bench -p sketch_vision --bench pipeline`.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use sketch_vision::pipeline::{PipelineConfig, PixelSelection, VisualPipeline};
use sketch_vision::{simd_available, GrayImage, Kernel};
use std::hint::black_box;

const W: usize = 256;
const H: usize = 240;

fn texture(x: i64, y: i64) -> u8 {
    sketch_vision::synthetic::value_noise(x, y, 0).round() as u8
}

/// A far wall (disparity 8) and a near box (disparity 30), panned right by `pan` pixels.
fn scene(pan: i64) -> (Vec<u8>, Vec<u8>) {
    let mut l = vec![0u8; W * H];
    let mut r = vec![0u8; W * H];
    for y in 0..H as i64 {
        for x in 0..W as i64 {
            for (img, s) in [(&mut l, 0i64), (&mut r, 1)] {
                let xs = x - pan;
                let bx = xs + s * 30;
                let v = if (96..160).contains(&bx) && (70..190).contains(&y) {
                    texture(bx + 1000, y)
                } else if y < 190 {
                    texture(xs + s * 8, y + 500)
                } else {
                    100
                };
                img[y as usize * W + x as usize] = v;
            }
        }
    }
    (l, r)
}

fn bench_pipeline(c: &mut Criterion) {
    let frames: Vec<(Vec<u8>, Vec<u8>)> = (0..8).map(|k| scene(3 * k)).collect();
    let mut kernels = vec![("scalar", Kernel::Scalar)];
    if simd_available() {
        kernels.push(("simd", Kernel::Simd));
    }
    let mut group = c.benchmark_group("pipeline");
    for (name, kernel) in kernels {
        let mut p = VisualPipeline::new(PipelineConfig::DEFAULT, kernel).unwrap();
        p.reset(PixelSelection::Nearest, PixelSelection::Nearest)
            .unwrap();
        let mut k = 0usize;
        group.bench_function(BenchmarkId::new("step", name), |b| {
            b.iter(|| {
                let (l, r) = &frames[k % frames.len()];
                k += 1;
                let li = GrayImage::new("left", l, W, H).unwrap();
                let ri = GrayImage::new("right", r, W, H).unwrap();
                black_box(p.step(&li, &ri, None).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_pipeline);
criterion_main!(benches);
