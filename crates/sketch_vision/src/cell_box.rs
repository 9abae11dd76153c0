//! The cell geometry every stage after matching shares: [`CellBox`], a box on the fine grid in
//! cell units (the target's extent, a gate, an operator's selection).

use crate::matching::block::Grid;

/// An axis-aligned box on the cell grid, in cell units: cell `(c, r)` spans `[c, c+1) × [r, r+1)`,
/// so pixel `x` of the fine image is cell coordinate `(x − margin_x) / block`. Edges may be
/// fractional and may lie outside the grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellBox {
    /// Left edge.
    pub x0: f64,
    /// Top edge.
    pub y0: f64,
    /// Right edge (exclusive).
    pub x1: f64,
    /// Bottom edge (exclusive).
    pub y1: f64,
}

impl CellBox {
    /// A box from a pixel rectangle `[x0, x1) × [y0, y1)` of the image that `grid` tiles.
    pub fn from_pixels(grid: &Grid, x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        let (b, mx, my) = (
            grid.block as f64,
            grid.margin_x as f64,
            grid.margin_y as f64,
        );
        Self {
            x0: (x0 - mx) / b,
            y0: (y0 - my) / b,
            x1: (x1 - mx) / b,
            y1: (y1 - my) / b,
        }
    }

    /// The smallest box holding the given row-major cells of a grid `cols` wide, or `None`.
    pub fn around_cells(cols: usize, cells: impl Iterator<Item = usize>) -> Option<Self> {
        let mut b: Option<CellBox> = None;
        for i in cells {
            let (c, r) = ((i % cols) as f64, (i / cols) as f64);
            let cell = CellBox {
                x0: c,
                y0: r,
                x1: c + 1.0,
                y1: r + 1.0,
            };
            b = Some(match b {
                None => cell,
                Some(b) => CellBox {
                    x0: b.x0.min(cell.x0),
                    y0: b.y0.min(cell.y0),
                    x1: b.x1.max(cell.x1),
                    y1: b.y1.max(cell.y1),
                },
            });
        }
        b
    }

    /// Centre `(x, y)`.
    pub fn centre(&self) -> (f64, f64) {
        ((self.x0 + self.x1) * 0.5, (self.y0 + self.y1) * 0.5)
    }

    /// Width in cells.
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }

    /// Height in cells.
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }

    /// Whether all four edges are finite and the box has a positive area.
    pub fn is_valid(&self) -> bool {
        [self.x0, self.y0, self.x1, self.y1]
            .iter()
            .all(|v| v.is_finite())
            && self.x1 > self.x0
            && self.y1 > self.y0
    }

    /// Whether the centre of cell `(col, row)` lies inside.
    pub fn holds_cell(&self, col: usize, row: usize) -> bool {
        let (x, y) = (col as f64 + 0.5, row as f64 + 0.5);
        self.x0 <= x && x < self.x1 && self.y0 <= y && y < self.y1
    }

    /// The box moved by `(dx, dy)` cells.
    pub fn shifted(&self, dx: f64, dy: f64) -> Self {
        Self {
            x0: self.x0 + dx,
            y0: self.y0 + dy,
            x1: self.x1 + dx,
            y1: self.y1 + dy,
        }
    }

    /// The box grown by `m` cells on every side.
    pub fn dilated(&self, m: f64) -> Self {
        Self {
            x0: self.x0 - m,
            y0: self.y0 - m,
            x1: self.x1 + m,
            y1: self.y1 + m,
        }
    }

    /// Whether the extent lies clear of the grid's sides (a cell from each of its first and
    /// last column): a target cut by the image's edge shows only a part of its width.
    pub fn clear_of_sides(&self, cols: usize) -> bool {
        self.x0 >= 1.0 && self.x1 <= cols as f64 - 1.0
    }

    /// Whether a carried (unseen) target with this extent counts as in view, where it is not a
    /// projection of a point on the floor (without the rig or the turn; with them,
    /// [`Self::reaches_into`]): more than [`IN_VIEW_FRACTION`] of its width lies in the grid's
    /// columns, and it overlaps the rows. Such an extent is only the last one seen moved by the
    /// turn, so a sliver of it at the edge says little.
    pub fn in_view(&self, cols: usize, rows: usize) -> bool {
        let inside = (self.x1.min(cols as f64) - self.x0.max(0.0)).max(0.0);
        inside > IN_VIEW_FRACTION * self.width() && self.y1 > 0.0 && self.y0 < rows as f64
    }

    /// Whether a carried target's projection ([`crate::rig`]: its silhouette's first and last
    /// column over its rows) reaches into the image that `grid` tiles, `image_width` px wide:
    /// more than [`IN_VIEW_MIN_PX`] of its columns lie in the image, and it overlaps the image's
    /// rows. This is the oracle's definition (a target is lost when no pixel of its projection
    /// is in the image), on the oracle's sampling.
    pub fn reaches_into(&self, grid: &Grid, image_width: usize) -> bool {
        let (b, mx, my) = (
            grid.block as f64,
            grid.margin_x as f64,
            grid.margin_y as f64,
        );
        let (x0, x1) = (mx + self.x0 * b, mx + self.x1 * b);
        let inside = x1.min(image_width as f64) - x0.max(0.0);
        let height = (grid.rows * grid.block) as f64 + 2.0 * my;
        inside > IN_VIEW_MIN_PX && my + self.y1 * b > 0.0 && my + self.y0 * b < height
    }
}

/// How many pixel columns of a carried target's projection must lie in the image for it to
/// count as in view ([`CellBox::reaches_into`]): the oracle samples every 4th column from the
/// 3rd (pixel centres 2.5, 6.5, …, 254.5), so a projection reaching less than 1.5–2.5 px into
/// the image has no sample in it and the oracle calls the target lost.
pub const IN_VIEW_MIN_PX: f64 = 2.0;

/// The share of a carried target's width that must lie in the image for it to count as in view
/// ([`CellBox::in_view`]): 0.25, 0.35 and 0.4 measured the same on the accuracy bench (whole
/// status), the centre (0.5) 0.3 points lower, 0.1 0.2 lower.
pub const IN_VIEW_FRACTION: f64 = 0.25;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{grid, COLS};

    #[test]
    fn a_box_is_in_view_while_more_than_a_quarter_of_it_is() {
        let b = CellBox {
            x0: -2.0,
            y0: 2.0,
            x1: 2.0,
            y1: 6.0,
        };
        assert!(b.in_view(16, 10), "half in");
        assert!(b.shifted(-0.9, 0.0).in_view(16, 10), "0.275 in");
        assert!(!b.shifted(-1.0, 0.0).in_view(16, 10), "a quarter in");
        assert!(!b.shifted(-5.0, 0.0).in_view(16, 10));
        assert!(b.shifted(16.9, 0.0).in_view(16, 10));
        assert!(!b.shifted(17.0, 0.0).in_view(16, 10));
        assert!(!b.shifted(2.0, 8.0).in_view(16, 10), "below the rows");
    }

    #[test]
    fn a_projection_is_in_view_while_it_reaches_into_the_image() {
        // A 3-cell box beside the right edge of a 256-px image tiled with margins: in view
        // from 2 px inside (the oracle's sampling), whatever the share of its width.
        let g = Grid {
            margin_x: 8,
            margin_y: 40,
            ..grid()
        };
        let at = |left_px: f64| CellBox::from_pixels(&g, left_px, 40.0, left_px + 48.0, 200.0);
        assert!(at(253.0).reaches_into(&g, 256), "3 px in");
        assert!(!at(254.5).reaches_into(&g, 256), "1.5 px in");
        assert!(!at(256.0).reaches_into(&g, 256));
        assert!(at(-45.0).reaches_into(&g, 256), "3 px in on the left");
        assert!(!at(-47.0).reaches_into(&g, 256));
        // Its rows must overlap the image's (the grid's and its margins).
        let high = CellBox::from_pixels(&g, 100.0, -60.0, 140.0, -1.0);
        assert!(!high.reaches_into(&g, 256));
        assert!(CellBox::from_pixels(&g, 100.0, -60.0, 140.0, 1.0).reaches_into(&g, 256));
    }

    #[test]
    fn boxes_convert_from_pixels() {
        let g = Grid {
            margin_x: 8,
            ..grid()
        };
        let b = CellBox::from_pixels(&g, 40.0, 32.0, 72.0, 64.0);
        assert_eq!(
            b,
            CellBox {
                x0: 2.0,
                y0: 2.0,
                x1: 4.0,
                y1: 4.0
            }
        );
        assert!(b.holds_cell(2, 2) && b.holds_cell(3, 3) && !b.holds_cell(4, 3));
        let a = CellBox::around_cells(COLS, [COLS + 2, 2 * COLS + 5].into_iter()).unwrap();
        assert_eq!(
            a,
            CellBox {
                x0: 2.0,
                y0: 1.0,
                x1: 6.0,
                y1: 3.0
            }
        );
        assert!(CellBox::around_cells(COLS, std::iter::empty()).is_none());
    }
}
