//! The re-match of `match_both` (`docs/matching.md`, "The re-match"): on a periodic texture the
//! coarse level often picks a repeat, and the fine window centred on it cannot hold the true
//! match; the cell is then not unique or fails the left–right check. A second look with the
//! window centred where the evidence points (its valid neighbours, or the other direction's
//! confirmed-by-its-neighbours cell) is narrower than the repeat, so the repeat no longer
//! competes; the left–right check and the dy rule then judge the new match as any other.

use super::block::{CellMatch, GridMatch, Reason};
use super::dy_rule::median_dy;
use super::lr::{partners, LrRule};

/// Fewer valid neighbours (of the 8 around a cell) than this and they propose nothing.
pub const REMATCH_MIN_NEIGHBOURS: usize = 2;

/// The valid neighbours propose only when their integer dx lie within this many px of each
/// other (one surface), and a cell agrees with them within it.
pub const REMATCH_SPREAD: i32 = 2;

/// The dy-bounded pass searches the rows within this many px of the frame's median dy (and
/// within the dy rule's `max_dy_from_median`). Measured on the real views: the dy rule's own 2
/// lets the print's repeat 2 rows from the median back in when the right image is 1 or 3 px
/// lower (one cell 55 px off); 1 gives the same density as is and 2 px lower, with no such
/// cell (`docs/matching.md`, *On real images*).
pub const DY_PASS_BOUND: f64 = 1.0;

/// A proposed window centre `(dx, dy)` per cell, row-major; `None` where nothing is proposed.
pub(crate) type Proposals = Vec<Option<(i64, i64)>>;

/// The lower median (the middle element, the lower of the two for an even count).
fn lower_median(v: &mut [i32]) -> i32 {
    v.sort_unstable();
    v[(v.len() - 1) / 2]
}

/// The lower-median `(dx, dy)` of the valid cells among the 8 around `(col, row)`, or `None`
/// with fewer than [`REMATCH_MIN_NEIGHBOURS`] of them or their dx spread over more than
/// [`REMATCH_SPREAD`].
pub(crate) fn neighbour_centre(level: &GridMatch, col: usize, row: usize) -> Option<(i32, i32)> {
    let g = level.grid;
    let (mut dxs, mut dys) = (Vec::with_capacity(8), Vec::with_capacity(8));
    for r in row.saturating_sub(1)..(row + 2).min(g.rows) {
        for c in col.saturating_sub(1)..(col + 2).min(g.cols) {
            let n = level.cell(c, r);
            if (c, r) != (col, row) && n.valid() {
                dxs.push(n.dx);
                dys.push(n.dy);
            }
        }
    }
    if dxs.len() < REMATCH_MIN_NEIGHBOURS {
        return None;
    }
    let (lo, hi) = (dxs.iter().min()?, dxs.iter().max()?);
    if hi - lo > REMATCH_SPREAD {
        return None;
    }
    Some((lower_median(&mut dxs), lower_median(&mut dys)))
}

/// The neighbour pass: each cell of `level` (after the checks) that is not unique or failed the
/// left–right check, centred on its valid neighbours' median.
pub(crate) fn neighbour_proposals(level: &GridMatch) -> Proposals {
    let g = level.grid;
    (0..g.len())
        .map(|k| {
            let c = &level.cells[k];
            if !matches!(c.reason, Reason::NotUnique | Reason::LrInconsistent) {
                return None;
            }
            let (dx, dy) = neighbour_centre(level, k % g.cols, k / g.cols)?;
            Some((i64::from(dx), i64::from(dy)))
        })
        .collect()
}

/// The partner pass: for each cell of `this` (after the checks) that failed the left–right
/// check although its valid neighbours agree with it (within [`REMATCH_SPREAD`]), its invalid
/// partners in `other` under `rule`, centred on the opposite displacement; where two cells
/// propose to one partner, the first in row-major order wins.
pub(crate) fn partner_proposals(this: &GridMatch, other: &GridMatch, rule: LrRule) -> Proposals {
    let g = this.grid;
    let mut out: Proposals = vec![None; other.grid.len()];
    for k in 0..g.len() {
        let (col, row) = (k % g.cols, k / g.cols);
        let c = &this.cells[k];
        if c.reason != Reason::LrInconsistent {
            continue;
        }
        let Some((mdx, _)) = neighbour_centre(this, col, row) else {
            continue;
        };
        if (c.dx - mdx).abs() > REMATCH_SPREAD {
            continue;
        }
        for p in partners(this, other, (col, row), c.dx, rule)
            .into_iter()
            .flatten()
        {
            let slot = &mut out[row * other.grid.cols + p];
            if slot.is_none() && !other.cell(p, row).valid() {
                *slot = Some((-i64::from(c.dx), -i64::from(c.dy)));
            }
        }
    }
    out
}

/// The dy-bounded pass's proposals for one direction: the fine rows it searches and the cells
/// to match again.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DyProposals {
    /// The rows `lo..=hi` (fine px) near the frame's vertical offset ([`dy_range`]).
    pub rows: (i64, i64),
    /// `Some(())` for each cell to match again, row-major.
    pub cells: Vec<Option<()>>,
}

/// The dy-bounded pass (`docs/matching.md`, "The re-match"): a periodic texture's repeat a few
/// rows off misleads the coarse level, whose window spans 9 coarse rows; searched again over the
/// rows near the frame's median dy alone, the repeat is out of reach. The rows are those within
/// `bound` of the median dy of the checked level's valid cells; the cells, those that are not
/// unique or failed the left–right check with their best outside these rows (a best inside
/// them would be found again). `None` under [`super::dy_rule::DY_RULE_MIN_CELLS`] valid cells
/// or where [`dy_range`] gives no rows.
pub(crate) fn dy_proposals(level: &GridMatch, bound: f64, fny: usize) -> Option<DyProposals> {
    let (lo, hi) = dy_range(median_dy(level)?, bound, fny)?;
    let cells = level
        .cells
        .iter()
        .map(|c| {
            let rejected = matches!(c.reason, Reason::NotUnique | Reason::LrInconsistent);
            (rejected && !(lo..=hi).contains(&i64::from(c.dy))).then_some(())
        })
        .collect();
    Some(DyProposals {
        rows: (lo, hi),
        cells,
    })
}

/// The fine rows `lo..=hi` within `bound` of `median` (`|dy − median| ≤ bound`), or `None`
/// when `bound` is 0 (the dy rule off), no integer row is accepted, or the rows outnumber the
/// fine window's `fny` (a bound that wide narrows nothing).
pub(crate) fn dy_range(median: f64, bound: f64, fny: usize) -> Option<(i64, i64)> {
    if bound <= 0.0 {
        return None;
    }
    let (lo, hi) = (
        (median - bound).ceil() as i64,
        (median + bound).floor() as i64,
    );
    (lo <= hi && hi - lo < fny as i64).then_some((lo, hi))
}

/// Replaces the cells of `level` (as matched, before the checks) whose proposal `matched`
/// turned into a match valid by the cell's own rules; the others keep their first match.
/// Returns how many it replaced.
pub(crate) fn take_valid<T: Copy>(
    level: &mut GridMatch,
    proposals: &[Option<T>],
    mut matched: impl FnMut(usize, T) -> CellMatch,
) -> usize {
    let mut taken = 0;
    for (k, p) in proposals.iter().enumerate() {
        if let Some(centre) = *p {
            let new = matched(k, centre);
            if new.valid() {
                level.cells[k] = new;
                taken += 1;
            }
        }
    }
    taken
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{grid, matched_cell};

    fn level(d: f32) -> GridMatch {
        let g = grid();
        GridMatch {
            grid: g,
            cells: vec![matched_cell(d); g.len()],
        }
    }

    #[test]
    fn neighbours_propose_their_lower_median_when_enough_agree() {
        let mut l = level(12.0);
        let g = l.grid;
        let at = |c: usize, r: usize| r * g.cols + c;
        // Around (5, 3): dx −12 ×6, −13, −14 → sorted −14 −13 −12 … → lower median −12.
        l.cells[at(4, 2)].dx = -13;
        l.cells[at(6, 4)].dx = -14;
        l.cells[at(5, 3)].reason = Reason::NotUnique;
        assert_eq!(neighbour_centre(&l, 5, 3), Some((-12, 0)));
        // Spread over 2 px: nothing.
        l.cells[at(6, 4)].dx = -15;
        assert_eq!(neighbour_centre(&l, 5, 3), None);
        // A corner with one valid neighbour of three: nothing.
        let mut l = level(12.0);
        l.cells[at(1, 0)].reason = Reason::LowTexture;
        l.cells[at(1, 1)].reason = Reason::LowTexture;
        assert_eq!(neighbour_centre(&l, 0, 0), None);
        l.cells[at(1, 1)].reason = Reason::Valid;
        assert_eq!(neighbour_centre(&l, 0, 0), Some((-12, 0)));
        // Only not-unique and left–right failures are proposed for.
        let mut l = level(12.0);
        l.cells[at(3, 3)].reason = Reason::LowTexture;
        l.cells[at(4, 3)].reason = Reason::LrInconsistent;
        let p = neighbour_proposals(&l);
        assert_eq!(p[at(3, 3)], None);
        assert_eq!(p[at(4, 3)], Some((-12, 0)));
        assert_eq!(p.iter().flatten().count(), 1);
    }

    #[test]
    fn the_dy_bounded_pass_searches_the_rows_the_dy_rule_accepts() {
        // |dy − median| ≤ bound, in whole rows.
        assert_eq!(dy_range(0.0, 2.0f64.min(DY_PASS_BOUND), 9), Some((-1, 1)));
        assert_eq!(dy_range(0.0, 2.0, 9), Some((-2, 2)));
        assert_eq!(dy_range(2.0, 2.0, 9), Some((0, 4)));
        assert_eq!(dy_range(0.5, 2.0, 9), Some((-1, 2)));
        assert_eq!(dy_range(-1.5, 1.5, 9), Some((-3, 0)));
        // Off, no row accepted, or wider than the fine window: no pass.
        assert_eq!(dy_range(0.0, 0.0, 9), None);
        assert_eq!(dy_range(0.5, 0.3, 9), None);
        assert_eq!(dy_range(0.0, 4.0, 9), Some((-4, 4)));
        assert_eq!(dy_range(0.0, 4.5, 9), Some((-4, 4)));
        assert_eq!(dy_range(0.5, 4.5, 9), None);
        // The proposals: the rows around the valid cells' median dy; the not unique and
        // LR-failing cells whose best lies outside them.
        let mut l = level(12.0);
        let g = l.grid;
        for c in l.cells.iter_mut() {
            c.dy = 1;
        }
        l.cells[0].reason = Reason::NotUnique;
        l.cells[0].dy = 5;
        l.cells[1].reason = Reason::LrInconsistent;
        l.cells[1].dy = -1;
        l.cells[2].reason = Reason::LowTexture;
        l.cells[2].dy = 6;
        l.cells[3].reason = Reason::OutOfImage;
        l.cells[3].dy = 6;
        l.cells[4].reason = Reason::NotUnique; // its best in the rows: found again
        l.cells[4].dy = 2;
        let p = dy_proposals(&l, 1.0, 9).unwrap();
        assert_eq!(p.rows, (0, 2));
        assert_eq!(p.cells.len(), g.len());
        assert_eq!(p.cells.iter().flatten().count(), 2);
        assert!(p.cells[0].is_some() && p.cells[1].is_some());
        // The rule off, or under 8 valid cells (no median): no pass.
        assert_eq!(dy_proposals(&l, 0.0, 9), None);
        for c in l.cells.iter_mut().skip(7) {
            c.reason = Reason::NotUnique;
        }
        assert_eq!(dy_proposals(&l, 1.0, 9), None);
    }

    #[test]
    fn a_supported_left_right_failure_proposes_its_invalid_partners() {
        // Left cells at dx −16 land on right cell c − 1 alone (16-px cells, no margin).
        let mut left = level(16.0);
        let mut right = level(16.0);
        for c in right.cells.iter_mut() {
            c.dx = 16;
        }
        let cols = left.grid.cols;
        left.cells[3 * cols + 8].reason = Reason::LrInconsistent;
        left.cells[3 * cols + 8].dy = 1;
        right.cells[3 * cols + 7].reason = Reason::NotUnique;
        right.cells[3 * cols + 7].dx = 40;
        let p = partner_proposals(&left, &right, LrRule::Overlap);
        assert_eq!(p[3 * cols + 7], Some((16, -1)));
        assert_eq!(p.iter().flatten().count(), 1);
        // A valid partner is left alone; an unsupported failure proposes nothing.
        right.cells[3 * cols + 7].reason = Reason::Valid;
        assert!(partner_proposals(&left, &right, LrRule::Overlap)
            .iter()
            .all(Option::is_none));
        right.cells[3 * cols + 7].reason = Reason::NotUnique;
        left.cells[3 * cols + 8].dx = -30;
        assert!(partner_proposals(&left, &right, LrRule::Overlap)
            .iter()
            .all(Option::is_none));
    }
}
