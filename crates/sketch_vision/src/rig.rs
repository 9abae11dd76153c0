//! The camera rig's geometry, for two priors on an upright target that stands on the floor (the
//! paper's target: a tall pole): where its bottom lies in the image, and how its outline leans.
//!
//! A 16-px cell grid cannot see a low obstacle's top edge across a thin target, and a target's
//! extent fitted to its visible cells loses the hidden bottom. The floor contact follows from
//! the target's disparity alone: depth `Z = f·B/d`, the floor point at that depth lies
//! `Y = H·cos t − D·sin t` below the optical axis with `D = (Z − H·sin t) / cos t` (camera at
//! height `H`, tilted down by `t`), so its row is `cy + f·Y/Z`. With the axes tilted down,
//! vertical lines meet below the image at row `cy + f / tan t`: a pole's bottom lies nearer the
//! image's centre column than its top, and the judged extent leans with it.

use crate::error::{Result, VisionError};

/// Pinhole geometry of both cameras (parallel, same height and tilt; pixels of the fine image).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rig {
    /// Focal length (px).
    pub focal_px: f64,
    /// Distance between the optical centres (m).
    pub baseline_m: f64,
    /// Height of the optical centres above the floor (m).
    pub height_m: f64,
    /// Downward tilt of the optical axes (radians, in `[0, π/2)`).
    pub tilt_rad: f64,
    /// Principal point column (px).
    pub centre_x_px: f64,
    /// Principal point row (px).
    pub centre_y_px: f64,
}

impl Rig {
    /// The simulator's default rig: 256 × 240 px, 60° field of view, B = 0.17 m, 0.6 m high,
    /// tilted down 10°.
    pub fn paper() -> Self {
        Self {
            focal_px: 128.0 / (30f64).to_radians().tan(),
            baseline_m: 0.17,
            height_m: 0.6,
            tilt_rad: 10f64.to_radians(),
            centre_x_px: 128.0,
            centre_y_px: 120.0,
        }
    }

    /// Checks that every field is finite, the focal length, baseline and height positive and
    /// the tilt in `[0, π/2)`.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("rig focal_px", self.focal_px, self.focal_px > 0.0),
            ("rig baseline_m", self.baseline_m, self.baseline_m > 0.0),
            ("rig height_m", self.height_m, self.height_m > 0.0),
            (
                "rig tilt",
                self.tilt_rad,
                (0.0..std::f64::consts::FRAC_PI_2).contains(&self.tilt_rad),
            ),
            ("rig centre_x_px", self.centre_x_px, true),
            ("rig centre_y_px", self.centre_y_px, true),
        ];
        for (field, v, ok) in fields {
            if !(v.is_finite() && ok) {
                return Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    why: "must be finite; focal, baseline, height > 0; tilt in [0, 90) degrees",
                });
            }
        }
        Ok(())
    }

    /// The image row (px) of the floor at the depth of a target with disparity `disparity_px`:
    /// the target's bottom. `None` for a disparity that is not positive and finite, or a floor
    /// point that is not in front of the camera.
    pub fn floor_row_px(&self, disparity_px: f64) -> Option<f64> {
        if !(disparity_px.is_finite() && disparity_px > 0.0) {
            return None;
        }
        let (s, c) = self.tilt_rad.sin_cos();
        let z = self.focal_px * self.baseline_m / disparity_px;
        let d = (z - self.height_m * s) / c;
        let y = self.height_m * c - d * s;
        (d > 0.0).then(|| self.centre_y_px + self.focal_px * y / z)
    }

    /// The row (px) where the images of vertical lines meet, below the image; `None` without
    /// tilt (then they are image columns).
    pub fn vanishing_row_px(&self) -> Option<f64> {
        let t = self.tilt_rad.tan();
        (t > 1e-9).then(|| self.centre_y_px + self.focal_px / t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_floor_row_by_hand() {
        let r = Rig::paper();
        // d = f·B / Z at Z = 1.5 m.
        let d = r.focal_px * 0.17 / 1.5;
        let (s, c) = r.tilt_rad.sin_cos();
        let dist = (1.5 - 0.6 * s) / c;
        let want = 120.0 + r.focal_px * (0.6 * c - dist * s) / 1.5;
        assert!((r.floor_row_px(d).unwrap() - want).abs() < 1e-9);
        // Nearer targets stand lower in the image.
        assert!(r.floor_row_px(40.0).unwrap() > r.floor_row_px(20.0).unwrap());
        // Untilted, the floor at depth Z lies f·H/Z below the centre row.
        let flat = Rig {
            tilt_rad: 0.0,
            ..Rig::paper()
        };
        let z = flat.focal_px * 0.17 / 20.0;
        let v = flat.floor_row_px(20.0).unwrap();
        assert!((v - (120.0 + flat.focal_px * 0.6 / z)).abs() < 1e-9);
        assert_eq!(flat.vanishing_row_px(), None);
        assert_eq!(r.floor_row_px(0.0), None);
        assert_eq!(r.floor_row_px(f64::NAN), None);
    }

    #[test]
    fn vertical_lines_meet_below_the_image() {
        let r = Rig::paper();
        let v = r.vanishing_row_px().unwrap();
        assert!((v - (120.0 + r.focal_px / 10f64.to_radians().tan())).abs() < 1e-9);
        assert!(v > 240.0);
    }

    #[test]
    fn bad_rigs_are_rejected() {
        assert!(Rig::paper().validate().is_ok());
        for bad in [
            Rig {
                focal_px: 0.0,
                ..Rig::paper()
            },
            Rig {
                height_m: f64::NAN,
                ..Rig::paper()
            },
            Rig {
                tilt_rad: 2.0,
                ..Rig::paper()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
