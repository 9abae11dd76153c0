//! The Python-side configs. Defaults come from the core's `PAPER` constants, so they are defined
//! once. Sizes are taken as Python ints and checked on conversion, so that a negative or absurd
//! value gets a `VisionError` naming the field rather than an overflow.

use pyo3::prelude::*;
use sketch_vision::{
    Kernel, LevelConfig, LrRule, Prefilter, SubpixelFit, Thresholds, UniquenessSpan,
};

use crate::args::named_args;
use crate::{vision_error, CoreError};

named_args! {
    stereo_coarse_cols: i64 = "invalid config", "coarse_cols", "a 64-bit int";
    stereo_coarse_rows: i64 = "invalid config", "coarse_rows", "a 64-bit int";
    stereo_coarse_block: i64 = "invalid config", "coarse_block", "a 64-bit int";
    stereo_coarse_search_w: i64 = "invalid config", "coarse_search_w", "a 64-bit int";
    stereo_coarse_search_h: i64 = "invalid config", "coarse_search_h", "a 64-bit int";
    stereo_fine_cols: i64 = "invalid config", "fine_cols", "a 64-bit int";
    stereo_fine_rows: i64 = "invalid config", "fine_rows", "a 64-bit int";
    stereo_fine_block: i64 = "invalid config", "fine_block", "a 64-bit int";
    stereo_fine_search_w: i64 = "invalid config", "fine_search_w", "a 64-bit int";
    stereo_fine_search_h: i64 = "invalid config", "fine_search_h", "a 64-bit int";
    stereo_min_texture: f64 = "invalid config", "min_texture", "a float";
    stereo_uniqueness: f64 = "invalid config", "uniqueness", "a float";
    stereo_uniqueness_span: String = "invalid config", "uniqueness_span", "'dx' or 'dxdy'";
    stereo_reject_cut_edge: bool = "invalid config", "reject_cut_edge", "a bool";
    stereo_low_texture_uniqueness: f64 = "invalid config", "low_texture_uniqueness", "a float";
    stereo_lr_tolerance: i64 = "invalid config", "lr_tolerance", "a 64-bit int";
    stereo_lr_rule: String = "invalid config", "lr_rule", "'centre' or 'overlap'";
    stereo_max_dy_from_median: f64 = "invalid config", "max_dy_from_median", "a float";
    stereo_rematch: bool = "invalid config", "rematch", "a bool";
    stereo_subpixel: bool = "invalid config", "subpixel", "a bool";
    stereo_subpixel_fit: String = "invalid config", "subpixel_fit", "'equiangular' or 'parabola'";
    stereo_prefilter: String = "invalid config", "prefilter", "'none' or 'xsobel'";
    stereo_prefilter_cap: i64 = "invalid config", "prefilter_cap", "a 64-bit int";
    stereo_parallel: bool = "invalid config", "parallel", "a bool";
    stereo_kernel: String = "invalid config", "kernel", "'auto', 'scalar' or 'simd'";
}
named_args! {
    motion_cols: i64 = "invalid config", "cols", "a 64-bit int";
    motion_rows: i64 = "invalid config", "rows", "a 64-bit int";
    motion_block: i64 = "invalid config", "block", "a 64-bit int";
    motion_search_w: i64 = "invalid config", "search_w", "a 64-bit int";
    motion_search_h: i64 = "invalid config", "search_h", "a 64-bit int";
    motion_min_texture: f64 = "invalid config", "min_texture", "a float";
    motion_uniqueness: f64 = "invalid config", "uniqueness", "a float";
    motion_parallel: bool = "invalid config", "parallel", "a bool";
    motion_kernel: String = "invalid config", "kernel", "'auto', 'scalar' or 'simd'";
}

const S: sketch_vision::StereoConfig = sketch_vision::StereoConfig::PAPER;
const M: sketch_vision::MotionConfig = sketch_vision::MotionConfig::PAPER;

fn size(field: &str, v: i64) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| {
        vision_error(format!(
            "invalid config: {field} = {v} (must be a positive size)"
        ))
    })
}

/// A level's config error under the Python fields' names: the core names the field of a level
/// without the level (`cols`, "level coarse"; a search area "must be block..=1024 pixels"), this
/// config spells them `coarse_cols`, `coarse_block`.
fn level_field(e: sketch_vision::VisionError, prefix: &str) -> PyErr {
    match e {
        sketch_vision::VisionError::InvalidConfig { field, value, why } => vision_error(format!(
            "invalid config: {prefix}{field} = {value} ({})",
            why.replace("block", &format!("{prefix}block"))
        )),
        other => CoreError(other).into(),
    }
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

/// Parses `"dx" | "dxdy"`.
fn uniqueness_span(name: &str) -> PyResult<UniquenessSpan> {
    match name {
        "dx" => Ok(UniquenessSpan::Dx),
        "dxdy" => Ok(UniquenessSpan::DxDy),
        other => Err(vision_error(format!(
            "invalid config: uniqueness_span = {other:?} (must be 'dx' or 'dxdy')"
        ))),
    }
}

/// The Python name of a span.
fn uniqueness_span_name(span: UniquenessSpan) -> String {
    match span {
        UniquenessSpan::Dx => "dx",
        UniquenessSpan::DxDy => "dxdy",
    }
    .to_string()
}

/// Parses `"centre" | "overlap"`.
fn lr_rule(name: &str) -> PyResult<LrRule> {
    match name {
        "centre" => Ok(LrRule::Centre),
        "overlap" => Ok(LrRule::Overlap),
        other => Err(vision_error(format!(
            "invalid config: lr_rule = {other:?} (must be 'centre' or 'overlap')"
        ))),
    }
}

/// The Python name of a left–right rule.
fn lr_rule_name(rule: LrRule) -> String {
    match rule {
        LrRule::Centre => "centre",
        LrRule::Overlap => "overlap",
    }
    .to_string()
}

/// Parses `"none" | "xsobel"`.
fn prefilter(name: &str) -> PyResult<Prefilter> {
    match name {
        "none" => Ok(Prefilter::None),
        "xsobel" => Ok(Prefilter::XSobel),
        other => Err(vision_error(format!(
            "invalid config: prefilter = {other:?} (must be 'none' or 'xsobel')"
        ))),
    }
}

/// The Python name of a prefilter.
fn prefilter_name(p: Prefilter) -> String {
    match p {
        Prefilter::None => "none",
        Prefilter::XSobel => "xsobel",
    }
    .to_string()
}

/// Coarse-to-fine stereo settings; the defaults are the paper's (see docs/matching.md).
#[pyclass(module = "stereo_sketch._native", get_all, eq, from_py_object)]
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
    uniqueness_span: String,
    reject_cut_edge: bool,
    low_texture_uniqueness: f64,
    lr_tolerance: i64,
    lr_rule: String,
    max_dy_from_median: f64,
    rematch: bool,
    subpixel: bool,
    subpixel_fit: String,
    prefilter: String,
    prefilter_cap: i64,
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
        uniqueness_span = uniqueness_span_name(S.uniqueness_span),
        reject_cut_edge = S.reject_cut_edge,
        low_texture_uniqueness = S.low_texture_uniqueness,
        lr_tolerance = S.lr_tolerance as i64,
        lr_rule = lr_rule_name(S.lr_rule),
        max_dy_from_median = S.max_dy_from_median,
        rematch = S.rematch,
        subpixel = S.subpixel,
        subpixel_fit = subpixel_fit_name(S.subpixel_fit),
        prefilter = prefilter_name(S.prefilter),
        prefilter_cap = i64::from(S.prefilter_cap),
        parallel = S.parallel,
        kernel = "auto".to_string(),
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = stereo_coarse_cols)] coarse_cols: i64,
        #[pyo3(from_py_with = stereo_coarse_rows)] coarse_rows: i64,
        #[pyo3(from_py_with = stereo_coarse_block)] coarse_block: i64,
        #[pyo3(from_py_with = stereo_coarse_search_w)] coarse_search_w: i64,
        #[pyo3(from_py_with = stereo_coarse_search_h)] coarse_search_h: i64,
        #[pyo3(from_py_with = stereo_fine_cols)] fine_cols: i64,
        #[pyo3(from_py_with = stereo_fine_rows)] fine_rows: i64,
        #[pyo3(from_py_with = stereo_fine_block)] fine_block: i64,
        #[pyo3(from_py_with = stereo_fine_search_w)] fine_search_w: i64,
        #[pyo3(from_py_with = stereo_fine_search_h)] fine_search_h: i64,
        #[pyo3(from_py_with = stereo_min_texture)] min_texture: f64,
        #[pyo3(from_py_with = stereo_uniqueness)] uniqueness: f64,
        #[pyo3(from_py_with = stereo_uniqueness_span)] uniqueness_span: String,
        #[pyo3(from_py_with = stereo_reject_cut_edge)] reject_cut_edge: bool,
        #[pyo3(from_py_with = stereo_low_texture_uniqueness)] low_texture_uniqueness: f64,
        #[pyo3(from_py_with = stereo_lr_tolerance)] lr_tolerance: i64,
        #[pyo3(from_py_with = stereo_lr_rule)] lr_rule: String,
        #[pyo3(from_py_with = stereo_max_dy_from_median)] max_dy_from_median: f64,
        #[pyo3(from_py_with = stereo_rematch)] rematch: bool,
        #[pyo3(from_py_with = stereo_subpixel)] subpixel: bool,
        #[pyo3(from_py_with = stereo_subpixel_fit)] subpixel_fit: String,
        #[pyo3(from_py_with = stereo_prefilter)] prefilter: String,
        #[pyo3(from_py_with = stereo_prefilter_cap)] prefilter_cap: i64,
        #[pyo3(from_py_with = stereo_parallel)] parallel: bool,
        #[pyo3(from_py_with = stereo_kernel)] kernel: String,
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
            uniqueness_span,
            reject_cut_edge,
            low_texture_uniqueness,
            lr_tolerance,
            lr_rule,
            max_dy_from_median,
            rematch,
            subpixel,
            subpixel_fit,
            prefilter,
            prefilter_cap,
            parallel,
            kernel,
        };
        c.to_core()?;
        Ok(c)
    }

    /// Sets one field, checked as the constructor checks it: a value of the wrong type or out
    /// of range is a `VisionError` naming the field, and the config is then unchanged.
    fn __setattr__(&mut self, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut next = self.clone();
        match name {
            "coarse_cols" => next.coarse_cols = stereo_coarse_cols(value)?,
            "coarse_rows" => next.coarse_rows = stereo_coarse_rows(value)?,
            "coarse_block" => next.coarse_block = stereo_coarse_block(value)?,
            "coarse_search_w" => next.coarse_search_w = stereo_coarse_search_w(value)?,
            "coarse_search_h" => next.coarse_search_h = stereo_coarse_search_h(value)?,
            "fine_cols" => next.fine_cols = stereo_fine_cols(value)?,
            "fine_rows" => next.fine_rows = stereo_fine_rows(value)?,
            "fine_block" => next.fine_block = stereo_fine_block(value)?,
            "fine_search_w" => next.fine_search_w = stereo_fine_search_w(value)?,
            "fine_search_h" => next.fine_search_h = stereo_fine_search_h(value)?,
            "min_texture" => next.min_texture = stereo_min_texture(value)?,
            "uniqueness" => next.uniqueness = stereo_uniqueness(value)?,
            "uniqueness_span" => next.uniqueness_span = stereo_uniqueness_span(value)?,
            "reject_cut_edge" => next.reject_cut_edge = stereo_reject_cut_edge(value)?,
            "low_texture_uniqueness" => {
                next.low_texture_uniqueness = stereo_low_texture_uniqueness(value)?
            }
            "lr_tolerance" => next.lr_tolerance = stereo_lr_tolerance(value)?,
            "lr_rule" => next.lr_rule = stereo_lr_rule(value)?,
            "max_dy_from_median" => next.max_dy_from_median = stereo_max_dy_from_median(value)?,
            "rematch" => next.rematch = stereo_rematch(value)?,
            "subpixel" => next.subpixel = stereo_subpixel(value)?,
            "subpixel_fit" => next.subpixel_fit = stereo_subpixel_fit(value)?,
            "prefilter" => next.prefilter = stereo_prefilter(value)?,
            "prefilter_cap" => next.prefilter_cap = stereo_prefilter_cap(value)?,
            "parallel" => next.parallel = stereo_parallel(value)?,
            "kernel" => next.kernel = stereo_kernel(value)?,
            other => {
                return Err(pyo3::exceptions::PyAttributeError::new_err(format!(
                    "{} has no field {other:?}",
                    "StereoConfig"
                )))
            }
        }
        next.to_core()?;
        *self = next;
        Ok(())
    }

    /// The visual pipeline's named default: the paper's sizes with a coarse search of 96
    /// instead of 64 coarse px, so that the target is still matched 0.25–0.4 m ahead, where
    /// the goal is. `VisualPipeline(stereo=None)` uses exactly this; `StereoConfig()` is the
    /// paper's matcher, and a pipeline given it uses the paper's search.
    #[staticmethod]
    fn pipeline_default() -> PyResult<Self> {
        Self::pipeline()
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
        Self::of_core(&S)
    }

    /// The pipeline's default (`PipelineConfig::DEFAULT.stereo`): what `VisualPipeline` uses
    /// when it is given no stereo config.
    pub(crate) fn pipeline() -> PyResult<Self> {
        Self::of_core(&sketch_vision::pipeline::PipelineConfig::DEFAULT.stereo)
    }

    /// A core config as the Python one, with the automatic kernel.
    fn of_core(c: &sketch_vision::StereoConfig) -> PyResult<Self> {
        Self::new(
            c.coarse.cols as i64,
            c.coarse.rows as i64,
            c.coarse.block as i64,
            c.coarse.search_w as i64,
            c.coarse.search_h as i64,
            c.fine.cols as i64,
            c.fine.rows as i64,
            c.fine.block as i64,
            c.fine.search_w as i64,
            c.fine.search_h as i64,
            c.thresholds.min_texture,
            c.thresholds.uniqueness,
            uniqueness_span_name(c.uniqueness_span),
            c.reject_cut_edge,
            c.low_texture_uniqueness,
            c.lr_tolerance as i64,
            lr_rule_name(c.lr_rule),
            c.max_dy_from_median,
            c.rematch,
            c.subpixel,
            subpixel_fit_name(c.subpixel_fit),
            prefilter_name(c.prefilter),
            i64::from(c.prefilter_cap),
            c.parallel,
            "auto".to_string(),
        )
    }

    /// The core config and kernel, validated.
    pub(crate) fn to_core(&self) -> PyResult<(sketch_vision::StereoConfig, Kernel)> {
        let tol = self.lr_tolerance;
        let cap = self.prefilter_cap;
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
            uniqueness_span: uniqueness_span(&self.uniqueness_span)?,
            reject_cut_edge: self.reject_cut_edge,
            low_texture_uniqueness: self.low_texture_uniqueness,
            lr_tolerance: u32::try_from(tol).map_err(|_| {
                vision_error(format!(
                    "invalid config: lr_tolerance = {tol} (must be >= 0)"
                ))
            })?,
            lr_rule: lr_rule(&self.lr_rule)?,
            max_dy_from_median: self.max_dy_from_median,
            rematch: self.rematch,
            subpixel: self.subpixel,
            subpixel_fit: subpixel_fit(&self.subpixel_fit)?,
            prefilter: prefilter(&self.prefilter)?,
            prefilter_cap: u8::try_from(cap).map_err(|_| {
                vision_error(format!(
                    "invalid config: prefilter_cap = {cap} (must be 1..=127)"
                ))
            })?,
            parallel: self.parallel,
        };
        cfg.coarse
            .validate("coarse")
            .map_err(|e| level_field(e, "coarse_"))?;
        cfg.fine
            .validate("fine")
            .map_err(|e| level_field(e, "fine_"))?;
        cfg.validate().map_err(CoreError)?;
        Ok((cfg, kernel(&self.kernel)?))
    }
}

/// Motion matcher settings; the defaults are the paper's.
#[pyclass(module = "stereo_sketch._native", get_all, eq, from_py_object)]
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
        #[pyo3(from_py_with = motion_cols)] cols: i64,
        #[pyo3(from_py_with = motion_rows)] rows: i64,
        #[pyo3(from_py_with = motion_block)] block: i64,
        #[pyo3(from_py_with = motion_search_w)] search_w: i64,
        #[pyo3(from_py_with = motion_search_h)] search_h: i64,
        #[pyo3(from_py_with = motion_min_texture)] min_texture: f64,
        #[pyo3(from_py_with = motion_uniqueness)] uniqueness: f64,
        #[pyo3(from_py_with = motion_parallel)] parallel: bool,
        #[pyo3(from_py_with = motion_kernel)] kernel: String,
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

    /// Sets one field, checked as the constructor checks it: a value of the wrong type or out
    /// of range is a `VisionError` naming the field, and the config is then unchanged.
    fn __setattr__(&mut self, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let mut next = self.clone();
        match name {
            "cols" => next.cols = motion_cols(value)?,
            "rows" => next.rows = motion_rows(value)?,
            "block" => next.block = motion_block(value)?,
            "search_w" => next.search_w = motion_search_w(value)?,
            "search_h" => next.search_h = motion_search_h(value)?,
            "min_texture" => next.min_texture = motion_min_texture(value)?,
            "uniqueness" => next.uniqueness = motion_uniqueness(value)?,
            "parallel" => next.parallel = motion_parallel(value)?,
            "kernel" => next.kernel = motion_kernel(value)?,
            other => {
                return Err(pyo3::exceptions::PyAttributeError::new_err(format!(
                    "{} has no field {other:?}",
                    "MotionConfig"
                )))
            }
        }
        next.to_core()?;
        *self = next;
        Ok(())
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
