//! The left–right check of `match_both` (`docs/matching.md`): a cell is trusted only when the
//! other reference direction, matched independently, finds the same disparity.

use super::block::{GridMatch, Reason, NO_SAD};

/// Which cells of the other direction the left–right check compares a cell with
/// (`docs/matching.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LrRule {
    /// The one cell holding the matched block's centre.
    Centre,
    /// The one or two cells the matched block overlaps; one that agrees suffices. A block
    /// straddles two cells whenever the disparity is not a multiple of the block, and the
    /// centre's cell may be one whose own match left the image.
    Overlap,
}

/// Marks, in both directions, the otherwise valid cells that no counterpart confirms: one
/// inside the grid that has a best (a partner whose best the edge rule rejected, because its
/// match may continue past the image, still has one: the cell's own match, wholly inside the
/// image, says where it ends), within `tolerance` integer pixels.
pub(crate) fn lr_check(left: &mut GridMatch, right: &mut GridMatch, tolerance: u32, rule: LrRule) {
    let l_flags = inconsistent(left, right, tolerance, rule);
    let r_flags = inconsistent(right, left, tolerance, rule);
    for (cell, bad) in left.cells.iter_mut().zip(l_flags) {
        if bad && cell.reason == Reason::Valid {
            cell.reason = Reason::LrInconsistent;
        }
    }
    for (cell, bad) in right.cells.iter_mut().zip(r_flags) {
        if bad && cell.reason == Reason::Valid {
            cell.reason = Reason::LrInconsistent;
        }
    }
}

/// The cells of `other` (row `row`) that a cell of `this` at `col` matched at `dx` is compared
/// with under `rule`: the same one twice when the block fits one cell.
#[inline]
pub(crate) fn partners(
    this: &GridMatch,
    other: &GridMatch,
    (col, row): (usize, usize),
    dx: i32,
    rule: LrRule,
) -> [Option<usize>; 2] {
    let g = this.grid;
    let (b, half) = (g.block as i64, (g.block / 2) as i64);
    let x = g.origin(col, row).0 as i64 + i64::from(dx);
    match rule {
        LrRule::Centre => {
            let c = other.grid.col_of(x + half);
            [c, c]
        }
        // The first and last pixel's cells: the same one when the block fits a cell.
        LrRule::Overlap => [other.grid.col_of(x), other.grid.col_of(x + b - 1)],
    }
}

/// For each cell of `this`, whether no cell of `other` under its match confirms it.
fn inconsistent(this: &GridMatch, other: &GridMatch, tolerance: u32, rule: LrRule) -> Vec<bool> {
    let g = this.grid;
    (0..g.len())
        .map(|k| {
            let (col, row) = (k % g.cols, k / g.cols);
            let cell = &this.cells[k];
            if cell.reason == Reason::OutOfImage {
                return true;
            }
            let confirms = |c: Option<usize>| {
                c.is_some_and(|c| {
                    let o = other.cell(c, row);
                    o.min_sad != NO_SAD
                        && (i64::from(cell.dx) + i64::from(o.dx)).unsigned_abs()
                            <= u64::from(tolerance)
                })
            };
            let [a, b] = partners(this, other, (col, row), cell.dx, rule);
            !(confirms(a) || confirms(b))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matching::block::{CellMatch, Grid, NO_SAD};

    /// One row of `cols` 16-px cells, valid, with the given dx.
    fn row(dxs: &[i32]) -> GridMatch {
        let cell = |dx| CellMatch {
            dx,
            dy: 0,
            dx_subpixel: dx as f32,
            min_sad: 0,
            second_sad: NO_SAD,
            texture_sum: 100,
            texture: 10.0,
            reason: Reason::Valid,
        };
        GridMatch {
            grid: Grid {
                cols: dxs.len(),
                rows: 1,
                block: 16,
                margin_x: 0,
                margin_y: 0,
            },
            cells: dxs.iter().map(|&d| cell(d)).collect(),
        }
    }

    #[test]
    fn the_centre_rule_reads_one_cell_and_the_overlap_rule_either() {
        // Left cell 2 (x 32..48) matches at dx −12: the block covers right x 20..36, cells 1
        // and 2, its centre (x 28) in cell 1. Right cell 1 disagrees (dx 0), right cell 2 agrees.
        let left = row(&[0, 0, -12, 0]);
        let mut right = row(&[0, 0, 12, 0]);
        assert_eq!(
            inconsistent(&left, &right, 1, LrRule::Centre),
            [false, false, true, false]
        );
        assert_eq!(
            inconsistent(&left, &right, 1, LrRule::Overlap),
            [false, false, false, false]
        );
        // A partner with no candidate inside the image confirms nothing, under either rule;
        // one whose best the edge rule rejected still has a best, and confirms.
        right.cells[2].reason = Reason::OutOfImage;
        assert_eq!(
            inconsistent(&left, &right, 1, LrRule::Overlap),
            [false, false, false, false]
        );
        right.cells[2].min_sad = NO_SAD;
        assert_eq!(
            inconsistent(&left, &right, 1, LrRule::Overlap),
            [false, false, true, false]
        );
        // A block wholly inside one cell has one partner: dx −16 covers cell 1 alone.
        let left = row(&[0, 0, -16, 0]);
        let right = row(&[0, 0, 16, 0]);
        assert_eq!(
            inconsistent(&left, &right, 1, LrRule::Overlap),
            [false, false, true, false]
        );
        // Outside the grid there is no partner: cell 0 at dx −12 covers x −12..4, cell 0 only.
        let left = row(&[-12, 0]);
        let right = row(&[0, 0]);
        assert_eq!(
            inconsistent(&left, &right, 1, LrRule::Overlap),
            [true, false]
        );
    }

    #[test]
    fn lr_check_marks_only_valid_cells() {
        let mut left = row(&[0, 0, -12, 0]);
        let mut right = row(&[0, 40, 40, 0]);
        left.cells[2].reason = Reason::LowTexture;
        lr_check(&mut left, &mut right, 1, LrRule::Overlap);
        assert_eq!(left.cells[2].reason, Reason::LowTexture);
        // Right cell 1 (x 16..32) at dx 40 covers left x 56..72, cells 3 and 4: 3 disagrees
        // (dx 0 + 40), 4 is outside the grid.
        assert_eq!(right.cells[1].reason, Reason::LrInconsistent);
        assert_eq!(right.cells[0].reason, Reason::Valid);
    }
}
