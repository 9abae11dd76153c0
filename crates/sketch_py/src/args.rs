//! Argument conversions whose error names the argument.
//!
//! pyo3's own conversion error names no argument (`StereoConfig(kernel=None)` gave "'None' is
//! not an instance of 'str'": pyo3 0.30 only attaches a note, which `str(error)` does not show)
//! and is a `TypeError`. Every argument of the module's constructors and calls is read with one
//! of these instead (`#[pyo3(from_py_with = ...)]`), so a value of the wrong type is a
//! `VisionError` like every other bad input, saying which argument, what it was and what was
//! expected.

use pyo3::prelude::*;

use crate::vision_error;

/// `repr(obj)`, cut to a readable length.
fn shown(obj: &Bound<'_, PyAny>) -> String {
    let r = obj
        .repr()
        .map(|r| r.to_string())
        .unwrap_or_else(|_| "<unprintable>".into());
    if r.chars().count() > 60 {
        format!("{}...", r.chars().take(57).collect::<String>())
    } else {
        r
    }
}

/// The error of a value that did not convert: `{kind}: {name} = {repr} (expected {expected})`.
pub(crate) fn wrong_type(obj: &Bound<'_, PyAny>, kind: &str, name: &str, expected: &str) -> PyErr {
    vision_error(format!(
        "{kind}: {name} = {} (expected {expected}, got {})",
        shown(obj),
        obj.get_type()
            .name()
            .map(|n| n.to_string())
            .unwrap_or_else(|_| "?".into())
    ))
}

/// Defines one named conversion per argument: `fn_name: Type = "kind", "name", "expected";`.
macro_rules! named_args {
    ($($f:ident: $t:ty = $kind:literal, $name:literal, $expected:literal;)*) => {
        $(
            #[doc = concat!("`", $name, "` as `", stringify!($t), "`, or a `VisionError` naming it.")]
            pub(crate) fn $f(obj: &pyo3::Bound<'_, pyo3::PyAny>) -> pyo3::PyResult<$t> {
                use pyo3::types::PyAnyMethods;
                obj.extract::<$t>()
                    .map_err(|_| $crate::args::wrong_type(obj, $kind, $name, $expected))
            }
        )*
    };
}
pub(crate) use named_args;
