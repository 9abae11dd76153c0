//! `stereo_sketch._native`: thin PyO3 bindings of `sketch_vision`, and of the simulator's ray
//! caster `sketch_render` (`RayCaster`; the vision crate does not know it).
//!
//! Inputs are checked (type, dtype, ndim, emptiness, contiguity, size) before any pointer is
//! taken; a C-contiguous uint8 array is read in place, and the interpreter lock is released while
//! matching. Every failure is a `VisionError` (a `ValueError`) with a message naming the problem
//! and the argument: a value of the wrong type too ([`args`]), so the argument is named where
//! pyo3's own conversion error would not name it.

mod args;
mod arrays;
mod config;
mod matchers;
mod pipeline;
mod render;

use pyo3::prelude::*;

pyo3::create_exception!(
    _native,
    VisionError,
    pyo3::exceptions::PyValueError,
    "Bad input to the vision core: wrong dtype, shape or size, a value of the wrong type, an \
     argument out of its range, or an invalid config value; the message names the argument."
);

/// Wraps the core error so it can become a Python exception (the orphan rule forbids
/// `impl From<sketch_vision::VisionError> for PyErr`).
pub(crate) struct CoreError(sketch_vision::VisionError);

impl From<sketch_vision::VisionError> for CoreError {
    fn from(e: sketch_vision::VisionError) -> Self {
        CoreError(e)
    }
}

impl From<CoreError> for PyErr {
    fn from(e: CoreError) -> PyErr {
        VisionError::new_err(e.0.to_string())
    }
}

/// A `VisionError` with a message.
pub(crate) fn vision_error(msg: impl Into<String>) -> PyErr {
    VisionError::new_err(msg.into())
}

/// Whether this CPU can run the SIMD (AVX2) kernel.
#[pyfunction]
fn simd_available() -> bool {
    sketch_vision::simd_available()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("VisionError", m.py().get_type::<VisionError>())?;
    m.add("NO_SAD", sketch_vision::NO_SAD)?;
    m.add("REASON_VALID", sketch_vision::Reason::Valid as u8)?;
    m.add(
        "REASON_OUT_OF_IMAGE",
        sketch_vision::Reason::OutOfImage as u8,
    )?;
    m.add(
        "REASON_LOW_TEXTURE",
        sketch_vision::Reason::LowTexture as u8,
    )?;
    m.add("REASON_NOT_UNIQUE", sketch_vision::Reason::NotUnique as u8)?;
    m.add(
        "REASON_LR_INCONSISTENT",
        sketch_vision::Reason::LrInconsistent as u8,
    )?;
    m.add_function(wrap_pyfunction!(simd_available, m)?)?;
    m.add_class::<config::StereoConfig>()?;
    m.add_class::<config::MotionConfig>()?;
    m.add_class::<matchers::StereoMatcher>()?;
    m.add_class::<matchers::MotionMatcher>()?;
    m.add_class::<matchers::StereoResult>()?;
    m.add_class::<matchers::StereoPairResult>()?;
    m.add_class::<matchers::MotionResult>()?;
    m.add_class::<pipeline::VisualPipeline>()?;
    m.add_class::<pipeline::PipelineOutput>()?;
    m.add_class::<pipeline::CameraOutput>()?;
    m.add_class::<render::RayCaster>()?;
    m.add_class::<render::PrismProjector>()?;
    m.add("N_SEEN", sketch_vision::status::N_SEEN)?;
    m.add("N_IMAGE_STATUSES", sketch_vision::status::N_IMAGE_STATUSES)?;
    m.add("N_STATES", sketch_vision::status::N_STATES)?;
    m.add_function(wrap_pyfunction!(pipeline::status_table, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::default_status_thresholds, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::pair_state_id, m)?)?;
    m.add_function(wrap_pyfunction!(pipeline::pair_statuses, m)?)?;
    Ok(())
}
