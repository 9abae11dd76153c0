//! Borrowed 8-bit grey images (row-major `&[u8]` plus size) and the 2×2 pyramid step.

use crate::error::{Result, VisionError};

/// A borrowed, row-major 8-bit grey image. Pixel `(x, y)` is `data[y * width + x]`.
#[derive(Debug, Clone, Copy)]
pub struct GrayImage<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
}

impl<'a> GrayImage<'a> {
    /// Wraps a buffer, checking that it holds exactly `width * height` pixels and is not empty.
    /// `what` names the image in error messages ("left", "prev", ...).
    pub fn new(what: &'static str, data: &'a [u8], width: usize, height: usize) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(VisionError::Empty {
                what,
                width,
                height,
            });
        }
        if width.checked_mul(height) != Some(data.len()) {
            return Err(VisionError::BadBuffer {
                what,
                len: data.len(),
                width,
                height,
            });
        }
        Ok(Self {
            data,
            width,
            height,
        })
    }

    /// The pixel buffer.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }
}

/// Halves an image by 2×2 averaging with rounding: `(a + b + c + d + 2) / 4`.
/// The result is `(width / 2) × (height / 2)`; an odd last column or row is dropped.
pub fn downsample_2x2(image: &GrayImage<'_>) -> Vec<u8> {
    let (w, cw, ch) = (image.width, image.width / 2, image.height / 2);
    let src = image.data;
    let mut out = Vec::with_capacity(cw * ch);
    for y in 0..ch {
        let top = &src[2 * y * w..2 * y * w + 2 * cw];
        let bottom = &src[(2 * y + 1) * w..(2 * y + 1) * w + 2 * cw];
        out.extend(
            top.chunks_exact(2)
                .zip(bottom.chunks_exact(2))
                .map(|(t, b)| {
                    ((u16::from(t[0]) + u16::from(t[1]) + u16::from(b[0]) + u16::from(b[1]) + 2)
                        / 4) as u8
                }),
        );
    }
    out
}

/// Checks that two images have the same size.
pub(crate) fn same_shape(
    first: (&'static str, &GrayImage<'_>),
    second: (&'static str, &GrayImage<'_>),
) -> Result<()> {
    let (a, b) = (first.1, second.1);
    if a.width != b.width || a.height != b.height {
        return Err(VisionError::ShapeMismatch {
            first: first.0,
            w1: a.width,
            h1: a.height,
            second: second.0,
            w2: b.width,
            h2: b.height,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_wrong_length_and_empty() {
        assert!(matches!(
            GrayImage::new("left", &[0; 5], 2, 3),
            Err(VisionError::BadBuffer { .. })
        ));
        assert!(matches!(
            GrayImage::new("left", &[], 0, 3),
            Err(VisionError::Empty { .. })
        ));
    }

    #[test]
    fn downsample_rounds_half_up_and_drops_odd_edge() {
        // 3x2 image: the odd third column is dropped.
        let data = [1, 2, 9, 3, 4, 9];
        let img = GrayImage::new("t", &data, 3, 2).unwrap();
        // (1 + 2 + 3 + 4 + 2) / 4 = 3
        assert_eq!(downsample_2x2(&img), vec![3]);
        let data = [0, 1, 0, 1];
        let img = GrayImage::new("t", &data, 2, 2).unwrap();
        // (0 + 1 + 0 + 1 + 2) / 4 = 1 (0.5 rounds up)
        assert_eq!(downsample_2x2(&img), vec![1]);
    }
}
