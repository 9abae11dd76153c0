//! `RayCaster`: the simulator's renderer loops (`sketch_render`) for one layout's prisms.
//!
//! The Python renderer (`stereo_sketch.sim.camera.SceneRenderer`) computes everything that
//! does not depend on the pose once, and per pose the few small arrays the loops need; this
//! class runs the per-azimuth and per-pixel loops with the interpreter lock released. Every
//! array is checked (dtype, C-contiguity, length) before it is read; a failure is a
//! `VisionError` naming the argument.

use numpy::{
    dtype, Element, PyArray1, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn,
    PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use sketch_render::{
    self as core, ColumnCamera, ColumnPose, Paint, Prisms, Rays, RenderError, Sensor, TextureMap,
};

use crate::vision_error;

fn render_error(e: RenderError) -> PyErr {
    vision_error(e.to_string())
}

/// Checks that `obj` is a C-contiguous array of `T` (any shape) and borrows it read-only.
fn flat<'py, T: Element>(
    what: &str,
    expected: &str,
    obj: &Bound<'py, PyAny>,
) -> PyResult<PyReadonlyArrayDyn<'py, T>> {
    let py = obj.py();
    let arr = obj.cast::<PyUntypedArray>().map_err(|_| {
        vision_error(format!(
            "{what}: expected a numpy.ndarray of dtype {expected}"
        ))
    })?;
    if !arr.dtype().is_equiv_to(&dtype::<T>(py)) {
        return Err(vision_error(format!(
            "{what}: expected dtype {expected}, got dtype {}",
            arr.dtype()
        )));
    }
    if !arr.is_c_contiguous() {
        return Err(vision_error(format!(
            "{what}: array is not C-contiguous; pass numpy.ascontiguousarray({what})"
        )));
    }
    let typed = arr
        .cast::<PyArrayDyn<T>>()
        .map_err(|e| vision_error(format!("{what}: {e}")))?;
    typed
        .try_readonly()
        .map_err(|e| vision_error(format!("{what}: cannot borrow the array: {e}")))
}

fn slice<'a, T: Element>(what: &str, arr: &'a PyReadonlyArrayDyn<'_, T>) -> PyResult<&'a [T]> {
    arr.as_slice()
        .map_err(|e| vision_error(format!("{what}: {e}")))
}

fn vec_of<T: Element + Copy>(
    what: &str,
    expected: &str,
    obj: &Bound<'_, PyAny>,
) -> PyResult<Vec<T>> {
    let arr = flat::<T>(what, expected, obj)?;
    Ok(slice(what, &arr)?.to_vec())
}

fn pair(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<[[f32; 2]; 2]> {
    let v = vec_of::<f32>(what, "float32", obj)?;
    if v.len() != 4 {
        return Err(vision_error(format!(
            "{what}: expected 4 values (2 cameras x 2), got {}",
            v.len()
        )));
    }
    Ok([[v[0], v[1]], [v[2], v[3]]])
}

/// One layout's prisms, ready to be cast for any pose (built once per layout).
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct RayCaster {
    prisms: Prisms,
    heights: Vec<f32>,
    mount_height: f32,
}

type CastArrays<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<f32>>,
);

/// `CastArrays` and the two images' pixels.
type RenderArrays<'py> = (
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<u8>>,
);

/// The per-pose inputs both methods share, borrowed.
struct PoseInputs<'py> {
    num: PyReadonlyArrayDyn<'py, f32>,
    cams: [[f32; 2]; 2],
    dx: PyReadonlyArrayDyn<'py, f32>,
    dy: PyReadonlyArrayDyn<'py, f32>,
}

impl<'py> PoseInputs<'py> {
    fn new(
        num: &Bound<'py, PyAny>,
        cams: &Bound<'py, PyAny>,
        dx: &Bound<'py, PyAny>,
        dy: &Bound<'py, PyAny>,
    ) -> PyResult<Self> {
        Ok(PoseInputs {
            num: flat("num", "float32", num)?,
            cams: pair("cams", cams)?,
            dx: flat("dx", "float32", dx)?,
            dy: flat("dy", "float32", dy)?,
        })
    }
}

/// The pose-independent ray arrays, borrowed.
struct RayInputs<'py> {
    az: PyReadonlyArrayDyn<'py, i64>,
    k: PyReadonlyArrayDyn<'py, f32>,
    s_floor: PyReadonlyArrayDyn<'py, f32>,
    base_ids: PyReadonlyArrayDyn<'py, u8>,
    col_lo: PyReadonlyArrayDyn<'py, i64>,
    col_hi: PyReadonlyArrayDyn<'py, i64>,
    row_k_min: PyReadonlyArrayDyn<'py, f32>,
    row_k_max: PyReadonlyArrayDyn<'py, f32>,
}

impl<'py> RayInputs<'py> {
    fn new(
        az: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        s_floor: &Bound<'py, PyAny>,
        base_ids: &Bound<'py, PyAny>,
        col_lo: &Bound<'py, PyAny>,
        col_hi: &Bound<'py, PyAny>,
        row_k: [&Bound<'py, PyAny>; 2],
    ) -> PyResult<Self> {
        Ok(RayInputs {
            az: flat("az", "int64", az)?,
            k: flat("k", "float32", k)?,
            s_floor: flat("s_floor", "float32", s_floor)?,
            base_ids: flat("base_ids", "uint8", base_ids)?,
            col_lo: flat("col_lo", "int64", col_lo)?,
            col_hi: flat("col_hi", "int64", col_hi)?,
            row_k_min: flat("row_k_min", "float32", row_k[0])?,
            row_k_max: flat("row_k_max", "float32", row_k[1])?,
        })
    }

    fn rays(&self) -> PyResult<Rays<'_>> {
        Ok(Rays {
            az: slice("az", &self.az)?,
            k: slice("k", &self.k)?,
            s_floor: slice("s_floor", &self.s_floor)?,
            base_ids: slice("base_ids", &self.base_ids)?,
            // The pixel grid's columns: the last axis of the (camera, row, column) arrays.
            cols: self.k.shape().last().copied().unwrap_or(0),
            col_lo: slice("col_lo", &self.col_lo)?,
            col_hi: slice("col_hi", &self.col_hi)?,
            row_k_min: slice("row_k_min", &self.row_k_min)?,
            row_k_max: slice("row_k_max", &self.row_k_max)?,
        })
    }
}

fn arrays(py: Python<'_>, cast: core::Cast) -> CastArrays<'_> {
    (
        PyArray1::from_vec(py, cast.s_best),
        PyArray1::from_vec(py, cast.ids),
        PyArray1::from_vec(py, cast.s_target),
    )
}

#[pymethods]
impl RayCaster {
    /// Prisms as the Python renderer lays them out: `normals`, `starts`, `tangents`
    /// (n_obj, n_edges, 2) float32, `perim0` (n_obj, n_edges) float32, `heights`,
    /// `inv_texel_h` (n_obj,) float32, `ncols` (n_obj,) int64, `level_dist` float64, the flat
    /// texture strides, and the cameras' `mount_height` (m).
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (normals, starts, tangents, perim0, heights, inv_texel_h, ncols, level_dist, obj_stride, level_stride, mount_height))]
    fn new(
        normals: &Bound<'_, PyAny>,
        starts: &Bound<'_, PyAny>,
        tangents: &Bound<'_, PyAny>,
        perim0: &Bound<'_, PyAny>,
        heights: &Bound<'_, PyAny>,
        inv_texel_h: &Bound<'_, PyAny>,
        ncols: &Bound<'_, PyAny>,
        level_dist: &Bound<'_, PyAny>,
        obj_stride: i64,
        level_stride: i64,
        mount_height: f32,
    ) -> PyResult<Self> {
        let shape = flat::<f32>("normals", "float32", normals)?.shape().to_vec();
        if shape.len() != 3 || shape[2] != 2 {
            return Err(vision_error(format!(
                "normals: expected shape (n_obj, n_edges, 2), got {shape:?}"
            )));
        }
        let heights = vec_of::<f32>("heights", "float32", heights)?;
        if heights.len() != shape[0] {
            return Err(vision_error(format!(
                "heights: expected {} values, got {}",
                shape[0],
                heights.len()
            )));
        }
        if !mount_height.is_finite() || mount_height <= 0.0 {
            return Err(vision_error(format!(
                "mount_height must be positive and finite, got {mount_height}"
            )));
        }
        let texture = TextureMap {
            inv_texel_h: vec_of("inv_texel_h", "float32", inv_texel_h)?,
            ncols: vec_of("ncols", "int64", ncols)?,
            level_dist: vec_of("level_dist", "float64", level_dist)?,
            obj_stride,
            level_stride,
        };
        let prisms = Prisms::new(
            shape[0],
            shape[1],
            vec_of("normals", "float32", normals)?,
            vec_of("starts", "float32", starts)?,
            vec_of("tangents", "float32", tangents)?,
            vec_of("perim0", "float32", perim0)?,
            texture,
        )
        .map_err(render_error)?;
        Ok(RayCaster {
            prisms,
            heights,
            mount_height,
        })
    }

    /// Ground truth without images: the azimuth table over entries `lo .. lo + len(dx)` of
    /// `n_az` per camera, then every ray cast; flat `(s_best, ids, s_target)` per ray.
    /// `col_lo` / `col_hi` (camera, column) bound each column's azimuth entries, `row_k_min` /
    /// `row_k_max` (row) each row's elevation slopes.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (num, cams, dx, dy, lo, n_az, az, k, s_floor, base_ids, col_lo, col_hi, row_k_min, row_k_max))]
    fn cast<'py>(
        &self,
        py: Python<'py>,
        num: &Bound<'py, PyAny>,
        cams: &Bound<'py, PyAny>,
        dx: &Bound<'py, PyAny>,
        dy: &Bound<'py, PyAny>,
        lo: usize,
        n_az: usize,
        az: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        s_floor: &Bound<'py, PyAny>,
        base_ids: &Bound<'py, PyAny>,
        col_lo: &Bound<'py, PyAny>,
        col_hi: &Bound<'py, PyAny>,
        row_k_min: &Bound<'py, PyAny>,
        row_k_max: &Bound<'py, PyAny>,
    ) -> PyResult<CastArrays<'py>> {
        let pose = PoseInputs::new(num, cams, dx, dy)?;
        let row_k = [row_k_min, row_k_max];
        let rays_in = RayInputs::new(az, k, s_floor, base_ids, col_lo, col_hi, row_k)?;
        let (num, dx, dy) = (
            slice("num", &pose.num)?,
            slice("dx", &pose.dx)?,
            slice("dy", &pose.dy)?,
        );
        let rays = rays_in.rays()?;
        let out = py
            .detach(|| {
                let table = self.prisms.table(num, pose.cams, dx, dy, lo, n_az, false)?;
                core::cast(&table, &self.heights, rays, self.mount_height, None)
            })
            .map_err(render_error)?;
        Ok(arrays(py, out))
    }

    /// The stereo pair: the textured table over every entry, every ray cast with textures
    /// painted over `image` (the plain grey levels, left as they are), then per camera
    /// `gain`, `offset` and `noise_sigma * noise`, clipped, as uint8. Flat
    /// `(depth, ids, target_depth, pixels)` per ray: the distances times `inv_h`.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (num, cams, dx, dy, az, k, s_floor, base_ids, col_lo, col_hi, row_k_min, row_k_max, image, tex, tex_h, tex_w, inv_texel, gain, offset, noise_sigma, noise, inv_h))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        num: &Bound<'py, PyAny>,
        cams: &Bound<'py, PyAny>,
        dx: &Bound<'py, PyAny>,
        dy: &Bound<'py, PyAny>,
        az: &Bound<'py, PyAny>,
        k: &Bound<'py, PyAny>,
        s_floor: &Bound<'py, PyAny>,
        base_ids: &Bound<'py, PyAny>,
        col_lo: &Bound<'py, PyAny>,
        col_hi: &Bound<'py, PyAny>,
        row_k_min: &Bound<'py, PyAny>,
        row_k_max: &Bound<'py, PyAny>,
        image: &Bound<'py, PyAny>,
        tex: &Bound<'py, PyAny>,
        tex_h: usize,
        tex_w: usize,
        inv_texel: f32,
        gain: (f32, f32),
        offset: (f32, f32),
        noise_sigma: f32,
        noise: &Bound<'py, PyAny>,
        inv_h: &Bound<'py, PyAny>,
    ) -> PyResult<RenderArrays<'py>> {
        let pose = PoseInputs::new(num, cams, dx, dy)?;
        let row_k = [row_k_min, row_k_max];
        let rays_in = RayInputs::new(az, k, s_floor, base_ids, col_lo, col_hi, row_k)?;
        let image_in = flat::<f32>("image", "float32", image)?;
        let tex_in = flat::<f32>("tex", "float32", tex)?;
        let noise_in = flat::<f32>("noise", "float32", noise)?;
        let inv_h_in = flat::<f32>("inv_h", "float32", inv_h)?;
        let inv_h = slice("inv_h", &inv_h_in)?;
        let (num, dx, dy) = (
            slice("num", &pose.num)?,
            slice("dx", &pose.dx)?,
            slice("dy", &pose.dy)?,
        );
        let rays = rays_in.rays()?;
        let grey = slice("image", &image_in)?;
        let tex = slice("tex", &tex_in)?;
        let sensor = Sensor {
            gain: [gain.0, gain.1],
            offset: [offset.0, offset.1],
            noise_sigma,
            noise: slice("noise", &noise_in)?,
        };
        let n_az = dx.len();
        let (out, pixels) = py
            .detach(|| {
                let table = self.prisms.table(num, pose.cams, dx, dy, 0, n_az, true)?;
                // The plain floor and background's pixels first; the cast then paints the
                // prisms' pixels over them.
                let mut pixels = core::finish(grey, &sensor)?;
                let paint = Paint {
                    pixels: &mut pixels,
                    sensor,
                    tex,
                    tex_h,
                    tex_w,
                    inv_texel,
                };
                let mut out =
                    core::cast(&table, &self.heights, rays, self.mount_height, Some(paint))?;
                core::to_depth(&mut out.s_best, inv_h)?;
                core::to_depth(&mut out.s_target, inv_h)?;
                Ok::<_, RenderError>((out, pixels))
            })
            .map_err(render_error)?;
        let (s_best, ids, s_target) = arrays(py, out);
        Ok((s_best, ids, s_target, PyArray1::from_vec(py, pixels)))
    }

    fn __repr__(&self) -> String {
        format!("RayCaster(objects={})", self.prisms.n_obj())
    }
}

/// The image columns a vertical prism spans in each camera (`sketch_render::prism_columns`):
/// the oracle's exact target and obstacle spans, built once per rig.
#[pyclass(module = "stereo_sketch._native", frozen)]
pub struct PrismProjector {
    cameras: [ColumnCamera; 2],
}

fn finite(what: &str, value: f64, positive: bool) -> PyResult<f64> {
    if !value.is_finite() || (positive && value <= 0.0) {
        let kind = if positive {
            "a finite number > 0"
        } else {
            "a finite number"
        };
        return Err(vision_error(format!(
            "{what}: expected {kind}, got {value}"
        )));
    }
    Ok(value)
}

#[pymethods]
impl PrismProjector {
    #[new]
    #[pyo3(signature = (focal, principal_points, width, height, tilt, mount_height, near))]
    fn new(
        focal: f64,
        principal_points: [[f64; 2]; 2],
        width: f64,
        height: f64,
        tilt: f64,
        mount_height: f64,
        near: f64,
    ) -> PyResult<Self> {
        let (focal, width, height) = (
            finite("focal", focal, true)?,
            finite("width", width, true)?,
            finite("height", height, true)?,
        );
        let (tilt, mount_height, near) = (
            finite("tilt", tilt, false)?,
            finite("mount_height", mount_height, true)?,
            finite("near", near, true)?,
        );
        let camera = |[u0, v0]: [f64; 2]| -> PyResult<ColumnCamera> {
            Ok(ColumnCamera {
                focal,
                u0: finite("principal_points", u0, false)?,
                v0: finite("principal_points", v0, false)?,
                width,
                height,
                tilt,
                mount_height,
                near,
            })
        };
        Ok(Self {
            cameras: [camera(principal_points[0])?, camera(principal_points[1])?],
        })
    }

    /// First and last column (continuous px) of the prism over ``corners`` ((n, 2) float64,
    /// top view, m) up to ``prism_height`` in camera ``camera``'s image, seen from the optical
    /// centre ``origin`` looking along the unit ``forward``; None when out of view.
    #[pyo3(signature = (camera, corners, prism_height, origin, forward))]
    fn columns(
        &self,
        camera: usize,
        corners: &Bound<'_, PyAny>,
        prism_height: f64,
        origin: [f64; 2],
        forward: [f64; 2],
    ) -> PyResult<Option<(f64, f64)>> {
        let cam = self.cameras.get(camera).ok_or_else(|| {
            vision_error(format!(
                "camera: expected 0 (left) or 1 (right), got {camera}"
            ))
        })?;
        let arr = flat::<f64>("corners", "float64", corners)?;
        if arr.shape().len() != 2 || arr.shape()[1] != 2 {
            return Err(vision_error(format!(
                "corners: expected shape (n, 2), got {:?}",
                arr.shape()
            )));
        }
        let values = slice("corners", &arr)?;
        if values.iter().any(|v| !v.is_finite()) {
            return Err(vision_error("corners: every value must be finite"));
        }
        let corners: Vec<[f64; 2]> = values.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        let pose = ColumnPose {
            origin: [
                finite("origin", origin[0], false)?,
                finite("origin", origin[1], false)?,
            ],
            forward: [
                finite("forward", forward[0], false)?,
                finite("forward", forward[1], false)?,
            ],
        };
        Ok(sketch_render::prism_columns(
            &corners,
            finite("prism_height", prism_height, false)?,
            &pose,
            cam,
        ))
    }

    fn __repr__(&self) -> String {
        format!("PrismProjector(focal={})", self.cameras[0].focal)
    }
}
