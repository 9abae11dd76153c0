//! The frame-wide dy rule of the stereo matcher (`docs/matching.md`, "The dy rule"): a rectified
//! but roughly calibrated rig puts one vertical offset on the whole frame, so a cell whose best
//! lies far from the frame's median dy is a repeat of a periodic texture (a printed cloth that
//! matches itself a few rows off at the same dx), not a calibration error. Both directions find
//! such a repeat alike, so the left–right check does not catch it.

use super::block::{GridMatch, Reason};

/// Fewer valid fine cells than this and the rule leaves the pass alone: the median of a handful
/// of cells is no frame-wide evidence.
pub const DY_RULE_MIN_CELLS: usize = 8;

/// The median dy over the valid cells of `level` (the mean of the two middle values for an even
/// count), or `None` with fewer than [`DY_RULE_MIN_CELLS`] of them.
pub fn median_dy(level: &GridMatch) -> Option<f64> {
    let mut dys: Vec<i32> = level
        .cells
        .iter()
        .filter(|c| c.valid())
        .map(|c| c.dy)
        .collect();
    if dys.len() < DY_RULE_MIN_CELLS {
        return None;
    }
    dys.sort_unstable();
    let n = dys.len();
    Some(if n % 2 == 1 {
        f64::from(dys[n / 2])
    } else {
        (f64::from(dys[n / 2 - 1]) + f64::from(dys[n / 2])) / 2.0
    })
}

/// Marks *not unique* every valid cell of `level` whose `|dy − median| > bound` (px); `bound`
/// 0 is off. The median is taken over the cells valid on entry, before any is marked.
pub(crate) fn apply_dy_rule(level: &mut GridMatch, bound: f64) {
    if bound <= 0.0 {
        return;
    }
    let Some(median) = median_dy(level) else {
        return;
    };
    for cell in level.cells.iter_mut() {
        if cell.valid() && (f64::from(cell.dy) - median).abs() > bound {
            cell.reason = Reason::NotUnique;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{grid, matched_cell};

    fn level(dys: &[i32], valid: usize) -> GridMatch {
        let g = grid();
        let mut cells = vec![matched_cell(10.0); g.len()];
        for (k, c) in cells.iter_mut().enumerate() {
            c.dy = dys[k % dys.len()];
            if k >= valid {
                c.reason = Reason::LowTexture;
            }
        }
        GridMatch { grid: g, cells }
    }

    #[test]
    fn the_median_is_over_valid_cells_and_halves_an_even_count() {
        assert_eq!(median_dy(&level(&[1, 2, 9, 2], 160)), Some(2.0));
        // Eight valid cells: dy 1 2 9 2 1 2 9 2 -> sorted 1 1 2 2 2 2 9 9.
        assert_eq!(median_dy(&level(&[1, 2, 9, 2], 8)), Some(2.0));
        assert_eq!(median_dy(&level(&[1, 2], 8)), Some(1.5));
        assert_eq!(median_dy(&level(&[1, 2], DY_RULE_MIN_CELLS - 1)), None);
    }

    #[test]
    fn cells_past_the_bound_are_not_unique_and_too_few_cells_leave_the_rule_inert() {
        let mut l = level(&[2, 2, 2, 5, 2, -1, 2, 4], 160);
        apply_dy_rule(&mut l, 2.0);
        for (k, c) in l.cells.iter().enumerate() {
            let want = if c.dy == 5 || c.dy == -1 {
                Reason::NotUnique
            } else {
                Reason::Valid
            };
            assert_eq!(c.reason, want, "cell {k} dy {}", c.dy);
        }
        // Off, and with seven valid cells: nothing changes.
        for (bound, valid) in [(0.0, 160), (2.0, DY_RULE_MIN_CELLS - 1)] {
            let mut l = level(&[0, 9], valid);
            let before = l.clone();
            apply_dy_rule(&mut l, bound);
            assert_eq!(l, before, "bound {bound} valid {valid}");
        }
    }
}
