//! The matcher classes and their per-cell result objects.

use numpy::{PyArray2, PyArrayMethods, PyReadonlyArray3, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use sketch_vision::{GridMatch, Reference};

use crate::args::named_args;
use crate::arrays::{gray, grid_array, readonly_2d};
use crate::config;
use crate::{vision_error, CoreError};

named_args! {
    stereo_config: Option<config::StereoConfig> = "invalid argument", "config", "a StereoConfig or None";
    motion_config: Option<config::MotionConfig> = "invalid argument", "config", "a MotionConfig or None";
    reference_arg: String = "invalid argument", "reference", "'left' or 'right'";
}

fn reference(name: &str) -> PyResult<Reference> {
    match name {
        "left" => Ok(Reference::Left),
        "right" => Ok(Reference::Right),
        other => Err(vision_error(format!(
            "reference must be 'left' or 'right', got {other:?}"
        ))),
    }
}

fn reference_name(r: Reference) -> &'static str {
    match r {
        Reference::Left => "left",
        Reference::Right => "right",
    }
}

/// Per-cell fields shared by the stereo and motion results.
fn field<'py, T: numpy::Element>(
    py: Python<'py>,
    level: &GridMatch,
    f: impl Fn(&sketch_vision::CellMatch) -> T,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    grid_array(py, &level.grid, level.cells.iter().map(f).collect())
}

/// One direction of a stereo match at one level: per-cell arrays of shape `(rows, cols)`.
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct StereoResult {
    level: GridMatch,
    reference: Reference,
    coarse: Option<Py<StereoResult>>,
}

impl StereoResult {
    /// The Python result of one direction (fine level, with its coarse level inside).
    pub(crate) fn new(py: Python<'_>, m: sketch_vision::StereoMatch) -> PyResult<Self> {
        let coarse = Py::new(
            py,
            StereoResult {
                level: m.coarse,
                reference: m.reference,
                coarse: None,
            },
        )?;
        Ok(StereoResult {
            level: m.fine,
            reference: m.reference,
            coarse: Some(coarse),
        })
    }
}

#[pymethods]
impl StereoResult {
    /// "left" or "right": the image that held the templates.
    #[getter]
    fn reference(&self) -> &'static str {
        reference_name(self.reference)
    }
    /// The coarse level's result (None on the coarse result itself).
    #[getter]
    fn coarse(&self, py: Python<'_>) -> Option<Py<StereoResult>> {
        self.coarse.as_ref().map(|c| c.clone_ref(py))
    }
    /// Disparity `x_left - x_right` in this level's pixels, NaN where invalid.
    #[getter]
    fn disparity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let sign = self.reference.disparity_sign();
        field(py, &self.level, |c| {
            if c.valid() {
                sign * c.dx_subpixel
            } else {
                f32::NAN
            }
        })
    }
    /// Integer horizontal displacement of the best match in the searched image.
    #[getter]
    fn dx<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        field(py, &self.level, |c| c.dx)
    }
    /// Integer vertical displacement of the best match.
    #[getter]
    fn dy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        field(py, &self.level, |c| c.dy)
    }
    /// `dx` refined by the SAD parabola.
    #[getter]
    fn dx_subpixel<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        field(py, &self.level, |c| c.dx_subpixel)
    }
    /// Minimum SAD (NO_SAD where out of image).
    #[getter]
    fn min_sad<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        field(py, &self.level, |c| c.min_sad)
    }
    /// Second-best SAD outside the best's neighbourhood (`uniqueness_span`; NO_SAD when none).
    #[getter]
    fn second_sad<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        field(py, &self.level, |c| c.second_sad)
    }
    /// Mean absolute gradient of each template.
    #[getter]
    fn texture<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        field(py, &self.level, |c| c.texture)
    }
    /// Reason codes (REASON_*).
    #[getter]
    fn reason<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        field(py, &self.level, |c| c.reason as u8)
    }
    /// `reason == REASON_VALID`.
    #[getter]
    fn valid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        field(py, &self.level, |c| c.valid())
    }
    /// `(rows, cols)` of the grid.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.level.grid.rows, self.level.grid.cols)
    }
    /// `(margin_x, margin_y, block)`: cell `(c, r)` starts at `(margin_x + c*block, margin_y + r*block)`.
    #[getter]
    fn geometry(&self) -> (usize, usize, usize) {
        let g = &self.level.grid;
        (g.margin_x, g.margin_y, g.block)
    }
    fn __repr__(&self) -> String {
        let valid = self.level.cells.iter().filter(|c| c.valid()).count();
        format!(
            "StereoResult(reference={:?}, shape={:?}, valid={valid}/{})",
            reference_name(self.reference),
            self.shape(),
            self.level.cells.len()
        )
    }
}

/// Both directions of a stereo match, after the left–right check.
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct StereoPairResult {
    left: Py<StereoResult>,
    right: Py<StereoResult>,
}

#[pymethods]
impl StereoPairResult {
    /// The left-referenced result.
    #[getter]
    fn left(&self, py: Python<'_>) -> Py<StereoResult> {
        self.left.clone_ref(py)
    }
    /// The right-referenced result.
    #[getter]
    fn right(&self, py: Python<'_>) -> Py<StereoResult> {
        self.right.clone_ref(py)
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "StereoPairResult(left={}, right={})",
            self.left.get().__repr__(),
            self.right.bind(py).get().__repr__()
        )
    }
}

/// Motion vectors of one camera between two frames: per-cell arrays of shape `(rows, cols)`.
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct MotionResult {
    pub(crate) level: GridMatch,
}

#[pymethods]
impl MotionResult {
    /// Horizontal motion in pixels (current minus previous position).
    #[getter]
    fn dx<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        field(py, &self.level, |c| c.dx)
    }
    /// Vertical motion in pixels.
    #[getter]
    fn dy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<i32>>> {
        field(py, &self.level, |c| c.dy)
    }
    /// Minimum SAD (NO_SAD where out of image).
    #[getter]
    fn min_sad<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        field(py, &self.level, |c| c.min_sad)
    }
    /// Second-best SAD outside the ±1 neighbourhood (NO_SAD when none).
    #[getter]
    fn second_sad<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        field(py, &self.level, |c| c.second_sad)
    }
    /// Mean absolute gradient of each template.
    #[getter]
    fn texture<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        field(py, &self.level, |c| c.texture)
    }
    /// Reason codes (REASON_*; never LR-inconsistent).
    #[getter]
    fn reason<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        field(py, &self.level, |c| c.reason as u8)
    }
    /// `reason == REASON_VALID`.
    #[getter]
    fn valid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        field(py, &self.level, |c| c.valid())
    }
    /// `(rows, cols)` of the grid.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.level.grid.rows, self.level.grid.cols)
    }
    /// `(margin_x, margin_y, block)` of the grid.
    #[getter]
    fn geometry(&self) -> (usize, usize, usize) {
        let g = &self.level.grid;
        (g.margin_x, g.margin_y, g.block)
    }
    fn __repr__(&self) -> String {
        let valid = self.level.cells.iter().filter(|c| c.valid()).count();
        format!(
            "MotionResult(shape={:?}, valid={valid}/{})",
            self.shape(),
            self.level.cells.len()
        )
    }
}

/// Coarse-to-fine SAD stereo matcher (paper §3.1).
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct StereoMatcher {
    inner: sketch_vision::StereoMatcher,
    config: config::StereoConfig,
}

#[pymethods]
impl StereoMatcher {
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(
        #[pyo3(from_py_with = stereo_config)] config: Option<config::StereoConfig>,
    ) -> PyResult<Self> {
        let config = match config {
            Some(c) => c,
            None => config::StereoConfig::paper()?,
        };
        let (core, kernel) = config.to_core()?;
        let inner = sketch_vision::StereoMatcher::new(core, kernel).map_err(CoreError)?;
        Ok(Self { inner, config })
    }

    /// A copy of the config this matcher was built with.
    #[getter]
    fn config(&self) -> config::StereoConfig {
        self.config.clone()
    }

    /// The kernel in use: "scalar" or "simd".
    #[getter]
    fn kernel(&self) -> &'static str {
        match self.inner.kernel() {
            sketch_vision::Kernel::Scalar => "scalar",
            sketch_vision::Kernel::Simd => "simd",
        }
    }

    /// Matches one direction. `coarse_left`/`coarse_right` (both or neither) replace the 2×2
    /// averaged coarse pair.
    #[pyo3(name = "match", signature = (left, right, reference = "left".to_string(), coarse_left = None, coarse_right = None))]
    fn match_(
        &self,
        py: Python<'_>,
        left: &Bound<'_, PyAny>,
        right: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = reference_arg)] reference: String,
        coarse_left: Option<&Bound<'_, PyAny>>,
        coarse_right: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<StereoResult> {
        let reference = self::reference(&reference)?;
        let (la, ra) = (
            readonly_2d::<u8>("left", "uint8", left)?,
            readonly_2d::<u8>("right", "uint8", right)?,
        );
        let coarse = coarse_pair(coarse_left, coarse_right)?;
        let l = gray(&la, "left")?;
        let r = gray(&ra, "right")?;
        let m = match &coarse {
            None => py.detach(|| self.inner.match_pair(&l, &r, reference)),
            Some((ca, cb)) => {
                let cl = gray(ca, "coarse_left")?;
                let cr = gray(cb, "coarse_right")?;
                py.detach(|| self.inner.match_pyramid(&l, &r, &cl, &cr, reference))
            }
        }
        .map_err(CoreError)?;
        StereoResult::new(py, m)
    }

    /// Matches both directions and marks LR-inconsistent cells in both results.
    #[pyo3(signature = (left, right, coarse_left = None, coarse_right = None))]
    fn match_both(
        &self,
        py: Python<'_>,
        left: &Bound<'_, PyAny>,
        right: &Bound<'_, PyAny>,
        coarse_left: Option<&Bound<'_, PyAny>>,
        coarse_right: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<StereoPairResult> {
        let (la, ra) = (
            readonly_2d::<u8>("left", "uint8", left)?,
            readonly_2d::<u8>("right", "uint8", right)?,
        );
        let coarse = coarse_pair(coarse_left, coarse_right)?;
        let l = gray(&la, "left")?;
        let r = gray(&ra, "right")?;
        let pair = match &coarse {
            None => py.detach(|| self.inner.match_both(&l, &r)),
            Some((ca, cb)) => {
                let cl = gray(ca, "coarse_left")?;
                let cr = gray(cb, "coarse_right")?;
                py.detach(|| self.inner.match_both_pyramid(&l, &r, &cl, &cr))
            }
        }
        .map_err(CoreError)?;
        Ok(StereoPairResult {
            left: Py::new(py, StereoResult::new(py, pair.left)?)?,
            right: Py::new(py, StereoResult::new(py, pair.right)?)?,
        })
    }

    fn __repr__(&self) -> String {
        format!("StereoMatcher(kernel={:?})", self.kernel())
    }
}

type Coarse<'py> = Option<(
    numpy::PyReadonlyArray2<'py, u8>,
    numpy::PyReadonlyArray2<'py, u8>,
)>;

fn coarse_pair<'py>(
    a: Option<&Bound<'py, PyAny>>,
    b: Option<&Bound<'py, PyAny>>,
) -> PyResult<Coarse<'py>> {
    match (a, b) {
        (None, None) => Ok(None),
        (Some(a), Some(b)) => Ok(Some((
            readonly_2d::<u8>("coarse_left", "uint8", a)?,
            readonly_2d::<u8>("coarse_right", "uint8", b)?,
        ))),
        _ => Err(vision_error(
            "coarse_left and coarse_right must be given together or not at all",
        )),
    }
}

/// Block-matching motion vectors between consecutive frames of one camera (paper §3.2.2).
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct MotionMatcher {
    inner: sketch_vision::MotionMatcher,
    config: config::MotionConfig,
}

#[pymethods]
impl MotionMatcher {
    #[new]
    #[pyo3(signature = (config = None))]
    fn new(
        #[pyo3(from_py_with = motion_config)] config: Option<config::MotionConfig>,
    ) -> PyResult<Self> {
        let config = match config {
            Some(c) => c,
            None => config::MotionConfig::paper()?,
        };
        let (core, kernel) = config.to_core()?;
        let inner = sketch_vision::MotionMatcher::new(core, kernel).map_err(CoreError)?;
        Ok(Self { inner, config })
    }

    /// A copy of the config this matcher was built with.
    #[getter]
    fn config(&self) -> config::MotionConfig {
        self.config.clone()
    }

    /// Matches the cells of `prev` in `curr`; `predicted` is an optional `(rows, cols, 2)` float
    /// array of (dx, dy) window centres.
    #[pyo3(name = "match", signature = (prev, curr, predicted = None))]
    fn match_(
        &self,
        py: Python<'_>,
        prev: &Bound<'_, PyAny>,
        curr: &Bound<'_, PyAny>,
        predicted: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<MotionResult> {
        let (pa, ca) = (
            readonly_2d::<u8>("prev", "uint8", prev)?,
            readonly_2d::<u8>("curr", "uint8", curr)?,
        );
        let level = self.inner.config().level;
        let pred = match predicted {
            None => None,
            Some(obj) if obj.is_none() => None,
            Some(obj) => Some(prediction(obj, level.rows, level.cols)?),
        };
        let p = gray(&pa, "prev")?;
        let c = gray(&ca, "curr")?;
        let level = py
            .detach(|| self.inner.match_frames(&p, &c, pred.as_deref()))
            .map_err(CoreError)?;
        Ok(MotionResult { level })
    }

    fn __repr__(&self) -> String {
        "MotionMatcher()".to_string()
    }
}

/// Reads a `(rows, cols, 2)` float32 or float64 array of predicted offsets.
fn prediction(obj: &Bound<'_, PyAny>, rows: usize, cols: usize) -> PyResult<Vec<[f64; 2]>> {
    let arr = obj.cast::<PyUntypedArray>().map_err(|_| {
        vision_error("predicted: expected a numpy.ndarray of shape (rows, cols, 2) or None")
    })?;
    if arr.shape() != [rows, cols, 2] {
        return Err(vision_error(format!(
            "predicted: expected shape ({rows}, {cols}, 2), got {:?}",
            arr.shape()
        )));
    }
    let values: Vec<f64> = if let Ok(a) = arr.cast::<numpy::PyArray3<f64>>() {
        let r: PyReadonlyArray3<'_, f64> = a
            .try_readonly()
            .map_err(|e| vision_error(format!("predicted: {e}")))?;
        r.as_array().iter().copied().collect()
    } else if let Ok(a) = arr.cast::<numpy::PyArray3<f32>>() {
        let r = a
            .try_readonly()
            .map_err(|e| vision_error(format!("predicted: {e}")))?;
        r.as_array().iter().map(|&v| f64::from(v)).collect()
    } else {
        return Err(vision_error(format!(
            "predicted: expected dtype float32 or float64, got dtype {}",
            numpy::PyUntypedArrayMethods::dtype(arr)
        )));
    };
    Ok(values.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
}
