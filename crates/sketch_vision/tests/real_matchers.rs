//! The region tracker and the occlusion judgment behind the real matchers, on rendered images:
//! through the crate's public API only, as `sketch_py` uses it.

use sketch_vision::{
    Appearance, GrayImage, Kernel, MotionConfig, MotionMatcher, PipelineConfig, RegionTracker,
    StereoMatcher, TargetSelection, TargetView, TrackInput, TrackState, TrackerConfig,
};

fn noise(x: i64, y: i64, seed: u64) -> u8 {
    sketch_vision::synthetic::value_noise(x, y, seed) as u8
}

/// A 256×240 image: a far background (disparity 8), a square at x 80..180, y 60..180
/// (disparity 24) and a pole 40 px wide at `pole_x` (disparity 40) in front of both. The
/// right image shifts each layer left by its disparity.
fn rendered(pole_x: i64, right: bool) -> Vec<u8> {
    let (far, near, pole) = if right { (8, 24, 40) } else { (0, 0, 0) };
    let mut v = Vec::with_capacity(256 * 240);
    for y in 0..240i64 {
        for x in 0..256i64 {
            v.push(
                if (pole_x - pole..pole_x + 40 - pole).contains(&x) && y >= 30 {
                    noise(x + pole - pole_x, y, 3)
                } else if (80 - near..180 - near).contains(&x) && (60..180).contains(&y) {
                    noise(x + near, y, 2)
                } else {
                    noise(x + far, y, 1)
                },
            );
        }
    }
    v
}

#[test]
fn a_pole_sweeping_across_a_rendered_target_with_the_real_matchers() {
    // The pipeline's matcher: the occlusion judgment reads its failed matches as evidence and
    // is tuned on plain SAD (`PipelineConfig::NEAR_STEREO`), not on the real-texture defaults.
    let stereo = StereoMatcher::new(PipelineConfig::NEAR_STEREO, Kernel::Scalar).unwrap();
    let motion = MotionMatcher::new(MotionConfig::PAPER, Kernel::Scalar).unwrap();
    let mut t = RegionTracker::new(TrackerConfig::DEFAULT).unwrap();
    let mut prev: Option<Vec<u8>> = None;
    let mut seen = Vec::new();
    for f in 0..10 {
        let pole_x = -40 + 28 * f as i64;
        let (l, r) = (rendered(pole_x, false), rendered(pole_x, true));
        let li = GrayImage::new("left", &l, 256, 240).unwrap();
        let ri = GrayImage::new("right", &r, 256, 240).unwrap();
        let s = stereo.match_both(&li, &ri).unwrap();
        if f == 0 {
            let g = s.left.fine.grid;
            t.reset(TargetSelection::pixel_box(
                &g,
                [80.0, 60.0, 180.0, 180.0],
                Some(24.0),
            ))
            .unwrap();
        }
        let m = prev.as_ref().map(|p| {
            let pi = GrayImage::new("prev", p, 256, 240).unwrap();
            motion.match_frames(&pi, &li, None).unwrap()
        });
        let d = s.left.disparity();
        let out = t.update(&TrackInput::new(&s.left, &d, m.as_ref())).unwrap();
        assert_eq!(out.state, TrackState::Visible, "frame {f}");
        assert!(matches!(out.view(), TargetView::Seen { .. }));
        let target = out.target.as_ref().unwrap();
        assert!((target.disparity_px - 24.0).abs() < 1.0, "frame {f}");
        assert!((target.extent.centre().0 - 8.125).abs() < 1.0, "frame {f}");
        // The truth as Python's oracle has it: hidden pixels of the square's columns
        // 80..180 left and right of its centre 130; not occluded at >= 95 % visible.
        let (lo, hi) = (pole_x.max(80), (pole_x + 40).min(180));
        let (left, right) = ((130.min(hi) - lo).max(0), (hi - 130.max(lo)).max(0));
        let want = match (left, right) {
            (l, r) if l + r <= 5 => Appearance::NoOcclusion,
            (l, r) if r > l => Appearance::RightOccluded,
            _ => Appearance::LeftOccluded,
        };
        seen.push((f, out.appearance().unwrap(), want));
        prev = Some(l);
    }
    let wrong: Vec<_> = seen.iter().filter(|(_, got, want)| got != want).collect();
    assert!(wrong.is_empty(), "disagreements: {wrong:?} of {seen:?}");
}
