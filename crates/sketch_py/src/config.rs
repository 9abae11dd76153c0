//! The Python-side configs. Defaults come from the core's `PAPER` constants, so they are defined
//! once. Sizes are taken as Python ints and checked on conversion, so that a negative or absurd
//! value gets a `VisionError` naming the field rather than an overflow.

use pyo3::prelude::*;
use sketch_vision::{Kernel, LevelConfig, SubpixelFit, Thresholds};

use crate::{vision_error, CoreError};

const S: sketch_vision::StereoConfig = sketch_vision::StereoConfig::PAPER;
const M: sketch_vision::MotionConfig = sketch_vision::MotionConfig::PAPER;

fn size(field: &str, v: i64) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| {
        vision_error(format!(
            "invalid config: {field} = {v} (must be a positive size)"
        ))
    })
}

/// Parses `"auto" | "scalar" | "simd"`.
pub(crate) fn kernel(name: &str) -> PyResult<Kernel> {
    match name {
        "auto" => Ok(Kernel::auto()),
        "scalar" => Ok(Kernel::Scalar),
        "simd" => {
            if sketch_vision::simd_available() {
                Ok(Kernel::Simd)
            } else {
                Err(CoreError(sketch_vision::VisionError::SimdUnavailable).into())
            }
        }
        other => Err(vision_error(format!(
            "invalid config: kernel = {other:?} (must be 'auto', 'scalar' or 'simd')"
        ))),
    }
}

/// Parses `"equiangular" | "parabola"`.
fn subpixel_fit(name: &str) -> PyResult<SubpixelFit> {
    match name {
        "equiangular" => Ok(SubpixelFit::Equiangular),
        "parabola" => Ok(SubpixelFit::Parabola),
        other => Err(vision_error(format!(
            "invalid config: subpixel_fit = {other:?} (must be 'equiangular' or 'parabola')"
        ))),
    }
}

/// The Python name of a fit.
fn subpixel_fit_name(fit: SubpixelFit) -> String {
    match fit {
        SubpixelFit::Equiangular => "equiangular",
        SubpixelFit::Parabola => "parabola",
    }
    .to_string()
}

/// Coarse-to-fine stereo settings; the defaults are the paper's (see docs/matching.md).
#[pyclass(module = "stereo_sketch._native", get_all, set_all, eq, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub struct StereoConfig {
    coarse_cols: i64,
    coarse_rows: i64,
    coarse_block: i64,
    coarse_search_w: i64,
    coarse_search_h: i64,
    fine_cols: i64,
    fine_rows: i64,
    fine_block: i64,
    fine_search_w: i64,
    fine_search_h: i64,
    min_texture: f64,
    uniqueness: f64,
    lr_tolerance: i64,
    subpixel: bool,
    subpixel_fit: String,
    parallel: bool,
    kernel: String,
}

#[pymethods]
impl StereoConfig {
    #[new]
    #[pyo3(signature = (
        *,
        coarse_cols = S.coarse.cols as i64,
        coarse_rows = S.coarse.rows as i64,
        coarse_block = S.coarse.block as i64,
        coarse_search_w = S.coarse.search_w as i64,
        coarse_search_h = S.coarse.search_h as i64,
        fine_cols = S.fine.cols as i64,
        fine_rows = S.fine.rows as i64,
        fine_block = S.fine.block as i64,
        fine_search_w = S.fine.search_w as i64,
        fine_search_h = S.fine.search_h as i64,
        min_texture = S.thresholds.min_texture,
        uniqueness = S.thresholds.uniqueness,
        lr_tolerance = S.lr_tolerance as i64,
        subpixel = S.subpixel,
        subpixel_fit = subpixel_fit_name(S.subpixel_fit),
        parallel = S.parallel,
        kernel = "auto".to_string(),
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        coarse_cols: i64,
        coarse_rows: i64,
        coarse_block: i64,
        coarse_search_w: i64,
        coarse_search_h: i64,
        fine_cols: i64,
        fine_rows: i64,
        fine_block: i64,
        fine_search_w: i64,
        fine_search_h: i64,
        min_texture: f64,
        uniqueness: f64,
        lr_tolerance: i64,
        subpixel: bool,
        subpixel_fit: String,
        parallel: bool,
        kernel: String,
    ) -> PyResult<Self> {
        let c = Self {
            coarse_cols,
            coarse_rows,
            coarse_block,
            coarse_search_w,
            coarse_search_h,
            fine_cols,
            fine_rows,
            fine_block,
            fine_search_w,
            fine_search_h,
            min_texture,
            uniqueness,
            lr_tolerance,
            subpixel,
            subpixel_fit,
            parallel,
            kernel,
        };
        c.to_core()?;
        Ok(c)
    }

    fn __repr__(&self) -> String {
        format!("{self:?}")
            .replacen("StereoConfig {", "StereoConfig(", 1)
            .replace(": ", "=")
            .replace(" }", ")")
    }
}

impl StereoConfig {
    /// The paper's defaults.
    pub(crate) fn paper() -> PyResult<Self> {
        Self::new(
            S.coarse.cols as i64,
            S.coarse.rows as i64,
            S.coarse.block as i64,
            S.coarse.search_w as i64,
            S.coarse.search_h as i64,
            S.fine.cols as i64,
            S.fine.rows as i64,
            S.fine.block as i64,
            S.fine.search_w as i64,
            S.fine.search_h as i64,
            S.thresholds.min_texture,
            S.thresholds.uniqueness,
            S.lr_tolerance as i64,
            S.subpixel,
            subpixel_fit_name(S.subpixel_fit),
            S.parallel,
            "auto".to_string(),
        )
    }

    /// The core config and kernel, validated.
    pub(crate) fn to_core(&self) -> PyResult<(sketch_vision::StereoConfig, Kernel)> {
        let tol = self.lr_tolerance;
        let cfg = sketch_vision::StereoConfig {
            coarse: LevelConfig {
                cols: size("coarse_cols", self.coarse_cols)?,
                rows: size("coarse_rows", self.coarse_rows)?,
                block: size("coarse_block", self.coarse_block)?,
                search_w: size("coarse_search_w", self.coarse_search_w)?,
                search_h: size("coarse_search_h", self.coarse_search_h)?,
            },
            fine: LevelConfig {
                cols: size("fine_cols", self.fine_cols)?,
                rows: size("fine_rows", self.fine_rows)?,
                block: size("fine_block", self.fine_block)?,
                search_w: size("fine_search_w", self.fine_search_w)?,
                search_h: size("fine_search_h", self.fine_search_h)?,
            },
            thresholds: Thresholds {
                min_texture: self.min_texture,
                uniqueness: self.uniqueness,
            },
            lr_tolerance: u32::try_from(tol).map_err(|_| {
                vision_error(format!(
                    "invalid config: lr_tolerance = {tol} (must be >= 0)"
                ))
            })?,
            subpixel: self.subpixel,
            subpixel_fit: subpixel_fit(&self.subpixel_fit)?,
            parallel: self.parallel,
        };
        cfg.validate().map_err(CoreError)?;
        Ok((cfg, kernel(&self.kernel)?))
    }
}

/// Motion matcher settings; the defaults are the paper's.
#[pyclass(module = "stereo_sketch._native", get_all, set_all, eq, from_py_object)]
#[derive(Clone, Debug, PartialEq)]
pub struct MotionConfig {
    cols: i64,
    rows: i64,
    block: i64,
    search_w: i64,
    search_h: i64,
    min_texture: f64,
    uniqueness: f64,
    parallel: bool,
    kernel: String,
}

#[pymethods]
impl MotionConfig {
    #[new]
    #[pyo3(signature = (
        *,
        cols = M.level.cols as i64,
        rows = M.level.rows as i64,
        block = M.level.block as i64,
        search_w = M.level.search_w as i64,
        search_h = M.level.search_h as i64,
        min_texture = M.thresholds.min_texture,
        uniqueness = M.thresholds.uniqueness,
        parallel = M.parallel,
        kernel = "auto".to_string(),
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        cols: i64,
        rows: i64,
        block: i64,
        search_w: i64,
        search_h: i64,
        min_texture: f64,
        uniqueness: f64,
        parallel: bool,
        kernel: String,
    ) -> PyResult<Self> {
        let c = Self {
            cols,
            rows,
            block,
            search_w,
            search_h,
            min_texture,
            uniqueness,
            parallel,
            kernel,
        };
        c.to_core()?;
        Ok(c)
    }

    fn __repr__(&self) -> String {
        format!("{self:?}")
            .replacen("MotionConfig {", "MotionConfig(", 1)
            .replace(": ", "=")
            .replace(" }", ")")
    }
}

impl MotionConfig {
    /// The paper's defaults.
    pub(crate) fn paper() -> PyResult<Self> {
        Self::new(
            M.level.cols as i64,
            M.level.rows as i64,
            M.level.block as i64,
            M.level.search_w as i64,
            M.level.search_h as i64,
            M.thresholds.min_texture,
            M.thresholds.uniqueness,
            M.parallel,
            "auto".to_string(),
        )
    }

    /// The core config and kernel, validated.
    pub(crate) fn to_core(&self) -> PyResult<(sketch_vision::MotionConfig, Kernel)> {
        let cfg = sketch_vision::MotionConfig {
            level: LevelConfig {
                cols: size("cols", self.cols)?,
                rows: size("rows", self.rows)?,
                block: size("block", self.block)?,
                search_w: size("search_w", self.search_w)?,
                search_h: size("search_h", self.search_h)?,
            },
            thresholds: Thresholds {
                min_texture: self.min_texture,
                uniqueness: self.uniqueness,
            },
            parallel: self.parallel,
        };
        cfg.validate().map_err(CoreError)?;
        Ok((cfg, kernel(&self.kernel)?))
    }
}
