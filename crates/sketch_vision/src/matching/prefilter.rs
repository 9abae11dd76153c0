//! An optional prefilter of both images before the SAD, as OpenCV's `StereoBM` does by default:
//! the horizontal Sobel response, clipped to `±cap` and offset by `cap` so that it stays a `u8`.
//!
//! Why: two real cameras differ in gain, offset and vignetting, and plain SAD puts its minimum
//! where the grey levels agree best, not where the texture does. The x-gradient ignores any
//! offset and is far less sensitive to a gain or a slow brightness ramp; the clip keeps a
//! single strong edge from outweighing the rest of the block. The exact definition is in
//! `docs/matching.md` ("Prefilter").

use super::image::GrayImage;

/// Which prefilter the stereo matcher applies to both images of each level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Prefilter {
    /// Match the grey levels as they are.
    None,
    /// Match `clamp(Sobel_x, −cap, cap) + cap` (OpenCV's `PREFILTER_XSOBEL`).
    XSobel,
}

/// Largest `prefilter_cap`: `2·cap` must fit a `u8`.
pub const MAX_CAP: u8 = 127;

/// The x-Sobel response of every pixel, clipped to `±cap` and offset by `cap`:
/// `g = (I[y−1][x+1] + 2·I[y][x+1] + I[y+1][x+1]) − (I[y−1][x−1] + 2·I[y][x−1] + I[y+1][x−1])`,
/// reading outside the image as the nearest edge pixel. `cap` must be `1..=MAX_CAP`.
pub fn xsobel(image: &GrayImage<'_>, cap: u8) -> Vec<u8> {
    debug_assert!((1..=MAX_CAP).contains(&cap));
    let (w, h, d) = (image.width(), image.height(), image.data());
    let cap = i16::from(cap);
    let mut out = vec![0u8; w * h];
    // Per row: the vertical [1 2 1] sum of each column (at most 4·255, an i16), then the
    // horizontal difference; the interior loops have no edge tests, so they vectorise.
    let mut col = vec![0i16; w];
    let clip = |g: i16| (g.clamp(-cap, cap) + cap) as u8;
    for y in 0..h {
        let up = &d[y.saturating_sub(1) * w..][..w];
        let mid = &d[y * w..][..w];
        let down = &d[(y + 1).min(h - 1) * w..][..w];
        for (((c, &u), &m), &v) in col.iter_mut().zip(up).zip(mid).zip(down) {
            *c = i16::from(u) + 2 * i16::from(m) + i16::from(v);
        }
        let row = &mut out[y * w..][..w];
        if w == 1 {
            row[0] = clip(0);
            continue;
        }
        row[0] = clip(col[1] - col[0]);
        row[w - 1] = clip(col[w - 1] - col[w - 2]);
        for ((o, &l), &r) in row[1..w - 1].iter_mut().zip(&col[..w - 2]).zip(&col[2..]) {
            *o = clip(r - l);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_response_and_edges() {
        // 3x3: columns 0, 10, 40 in every row.
        let data = [0u8, 10, 40, 0, 10, 40, 0, 10, 40];
        let img = GrayImage::new("t", &data, 3, 3).unwrap();
        // x = 0: right col 10, left (replicated) 0: 4·10 = 40, clipped to 31, + 31 = 62.
        // x = 1: 4·(40 − 0) = 160 → 62; x = 2: 4·(40 − 10) = 120 → 62.
        assert_eq!(xsobel(&img, 31), vec![62; 9]);
        // With a large cap: 40 + 100, 160 + 100, 120 + 100.
        assert_eq!(xsobel(&img, 127)[..3], [127 + 40, 127 + 127, 127 + 120]);
        // Falling edges go below the offset.
        let data = [40u8, 10, 0];
        let img = GrayImage::new("t", &data, 3, 1).unwrap();
        // One row: the vertical sum is 4·I. x = 0: 4·(10 − 40) = −120; x = 1: 4·(0 − 40) =
        // −160; x = 2: 4·(0 − 10) = −40; cap 127: 7, 0, 87.
        assert_eq!(xsobel(&img, 127), vec![7, 0, 87]);
    }

    #[test]
    fn offset_is_removed_exactly() {
        let data: Vec<u8> = (0..64u32).map(|i| ((i * 37) % 200) as u8).collect();
        let brighter: Vec<u8> = data.iter().map(|&v| v + 40).collect();
        let a = GrayImage::new("a", &data, 8, 8).unwrap();
        let b = GrayImage::new("b", &brighter, 8, 8).unwrap();
        assert_eq!(xsobel(&a, 31), xsobel(&b, 31));
    }
}
