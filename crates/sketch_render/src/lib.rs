//! The simulator's ray caster: the two loops of `stereo_sketch.sim.camera.SceneRenderer` that
//! touch every azimuth and every pixel, in Rust.
//!
//! The scene is the floor plane and vertical convex prisms. Where a ray meets a prism depends
//! on the ray's azimuth alone, so per pose [`Prisms::table`] intersects a fine grid of azimuths
//! with every prism in the top view (entry and exit distances, and the texture column of the
//! entry point), and [`cast`] then only looks up each pixel's azimuth entry and checks the
//! height at that distance along its elevation. [`finish`] turns grey levels into 8-bit images
//! (per-camera gain and offset, sensor noise, clipping): the plain floor and background's, over
//! which [`cast`] then paints each prism pixel's texel through the same [`Sensor`].
//!
//! Every operation is the numpy renderer's, in the same order and in `f32` (no fused
//! multiply-adds, which Rust never forms on its own), so the images, ids and depths are
//! bit-identical to it; the Python tests check that on many layouts and poses. Everything
//! that does not depend on the pose (ray directions, textures) is computed once in Python and
//! passed in as flat, row-major slices.
//!
//! Buffers are camera-major: a ray index runs over (camera, row, column), and a table entry
//! over (object, camera, azimuth entry), objects in the order target first, then obstacles.

use thiserror::Error;

pub mod columns;
pub use columns::{prism_columns, ColumnCamera, ColumnPose};

/// Bad input to the ray caster: a slice of the wrong length or an index out of range.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum RenderError {
    /// A slice's length does not match the sizes it is used with.
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        /// Which argument.
        what: &'static str,
        /// The length the other arguments imply.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// An index (azimuth entry, texture texel) points outside its table.
    #[error("{what}: index {index} outside 0..{len}")]
    Index {
        /// Which argument holds the index.
        what: &'static str,
        /// The offending index.
        index: i64,
        /// The table's length.
        len: usize,
    },
    /// A size argument is out of range.
    #[error("{0}")]
    Size(String),
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), RenderError> {
    if got == expected {
        Ok(())
    } else {
        Err(RenderError::Length {
            what,
            expected,
            got,
        })
    }
}

/// How prisms map distances and perimeter positions to texels (the numpy renderer's
/// `_inv_texel_h`, `_ncols`, `_level_dist`, `_obj_stride`, `_level_stride`).
#[derive(Debug, Clone, PartialEq)]
pub struct TextureMap {
    /// Per object: texture columns per metre of perimeter.
    pub inv_texel_h: Vec<f32>,
    /// Per object: its texture's column count (columns are clipped to it).
    pub ncols: Vec<i64>,
    /// Beyond each of these distances (m) the next blur level is used (compared in `f64`).
    pub level_dist: Vec<f64>,
    /// Flat texture index step from one object to the next.
    pub obj_stride: i64,
    /// Flat texture index step from one blur level to the next.
    pub level_stride: i64,
}

/// A layout's prisms in the top view: per object, `n_edges` edges (padding edges have a zero
/// normal and never constrain a ray).
#[derive(Debug, Clone, PartialEq)]
pub struct Prisms {
    n_obj: usize,
    n_edges: usize,
    /// (n_obj, n_edges, 2) outward unit normals: inside is `normal·p <= offset`.
    normals: Vec<f32>,
    /// (n_obj, n_edges, 2) each edge's first vertex.
    starts: Vec<f32>,
    /// (n_obj, n_edges, 2) each edge's unit direction.
    tangents: Vec<f32>,
    /// (n_obj, n_edges) perimeter position (m) of each edge's first vertex.
    perim0: Vec<f32>,
    texture: TextureMap,
    /// Per object: a circle holding all its vertices, [`Prisms::table`]'s shortcut.
    bounds: Vec<Option<Bound>>,
}

/// A circle (top view, `f64`) that holds an object's vertices, widened far beyond `f32`
/// rounding: a ray that passes outside it misses the prism, so [`Prisms::table`] skips the
/// entry (a pure shortcut, the table is the same).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Bound {
    centre: [f64; 2],
    radius: f64,
}

impl Bound {
    /// The circle about the mean of the edges' first vertices (padding edges, with a zero
    /// normal, left out); None for an object of padding edges only.
    fn of(normals: &[f32], starts: &[f32]) -> Option<Bound> {
        let real: Vec<[f64; 2]> = normals
            .chunks_exact(2)
            .zip(starts.chunks_exact(2))
            .filter(|(n, _)| n[0] != 0.0 || n[1] != 0.0)
            .map(|(_, s)| [f64::from(s[0]), f64::from(s[1])])
            .collect();
        if real.is_empty() {
            return None;
        }
        let n = real.len() as f64;
        let centre = [
            real.iter().map(|p| p[0]).sum::<f64>() / n,
            real.iter().map(|p| p[1]).sum::<f64>() / n,
        ];
        let far = real
            .iter()
            .map(|p| (p[0] - centre[0]).hypot(p[1] - centre[1]))
            .fold(0.0, f64::max);
        Some(Bound {
            centre,
            radius: far * (1.0 + 1e-3) + 1e-3,
        })
    }

    /// Whether the ray along `(dx, dy)` from a camera outside the circle, `rel` from its
    /// centre (see [`Bound::outside`]), surely misses the circle, so the prism.
    #[inline]
    fn misses(&self, rel: [f64; 2], dx: f32, dy: f32) -> bool {
        let (dx, dy) = (f64::from(dx), f64::from(dy));
        let along = rel[0] * dx + rel[1] * dy;
        let across = rel[0] * dy - rel[1] * dx;
        // The camera is outside the circle: a ray pointing away from the centre misses it,
        // as does one that passes farther from the centre than the radius.
        along < 0.0 || across * across > self.radius * self.radius * (dx * dx + dy * dy)
    }

    /// The camera's offset to the centre, or None when the camera is inside the circle (every
    /// ray may meet the prism).
    fn outside(&self, cam: [f32; 2]) -> Option<[f64; 2]> {
        let rel = [
            self.centre[0] - f64::from(cam[0]),
            self.centre[1] - f64::from(cam[1]),
        ];
        (rel[0].hypot(rel[1]) > self.radius).then_some(rel)
    }
}

/// One pose's azimuth table, (object, camera, entry) row-major with `n_az` entries per camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Entries per camera.
    pub n_az: usize,
    /// Horizontal distance from the camera to where the ray enters the prism (0 when the
    /// camera is inside it), `inf` for a miss.
    pub s_in: Vec<f32>,
    /// Distance to where it leaves the prism, `inf` for a miss.
    pub s_out: Vec<f32>,
    /// Flat texture index of the entry point's column and blur level (row 0), 0 for a miss;
    /// only when asked for.
    pub tex_base: Option<Vec<i64>>,
}

impl Prisms {
    /// Prisms from flat row-major arrays; the lengths must agree with `n_obj` and `n_edges`.
    pub fn new(
        n_obj: usize,
        n_edges: usize,
        normals: Vec<f32>,
        starts: Vec<f32>,
        tangents: Vec<f32>,
        perim0: Vec<f32>,
        texture: TextureMap,
    ) -> Result<Self, RenderError> {
        if n_obj == 0 || n_edges == 0 {
            return Err(RenderError::Size(format!(
                "need at least one object and one edge, got {n_obj} objects of {n_edges} edges"
            )));
        }
        let pairs = n_obj * n_edges;
        check_len("normals", normals.len(), pairs * 2)?;
        check_len("starts", starts.len(), pairs * 2)?;
        check_len("tangents", tangents.len(), pairs * 2)?;
        check_len("perim0", perim0.len(), pairs)?;
        check_len("inv_texel_h", texture.inv_texel_h.len(), n_obj)?;
        check_len("ncols", texture.ncols.len(), n_obj)?;
        let per = 2 * n_edges;
        let bounds = (0..n_obj)
            .map(|j| Bound::of(&normals[j * per..][..per], &starts[j * per..][..per]))
            .collect();
        Ok(Prisms {
            n_obj,
            n_edges,
            normals,
            starts,
            tangents,
            perim0,
            texture,
            bounds,
        })
    }

    /// Number of objects (target first).
    pub fn n_obj(&self) -> usize {
        self.n_obj
    }

    /// Intersects every prism with azimuth entries `lo .. lo + dx.len()` of both cameras.
    ///
    /// `num` is (camera, object, edge): `offset - normal·camera`, positive where the camera is
    /// inside the edge's half-plane; `cams` the two cameras' top-view positions; `dx`, `dy`
    /// the world direction of each entry's azimuth. Entries outside the range count as
    /// misses. With `texture`, also the texture index of each entry point (only for a table
    /// over every entry: `lo == 0` and `dx.len() == n_az`).
    ///
    /// `num` must come from these prisms' own edges (as its definition says): entries whose
    /// rays pass outside a circle round an object's vertices are skipped as misses.
    #[allow(clippy::too_many_arguments)]
    pub fn table(
        &self,
        num: &[f32],
        cams: [[f32; 2]; 2],
        dx: &[f32],
        dy: &[f32],
        lo: usize,
        n_az: usize,
        texture: bool,
    ) -> Result<Table, RenderError> {
        let (n_obj, n_e) = (self.n_obj, self.n_edges);
        let m = dx.len();
        check_len("num", num.len(), 2 * n_obj * n_e)?;
        check_len("dy", dy.len(), m)?;
        if lo + m > n_az {
            return Err(RenderError::Size(format!(
                "entries {lo}..{} do not fit in n_az = {n_az}",
                lo + m
            )));
        }
        if texture && (lo != 0 || m != n_az) {
            return Err(RenderError::Size(
                "texture: a textured table covers every entry (lo = 0, len = n_az)".into(),
            ));
        }
        let size = n_obj * 2 * n_az;
        let mut s_in = vec![f32::INFINITY; size];
        let mut s_out = vec![f32::INFINITY; size];
        let mut tex_base = if texture {
            Some(vec![0i64; size])
        } else {
            None
        };
        let tm = &self.texture;
        // Per (object, edge): den = n·d per entry, computed once for both cameras.
        let mut den = vec![0f32; n_e];
        for j in 0..n_obj {
            // Per camera: its offset to the object's circle when outside it (entries whose
            // rays miss the circle are skipped), None when every entry must be intersected.
            let rel = cams.map(|cam| self.bounds[j].and_then(|b| b.outside(cam).map(|r| (b, r))));
            for i in 0..m {
                let work = rel.map(|r| r.is_none_or(|(b, rel)| !b.misses(rel, dx[i], dy[i])));
                if !work[0] && !work[1] {
                    continue;
                }
                for (e, d) in den.iter_mut().enumerate() {
                    let n = &self.normals[(j * n_e + e) * 2..];
                    *d = n[0] * dx[i] + n[1] * dy[i];
                }
                for (c, cam) in cams.iter().enumerate() {
                    if !work[c] {
                        continue;
                    }
                    let nums = &num[(c * n_obj + j) * n_e..][..n_e];
                    let mut t_in = f32::NEG_INFINITY;
                    let mut e_in = 0usize;
                    let mut t_out = f32::INFINITY;
                    let mut parallel_outside = false;
                    for e in 0..n_e {
                        let d = den[e];
                        // A ray parallel to an edge divides by a tiny number instead (its
                        // t is never used), exactly as the numpy renderer does.
                        let t = nums[e] / if d == 0.0 { 1e-30f32 } else { d };
                        if d < 0.0 && t > t_in {
                            t_in = t;
                            e_in = e;
                        }
                        if d > 0.0 && t < t_out {
                            t_out = t;
                        }
                        if d == 0.0 && nums[e] < 0.0 {
                            parallel_outside = true;
                        }
                    }
                    let hit = t_in < t_out && t_out > 0.0 && !parallel_outside;
                    if !hit {
                        continue;
                    }
                    let at = (j * 2 + c) * n_az + lo + i;
                    let s = t_in.max(0.0);
                    s_in[at] = s;
                    s_out[at] = t_out;
                    if let Some(base) = tex_base.as_mut() {
                        let k = j * n_e + e_in;
                        let (st, tg) = (&self.starts[k * 2..], &self.tangents[k * 2..]);
                        let px = cam[0] + s * dx[i] - st[0];
                        let py = cam[1] + s * dy[i] - st[1];
                        let perim = self.perim0[k] + px * tg[0] + py * tg[1];
                        // numpy's float to int cast truncates toward zero, as `as` does.
                        let col = ((perim * tm.inv_texel_h[j]) as i64).clamp(0, tm.ncols[j] - 1);
                        let level = tm.level_dist.iter().filter(|&&d| f64::from(s) > d).count();
                        base[at] = j as i64 * tm.obj_stride + level as i64 * tm.level_stride + col;
                    }
                }
            }
        }
        Ok(Table {
            n_az,
            s_in,
            s_out,
            tex_base,
        })
    }
}

/// The pose-independent ray data of one pixel grid, both cameras, (camera, row, column).
#[derive(Debug, Clone, Copy)]
pub struct Rays<'a> {
    /// Table entry of each ray's azimuth, camera offset included (`camera * n_az + entry`).
    pub az: &'a [i64],
    /// Elevation slope: height change per metre along the ray (negative below the horizon).
    pub k: &'a [f32],
    /// Distance along the ray to the floor, `inf` at and above the horizon.
    pub s_floor: &'a [f32],
    /// Id of what a ray sees with no prism: the floor or the background.
    pub base_ids: &'a [u8],
    /// Columns of the pixel grid (rays per row); rows follow from the length.
    pub cols: usize,
    /// (camera, column): the lowest azimuth entry (without the camera offset) of a column's
    /// rays; with [`Rays::col_hi`] it lets [`cast`] skip columns that cannot meet a prism.
    pub col_lo: &'a [i64],
    /// (camera, column): the highest azimuth entry of a column's rays.
    pub col_hi: &'a [i64],
    /// Per row: the lowest elevation slope of its rays (both cameras, every column); with
    /// [`Rays::row_k_max`] it lets [`cast`] skip rows that pass above or below a prism.
    pub row_k_min: &'a [f32],
    /// Per row: the highest elevation slope of its rays.
    pub row_k_max: &'a [f32],
}

/// Where and with what [`cast`] paints prism textures.
#[derive(Debug)]
pub struct Paint<'a> {
    /// 8-bit pixels per ray: on entry the plain floor and background through [`finish`]; a
    /// painted ray gets its texel's grey level through `sensor`, the pixel `finish` would give
    /// it (so the grey image is never copied nor passed over twice).
    pub pixels: &'a mut [u8],
    /// How grey levels become pixels.
    pub sensor: Sensor<'a>,
    /// Every prism's shaded texture levels, flat: (object, level, row, column).
    pub tex: &'a [f32],
    /// Texture rows (all objects padded to the tallest).
    pub tex_h: usize,
    /// Texture columns (all objects padded to the longest perimeter).
    pub tex_w: usize,
    /// Texture rows per metre of height.
    pub inv_texel: f32,
}

/// What every ray sees: [`cast`]'s output, per ray.
#[derive(Debug, Clone, PartialEq)]
pub struct Cast {
    /// Horizontal distance along the ray to the nearest surface (`inf`: background).
    pub s_best: Vec<f32>,
    /// Id of the nearest surface: 0 background, 1 floor, 2 target, 3 + i obstacle i.
    pub ids: Vec<u8>,
    /// Distance to the target's own surface ignoring everything in front of it, `inf` where
    /// the ray misses the target.
    pub s_target: Vec<f32>,
}

/// The elevation slopes a ray may have and still meet a prism of `height` whose table row is
/// `s_in` / `s_out`, seen from cameras `h` up, or `None` for any (a camera at or inside it).
///
/// A wall hit at distance `s >= s_min` needs `0 <= h + s k <= height`, so `k >= -h / s_min`,
/// and `k <= (height - h) / s_min` for a prism at least as tall as the cameras; a lower one is
/// met (wall or top face) no farther than its farthest exit `s_far`, so `k <= (height - h) /
/// s_far`. The bounds are widened by far more than `f32` rounding: only rows outside them are
/// skipped, a pure shortcut, so the result is the same.
fn row_filter(s_in: &[f32], s_out: &[f32], h: f32, height: f32) -> Option<(f64, f64)> {
    let (mut s_min, mut s_far) = (f64::INFINITY, 0.0_f64);
    for (&a, &b) in s_in.iter().zip(s_out) {
        if a.is_finite() {
            s_min = s_min.min(f64::from(a));
            s_far = s_far.max(f64::from(a));
            if !b.is_nan() {
                s_far = s_far.max(f64::from(b)); // inf (no exit) leaves no upper bound below 0
            }
        }
    }
    // The bounds' monotony needs cameras above the floor and a prism standing on it.
    if !(s_min > 0.0 && s_min.is_finite() && h > 0.0 && height >= 0.0) {
        return None;
    }
    let (h, height) = (f64::from(h), f64::from(height));
    let k_lo = -h / s_min;
    let k_hi = if height >= h {
        (height - h) / s_min
    } else {
        (height - h) / s_far.max(s_min)
    };
    let margin = |k: f64| 1e-4 * (1.0 + k.abs());
    Some((k_lo - margin(k_lo), k_hi + margin(k_hi)))
}

/// Casts every ray of `rays` against the prisms of `table`, nearest surface first; with
/// `paint`, writes each prism's texture where it is the nearest so far.
///
/// `heights` are the prisms' heights and `mount_height` the cameras' height (m). A ray that
/// passes over a prism's near wall may come down onto its top face.
pub fn cast(
    table: &Table,
    heights: &[f32],
    rays: Rays<'_>,
    mount_height: f32,
    mut paint: Option<Paint<'_>>,
) -> Result<Cast, RenderError> {
    let n = rays.az.len();
    check_len("k", rays.k.len(), n)?;
    check_len("s_floor", rays.s_floor.len(), n)?;
    check_len("base_ids", rays.base_ids.len(), n)?;
    let cols = rays.cols;
    if cols == 0 || n % (2 * cols) != 0 {
        return Err(RenderError::Size(format!(
            "cols: {n} rays are not 2 cameras x rows x {cols} columns"
        )));
    }
    let rows = n / (2 * cols);
    check_len("col_lo", rays.col_lo.len(), 2 * cols)?;
    check_len("col_hi", rays.col_hi.len(), 2 * cols)?;
    check_len("row_k_min", rays.row_k_min.len(), rows)?;
    check_len("row_k_max", rays.row_k_max.len(), rows)?;
    let row_len = 2 * table.n_az;
    let n_obj = heights.len();
    check_len("table.s_in", table.s_in.len(), n_obj * row_len)?;
    check_len("table.s_out", table.s_out.len(), n_obj * row_len)?;
    let tex_base = match (&paint, &table.tex_base) {
        (Some(p), Some(base)) => {
            check_len("pixels", p.pixels.len(), n)?;
            p.sensor.check(n)?;
            if p.tex_h == 0 || p.tex_w == 0 {
                return Err(RenderError::Size("tex_h and tex_w must be >= 1".into()));
            }
            Some(base.as_slice())
        }
        (Some(_), None) => {
            return Err(RenderError::Size(
                "paint: the table was built without texture".into(),
            ))
        }
        (None, _) => None,
    };
    let h = mount_height;
    let mut s_best = rays.s_floor.to_vec();
    let mut ids = rays.base_ids.to_vec();
    let mut s_target = vec![f32::INFINITY; n];
    for (j, &height) in heights.iter().enumerate() {
        let s_in = &table.s_in[j * row_len..][..row_len];
        let s_out = &table.s_out[j * row_len..][..row_len];
        let id = 2 + j as u8;
        let rise = height - h;
        // Only columns whose azimuth entries reach the object's hit entries can meet it (the
        // others would all look up misses): a pure shortcut, the result is the same.
        let mut spans = Vec::with_capacity(2 * rows);
        let meets = row_filter(s_in, s_out, h, height);
        for c in 0..2 {
            let entries = &s_in[c * table.n_az..][..table.n_az];
            let Some(first) = entries.iter().position(|s| s.is_finite()) else {
                continue;
            };
            let last = entries.iter().rposition(|s| s.is_finite()).unwrap_or(first);
            let (lo_c, hi_c) = (
                &rays.col_lo[c * cols..][..cols],
                &rays.col_hi[c * cols..][..cols],
            );
            let reach = |u: usize| hi_c[u] >= first as i64 && lo_c[u] <= last as i64;
            let Some(u0) = (0..cols).find(|&u| reach(u)) else {
                continue;
            };
            let u1 = (0..cols).rfind(|&u| reach(u)).unwrap_or(u0) + 1;
            for v in 0..rows {
                if meets.is_some_and(|(k_lo, k_hi)| {
                    f64::from(rays.row_k_max[v]) < k_lo || f64::from(rays.row_k_min[v]) > k_hi
                }) {
                    continue;
                }
                let start = (c * rows + v) * cols;
                spans.push(start + u0..start + u1);
            }
        }
        for r in spans.into_iter().flatten() {
            // A negative entry wraps to a huge one and fails the same check.
            let a = rays.az[r] as usize;
            let Some(&s0) = s_in.get(a) else {
                return Err(RenderError::Index {
                    what: "az",
                    index: rays.az[r],
                    len: row_len,
                });
            };
            let mut s = s0;
            if s == f32::INFINITY {
                continue; // a miss: no hit whatever the elevation
            }
            let k = rays.k[r];
            let z = h + s * k;
            let mut hit = z >= 0.0 && z <= height;
            if height < h && z > height {
                let s_top = rise / k;
                if s_top >= s && s_top <= s_out[a] {
                    s = s_top;
                    hit = true;
                }
            }
            if j == 0 && hit {
                s_target[r] = s;
            }
            if hit && s < s_best[r] {
                s_best[r] = s;
                ids[r] = id;
                if let (Some(p), Some(base)) = (paint.as_mut(), tex_base) {
                    // The texture row of the wall height the ray first met (z, not the top).
                    let row = clip(z * p.inv_texel, (p.tex_h - 1) as f32) as i64;
                    let at = row * p.tex_w as i64 + base[j * row_len + a];
                    let grey = usize::try_from(at).ok().and_then(|i| p.tex.get(i)).ok_or(
                        RenderError::Index {
                            what: "tex",
                            index: at,
                            len: p.tex.len(),
                        },
                    )?;
                    p.pixels[r] = p.sensor.pixel(r, n, *grey);
                }
            }
        }
    }
    Ok(Cast {
        s_best,
        ids,
        s_target,
    })
}

/// Horizontal distances along the rays to camera-frame depths, in place: `s * inv_h` per ray
/// (numpy's `s_best * inv_h`, the same `f32` product), so the caller gets depths without a
/// second pass over fresh arrays.
pub fn to_depth(s: &mut [f32], inv_h: &[f32]) -> Result<(), RenderError> {
    check_len("inv_h", inv_h.len(), s.len())?;
    for (d, &f) in s.iter_mut().zip(inv_h) {
        *d *= f;
    }
    Ok(())
}

/// `x` clipped to `0..=hi` as numpy's `clip` gives it for every number (and 0 for NaN, which
/// the casts after it give for NaN either way). Unlike `f32::clamp`, which checks its bounds
/// and is kept out of line, `max` and `min` let the pixel loops vectorise.
#[inline(always)]
fn clip(x: f32, hi: f32) -> f32 {
    x.max(0.0).min(hi)
}

/// A grey level already clipped by [`clip`] to `0..=255` as 8 bits, truncated (what `as u8`
/// gives). `as` checks for NaN and overflow value by value, which keeps [`finish`]'s loop
/// scalar; after `clip` neither can occur, so the unchecked cast is the same and vectorises.
#[inline(always)]
fn to_u8(x: f32) -> u8 {
    debug_assert!((0.0..=255.0).contains(&x));
    // SAFETY: `clip` returns a finite value in 0..=255 (NaN becomes 0), which an `i32` holds.
    let i: i32 = unsafe { x.to_int_unchecked() };
    i as u8
}

/// How grey levels become 8-bit pixels: per camera `grey * gain + offset`, plus
/// `noise_sigma * noise`, clipped to 0..255 and truncated (offsets carry the +0.5 that rounds).
#[derive(Debug, Clone, Copy)]
pub struct Sensor<'a> {
    /// Per camera.
    pub gain: [f32; 2],
    /// Per camera.
    pub offset: [f32; 2],
    /// Standard deviation of the noise (grey levels); 0 for none.
    pub noise_sigma: f32,
    /// Unit noise per pixel, (camera, pixel); ignored (and may be empty) when `noise_sigma`
    /// is 0.
    pub noise: &'a [f32],
}

impl Sensor<'_> {
    /// Checks that `n` pixels are two cameras' and that the noise covers them.
    fn check(&self, n: usize) -> Result<(), RenderError> {
        if n % 2 != 0 {
            return Err(RenderError::Size(format!(
                "image: expected two cameras' pixels, got an odd length {n}"
            )));
        }
        if self.noise_sigma > 0.0 {
            check_len("noise", self.noise.len(), n)?;
        }
        Ok(())
    }

    /// Pixel `r` of `n` (checked by [`Sensor::check`]) from its grey level: what [`finish`]
    /// makes of it.
    #[inline]
    fn pixel(&self, r: usize, n: usize, grey: f32) -> u8 {
        let c = usize::from(r >= n / 2);
        let (g, o) = (self.gain[c], self.offset[c]);
        if self.noise_sigma > 0.0 {
            to_u8(clip(
                (grey * g + o) + self.noise_sigma * self.noise[r],
                255.0,
            ))
        } else {
            to_u8(clip(grey * g + o, 255.0))
        }
    }
}

/// 8-bit images from grey levels through `sensor` (see [`Sensor`]); `image` is (camera,
/// pixel) with `image.len() / 2` pixels per camera. The same values as [`Sensor::pixel`], in a
/// loop that vectorises.
pub fn finish(image: &[f32], sensor: &Sensor<'_>) -> Result<Vec<u8>, RenderError> {
    sensor.check(image.len())?;
    let Sensor {
        gain,
        offset,
        noise_sigma,
        noise,
    } = *sensor;
    let noisy = noise_sigma > 0.0;
    let per = image.len() / 2;
    let mut out = vec![0u8; image.len()];
    for c in 0..2 {
        let span = c * per..(c + 1) * per;
        let (g, o) = (gain[c], offset[c]);
        let pixels = out[span.clone()].iter_mut().zip(&image[span.clone()]);
        if noisy {
            for ((p, &grey), &z) in pixels.zip(&noise[span]) {
                *p = to_u8(clip((grey * g + o) + noise_sigma * z, 255.0));
            }
        } else {
            for (p, &grey) in pixels {
                *p = to_u8(clip(grey * g + o, 255.0));
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
