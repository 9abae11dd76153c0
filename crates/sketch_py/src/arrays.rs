//! Checked conversions between numpy arrays and the core's borrowed images and per-cell vectors.

use numpy::{
    dtype, Element, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayMethods, PyReadonlyArray2,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use sketch_vision::{GrayImage, Grid};

use crate::{vision_error, CoreError};

/// Python type name of an object, for error messages.
fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// Checks that `obj` is a non-empty, C-contiguous, 2-D array of `T` and borrows it read-only.
pub(crate) fn readonly_2d<'py, T: Element>(
    what: &str,
    expected: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArray2<'py, T>> {
    let py = obj.py();
    let arr = obj.cast::<PyUntypedArray>().map_err(|_| {
        vision_error(format!(
            "{what}: expected a numpy.ndarray of dtype {expected}, got {}",
            type_name(obj)
        ))
    })?;
    if !arr.dtype().is_equiv_to(&dtype::<T>(py)) {
        return Err(vision_error(format!(
            "{what}: expected dtype {expected}, got dtype {}",
            arr.dtype()
        )));
    }
    if arr.ndim() != 2 {
        return Err(vision_error(format!(
            "{what}: expected a 2-D array (ndim 2), got ndim {} with shape {:?}",
            arr.ndim(),
            arr.shape()
        )));
    }
    if arr.shape().contains(&0) {
        return Err(vision_error(format!(
            "{what}: image is empty (shape {:?})",
            arr.shape()
        )));
    }
    if !arr.is_c_contiguous() {
        return Err(vision_error(format!(
            "{what}: array is not C-contiguous; pass numpy.ascontiguousarray({what})"
        )));
    }
    let typed = arr
        .cast::<PyArray2<T>>()
        .map_err(|e| vision_error(format!("{what}: {e}")))?;
    typed
        .try_readonly()
        .map_err(|e| vision_error(format!("{what}: cannot borrow the array: {e}")))
}

/// A checked image as the core's borrowed view (no copy).
pub(crate) fn gray<'a>(
    arr: &'a PyReadonlyArray2<'_, u8>,
    what: &'static str,
) -> PyResult<GrayImage<'a>> {
    let shape = arr.shape();
    let (h, w) = (shape[0], shape[1]);
    let data = arr
        .as_slice()
        .map_err(|e| vision_error(format!("{what}: {e}")))?;
    Ok(GrayImage::new(what, data, w, h).map_err(CoreError)?)
}
/// A `(rows, cols)` array from one value per cell, row-major.
pub(crate) fn grid_array<'py, T: Element>(
    py: Python<'py>,
    grid: &Grid,
    values: Vec<T>,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    PyArray1::from_vec(py, values).reshape([grid.rows, grid.cols])
}
