//! Region segmentation (paper §3.2.1): the valid cells of one image's disparity grid clustered in
//! the feature space F = (x, y, d) by an ISODATA-style split and merge in which every decision is
//! taken by the minimum-description-length (MDL) principle instead of ISODATA's thresholds.
//!
//! # Feature space
//!
//! A cell at column `col`, row `row` with disparity `d` (fine pixels) is the point
//! `(col + 0.5, row + 0.5, d / disparity_scale)`: x and y are in cells (a cell's centre, so cell
//! `c` spans `[c, c + 1)`), d is in units of `disparity_scale` pixels. With the default 4 px per
//! unit a depth step of 4 px weighs as much as one cell of image distance.
//!
//! # Code length
//!
//! A clustering of `n` cells into clusters `k` of `n_k` cells, ML mean `μ_k` and ML covariance
//! `S_k` costs
//!
//! ```text
//! L = Σ_k [ n_k·log2(n / n_k)                                   which cluster each cell is in
//!         + n_k·( ½·log2 det(2π·Σ_k ⊘ δδᵀ) + ½·tr(Σ_k⁻¹ S_k) / ln 2 )   the cells given the cluster
//!         + (P / 2)·log2 n ]                                    the cluster's parameters
//! ```
//!
//! with `Σ_k = S_k + diag(δ_a² / 2π)`: each axis `a` is quantised to a precision `δ_a` (one cell
//! for x and y, `disparity_precision_px / disparity_scale` for d), and the variance floor
//! `δ_a² / 2π` is the variance at which a Gaussian's peak density is one per quantisation step, so
//! no cell costs fewer than zero bits and a single column or a flat depth is not free. `P = 10`
//! (3 mean, 6 covariance, 1 weight). `det(2π·Σ ⊘ δδᵀ)` means `det(2πΣ) / (δ_x δ_y δ_d)²`.
//! [`cluster_code_length`] computes one term.
//!
//! # Procedure
//!
//! Start from one cluster of all cells, or from the given seed means (each cell to the nearest
//! seed, Euclidean in F). Then repeat: reassign every cell to the cluster that codes it in the
//! fewest bits (until stable); try, for each cluster, a split in two along each principal axis
//! (refined by 2-means) and keep the shortest if it shortens the code; merge the pair of clusters
//! that shortens the code most, while one does. Stop when a pass changes nothing or no longer
//! shortens the total code; the shortest clustering seen is returned. All loops run in a fixed
//! order, so the result is deterministic.
//!
//! Longer than 700 lines for a reason: it holds one algorithm end to end (about 640 lines of
//! code, then its tests), whose code length, reassignment, splits and merges read together.

use crate::error::{Result, VisionError};
use crate::matching::block::CellMatch;
use crate::occlusion::stereo_mismatched;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Number of parameters of one cluster: 3 mean, 6 covariance, 1 weight.
pub const PARAMS_PER_CLUSTER: f64 = 10.0;

/// Segmentation settings. The default is [`SegmentConfig::DEFAULT`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentConfig {
    /// Fine pixels of disparity per feature unit. Larger makes depth differences weigh less
    /// against image distance, so regions at different depths merge more easily; smaller
    /// separates depth layers more eagerly. Default 4.
    pub disparity_scale: f64,
    /// Quantisation precision of the disparity, in fine pixels: the depth noise below which two
    /// cells count as equally deep. Larger lets noisier regions stay one cluster; smaller makes
    /// flat regions cheaper and so favours splitting at small depth steps. Default 1.
    pub disparity_precision_px: f64,
    /// Each part of a split must hold at least this many cells. Larger suppresses small regions
    /// (isolated wrong matches are absorbed); 1 lets the code length alone decide. Default 2.
    pub min_split_cells: usize,
    /// Most clusters kept. Larger allows finer scenes at more cost. Default 12.
    pub max_clusters: usize,
    /// Most reassign–split–merge passes. Larger may find a shorter code on complex scenes; the
    /// loop usually stops after a few passes. Default 20.
    pub max_passes: usize,
}

impl SegmentConfig {
    /// The defaults documented on each field.
    pub const DEFAULT: SegmentConfig = SegmentConfig {
        disparity_scale: 4.0,
        disparity_precision_px: 1.0,
        min_split_cells: 2,
        max_clusters: 12,
        max_passes: 20,
    };

    /// Checks that the scales are finite and positive (at most 1e6), that `min_split_cells ≥ 1`,
    /// `1 ≤ max_clusters ≤ 1024` and `1 ≤ max_passes ≤ 1000`.
    pub fn validate(&self) -> Result<()> {
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 1e6 {
                Ok(())
            } else {
                Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    why: "must be finite, > 0 and <= 1e6",
                })
            }
        };
        positive("disparity_scale", self.disparity_scale)?;
        positive("disparity_precision_px", self.disparity_precision_px)?;
        let range = |field: &'static str, v: usize, lo: usize, hi: usize, why: &'static str| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(VisionError::InvalidConfig {
                    field,
                    value: v.to_string(),
                    why,
                })
            }
        };
        range(
            "min_split_cells",
            self.min_split_cells,
            1,
            1 << 20,
            "must be >= 1",
        )?;
        range(
            "max_clusters",
            self.max_clusters,
            1,
            1024,
            "must be 1..=1024",
        )?;
        range("max_passes", self.max_passes, 1, 1000, "must be 1..=1000")
    }

    /// Quantisation precision of each feature axis (x, y in cells; d in feature units).
    pub fn precision(&self) -> Vector3<f64> {
        Vector3::new(1.0, 1.0, self.disparity_precision_px / self.disparity_scale)
    }

    /// The feature point of cell `(col, row)` with disparity `d` fine pixels.
    pub fn feature(&self, col: usize, row: usize, d: f64) -> Vector3<f64> {
        Vector3::new(col as f64 + 0.5, row as f64 + 0.5, d / self.disparity_scale)
    }
}

impl Default for SegmentConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// One cluster of the result.
#[derive(Debug, Clone, PartialEq)]
pub struct Cluster {
    /// Mean in F: (x cells, y cells, d / disparity_scale).
    pub mean: Vector3<f64>,
    /// ML covariance in F (not including the variance floor).
    pub covariance: Matrix3<f64>,
    /// Number of cells.
    pub count: usize,
    /// Index of the seed this cluster grew from (inherited through splits; a merge keeps the
    /// seed of the larger part), or `None` when it was not seeded.
    pub seed: Option<usize>,
    /// This cluster's term of the total code length, in bits.
    pub code_length: f64,
}

impl Cluster {
    /// Mean disparity in fine pixels.
    pub fn disparity_px(&self, config: &SegmentConfig) -> f64 {
        self.mean[2] * config.disparity_scale
    }
}

/// The result of [`Segmenter::segment`].
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    /// Grid columns.
    pub cols: usize,
    /// Grid rows.
    pub rows: usize,
    /// Per cell (row-major): the index into `clusters`, or `None` for an invalid cell.
    pub labels: Vec<Option<usize>>,
    /// The clusters, in a deterministic order.
    pub clusters: Vec<Cluster>,
    /// Total code length in bits (the sum of the clusters' terms; 0 without valid cells).
    pub code_length: f64,
}

impl Segmentation {
    /// The labels as `i32`, with −1 for an invalid cell (for array outputs).
    pub fn labels_i32(&self) -> Vec<i32> {
        self.labels
            .iter()
            .map(|l| l.map_or(-1, |k| k as i32))
            .collect()
    }

    /// Row-major indices of the cells of cluster `k`.
    pub fn cells_of(&self, k: usize) -> impl Iterator<Item = usize> + '_ {
        self.labels
            .iter()
            .enumerate()
            .filter_map(move |(i, l)| (*l == Some(k)).then_some(i))
    }
}

/// Sufficient statistics of a set of feature points.
#[derive(Debug, Clone, Copy)]
struct Stats {
    n: usize,
    sum: Vector3<f64>,
    sum_sq: Matrix3<f64>,
}

impl Stats {
    fn empty() -> Self {
        Self {
            n: 0,
            sum: Vector3::zeros(),
            sum_sq: Matrix3::zeros(),
        }
    }

    fn add(&mut self, p: &Vector3<f64>) {
        self.n += 1;
        self.sum += p;
        self.sum_sq += p * p.transpose();
    }

    fn merged(&self, o: &Stats) -> Stats {
        Stats {
            n: self.n + o.n,
            sum: self.sum + o.sum,
            sum_sq: self.sum_sq + o.sum_sq,
        }
    }

    fn mean(&self) -> Vector3<f64> {
        self.sum / self.n.max(1) as f64
    }

    /// ML covariance, symmetrised, with tiny negative diagonals from rounding clipped to 0.
    fn scatter(&self) -> Matrix3<f64> {
        if self.n == 0 {
            return Matrix3::zeros();
        }
        let m = self.mean();
        let mut s = self.sum_sq / self.n as f64 - m * m.transpose();
        s = (s + s.transpose()) * 0.5;
        for a in 0..3 {
            s[(a, a)] = s[(a, a)].max(0.0);
        }
        s
    }
}

/// A cluster's Gaussian model ready to code points: mean, inverse covariance and the per-cell
/// constant part of the code length.
struct Model {
    mean: Vector3<f64>,
    inv: Matrix3<f64>,
    /// `log2(n / n_k) + ½·log2 det(2πΣ ⊘ δδᵀ)`.
    base_bits: f64,
}

fn regularised(scatter: &Matrix3<f64>, precision: &Vector3<f64>) -> Matrix3<f64> {
    let floor = precision.component_mul(precision) / (2.0 * std::f64::consts::PI);
    scatter + Matrix3::from_diagonal(&floor)
}

/// `½·log2 det(2πΣ) − log2(δ_x δ_y δ_d)`: the bits a cell at the mean costs, before the label.
fn log_volume_bits(sigma: &Matrix3<f64>, precision: &Vector3<f64>) -> f64 {
    let det = (sigma * (2.0 * std::f64::consts::PI)).determinant();
    0.5 * det.max(f64::MIN_POSITIVE).log2() - precision.iter().map(|p| p.log2()).sum::<f64>()
}

/// One cluster's term of the total code length (see the module text), in bits: `n_k` cells with
/// ML covariance `scatter` among `n_total` cells, at per-axis `precision`.
pub fn cluster_code_length(
    n_k: usize,
    n_total: usize,
    scatter: &Matrix3<f64>,
    precision: &Vector3<f64>,
) -> f64 {
    if n_k == 0 || n_total == 0 {
        return 0.0;
    }
    let (nk, n) = (n_k as f64, n_total as f64);
    let sigma = regularised(scatter, precision);
    let inv = sigma.try_inverse().unwrap_or_else(Matrix3::identity);
    let mahal = (inv * scatter).trace();
    nk * (n / nk).log2()
        + nk * (log_volume_bits(&sigma, precision) + 0.5 * mahal / std::f64::consts::LN_2)
        + 0.5 * PARAMS_PER_CLUSTER * n.log2()
}

/// The disparities the clustering trusts, one per cell (row-major): NaN (an invalid cell, left
/// unlabelled) where the stereo match is mismatched in the sense of [`stereo_mismatched`] with
/// this `stereo_sad_ratio` (a valid match with a high SAD is no trustworthy depth), the given
/// disparity elsewhere. The two slices are zipped: give them the same length.
pub fn trusted_disparity(
    disparity: &[f32],
    stereo: &[CellMatch],
    stereo_sad_ratio: f64,
) -> Vec<f32> {
    disparity
        .iter()
        .zip(stereo)
        .map(|(&d, s)| {
            if stereo_mismatched(s, stereo_sad_ratio) {
                f32::NAN
            } else {
                d
            }
        })
        .collect()
}

/// The clustering engine. Holds only its config; [`Segmenter::segment`] takes `&self`.
#[derive(Debug, Clone)]
pub struct Segmenter {
    config: SegmentConfig,
}

struct Work<'a> {
    config: &'a SegmentConfig,
    precision: Vector3<f64>,
    points: Vec<Vector3<f64>>,
    labels: Vec<usize>,
    seeds: Vec<Option<usize>>,
}

impl Segmenter {
    /// A segmenter with a validated config.
    pub fn new(config: SegmentConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The config.
    pub fn config(&self) -> &SegmentConfig {
        &self.config
    }

    /// Clusters the valid cells of a `cols × rows` grid. `disparity` holds one value per cell
    /// (row-major, fine pixels); NaN marks an invalid cell, which gets no label. `seeds` are
    /// initial cluster means in F (see the module text), e.g. a tracker's predictions; empty
    /// starts from one cluster.
    ///
    /// Errors: a zero-sized grid, a length other than `cols·rows`, an infinite disparity or a
    /// non-finite seed.
    pub fn segment(
        &self,
        cols: usize,
        rows: usize,
        disparity: &[f32],
        seeds: &[Vector3<f64>],
    ) -> Result<Segmentation> {
        if cols == 0 || rows == 0 {
            return Err(VisionError::BadGrid(format!(
                "grid is empty ({cols}x{rows})"
            )));
        }
        if cols.checked_mul(rows) != Some(disparity.len()) {
            return Err(VisionError::BadGrid(format!(
                "{} disparities given for a {cols}x{rows} grid",
                disparity.len()
            )));
        }
        if let Some(d) = disparity.iter().find(|d| d.is_infinite()) {
            return Err(VisionError::BadGrid(format!(
                "disparity {d} is infinite (NaN marks an invalid cell)"
            )));
        }
        if let Some(s) = seeds.iter().find(|s| !s.iter().all(|v| v.is_finite())) {
            return Err(VisionError::BadGrid(format!(
                "seed ({}, {}, {}) is not finite",
                s[0], s[1], s[2]
            )));
        }
        let mut cell_of_point = Vec::new();
        let mut points = Vec::new();
        for (i, d) in disparity.iter().enumerate() {
            if !d.is_nan() {
                cell_of_point.push(i);
                points.push(self.config.feature(i % cols, i / cols, *d as f64));
            }
        }
        let mut out = Segmentation {
            cols,
            rows,
            labels: vec![None; disparity.len()],
            clusters: Vec::new(),
            code_length: 0.0,
        };
        if points.is_empty() {
            return Ok(out);
        }
        let seeds = &seeds[..seeds.len().min(self.config.max_clusters)];
        let mut work = Work::start(&self.config, points, seeds);
        work.run();
        let stats = work.stats();
        for (k, s) in stats.iter().enumerate() {
            let scatter = s.scatter();
            out.clusters.push(Cluster {
                mean: s.mean(),
                covariance: scatter,
                count: s.n,
                seed: work.seeds[k],
                code_length: cluster_code_length(s.n, work.points.len(), &scatter, &work.precision),
            });
        }
        out.code_length = out.clusters.iter().map(|c| c.code_length).sum();
        for (p, &cell) in cell_of_point.iter().enumerate() {
            out.labels[cell] = Some(work.labels[p]);
        }
        Ok(out)
    }
}

impl<'a> Work<'a> {
    fn start(config: &'a SegmentConfig, points: Vec<Vector3<f64>>, seeds: &[Vector3<f64>]) -> Self {
        let (labels, seed_ids) = if seeds.is_empty() {
            (vec![0; points.len()], vec![None])
        } else {
            let labels = points
                .iter()
                .map(|p| nearest(p, seeds.iter().copied()))
                .collect();
            (labels, (0..seeds.len()).map(Some).collect())
        };
        let mut w = Work {
            config,
            precision: config.precision(),
            points,
            labels,
            seeds: seed_ids,
        };
        w.compact();
        w
    }

    fn k(&self) -> usize {
        self.seeds.len()
    }

    fn stats(&self) -> Vec<Stats> {
        let mut s = vec![Stats::empty(); self.k()];
        for (p, &l) in self.points.iter().zip(&self.labels) {
            s[l].add(p);
        }
        s
    }

    fn cost(&self, s: &Stats) -> f64 {
        cluster_code_length(s.n, self.points.len(), &s.scatter(), &self.precision)
    }

    fn total(&self) -> f64 {
        self.stats().iter().map(|s| self.cost(s)).sum()
    }

    /// Drops empty clusters, keeping the order of the others.
    fn compact(&mut self) {
        let stats = self.stats();
        let mut map = vec![usize::MAX; self.k()];
        let mut seeds = Vec::new();
        for (k, s) in stats.iter().enumerate() {
            if s.n > 0 {
                map[k] = seeds.len();
                seeds.push(self.seeds[k]);
            }
        }
        for l in &mut self.labels {
            *l = map[*l];
        }
        self.seeds = seeds;
    }

    fn run(&mut self) {
        let mut best = (self.total(), self.labels.clone(), self.seeds.clone());
        for _ in 0..self.config.max_passes {
            self.reassign();
            let split = self.split();
            let merged = self.merge();
            self.reassign();
            let total = self.total();
            let improved = total < best.0 - 1e-9;
            if improved {
                best = (total, self.labels.clone(), self.seeds.clone());
            }
            if !improved || (!split && !merged) {
                break;
            }
        }
        self.labels = best.1;
        self.seeds = best.2;
    }

    /// Classification-EM: every cell to the cluster that codes it in the fewest bits, until no
    /// cell moves (at most 50 rounds).
    fn reassign(&mut self) {
        let n = self.points.len() as f64;
        for _ in 0..50 {
            let models: Vec<Model> = self
                .stats()
                .iter()
                .map(|s| {
                    let sigma = regularised(&s.scatter(), &self.precision);
                    Model {
                        mean: s.mean(),
                        inv: sigma.try_inverse().unwrap_or_else(Matrix3::identity),
                        base_bits: (n / s.n as f64).log2()
                            + log_volume_bits(&sigma, &self.precision),
                    }
                })
                .collect();
            let mut moved = false;
            for (p, l) in self.points.iter().zip(self.labels.iter_mut()) {
                let mut best = (f64::INFINITY, *l);
                for (k, m) in models.iter().enumerate() {
                    let e = p - m.mean;
                    let bits =
                        m.base_bits + 0.5 * (e.transpose() * m.inv * e)[0] / std::f64::consts::LN_2;
                    if bits < best.0 {
                        best = (bits, k);
                    }
                }
                if best.1 != *l {
                    *l = best.1;
                    moved = true;
                }
            }
            self.compact();
            if !moved {
                break;
            }
        }
    }

    /// Splits every cluster whose best two-way split shortens the code. Returns whether any did.
    fn split(&mut self) -> bool {
        let mut any = false;
        let stats = self.stats();
        for (k, s) in stats.iter().enumerate() {
            if self.k() >= self.config.max_clusters {
                break;
            }
            if s.n < 2 * self.config.min_split_cells {
                continue;
            }
            let members: Vec<usize> = (0..self.points.len())
                .filter(|&i| self.labels[i] == k)
                .collect();
            let before = self.cost(s);
            let eig = SymmetricEigen::new(s.scatter());
            let mut best: Option<(f64, Vec<bool>)> = None;
            for axis in 0..3 {
                let Some(side) =
                    self.two_means(&members, &s.mean(), &eig.eigenvectors.column(axis).into())
                else {
                    continue;
                };
                let (mut a, mut b) = (Stats::empty(), Stats::empty());
                for (&i, &in_b) in members.iter().zip(&side) {
                    if in_b {
                        b.add(&self.points[i]);
                    } else {
                        a.add(&self.points[i]);
                    }
                }
                let delta = self.cost(&a) + self.cost(&b) - before;
                if delta < -1e-9 && best.as_ref().is_none_or(|(d, _)| delta < *d) {
                    best = Some((delta, side));
                }
            }
            if let Some((_, side)) = best {
                let new = self.k();
                self.seeds.push(self.seeds[k]);
                for (&i, &in_b) in members.iter().zip(&side) {
                    if in_b {
                        self.labels[i] = new;
                    }
                }
                any = true;
            }
        }
        any
    }

    /// Two-way partition of `members`: by the side of the plane through `mean` normal to `axis`,
    /// refined by at most 10 rounds of 2-means. `None` when a part is smaller than
    /// `min_split_cells`. `true` marks the second part.
    fn two_means(
        &self,
        members: &[usize],
        mean: &Vector3<f64>,
        axis: &Vector3<f64>,
    ) -> Option<Vec<bool>> {
        let mut side: Vec<bool> = members
            .iter()
            .map(|&i| (self.points[i] - mean).dot(axis) > 0.0)
            .collect();
        for _ in 0..10 {
            let (mut a, mut b) = (Stats::empty(), Stats::empty());
            for (&i, &s) in members.iter().zip(&side) {
                if s {
                    b.add(&self.points[i]);
                } else {
                    a.add(&self.points[i]);
                }
            }
            if a.n == 0 || b.n == 0 {
                return None;
            }
            let (ma, mb) = (a.mean(), b.mean());
            let next: Vec<bool> = members
                .iter()
                .map(|&i| {
                    let p = self.points[i];
                    (p - mb).norm_squared() < (p - ma).norm_squared()
                })
                .collect();
            if next == side {
                break;
            }
            side = next;
        }
        let nb = side.iter().filter(|&&s| s).count();
        let min = self.config.min_split_cells;
        (nb >= min && side.len() - nb >= min).then_some(side)
    }

    /// Merges, one pair at a time, the pair that shortens the code most, while one does.
    fn merge(&mut self) -> bool {
        let mut any = false;
        loop {
            let stats = self.stats();
            let costs: Vec<f64> = stats.iter().map(|s| self.cost(s)).collect();
            let mut best: Option<(f64, usize, usize)> = None;
            for a in 0..stats.len() {
                for b in a + 1..stats.len() {
                    let delta = self.cost(&stats[a].merged(&stats[b])) - costs[a] - costs[b];
                    if delta < -1e-9 && best.is_none_or(|(d, _, _)| delta < d) {
                        best = Some((delta, a, b));
                    }
                }
            }
            let Some((_, a, b)) = best else {
                return any;
            };
            if stats[b].n > stats[a].n {
                self.seeds[a] = self.seeds[b];
            }
            for l in &mut self.labels {
                if *l == b {
                    *l = a;
                }
            }
            self.compact();
            any = true;
        }
    }
}

fn nearest(p: &Vector3<f64>, means: impl Iterator<Item = Vector3<f64>>) -> usize {
    let mut best = (f64::INFINITY, 0);
    for (k, m) in means.enumerate() {
        let d = (p - m).norm_squared();
        if d < best.0 {
            best = (d, k);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAN: f32 = f32::NAN;

    fn seg() -> Segmenter {
        Segmenter::new(SegmentConfig::DEFAULT).unwrap()
    }

    /// A grid filled with NaN and the given rectangles `(c0, c1, r0, r1, d)` (half-open).
    fn grid(cols: usize, rows: usize, rects: &[(usize, usize, usize, usize, f32)]) -> Vec<f32> {
        let mut g = vec![NAN; cols * rows];
        for &(c0, c1, r0, r1, d) in rects {
            for r in r0..r1 {
                for c in c0..c1 {
                    g[r * cols + c] = d;
                }
            }
        }
        g
    }

    fn label_set(s: &Segmentation, rect: (usize, usize, usize, usize)) -> Vec<Option<usize>> {
        let mut v: Vec<Option<usize>> = Vec::new();
        for r in rect.2..rect.3 {
            for c in rect.0..rect.1 {
                let l = s.labels[r * s.cols + c];
                if !v.contains(&l) {
                    v.push(l);
                }
            }
        }
        v
    }

    #[test]
    fn code_length_of_a_single_cell_by_hand() {
        // One cell alone: no label bits (log2 1 = 0), S = 0 so Σ = diag(δ²/2π) and
        // ½·log2 det(2πΣ) = log2(δx δy δd): the data costs exactly 0 bits. Only the
        // parameters remain: 5·log2 1 = 0. With n = 8 cells in all: 1·log2 8 + 5·log2 8 = 18.
        let p = SegmentConfig::DEFAULT.precision();
        let z = Matrix3::zeros();
        assert!(cluster_code_length(1, 1, &z, &p).abs() < 1e-12);
        assert!((cluster_code_length(1, 8, &z, &p) - 18.0).abs() < 1e-9);
        assert_eq!(cluster_code_length(0, 8, &z, &p), 0.0);
    }

    #[test]
    fn code_length_of_a_spread_cluster_by_hand() {
        // Two cells one column apart, same row and depth: S = diag(¼, 0, 0). With δ = 1 on x:
        // Σ_x = ¼ + 1/2π; bits per cell = ½·log2(2π·Σ_x) + ½·(¼/Σ_x)/ln2 (y, d add 0).
        let p = SegmentConfig::DEFAULT.precision();
        let s = Matrix3::from_diagonal(&Vector3::new(0.25, 0.0, 0.0));
        let sx = 0.25 + 1.0 / (2.0 * std::f64::consts::PI);
        let per_cell = 0.5 * (2.0 * std::f64::consts::PI * sx).log2()
            + 0.5 * (0.25 / sx) / std::f64::consts::LN_2;
        let want = 2.0 * per_cell + 5.0 * 2f64.log2();
        assert!((cluster_code_length(2, 2, &s, &p) - want).abs() < 1e-9);
    }

    #[test]
    fn mdl_split_decision_on_a_tiny_case_by_hand() {
        // Four cells in a row: two at 0 px, two at 40 px (10 feature units apart).
        let d = [0.0, 0.0, 40.0, 40.0];
        let c = SegmentConfig::DEFAULT;
        let p = c.precision();
        let pts: Vec<Vector3<f64>> = (0..4).map(|i| c.feature(i, 0, d[i] as f64)).collect();
        let scatter = |idx: &[usize]| {
            let mut s = Stats::empty();
            for &i in idx {
                s.add(&pts[i]);
            }
            s.scatter()
        };
        let one = cluster_code_length(4, 4, &scatter(&[0, 1, 2, 3]), &p);
        let two = 2.0 * cluster_code_length(2, 4, &scatter(&[0, 1]), &p);
        assert!(two < one, "split should pay: {two} vs {one}");
        let s = seg().segment(4, 1, &d, &[]).unwrap();
        assert_eq!(s.clusters.len(), 2);
        assert!((s.code_length - two).abs() < 1e-9);
        assert_eq!(s.labels[0], s.labels[1]);
        assert_ne!(s.labels[1], s.labels[2]);
    }

    #[test]
    fn mdl_keeps_a_flat_block_as_one_cluster() {
        // Same four cells at one depth: one cluster is shorter than any split.
        let d = [20.0; 4];
        let s = seg().segment(4, 1, &d, &[]).unwrap();
        assert_eq!(s.clusters.len(), 1);
        assert_eq!(s.clusters[0].count, 4);
        let p = SegmentConfig::DEFAULT.precision();
        let want = cluster_code_length(4, 4, &s.clusters[0].covariance, &p);
        assert!((s.code_length - want).abs() < 1e-9);
        assert!((s.clusters[0].mean - Vector3::new(2.0, 0.5, 5.0)).norm() < 1e-12);
    }

    #[test]
    fn two_separated_depth_layers() {
        // 16×10: a far wall at 10 px everywhere, a near box at 44 px over cols 5..10, rows 2..8.
        let mut g = grid(16, 10, &[(0, 16, 0, 10, 10.0), (5, 10, 2, 8, 44.0)]);
        // a little deterministic noise
        for (i, v) in g.iter_mut().enumerate() {
            *v += ((i * 37 % 11) as f32 - 5.0) * 0.05;
        }
        let s = seg().segment(16, 10, &g, &[]).unwrap();
        let near = label_set(&s, (5, 10, 2, 8));
        assert_eq!(near.len(), 1, "the box is one region: {near:?}");
        for (i, l) in s.labels.iter().enumerate() {
            let (c, r) = (i % 16, i / 16);
            let in_box = (5..10).contains(&c) && (2..8).contains(&r);
            assert_eq!(*l == near[0], in_box, "cell ({c},{r})");
        }
        let k = near[0].unwrap();
        assert_eq!(s.clusters[k].count, 30);
        assert!((s.clusters[k].disparity_px(&SegmentConfig::DEFAULT) - 44.0).abs() < 0.1);
    }

    #[test]
    fn two_boxes_side_by_side_and_invalid_cells() {
        // Two boxes at different depths touching, with invalid cells elsewhere.
        let g = grid(16, 10, &[(2, 6, 3, 7, 24.0), (6, 10, 3, 7, 48.0)]);
        let s = seg().segment(16, 10, &g, &[]).unwrap();
        assert_eq!(s.clusters.len(), 2);
        assert_eq!(label_set(&s, (2, 6, 3, 7)).len(), 1);
        assert_eq!(label_set(&s, (6, 10, 3, 7)).len(), 1);
        assert_ne!(label_set(&s, (2, 6, 3, 7)), label_set(&s, (6, 10, 3, 7)));
        assert_eq!(s.labels[0], None);
        assert_eq!(s.labels_i32()[0], -1);
        assert_eq!(s.labels.iter().filter(|l| l.is_some()).count(), 32);
        let k = s.labels[3 * 16 + 2].unwrap();
        assert_eq!(s.cells_of(k).count(), 16);
    }

    #[test]
    fn a_seeded_cluster_splits_when_an_occluder_enters() {
        // One seed on a target at 24 px; a nearer occluder at 48 px now covers its left part.
        let g = grid(16, 10, &[(4, 6, 3, 7, 48.0), (6, 10, 3, 7, 24.0)]);
        let c = SegmentConfig::DEFAULT;
        let seed = c.feature(6, 4, 24.0) + Vector3::new(0.5, 0.5, 0.0);
        let s = seg().segment(16, 10, &g, &[seed]).unwrap();
        assert_eq!(s.clusters.len(), 2, "split: {:?}", s.clusters);
        assert!(s.clusters.iter().all(|k| k.seed == Some(0)));
        assert_ne!(label_set(&s, (4, 6, 3, 7)), label_set(&s, (6, 10, 3, 7)));
    }

    #[test]
    fn two_seeds_on_one_region_merge() {
        // Two seeds on one flat box: the merge is shorter, one cluster remains.
        let g = grid(16, 10, &[(4, 10, 3, 7, 30.0)]);
        let c = SegmentConfig::DEFAULT;
        let seeds = [c.feature(4, 4, 30.0), c.feature(9, 4, 30.0)];
        let s = seg().segment(16, 10, &g, &seeds).unwrap();
        assert_eq!(s.clusters.len(), 1);
        assert_eq!(s.clusters[0].count, 24);
        assert!(s.clusters[0].seed.is_some());
    }

    #[test]
    fn seeds_keep_their_identity() {
        let g = grid(16, 10, &[(1, 4, 2, 6, 12.0), (10, 14, 2, 6, 40.0)]);
        let c = SegmentConfig::DEFAULT;
        let seeds = [c.feature(12, 3, 40.0), c.feature(2, 3, 12.0)];
        let s = seg().segment(16, 10, &g, &seeds).unwrap();
        assert_eq!(s.clusters.len(), 2);
        let near = s.labels[2 * 16 + 11].unwrap();
        assert_eq!(s.clusters[near].seed, Some(0));
        let far = s.labels[2 * 16 + 2].unwrap();
        assert_eq!(s.clusters[far].seed, Some(1));
    }

    #[test]
    fn deterministic() {
        let mut g = grid(
            16,
            10,
            &[
                (0, 16, 0, 10, 8.0),
                (3, 7, 1, 9, 30.0),
                (9, 14, 4, 10, 50.0),
            ],
        );
        for (i, v) in g.iter_mut().enumerate() {
            *v += ((i * 53 % 17) as f32 - 8.0) * 0.3;
            if i % 13 == 0 {
                *v = NAN;
            }
        }
        let a = seg().segment(16, 10, &g, &[]).unwrap();
        let b = seg().segment(16, 10, &g, &[]).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.clusters.len(), 3, "{:?}", a.clusters);
    }

    #[test]
    fn no_valid_cells_gives_no_clusters() {
        let s = seg().segment(3, 2, &[NAN; 6], &[]).unwrap();
        assert!(s.clusters.is_empty());
        assert_eq!(s.labels, vec![None; 6]);
        assert_eq!(s.code_length, 0.0);
    }

    #[test]
    fn bad_input_is_an_error() {
        let s = seg();
        assert!(matches!(
            s.segment(0, 3, &[], &[]),
            Err(VisionError::BadGrid(_))
        ));
        assert!(matches!(
            s.segment(2, 2, &[1.0; 3], &[]),
            Err(VisionError::BadGrid(_))
        ));
        assert!(matches!(
            s.segment(2, 1, &[1.0, f32::INFINITY], &[]),
            Err(VisionError::BadGrid(_))
        ));
        let bad_seed = [Vector3::new(f64::NAN, 0.0, 0.0)];
        assert!(matches!(
            s.segment(2, 1, &[1.0, 2.0], &bad_seed),
            Err(VisionError::BadGrid(_))
        ));
        for c in [
            SegmentConfig {
                disparity_scale: 0.0,
                ..SegmentConfig::DEFAULT
            },
            SegmentConfig {
                disparity_precision_px: f64::NAN,
                ..SegmentConfig::DEFAULT
            },
            SegmentConfig {
                min_split_cells: 0,
                ..SegmentConfig::DEFAULT
            },
            SegmentConfig {
                max_clusters: 0,
                ..SegmentConfig::DEFAULT
            },
            SegmentConfig {
                max_passes: 0,
                ..SegmentConfig::DEFAULT
            },
        ] {
            assert!(matches!(
                Segmenter::new(c),
                Err(VisionError::InvalidConfig { .. })
            ));
        }
    }
}
