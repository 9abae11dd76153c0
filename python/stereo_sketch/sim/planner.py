"""A grid planner that certifies a layout: the robot can reach the target without touching anything.

The robot is treated as a disc of its footprint's circumradius, so any path found can be driven
with any heading (the robot turns on the spot). Cells are blocked where that disc would touch
an obstacle, the target or the arena boundary; the goal is any free cell close to the target.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.sim.layout import Layout, Prism


def polygon_distance(
    prism: Prism, x: NDArray[np.float64], y: NDArray[np.float64]
) -> NDArray[np.float64]:
    """A lower bound of each point's distance to a convex polygon (negative inside).

    The largest signed distance to the polygon's edge lines: exact beside an edge, smaller than
    the true distance near a corner, so blocking by it errs on the safe side.
    """
    v = prism.array
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    c = np.sum(n * v, axis=1)
    d = x[..., None] * n[:, 0] + y[..., None] * n[:, 1] - c
    out: NDArray[np.float64] = d.max(axis=-1)
    return out


def free_cells(
    layout: Layout,
    radius: float,
    resolution: float,
    window: tuple[int, int, int, int] | None = None,
) -> NDArray[np.bool_]:
    """(ny, nx) grid over the arena: True where a disc of ``radius`` at the cell centre is clear.

    ``window`` (first column, first row, columns, rows) computes only that part of the grid.
    """
    w, h = layout.arena
    i0, j0, nx, ny = window or (0, 0, int(np.ceil(w / resolution)), int(np.ceil(h / resolution)))
    xs = (np.arange(i0, i0 + nx) + 0.5) * resolution
    ys = (np.arange(j0, j0 + ny) + 0.5) * resolution
    x, y = np.meshgrid(xs, ys)
    free: NDArray[np.bool_] = (x >= radius) & (x <= w - radius) & (y >= radius) & (y <= h - radius)
    for prism in (layout.target, *layout.obstacles):
        free &= polygon_distance(prism, x, y) >= radius
    return free


def _window(layout: Layout, radius: float, resolution: float) -> tuple[int, int, int, int]:
    """The grid cells around every shape and the start, with a free ring of a disc's diameter
    and a cell beyond them, clipped to the arena: a detour outside it can always be redrawn
    along the ring, so a path exists in the window exactly when it does in the whole arena."""
    pts = np.vstack([p.array for p in (layout.target, *layout.obstacles)])
    pts = np.vstack([pts, [[layout.robot.x, layout.robot.y]]])
    pad = 2.0 * radius + 2.0 * resolution
    w, h = layout.arena
    x0 = max(int(np.floor((pts[:, 0].min() - pad) / resolution)), 0)
    y0 = max(int(np.floor((pts[:, 1].min() - pad) / resolution)), 0)
    x1 = min(int(np.ceil((pts[:, 0].max() + pad) / resolution)), int(np.ceil(w / resolution)))
    y1 = min(int(np.ceil((pts[:, 1].max() + pad) / resolution)), int(np.ceil(h / resolution)))
    return x0, y0, x1 - x0, y1 - y0


def has_path(layout: Layout, radius: float, reach: float = 0.35, resolution: float = 0.05) -> bool:
    """True when the robot disc can get from its start to within ``reach`` of the target.

        Eight-connected moves between free cells: the start's component must hold a goal cell. Only
    the cells around the shapes are searched (:func:`_window`), which gives the same answer.

        ``reach`` is measured from the target's surface to the disc's edge; a smaller value asks for
        a path that gets closer.
    """
    window = _window(layout, radius, resolution)
    free = free_cells(layout, radius, resolution, window)
    ny, nx = free.shape
    sx = int(layout.robot.x / resolution) - window[0]
    sy = int(layout.robot.y / resolution) - window[1]
    if not (0 <= sx < nx and 0 <= sy < ny) or not free[sy, sx]:
        return False
    xs = (np.arange(window[0], window[0] + nx) + 0.5) * resolution
    ys = (np.arange(window[1], window[1] + ny) + 0.5) * resolution
    x, y = np.meshgrid(xs, ys)
    goal = free & (polygon_distance(layout.target, x, y) <= radius + reach)
    if not goal.any():
        return False
    runs, label = _run_components(free)
    start = label[_run_at(runs, sy, sx)]
    return any(
        label[(row, i)] == start and bool(goal[row, x0 : x1 + 1].any())
        for row, row_runs in enumerate(runs)
        for i, (x0, x1) in enumerate(row_runs)
    )


def _runs(free: NDArray[np.bool_]) -> list[list[tuple[int, int]]]:
    """Per row, the [first, last] columns of each horizontal run of free cells."""
    ny, nx = free.shape
    padded = np.zeros((ny, nx + 2), dtype=np.int8)
    padded[:, 1:-1] = free
    edges = np.diff(padded, axis=1)
    out: list[list[tuple[int, int]]] = [[] for _ in range(ny)]
    for (y, x0), x1 in zip(np.argwhere(edges == 1), np.argwhere(edges == -1)[:, 1], strict=True):
        out[int(y)].append((int(x0), int(x1) - 1))
    return out


def _run_components(
    free: NDArray[np.bool_],
) -> tuple[list[list[tuple[int, int]]], dict[tuple[int, int], int]]:
    """Eight-connected components of the free cells, as a label per (row, run index).

    Runs in neighbouring rows touch when their column ranges overlap after widening one of
    them by a cell on each side (diagonal steps); a union-find joins them. Far cheaper than
    a cell-by-cell flood fill in Python or numpy.
    """
    runs = _runs(free)
    parent: dict[tuple[int, int], tuple[int, int]] = {}

    def find(a: tuple[int, int]) -> tuple[int, int]:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for y, row in enumerate(runs):
        for i in range(len(row)):
            parent[(y, i)] = (y, i)
    for y in range(len(runs) - 1):
        for i, (a0, a1) in enumerate(runs[y]):
            for j, (b0, b1) in enumerate(runs[y + 1]):
                if b0 <= a1 + 1 and a0 <= b1 + 1:
                    ra, rb = find((y, i)), find((y + 1, j))
                    if ra != rb:
                        parent[ra] = rb
    roots: dict[tuple[int, int], int] = {}
    label = {key: roots.setdefault(find(key), len(roots)) for key in parent}
    return runs, label


def _run_at(runs: list[list[tuple[int, int]]], y: int, x: int) -> tuple[int, int]:
    """The (row, run index) key of a free cell."""
    for i, (x0, x1) in enumerate(runs[y]):
        if x0 <= x <= x1:
            return y, i
    raise ValueError(f"cell ({y}, {x}) is not free")
