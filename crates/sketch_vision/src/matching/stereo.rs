//! Coarse-to-fine SAD stereo (paper §3.1): a coarse pass over a 2×2-averaged pair with a wide,
//! one-sided search copes with rough calibration; a fine pass centred on twice the coarse match
//! refines it at full resolution. Both reference directions and a left–right check.
//!
//! Longer than 700 lines for a reason: about 450 of them are the tests of the two passes, the
//! edge reach, the dy rule, the re-match and the prefilter on one file's fixtures, and the
//! re-match's passes (`rematch.rs` holds their proposals) match on this file's level pairs.

use super::block::{
    match_cell_textured, match_grid, GridMatch, Images, LevelConfig, LevelJob, Reason, Rules,
    SubpixelFit, Thresholds, UniquenessSpan, Window, NO_SAD, UNMATCHED,
};
use super::dy_rule::apply_dy_rule;
use super::image::{downsample_2x2, same_shape, GrayImage};
use super::kernel::Kernel;
use super::lr::lr_check;
pub use super::lr::LrRule;
use super::prefilter::{xsobel, Prefilter, MAX_CAP};
use super::rematch::{
    dy_proposals, neighbour_proposals, partner_proposals, take_valid, DyProposals, Proposals,
    DY_PASS_BOUND,
};
use crate::error::{Result, VisionError};

/// Which image holds the templates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reference {
    /// Templates in the left image, searched in the right one (disparity = −dx).
    Left,
    /// Templates in the right image, searched in the left one (disparity = +dx).
    Right,
}

impl Reference {
    /// Sign that turns a displacement into a disparity `x_left − x_right`.
    pub fn disparity_sign(self) -> f32 {
        match self {
            Reference::Left => -1.0,
            Reference::Right => 1.0,
        }
    }
}

/// Everything the stereo matcher can be tuned by. [`StereoConfig::PAPER`] holds the paper's sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StereoConfig {
    /// The coarse level (paper: 8×5 cells of 16 px at 128×120, search 64×24).
    pub coarse: LevelConfig,
    /// The fine level (paper: 16×10 cells of 16 px at 256×240, search 32×24).
    pub fine: LevelConfig,
    /// Validity thresholds, the same at both levels.
    pub thresholds: Thresholds,
    /// Where the second best of the uniqueness rule is sought (see [`UniquenessSpan`]).
    pub uniqueness_span: UniquenessSpan,
    /// Reject a best on an edge of the window that the image cut (reason out of image); and
    /// (the edge rule's other half) let a fine cell reach the image edge that its coarse cell
    /// could not: see [`StereoMatcher`]'s fine level and `docs/matching.md`.
    pub reject_cut_edge: bool,
    /// A cell under `min_texture` is judged by the other rules all the same when
    /// `min_sad < low_texture_uniqueness · second_sad` (`0..=1`; 0 never): on real pairs a
    /// weakly textured block often still has one clear match, and independent sensor noise
    /// on a flat patch never gives a ratio under 0.8.
    pub low_texture_uniqueness: f64,
    /// Largest disagreement, in integer fine pixels, that the left–right check accepts. Larger
    /// accepts more cells near depth edges.
    pub lr_tolerance: u32,
    /// Which cells of the other direction the check compares with.
    pub lr_rule: LrRule,
    /// The frame-wide dy rule (`docs/matching.md`): a fine cell still valid after the other
    /// rules (and the left–right check) whose `|dy − median dy|` exceeds this many px is *not
    /// unique*, the median taken over those valid cells of the same pass; 0 is off. A roughly
    /// calibrated rig has one vertical offset for the frame; a periodic texture's repeat a few
    /// rows off passes every per-cell rule and the left–right check.
    pub max_dy_from_median: f64,
    /// The re-match of `match_both` (`docs/matching.md`): a fine cell that is not unique or
    /// fails the left–right check is matched once more, its window centred on its valid
    /// neighbours' median, and the invalid partners of a cell that its neighbours back but the
    /// other direction does not are matched centred on that cell's displacement; then both
    /// directions are checked again. On a periodic texture the coarse level often picks a
    /// repeat that the fine window, centred on it, cannot leave.
    pub rematch: bool,
    /// Refine dx to sub-pixel precision from the neighbouring SADs.
    pub subpixel: bool,
    /// How the sub-pixel offset is fitted (see [`SubpixelFit`]); ignored without `subpixel`.
    pub subpixel_fit: SubpixelFit,
    /// What the SAD compares at both levels (see [`Prefilter`]); the texture rule always reads
    /// the images as given.
    pub prefilter: Prefilter,
    /// The clip of the x-Sobel prefilter, `1..=127` (OpenCV's `preFilterCap`, default 31);
    /// ignored without it.
    pub prefilter_cap: u8,
    /// Spread the cells of each level over all cores.
    pub parallel: bool,
}

impl StereoConfig {
    /// The paper's sizes (§3.1) and this project's default thresholds (`docs/matching.md`).
    pub const PAPER: StereoConfig = StereoConfig {
        coarse: LevelConfig {
            cols: 8,
            rows: 5,
            block: 16,
            search_w: 64,
            search_h: 24,
        },
        fine: LevelConfig {
            cols: 16,
            rows: 10,
            block: 16,
            search_w: 32,
            search_h: 24,
        },
        thresholds: Thresholds {
            min_texture: 3.0,
            uniqueness: 0.9,
        },
        uniqueness_span: UniquenessSpan::Dx,
        reject_cut_edge: true,
        low_texture_uniqueness: 0.6,
        lr_tolerance: 1,
        lr_rule: LrRule::Overlap,
        max_dy_from_median: 2.0,
        rematch: true,
        subpixel: true,
        subpixel_fit: SubpixelFit::Equiangular,
        prefilter: Prefilter::XSobel,
        prefilter_cap: 31,
        parallel: false,
    };

    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        self.coarse.validate("coarse")?;
        self.fine.validate("fine")?;
        self.thresholds.validate()?;
        let ltu = self.low_texture_uniqueness;
        if !(0.0..=1.0).contains(&ltu) {
            return Err(VisionError::InvalidConfig {
                field: "low_texture_uniqueness",
                value: ltu.to_string(),
                why: "must be in [0, 1]",
            });
        }
        if self.lr_tolerance > 1024 {
            return Err(VisionError::InvalidConfig {
                field: "lr_tolerance",
                value: self.lr_tolerance.to_string(),
                why: "must be 0..=1024 pixels",
            });
        }
        let dy = self.max_dy_from_median;
        if !(dy.is_finite() && dy >= 0.0) {
            return Err(VisionError::InvalidConfig {
                field: "max_dy_from_median",
                value: dy.to_string(),
                why: "must be a finite number of pixels >= 0 (0 is off)",
            });
        }
        if !(1..=MAX_CAP).contains(&self.prefilter_cap) {
            return Err(VisionError::InvalidConfig {
                field: "prefilter_cap",
                value: self.prefilter_cap.to_string(),
                why: "must be 1..=127",
            });
        }
        Ok(())
    }
}

impl Default for StereoConfig {
    fn default() -> Self {
        Self::PAPER
    }
}

/// One direction's result: the fine level (the answer) and the coarse level it started from.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoMatch {
    /// Which image held the templates.
    pub reference: Reference,
    /// Fine-level cells.
    pub fine: GridMatch,
    /// Coarse-level cells.
    pub coarse: GridMatch,
}

impl StereoMatch {
    /// Fine-pixel disparity `x_left − x_right` per fine cell (sub-pixel when on), NaN where invalid.
    pub fn disparity(&self) -> Vec<f32> {
        level_disparity(&self.fine, self.reference)
    }

    /// The same for the coarse level, in coarse pixels.
    pub fn coarse_disparity(&self) -> Vec<f32> {
        level_disparity(&self.coarse, self.reference)
    }
}

fn level_disparity(level: &GridMatch, reference: Reference) -> Vec<f32> {
    let sign = reference.disparity_sign();
    level
        .cells
        .iter()
        .map(|c| {
            if c.valid() {
                sign * c.dx_subpixel
            } else {
                f32::NAN
            }
        })
        .collect()
}

/// Both directions after the left–right check.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoPairMatch {
    /// Left-referenced result.
    pub left: StereoMatch,
    /// Right-referenced result.
    pub right: StereoMatch,
}

/// The coarse-to-fine stereo matcher. Cheap to build; holds no per-frame state.
#[derive(Debug, Clone)]
pub struct StereoMatcher {
    config: StereoConfig,
    kernel: Kernel,
}

impl StereoMatcher {
    /// A matcher with a validated config and a kernel (see [`Kernel::auto`]).
    pub fn new(config: StereoConfig, kernel: Kernel) -> Result<Self> {
        config.validate()?;
        if kernel == Kernel::Simd && !crate::matching::kernel::simd_available() {
            return Err(VisionError::SimdUnavailable);
        }
        Ok(Self { config, kernel })
    }

    /// The config.
    pub fn config(&self) -> &StereoConfig {
        &self.config
    }

    /// The kernel in use.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Matches one direction; the coarse pair is made by 2×2 averaging.
    pub fn match_pair(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        reference: Reference,
    ) -> Result<StereoMatch> {
        self.check_fine(left, right)?;
        let (cl, cr) = (downsample_2x2(left), downsample_2x2(right));
        let (cw, ch) = (left.width() / 2, left.height() / 2);
        let cl = GrayImage::new("coarse_left", &cl, cw, ch)?;
        let cr = GrayImage::new("coarse_right", &cr, cw, ch)?;
        self.match_levels(left, right, &cl, &cr, reference)
    }

    /// Matches one direction with the caller's coarse pair, which must be `(w/2) × (h/2)`.
    pub fn match_pyramid(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        coarse_left: &GrayImage<'_>,
        coarse_right: &GrayImage<'_>,
        reference: Reference,
    ) -> Result<StereoMatch> {
        self.check_fine(left, right)?;
        self.check_coarse(left, coarse_left, coarse_right)?;
        self.match_levels(left, right, coarse_left, coarse_right, reference)
    }

    /// Matches both directions and applies the left–right check.
    pub fn match_both(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
    ) -> Result<StereoPairMatch> {
        self.check_fine(left, right)?;
        let (cl, cr) = (downsample_2x2(left), downsample_2x2(right));
        let (cw, ch) = (left.width() / 2, left.height() / 2);
        let cl = GrayImage::new("coarse_left", &cl, cw, ch)?;
        let cr = GrayImage::new("coarse_right", &cr, cw, ch)?;
        self.both_levels(left, right, &cl, &cr)
    }

    /// [`Self::match_both`] with the caller's coarse pair.
    pub fn match_both_pyramid(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        coarse_left: &GrayImage<'_>,
        coarse_right: &GrayImage<'_>,
    ) -> Result<StereoPairMatch> {
        self.check_fine(left, right)?;
        self.check_coarse(left, coarse_left, coarse_right)?;
        self.both_levels(left, right, coarse_left, coarse_right)
    }

    fn both_levels(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        cl: &GrayImage<'_>,
        cr: &GrayImage<'_>,
    ) -> Result<StereoPairMatch> {
        let (fine, coarse) = (self.sad_buffers(left, right), self.sad_buffers(cl, cr));
        let fine = LevelPair::new(left, right, &fine)?;
        let coarse = LevelPair::new(cl, cr, &coarse)?;
        let mut l = self.levels(&fine, &coarse, Reference::Left);
        let mut r = self.levels(&fine, &coarse, Reference::Right);
        if !self.config.rematch {
            self.checks(&mut l.fine, &mut r.fine);
            return Ok(StereoPairMatch { left: l, right: r });
        }
        // The matches as found (`l0`, `r0`) take the re-matched cells; the checks always run
        // on a copy of them, so that a cell's first rejection never sticks. Where a pass
        // replaced no cell, the checks' result stands as it is.
        let (mut l0, mut r0) = (l.fine.clone(), r.fine.clone());
        self.checks(&mut l.fine, &mut r.fine);
        let (pl, pr) = (neighbour_proposals(&l.fine), neighbour_proposals(&r.fine));
        let taken = self.rematch(&fine, Reference::Left, &mut l0, &pl)
            + self.rematch(&fine, Reference::Right, &mut r0, &pr);
        if taken > 0 {
            (l.fine, r.fine) = (l0.clone(), r0.clone());
            self.checks(&mut l.fine, &mut r.fine);
        }
        let rule = self.config.lr_rule;
        let (ql, qr) = (
            partner_proposals(&r.fine, &l.fine, rule),
            partner_proposals(&l.fine, &r.fine, rule),
        );
        let taken = self.rematch(&fine, Reference::Left, &mut l0, &ql)
            + self.rematch(&fine, Reference::Right, &mut r0, &qr);
        if taken > 0 {
            (l.fine, r.fine) = (l0.clone(), r0.clone());
            self.checks(&mut l.fine, &mut r.fine);
        }
        let (bound, fny) = (
            self.config.max_dy_from_median.min(DY_PASS_BOUND),
            self.config.fine.counts().1,
        );
        let mut taken = 0;
        if let Some(p) = dy_proposals(&l.fine, bound, fny) {
            taken += self.rematch_dy(&fine, &coarse, Reference::Left, &mut l0, &l.coarse, &p);
        }
        if let Some(p) = dy_proposals(&r.fine, bound, fny) {
            taken += self.rematch_dy(&fine, &coarse, Reference::Right, &mut r0, &r.coarse, &p);
        }
        if taken > 0 {
            (l.fine, r.fine) = (l0, r0);
            self.checks(&mut l.fine, &mut r.fine);
        }
        Ok(StereoPairMatch { left: l, right: r })
    }

    /// The left–right check, then the dy rule in each direction.
    fn checks(&self, l: &mut GridMatch, r: &mut GridMatch) {
        lr_check(l, r, self.config.lr_tolerance, self.config.lr_rule);
        apply_dy_rule(l, self.config.max_dy_from_median);
        apply_dy_rule(r, self.config.max_dy_from_median);
    }

    /// Matches the proposed cells of one direction's fine level again, each window centred on
    /// its proposal (no edge reach), and keeps the new matches that are valid; returns how
    /// many it kept.
    fn rematch(
        &self,
        pair: &LevelPair<'_>,
        reference: Reference,
        level: &mut GridMatch,
        proposals: &Proposals,
    ) -> usize {
        let images = pair.images(reference);
        let (g, block) = (level.grid, self.config.fine.block);
        let (nx, ny) = self.config.fine.counts();
        let rules = self.rules();
        let mut table = Vec::new();
        let textures: Vec<u32> = level.cells.iter().map(|c| c.texture_sum).collect();
        take_valid(level, proposals, |k, (cx, cy)| {
            let origin = g.origin(k % g.cols, k / g.cols);
            let win = Window::centred(cx, cy, nx, ny);
            let tex = textures[k];
            match_cell_textured(
                self.kernel,
                images,
                origin,
                block,
                win,
                rules,
                &mut table,
                tex,
            )
        })
    }

    /// The dy-bounded pass: matches the proposed cells of one direction's fine level again
    /// ([`dy_proposals`]), both levels searching only the proposals' rows: the coarse cell
    /// holding the fine cell's centre over its whole one-sided dx range, the fine cell
    /// centred on twice its new best. Keeps the new matches that are valid; returns how many
    /// it kept.
    fn rematch_dy(
        &self,
        fine: &LevelPair<'_>,
        coarse: &LevelPair<'_>,
        reference: Reference,
        level: &mut GridMatch,
        coarse_level: &GridMatch,
        proposals: &DyProposals,
    ) -> usize {
        let cfg = &self.config;
        let (fnx, _) = cfg.fine.counts();
        let (lo, hi) = proposals.rows;
        let (cnx, _) = cfg.coarse.counts();
        let (clo, chi) = (lo.div_euclid(2), (hi + 1).div_euclid(2));
        let coarse_win = Window {
            dx_lo: match reference {
                Reference::Left => -(cnx as i64 - 1),
                Reference::Right => 0,
            },
            dy_lo: clo,
            nx: cnx,
            ny: (chi - clo + 1) as usize,
        };
        let fine_rows = |cx: i64| Window {
            dx_lo: cx - (fnx / 2) as i64,
            dy_lo: lo,
            nx: fnx,
            ny: (hi - lo + 1) as usize,
        };
        let (fimg, cimg) = (fine.images(reference), coarse.images(reference));
        let (g, cg) = (level.grid, coarse_level.grid);
        let half = (cfg.fine.block / 2) as i64;
        let rules = self.rules();
        let mut table = Vec::new();
        // The coarse cells searched again, each once.
        let mut coarse_dx: Vec<Option<Option<i64>>> = vec![None; cg.len()];
        let textures: Vec<u32> = level.cells.iter().map(|c| c.texture_sum).collect();
        take_valid(level, &proposals.cells, |k, ()| {
            let (x0, y0) = g.origin(k % g.cols, k / g.cols);
            let tex = textures[k];
            let cc = coarse_cell_of(
                (x0 as i64 + half).div_euclid(2),
                cg.margin_x,
                cg.block,
                cg.cols,
            );
            let cr = coarse_cell_of(
                (y0 as i64 + half).div_euclid(2),
                cg.margin_y,
                cg.block,
                cg.rows,
            );
            let first = coarse_level.cell(cc, cr);
            let cdx = *coarse_dx[cr * cg.cols + cc].get_or_insert_with(|| {
                let c = match_cell_textured(
                    self.kernel,
                    cimg,
                    cg.origin(cc, cr),
                    cg.block,
                    coarse_win,
                    rules,
                    &mut table,
                    first.texture_sum,
                );
                (c.min_sad != NO_SAD).then_some(i64::from(c.dx))
            });
            match cdx {
                Some(cdx) => match_cell_textured(
                    self.kernel,
                    fimg,
                    (x0, y0),
                    g.block,
                    fine_rows(2 * cdx),
                    rules,
                    &mut table,
                    tex,
                ),
                None => UNMATCHED,
            }
        })
    }

    fn check_fine(&self, left: &GrayImage<'_>, right: &GrayImage<'_>) -> Result<()> {
        same_shape(("left", left), ("right", right))?;
        self.config
            .fine
            .check_fits("left", "fine", left.width(), left.height())?;
        self.config.coarse.check_fits(
            "left (halved)",
            "coarse",
            left.width() / 2,
            left.height() / 2,
        )
    }

    fn check_coarse(
        &self,
        left: &GrayImage<'_>,
        cl: &GrayImage<'_>,
        cr: &GrayImage<'_>,
    ) -> Result<()> {
        same_shape(("coarse_left", cl), ("coarse_right", cr))?;
        let (w, h) = (left.width() / 2, left.height() / 2);
        if cl.width() != w || cl.height() != h {
            return Err(VisionError::ShapeMismatch {
                first: "coarse_left",
                w1: cl.width(),
                h1: cl.height(),
                second: "half of left",
                w2: w,
                h2: h,
            });
        }
        Ok(())
    }

    fn match_levels(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        cl: &GrayImage<'_>,
        cr: &GrayImage<'_>,
        reference: Reference,
    ) -> Result<StereoMatch> {
        let (fine, coarse) = (self.sad_buffers(left, right), self.sad_buffers(cl, cr));
        let fine = LevelPair::new(left, right, &fine)?;
        let coarse = LevelPair::new(cl, cr, &coarse)?;
        let mut m = self.levels(&fine, &coarse, reference);
        apply_dy_rule(&mut m.fine, self.config.max_dy_from_median);
        Ok(m)
    }

    fn levels(
        &self,
        fine: &LevelPair<'_>,
        coarse: &LevelPair<'_>,
        reference: Reference,
    ) -> StereoMatch {
        let coarse = self.coarse_level(coarse, reference);
        let fine = self.fine_level(fine, &coarse, reference);
        StereoMatch {
            reference,
            fine,
            coarse,
        }
    }

    /// The prefiltered copies of a pair, or `None` when the SAD reads the images as given.
    fn sad_buffers(&self, left: &GrayImage<'_>, right: &GrayImage<'_>) -> Option<[Vec<u8>; 2]> {
        match self.config.prefilter {
            Prefilter::None => None,
            Prefilter::XSobel => Some([left, right].map(|i| xsobel(i, self.config.prefilter_cap))),
        }
    }

    /// The coarse stage alone, on a coarse pair (for benchmarks and inspection).
    pub fn match_coarse(
        &self,
        coarse_left: &GrayImage<'_>,
        coarse_right: &GrayImage<'_>,
        reference: Reference,
    ) -> Result<GridMatch> {
        same_shape(("coarse_left", coarse_left), ("coarse_right", coarse_right))?;
        self.config.coarse.check_fits(
            "coarse_left",
            "coarse",
            coarse_left.width(),
            coarse_left.height(),
        )?;
        let buffers = self.sad_buffers(coarse_left, coarse_right);
        let pair = LevelPair::new(coarse_left, coarse_right, &buffers)?;
        Ok(self.coarse_level(&pair, reference))
    }

    /// The fine stage alone, centred on a coarse result of the matching coarse pair (the dy
    /// rule applied to it).
    pub fn match_fine(
        &self,
        left: &GrayImage<'_>,
        right: &GrayImage<'_>,
        coarse: &GridMatch,
        reference: Reference,
    ) -> Result<GridMatch> {
        self.check_fine(left, right)?;
        let expect = self.config.coarse.grid(left.width() / 2, left.height() / 2);
        if coarse.grid != expect || coarse.cells.len() != expect.len() {
            return Err(VisionError::InvalidConfig {
                field: "coarse",
                value: format!("{}x{} cells", coarse.grid.cols, coarse.grid.rows),
                why: "the coarse result must come from this matcher's coarse level of this pair",
            });
        }
        let buffers = self.sad_buffers(left, right);
        let pair = LevelPair::new(left, right, &buffers)?;
        let mut fine = self.fine_level(&pair, coarse, reference);
        apply_dy_rule(&mut fine, self.config.max_dy_from_median);
        Ok(fine)
    }

    /// How both levels decide a cell.
    fn rules(&self) -> Rules {
        let cfg = &self.config;
        Rules {
            thresholds: cfg.thresholds,
            span: cfg.uniqueness_span,
            reject_cut_edge: cfg.reject_cut_edge,
            low_texture_uniqueness: cfg.low_texture_uniqueness,
            subpixel: cfg.subpixel.then_some(cfg.subpixel_fit),
        }
    }

    /// Coarse: one-sided along the epipolar line, vertical range centred on 0.
    fn coarse_level(&self, pair: &LevelPair<'_>, reference: Reference) -> GridMatch {
        let cfg = &self.config;
        let images = pair.images(reference);
        let (cnx, cny) = cfg.coarse.counts();
        let dx_lo = match reference {
            Reference::Left => -(cnx as i64 - 1),
            Reference::Right => 0,
        };
        let window = move |_: usize, _: usize| Window {
            dx_lo,
            dy_lo: -((cny / 2) as i64),
            nx: cnx,
            ny: cny,
        };
        match_grid(
            &LevelJob {
                kernel: self.kernel,
                grid: cfg.coarse.grid(images.tmpl.width(), images.tmpl.height()),
                window: &window,
                rules: self.rules(),
                parallel: cfg.parallel,
            },
            images,
        )
    }

    /// Fine: centred on twice the coarse match of the coarse cell holding the fine cell's centre.
    /// With `reject_cut_edge`, a fine cell whose coarse cell is invalid and had its window cut
    /// by the image on the side the search runs to (right for the right reference, left for
    /// the left) also searches up to one displacement past the image edge (so the edge rule
    /// judges a best there), its rows centred on dy 0: the coarse block is twice the fine one,
    /// so the coarse level cannot reach the last fine block's width of matches next to that edge.
    fn fine_level(
        &self,
        pair: &LevelPair<'_>,
        coarse: &GridMatch,
        reference: Reference,
    ) -> GridMatch {
        let cfg = &self.config;
        let images = pair.images(reference);
        let cg = coarse.grid;
        let fine_grid = cfg.fine.grid(images.tmpl.width(), images.tmpl.height());
        let (fnx, fny) = cfg.fine.counts();
        let (cnx, _) = cfg.coarse.counts();
        let half = (cfg.fine.block / 2) as i64;
        let (fw, fb) = (images.tmpl.width() as i64, cfg.fine.block as i64);
        let (cw, cb) = ((images.tmpl.width() / 2) as i64, cg.block as i64);
        let reach_edge = cfg.reject_cut_edge;
        let window = move |col: usize, row: usize| {
            let (x0, y0) = fine_grid.origin(col, row);
            let cc = coarse_cell_of(
                (x0 as i64 + half).div_euclid(2),
                cg.margin_x,
                cg.block,
                cg.cols,
            );
            let cr = coarse_cell_of(
                (y0 as i64 + half).div_euclid(2),
                cg.margin_y,
                cg.block,
                cg.rows,
            );
            let c = coarse.cell(cc, cr);
            let (cx, cy) = if c.min_sad == NO_SAD {
                (0, 0)
            } else {
                (2 * i64::from(c.dx), 2 * i64::from(c.dy))
            };
            let win = Window::centred(cx, cy, fnx, fny);
            if !reach_edge || c.reason == Reason::Valid {
                return win;
            }
            let cx0 = cg.origin(cc, cr).0 as i64;
            reach_past_edge(win, reference, (x0 as i64, fw, fb), (cx0, cw, cb, cnx))
        };
        match_grid(
            &LevelJob {
                kernel: self.kernel,
                grid: fine_grid,
                window: &window,
                rules: self.rules(),
                parallel: cfg.parallel,
            },
            images,
        )
    }
}

/// One level's left and right images, as given (the texture) and as the SAD compares them.
struct LevelPair<'a> {
    raw: [GrayImage<'a>; 2],
    sad: [GrayImage<'a>; 2],
}

impl<'a> LevelPair<'a> {
    /// The pair, compared through `buffers` (the prefiltered copies) when there are any.
    fn new(
        left: &GrayImage<'a>,
        right: &GrayImage<'a>,
        buffers: &'a Option<[Vec<u8>; 2]>,
    ) -> Result<Self> {
        let raw = [*left, *right];
        let sad = match buffers {
            None => raw,
            Some([l, r]) => [
                GrayImage::new("prefiltered left", l, left.width(), left.height())?,
                GrayImage::new("prefiltered right", r, right.width(), right.height())?,
            ],
        };
        Ok(Self { raw, sad })
    }

    /// Template and searched images for one reference direction.
    fn images(&self, reference: Reference) -> Images<'_> {
        let (t, s) = match reference {
            Reference::Left => (0, 1),
            Reference::Right => (1, 0),
        };
        Images {
            texture: &self.raw[t],
            tmpl: &self.sad[t],
            search: &self.sad[s],
        }
    }
}

/// `win` (an invalid coarse cell's) widened to one displacement past the searched image's edge
/// when the coarse cell's one-sided window (`cnx` displacements, its block `cb` at `cx0` of a
/// `cw`-wide image) was cut by that edge, its rows then centred on dy 0 (the invalid cell's dy
/// is no evidence); the fine block `fb` sits at `x0` of an `fw`-wide image.
fn reach_past_edge(
    win: Window,
    reference: Reference,
    (x0, fw, fb): (i64, i64, i64),
    (cx0, cw, cb, cnx): (i64, i64, i64, usize),
) -> Window {
    let (lo, hi) = (win.dx_lo, win.dx_lo + win.nx as i64 - 1);
    let (lo, hi) = match reference {
        // The coarse window is 0..cnx−1; the image ends at cw − cb − cx0.
        Reference::Right if cw - cb - cx0 < cnx as i64 - 1 => (lo, hi.max(fw - fb - x0 + 1)),
        // The coarse window is −(cnx−1)..0; the image ends at −cx0.
        Reference::Left if cx0 < cnx as i64 - 1 => (lo.min(-x0 - 1), hi),
        _ => return win,
    };
    Window {
        dx_lo: lo,
        nx: (hi - lo + 1) as usize,
        dy_lo: -((win.ny / 2) as i64),
        ny: win.ny,
    }
}

/// The coarse cell index holding coarse pixel `p`, clamped into the grid.
fn coarse_cell_of(p: i64, margin: usize, block: usize, count: usize) -> usize {
    (p - margin as i64)
        .div_euclid(block as i64)
        .clamp(0, count as i64 - 1) as usize
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    use crate::test_support::{pixel_noise, texture};

    /// A pair where every right pixel at `x` shows the left pixel at `x + d`, shifted down by `vy`.
    fn shifted_pair(w: usize, h: usize, d: i64, vy: i64) -> (Vec<u8>, Vec<u8>) {
        let mut l = vec![0u8; w * h];
        let mut r = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                l[y * w + x] = texture(x as i64, y as i64);
                r[y * w + x] = texture(x as i64 + d, y as i64 - vy);
            }
        }
        (l, r)
    }

    #[test]
    fn paper_sizes_recover_a_constant_disparity_and_vertical_offset() {
        let (w, h) = (256, 240);
        let (l, r) = shifted_pair(w, h, 20, 2);
        let li = GrayImage::new("left", &l, w, h).unwrap();
        let ri = GrayImage::new("right", &r, w, h).unwrap();
        // Plain SAD, so that the exact shift has SAD 0 (the prefilter's test is below).
        let cfg = StereoConfig {
            prefilter: Prefilter::None,
            ..StereoConfig::PAPER
        };
        let m = StereoMatcher::new(cfg, Kernel::auto()).unwrap();
        let res = m.match_pair(&li, &ri, Reference::Left).unwrap();
        // Cells at least 20 px from the left edge have the true match inside the right image.
        let mut checked = 0;
        for row in 0..10 {
            for col in 2..16 {
                let c = res.fine.cell(col, row);
                assert_eq!((c.dx, c.dy), (-20, 2), "cell {col},{row}");
                assert_eq!(c.min_sad, 0);
                assert!(c.valid(), "cell {col},{row}: {:?}", c.reason);
                checked += 1;
            }
        }
        assert_eq!(checked, 140);
        // On an exact integer shift the sub-pixel fit (equiangular by default) stays well inside
        // half a pixel of it.
        let d = res.disparity();
        assert!((d[2 * 16 + 5] - 20.0).abs() < 0.35, "{}", d[2 * 16 + 5]);
    }

    #[test]
    fn the_prefilter_is_exact_on_a_shift_and_ignores_a_gain_and_offset() {
        let (w, h) = (256, 240);
        let (l, r) = shifted_pair(w, h, 20, 2);
        let dim: Vec<u8> = r
            .iter()
            .map(|&v| (f64::from(v) * 0.8 + 30.0).round() as u8)
            .collect();
        let cfg = StereoConfig {
            prefilter: Prefilter::XSobel,
            ..StereoConfig::PAPER
        };
        let m = StereoMatcher::new(cfg, Kernel::auto()).unwrap();
        let li = GrayImage::new("left", &l, w, h).unwrap();
        for (right, exact) in [(&r, true), (&dim, false)] {
            let ri = GrayImage::new("right", right, w, h).unwrap();
            let res = m.match_both(&li, &ri).unwrap();
            for row in 0..10 {
                for col in 2..15 {
                    let c = res.left.fine.cell(col, row);
                    assert_eq!((c.dx, c.dy), (-20, 2), "cell {col},{row} exact {exact}");
                    assert!(c.valid(), "cell {col},{row}: {:?}", c.reason);
                    if exact {
                        assert_eq!(c.min_sad, 0);
                    }
                }
            }
        }
        // The texture rule reads the images as given: a flat pair stays low-texture.
        let flat = vec![90u8; w * h];
        let fi = GrayImage::new("left", &flat, w, h).unwrap();
        let res = m.match_pair(&fi, &fi, Reference::Left).unwrap();
        assert!(res
            .fine
            .cells
            .iter()
            .all(|c| c.reason == Reason::LowTexture));
        let bad = StereoConfig {
            prefilter_cap: 128,
            ..cfg
        };
        assert!(matches!(
            StereoMatcher::new(bad, Kernel::Scalar),
            Err(VisionError::InvalidConfig {
                field: "prefilter_cap",
                ..
            })
        ));
    }

    #[test]
    fn a_fine_cell_reaches_the_image_edge_that_its_coarse_cell_could_not() {
        let (w, h) = (256, 240);
        let (l, r) = shifted_pair(w, h, 12, 0);
        let li = GrayImage::new("left", &l, w, h).unwrap();
        let ri = GrayImage::new("right", &r, w, h).unwrap();
        // The re-match (which recovers the cell another way) off in both.
        let on = StereoConfig {
            rematch: false,
            ..StereoConfig::PAPER
        };
        let on = StereoMatcher::new(on, Kernel::auto()).unwrap();
        let off = StereoConfig {
            reject_cut_edge: false,
            rematch: false,
            ..StereoConfig::PAPER
        };
        let off = StereoMatcher::new(off, Kernel::auto()).unwrap();
        let (a, b) = (
            on.match_both(&li, &ri).unwrap(),
            off.match_both(&li, &ri).unwrap(),
        );
        for row in 0..10 {
            // Right cell 14 (x 224..240) shows left x 236..252, but its coarse cell (x 112..128
            // of 128) can try dx 0 alone, so its fine window would be centred on 0 (−8..8).
            assert_eq!(a.right.coarse.cell(7, row / 2).reason, Reason::OutOfImage);
            let c = a.right.fine.cell(14, row);
            assert_eq!(
                (c.dx, c.min_sad, c.reason),
                (12, 0, Reason::Valid),
                "row {row}"
            );
            assert_ne!(b.right.fine.cell(14, row).dx, 12, "row {row}");
            // Left cell 15 (x 240..256) lands on right x 228..244: cells 14 and 15, and now
            // the first confirms it.
            assert_eq!(a.left.fine.cell(15, row).reason, Reason::Valid, "row {row}");
            assert_eq!(
                b.left.fine.cell(15, row).reason,
                Reason::LrInconsistent,
                "row {row}"
            );
            // Right cell 15 (x 240..256) shows left x 252..268, past the image: not trusted.
            assert!(!a.right.fine.cell(15, row).valid(), "row {row}");
        }
    }

    #[test]
    fn a_periodic_patch_matched_rows_off_is_caught_by_the_dy_rule() {
        // The pair at dx 12, dy 0, with one patch of texture that repeats every 6 rows (x
        // 112..176, y 64..152 of the left image; the right shows the same at dx 12): its
        // cells match a repeat at the window's first dy (candidates run dy ascending) and no
        // per-cell rule or the left–right check objects (`Dx` does not count a same-dx repeat).
        let (w, h) = (256, 240);
        let (mut l, mut r) = shifted_pair(w, h, 12, 0);
        let periodic = |x: usize, y: usize| texture(x as i64, (y % 6) as i64);
        for y in 64..152 {
            for x in 112..176 {
                l[y * w + x] = periodic(x, y);
                r[y * w + x - 12] = periodic(x, y);
            }
        }
        let li = GrayImage::new("left", &l, w, h).unwrap();
        let ri = GrayImage::new("right", &r, w, h).unwrap();
        // The re-match off in both (it then finds the true match: below).
        let no_rematch = StereoConfig {
            rematch: false,
            ..StereoConfig::PAPER
        };
        let on = StereoMatcher::new(no_rematch, Kernel::auto()).unwrap();
        let off = StereoConfig {
            max_dy_from_median: 0.0,
            ..no_rematch
        };
        let off = StereoMatcher::new(off, Kernel::auto()).unwrap();
        let (a, b) = (
            on.match_both(&li, &ri).unwrap().left.fine,
            off.match_both(&li, &ri).unwrap().left.fine,
        );
        // Cell (8, 4) is x 128..144, y 88..104 (margin 20 rows): inside the patch.
        let c = b.cell(8, 4);
        assert_eq!((c.dx, c.reason), (-12, Reason::Valid));
        assert!(c.dy.abs() > 2, "dy {}", c.dy);
        assert_eq!(a.cell(8, 4).reason, Reason::NotUnique);
        let (mut caught, mut kept) = (0, 0);
        for (ca, cb) in a.cells.iter().zip(&b.cells) {
            assert_eq!((ca.dx, ca.dy, ca.min_sad), (cb.dx, cb.dy, cb.min_sad));
            if cb.valid() && cb.dy.abs() > 2 {
                assert_eq!(ca.reason, Reason::NotUnique);
                caught += 1;
            } else {
                assert_eq!(ca.reason, cb.reason);
                kept += usize::from(cb.valid());
            }
        }
        assert!(caught >= 1 && kept > 100, "caught {caught} kept {kept}");
        // The re-match centres the caught cell on its neighbours' dy 0: the window (dy −4..4)
        // no longer holds the repeats 6 rows off.
        let full = StereoMatcher::new(StereoConfig::PAPER, Kernel::auto()).unwrap();
        let c = *full.match_both(&li, &ri).unwrap().left.fine.cell(8, 4);
        assert_eq!(
            (c.dx, c.dy, c.min_sad, c.reason),
            (-12, 0, 0, Reason::Valid)
        );
        // One direction alone (no left–right check) takes the rule as well.
        let one = on.match_pair(&li, &ri, Reference::Left).unwrap().fine;
        assert_eq!(one.cell(8, 4).reason, Reason::NotUnique);
        // Too few valid cells (one textured block in a flat frame): the rule is inert.
        let flat_l: Vec<u8> = (0..w * h)
            .map(|k| {
                if (96..112).contains(&(k % w)) && (88..104).contains(&(k / w)) {
                    l[k]
                } else {
                    90
                }
            })
            .collect();
        let flat_r: Vec<u8> = (0..w * h)
            .map(|k| {
                if (84..100).contains(&(k % w)) && (88..104).contains(&(k / w)) {
                    r[k]
                } else {
                    90
                }
            })
            .collect();
        let fl = GrayImage::new("left", &flat_l, w, h).unwrap();
        let fr = GrayImage::new("right", &flat_r, w, h).unwrap();
        // Plain SAD, so that the flat cells beside the block get no texture from its edge.
        let plain = |max_dy_from_median| {
            let cfg = StereoConfig {
                prefilter: Prefilter::None,
                max_dy_from_median,
                ..StereoConfig::PAPER
            };
            StereoMatcher::new(cfg, Kernel::auto()).unwrap()
        };
        let (a, b) = (
            plain(2.0).match_both(&fl, &fr).unwrap().left.fine,
            plain(0.0).match_both(&fl, &fr).unwrap().left.fine,
        );
        let valid = b.cells.iter().filter(|c| c.valid()).count();
        assert!(
            (1..crate::matching::dy_rule::DY_RULE_MIN_CELLS).contains(&valid),
            "{valid}"
        );
        assert_eq!(a, b);
        let bad = StereoConfig {
            max_dy_from_median: f64::NAN,
            ..StereoConfig::PAPER
        };
        assert!(matches!(
            StereoMatcher::new(bad, Kernel::Scalar),
            Err(VisionError::InvalidConfig {
                field: "max_dy_from_median",
                ..
            })
        ));
    }

    /// The left reference's fine level of `match_both` with the paper's config, the re-match
    /// on and off.
    fn left_fine_with_and_without_rematch(
        l: &[u8],
        r: &[u8],
        w: usize,
        h: usize,
    ) -> (GridMatch, GridMatch) {
        let li = GrayImage::new("left", l, w, h).unwrap();
        let ri = GrayImage::new("right", r, w, h).unwrap();
        let on = StereoMatcher::new(StereoConfig::PAPER, Kernel::auto()).unwrap();
        let off = StereoConfig {
            rematch: false,
            ..StereoConfig::PAPER
        };
        let off = StereoMatcher::new(off, Kernel::auto()).unwrap();
        (
            on.match_both(&li, &ri).unwrap().left.fine,
            off.match_both(&li, &ri).unwrap().left.fine,
        )
    }

    #[test]
    fn the_rematch_recovers_cells_that_a_periodic_strip_misled() {
        // The pair at dx 12, dy 0, with a wide strip (left x 48..208, all rows) whose texture
        // repeats every 20 columns: a coarse cell inside it ties at the repeats and takes the
        // first in scan order, the farthest, so the fine windows (±8 px) centred there cannot
        // hold the true match. The left cells of columns 6..=11 match a repeat 40–60 px off
        // and fail the left–right check (the right reference scans from dx 0 and finds 12).
        // Their neighbours nearer the strip's edges are valid at −12: the re-match centres
        // the cells there, column by column inwards through the two passes.
        let (w, h) = (256, 240);
        let (mut l, mut r) = shifted_pair(w, h, 12, 0);
        let periodic = |x: usize, y: usize| texture((x % 20) as i64, y as i64);
        for y in 0..h {
            for x in 48..208 {
                l[y * w + x] = periodic(x, y);
                r[y * w + x - 12] = periodic(x, y);
            }
        }
        let (a, b) = left_fine_with_and_without_rematch(&l, &r, w, h);
        for col in 6..12 {
            for row in 0..10 {
                let (x, y) = (a.cell(col, row), b.cell(col, row));
                assert_eq!(
                    (y.reason, y.dx <= -52),
                    (Reason::LrInconsistent, true),
                    "off: cell {col},{row} dx {}",
                    y.dx
                );
                assert_eq!(
                    (x.reason, x.dx, x.dy, x.min_sad),
                    (Reason::Valid, -12, 0, 0),
                    "on: cell {col},{row}"
                );
            }
        }
        // The cells the first look got right keep their match; no valid cell of either is wrong.
        for (x, y) in a.cells.iter().zip(&b.cells) {
            if y.valid() {
                assert_eq!(x, y);
            }
        }
        for m in [&a, &b] {
            assert!(m.cells.iter().filter(|c| c.valid()).all(|c| c.dx == -12));
        }
        assert!(b.cells.iter().filter(|c| c.valid()).count() >= 90);
    }

    #[test]
    fn the_dy_bounded_pass_recovers_a_print_with_no_valid_neighbour() {
        // The pair at dx 12, dy 0, with a patch (left x 40..220, y 40..200) whose texture
        // repeats only along the diagonal (20, 6) px, as a print can: a coarse cell inside it
        // ties at the repeat 3 coarse rows up and takes it (the first in scan order), so its
        // left fine cells match dx −32, dy −6 and fail the left–right check. The inner ones
        // have no valid neighbour, so neither the neighbour nor the partner pass proposes
        // them; the dy-bounded pass searches rows −1..=1 alone (`DY_PASS_BOUND` around the
        // median 0), where the repeat is out of reach.
        let (w, h) = (256, 240);
        let (mut l, mut r) = shifted_pair(w, h, 12, 0);
        let print = |x: usize, y: usize| {
            pixel_noise(
                ((x + 400 - 20 * (y / 6) % 400) % 400) as i64,
                (y % 6) as i64,
            )
        };
        for y in 40..200 {
            for x in 40..220 {
                l[y * w + x] = print(x, y);
                if x >= 12 {
                    r[y * w + x - 12] = print(x, y);
                }
            }
        }
        let (a, b) = left_fine_with_and_without_rematch(&l, &r, w, h);
        for col in 4..12 {
            for row in 2..8 {
                let (x, y) = (a.cell(col, row), b.cell(col, row));
                assert_eq!(
                    (y.reason, y.dx, y.dy),
                    (Reason::LrInconsistent, -32, -6),
                    "off: cell {col},{row}"
                );
                assert_eq!(
                    (x.reason, x.dx, x.dy, x.min_sad),
                    (Reason::Valid, -12, 0, 0),
                    "on: cell {col},{row}"
                );
            }
        }
        assert!(a.cells.iter().filter(|c| c.valid()).all(|c| c.dx == -12));
        assert!(a.cells.iter().filter(|c| c.valid()).count() >= 150);
    }

    #[test]
    fn both_directions_agree_and_scalar_equals_simd() {
        let (w, h) = (256, 240);
        let (l, r) = shifted_pair(w, h, 12, -1);
        let li = GrayImage::new("left", &l, w, h).unwrap();
        let ri = GrayImage::new("right", &r, w, h).unwrap();
        let scalar = StereoMatcher::new(StereoConfig::PAPER, Kernel::Scalar).unwrap();
        let a = scalar.match_both(&li, &ri).unwrap();
        if crate::matching::kernel::simd_available() {
            let simd = StereoMatcher::new(StereoConfig::PAPER, Kernel::Simd).unwrap();
            assert_eq!(a, simd.match_both(&li, &ri).unwrap());
        }
        let parallel = StereoMatcher::new(
            StereoConfig {
                parallel: true,
                ..StereoConfig::PAPER
            },
            Kernel::Scalar,
        )
        .unwrap();
        assert_eq!(a, parallel.match_both(&li, &ri).unwrap());
        let c = a.right.fine.cell(8, 4);
        assert_eq!((c.dx, c.dy, c.reason), (12, 1, Reason::Valid));
        let c = a.left.fine.cell(8, 4);
        assert_eq!((c.dx, c.dy, c.reason), (-12, -1, Reason::Valid));
    }

    #[test]
    fn flat_images_are_low_texture() {
        let img = vec![90u8; 256 * 240];
        let i = GrayImage::new("left", &img, 256, 240).unwrap();
        let m = StereoMatcher::new(StereoConfig::PAPER, Kernel::auto()).unwrap();
        let res = m.match_pair(&i, &i, Reference::Right).unwrap();
        assert!(res
            .fine
            .cells
            .iter()
            .all(|c| c.reason == Reason::LowTexture));
        assert!(res.disparity().iter().all(|d| d.is_nan()));
        // Every candidate ties at 0, so a second best exists and ties too.
        assert_eq!(res.fine.cells[0].second_sad, 0);
        assert_ne!(res.fine.cells[0].min_sad, NO_SAD);
    }

    #[test]
    fn bad_sizes_are_errors() {
        let m = StereoMatcher::new(StereoConfig::PAPER, Kernel::Scalar).unwrap();
        let small = vec![0u8; 100 * 100];
        let s = GrayImage::new("left", &small, 100, 100).unwrap();
        assert!(matches!(
            m.match_pair(&s, &s, Reference::Left),
            Err(VisionError::TooSmall { .. })
        ));
        let big = vec![0u8; 256 * 240];
        let b = GrayImage::new("right", &big, 256, 240).unwrap();
        assert!(matches!(
            m.match_pair(&s, &b, Reference::Left),
            Err(VisionError::ShapeMismatch { .. })
        ));
        let cfg = StereoConfig {
            thresholds: Thresholds {
                min_texture: 3.0,
                uniqueness: 1.5,
            },
            ..StereoConfig::PAPER
        };
        assert!(matches!(
            StereoMatcher::new(cfg, Kernel::Scalar),
            Err(VisionError::InvalidConfig {
                field: "uniqueness",
                ..
            })
        ));
    }
}
