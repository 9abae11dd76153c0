"""The matchers on real images, scored against ground truth, side by side with OpenCV.

    .venv/bin/python experiments/real_stereo.py          (or: make bench-real)
    .venv/bin/python experiments/real_stereo.py --rendered 40     (also 40 rendered pairs)
    .venv/bin/python experiments/real_stereo.py --screen --rendered 48   (only the thresholds,
        one at a time, on the real views and 48 rendered pairs)
    .venv/bin/python experiments/real_stereo.py --write-fixture tests/data/motorcycle_256x240.npz
    .venv/bin/python experiments/real_stereo.py --write-sequence DIR [--frames 40]   (a real pan,
        in the robot runtime's replay format, for ``python -m stereo_sketch.replay_vision``)

The pairs: Middlebury 2014's *Motorcycle* (Scharstein et al., GCPR 2014), as scikit-image ships
it inside its wheel (``skimage.data.stereo_motorcycle()``: 741×500, left-image ground truth,
NaN where unknown; no download), cut into seven 256×240 views: the whole scene scaled by 0.48
and crops of it at scales 0.75 and 1 (disparities 3.5–29 px, 5–45 px and 7–60 px). And
Middlebury 2006's *Aloe* (Hirschmüller & Scharstein, CVPR 2007), as OpenCV's sample data ships
it (``aloeL.jpg``, ``aloeR.jpg``, ``aloeGT.png``: 1282×1110, JPEG images, the left image's truth
in whole px, 0 unknown) in Debian's ``opencv-doc`` package: read where that package is
installed, else fetched once with ``apt-get download`` (no PyPI package ships a second pair
with dense truth inside its files); nine views: the whole scene at 0.22 and its four corners at
0.3 and at 0.25 (disparities 9–45, 13–63 and 11–53 px). ``--no-aloe`` leaves it out. The views
are cached as ``.npz`` under ``--cache`` (made once). The tables are printed per pair and
pooled.

Scoring, per fine cell of the 16×10 grid (rows 40..199; the same cells for every method):

- **truth**: the median ground truth over the cell's 16×16 template in its reference image (the
  right image's truth is the left one's forward-warped, the nearer surface winning). A cell is
  *scored* when ground truth covers it cleanly: at least 90 % of its pixels known and the
  spread between their 10th and 90th percentile at most 2 px (one surface, not a depth edge).
- **density**: the share of scored cells that the method matched; **bad-1 / bad-2**: the share
  of the matched scored cells more than 1 / 2 px from the truth; **mean err**: their mean
  absolute error (px).
- The native grid: ``StereoMatcher.match_both`` (both references, the left-right check) with
  the defaults, with each rule added since f830ae6 set back alone and with all of them set
  back, and ``match`` (one direction, no left-right check); a valid cell is matched. More
  tables: which rule rejects the scored cells (and how many of those StereoBM matches), the
  scored cells per grid column, and the cells more than 1 px wrong with the brightness offset
  between the cameras there, the spread of their truth and their truth weighted by the
  x-gradient (what a block's SAD weighs).
- Where StereoBM answers: the native density in grid columns 4–15 (x ≥ 64, where OpenCV gives
  disparities at all) and on the scored cells StereoBM matched, against StereoBM's, per pair
  and pooled, as is and with the right image 2 px lower (the density target's table), with
  and without the re-match (``rematch``); the reason table also counts columns 4–15 alone.
- The frame-wide dy rule (``max_dy_from_median``) at bounds 0 (off), 1, 2, 3 and 4 px, on the real
  views (as is and right image 2 px lower) and on the rendered pairs (``dy_rule_table``).
- OpenCV ``StereoBM`` and ``StereoSGBM``: dense left-referenced disparities, taken per cell as
  the median of the cell's valid pixels; a cell is matched when at least half its pixels are.
  Their disparity range is 64 (covers the views' 60 px; the grid searches up to 96).

Conditions, all in the same run: the pairs as they are; the right image shifted down by 1–4 px
(rough calibration; the ground truth stays horizontal); a gain/offset difference (right image
``0.8·I + 30``). ``--rendered N`` adds N pairs of the simulator (the renderer's depth gives the
truth, both images) for the sub-pixel fits. OpenCV is the optional ``bench`` extra
(``pip install '.[bench]'``); without it only the native rows are printed. The pairs, the
per-cell truth and score and the perturbations are in ``real_data.py`` beside this file.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import stereo_sketch as ss
from real_data import (
    BLOCK,
    COLS,
    CV_DISPARITIES,
    DEFAULT_CACHE,
    MARGIN_Y,
    ROWS,
    Disp,
    Grey,
    H,
    Pair,
    Score,
    Truths,
    W,
    conditions,
    dense_cells,
    real_pairs,
    rendered_pairs,
    save_fixture,
    truths_of,
    write_sequence,
)

# The tests reach these through this module.
from real_data import cell_truth as cell_truth
from real_data import gain_offset as gain_offset
from real_data import load_fixture as load_fixture
from real_data import shift_down as shift_down
from real_data import warp_truth_to_right as warp_truth_to_right
from stereo_sketch.results import recorded

# ------------------------------------------------------------------------------ methods
Method = Callable[[Grey, Grey], tuple[Disp, Disp | None]]
"""(left, right) → per-cell disparity of the left reference and, if any, of the right one."""


def native_both(cfg: ss.StereoConfig) -> Method:
    """match_both: both references, with the left-right check."""
    m = ss.StereoMatcher(cfg)

    def run(left: Grey, right: Grey) -> tuple[Disp, Disp | None]:
        both = m.match_both(left, right)
        return np.asarray(both.left.disparity), np.asarray(both.right.disparity)

    return run


def native_one(cfg: ss.StereoConfig) -> Method:
    """match: the left reference alone, no left-right check."""
    m = ss.StereoMatcher(cfg)

    def run(left: Grey, right: Grey) -> tuple[Disp, Disp | None]:
        return np.asarray(m.match(left, right).disparity), None

    return run


def load_cv2() -> Any | None:
    """OpenCV when the bench extra is installed."""
    try:
        return importlib.import_module("cv2")
    except ImportError:
        return None


def opencv_bm(cv2: Any) -> Method:
    """StereoBM, 15 px blocks (OpenCV's default prefilter and uniqueness)."""
    bm = cv2.StereoBM_create(numDisparities=CV_DISPARITIES, blockSize=15)

    def run(left: Grey, right: Grey) -> tuple[Disp, Disp | None]:
        raw = bm.compute(left, right)  # fixed point, 4 fractional bits; invalid below 0
        return dense_cells(raw.astype(np.float32) / 16.0, raw >= 0), None

    return run


def opencv_sgbm(cv2: Any) -> Method:
    """StereoSGBM with the settings of OpenCV's own sample (5 px blocks, P1/P2 8/32·b²)."""
    b = 5
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=CV_DISPARITIES,
        blockSize=b,
        P1=8 * b * b,
        P2=32 * b * b,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=32,
    )

    def run(left: Grey, right: Grey) -> tuple[Disp, Disp | None]:
        raw = sgbm.compute(left, right)
        return dense_cells(raw.astype(np.float32) / 16.0, raw >= 0), None

    return run


Scores = tuple[Score, Score | None]


def evaluate_groups(
    method: Method,
    pairs: list[tuple[Pair, Truths]],
    perturb: Callable[[Grey], Grey],
) -> dict[str, Scores]:
    """Scores of one method with the right image perturbed, per source pair and pooled
    (``"pooled"``, last)."""
    out: dict[str, tuple[Score, Score]] = {}
    has_right = False
    for pair, t in pairs:
        sl, sr = out.setdefault(pair.source, (Score(), Score()))
        dl, dr = method(pair.left, perturb(pair.right))
        sl.add(dl, *t.left)
        if dr is not None:
            has_right = True
            sr.add(dr, *t.right)
    pl, pr = Score(), Score()
    for sl, sr in out.values():
        pl, pr = pl.plus(sl), pr.plus(sr)
    out["pooled"] = (pl, pr)
    return {k: (sl, sr if has_right else None) for k, (sl, sr) in out.items()}


def evaluate(
    method: Method,
    pairs: list[tuple[Pair, Truths]],
    perturb: Callable[[Grey], Grey],
) -> Scores:
    """Scores of one method over all the pairs with the right image perturbed."""
    return evaluate_groups(method, pairs, perturb)["pooled"]


# The matching rules as they were before issue 17's third step (commit f830ae6's defaults):
# plain SAD, the second best outside the 3×3 neighbourhood, the left–right check against the
# centre's cell only, a best on an edge cut by the image kept, weak texture never forgiven.
EARLIER: dict[str, Any] = {
    "prefilter": "none",
    "uniqueness_span": "dxdy",
    "lr_rule": "centre",
    "reject_cut_edge": False,
    "low_texture_uniqueness": 0.0,
    "min_texture": 3.0,
    "max_dy_from_median": 0.0,
    "rematch": False,
}


def with_fields(cfg: ss.StereoConfig, **fields: Any) -> ss.StereoConfig:
    """A copy of ``cfg`` with ``fields`` set."""
    out = ss.StereoConfig()
    for name in (*EARLIER, "uniqueness", "lr_tolerance", "coarse_search_h", "fine_search_h"):
        setattr(out, name, getattr(cfg, name))
    for name, value in fields.items():
        setattr(out, name, value)
    return out


def methods(cv2: Any | None) -> list[tuple[str, Method]]:
    """The rows of the table: the defaults, each rule changed since f830ae6 set back alone,
    all of them set back, one direction, no vertical search, OpenCV."""
    cfg = ss.StereoConfig()
    rows: list[tuple[str, Method]] = [("native match_both", native_both(cfg))]
    for name, value in EARLIER.items():
        if getattr(cfg, name) != value:
            rows.append((f"  {name}={value!r}", native_both(with_fields(cfg, **{name: value}))))
    rows += [
        ("native match_both, f830ae6's rules", native_both(with_fields(cfg, **EARLIER))),
        ("native match (no LR check)", native_one(cfg)),
        (
            "native match_both, no vertical search",
            native_both(with_fields(cfg, coarse_search_h=16, fine_search_h=16)),
        ),
    ]
    if cv2 is not None:
        rows += [
            ("cv2.StereoBM (block 15)", opencv_bm(cv2)),
            ("cv2.StereoSGBM (block 5)", opencv_sgbm(cv2)),
        ]
    return rows


def fmt(name: str, s: Score) -> str:
    """One table line."""
    return (
        f"  {name:<50} {s.density:>6.1f} % {s.density_inner:>6.1f} % {s.bad1_pct:>6.1f} %"
        f" {s.bad2_pct:>6.1f} % {s.mean_err:>7.3f}   {s.matched:>4}/{s.scored}"
    )


def table(pairs: list[tuple[Pair, Truths]], rows: list[tuple[str, Method]]) -> list[str]:
    """The whole table, per source pair and pooled, one block of lines per condition."""
    head = (
        f"  {'method':<50} {'density':>8} {'x >= 64':>8} {'bad-1':>8} {'bad-2':>8}"
        f" {'mean err':>8}   cells"
    )
    blocks: dict[str, list[str]] = {}
    for cname, perturb in conditions():
        for block in blocks.values():
            block.append(cname)
        for mname, method in rows:
            for group, (sl, sr) in evaluate_groups(method, pairs, perturb).items():
                block = blocks.setdefault(group, [cname])
                if sr is None:
                    block.append(fmt(mname, sl))
                else:
                    block.append(fmt(mname + ", left ref", sl))
                    block.append(fmt(mname + ", right ref", sr))
    out: list[str] = []
    for group, block in blocks.items():
        title = "all pairs pooled" if group == "pooled" else group
        out += [f"== {title}", head, "  " + "-" * (len(head) - 2), *block, ""]
    return out


REASONS = ("valid", "out of image", "low texture", "not unique", "LR inconsistent")
INNER = np.arange(COLS) * BLOCK >= CV_DISPARITIES
"""The grid columns where OpenCV's matchers give disparities at all (4-15)."""


def reason_table(pairs: list[tuple[Pair, Truths]], cv2: Any | None) -> list[str]:
    """Which rule rejects the scored cells (left reference, match_both, unperturbed pairs), in
    all columns and in columns 4-15 alone, and of the rejected ones how many StereoBM
    matches: where the density gap to it lies."""
    head = "  " + f"{'':<44}" + "".join(f"{r:>16}" for r in REASONS)
    out = ["why the scored cells are not matched (native match_both, left reference)", head]
    cfg = ss.StereoConfig()
    bm = opencv_bm(cv2) if cv2 is not None else None
    no_rematch = with_fields(cfg, rematch=False)
    every = np.ones(COLS, np.bool_)
    # (label, config, columns scored, whether StereoBM's share of the rejections is shown)
    rows = (
        ("defaults", cfg, every, True),
        (
            "  low_texture_uniqueness=0.0",
            with_fields(cfg, low_texture_uniqueness=0.0),
            every,
            False,
        ),
        ("  rematch=False", no_rematch, every, True),
        ("f830ae6's rules", with_fields(cfg, **EARLIER), every, False),
        ("defaults, columns 4-15", cfg, INNER, True),
        ("  rematch=False, columns 4-15", no_rematch, INNER, True),
    )
    for name, c, cols, with_bm in rows:
        m = ss.StereoMatcher(c)
        counts = np.zeros(len(REASONS), np.int64)
        bm_kept = np.zeros(len(REASONS), np.int64)
        for pair, t in pairs:
            scored = t.left[1] & cols[None, :]
            reason = np.asarray(m.match_both(pair.left, pair.right).left.reason)[scored]
            counts += np.bincount(reason, minlength=len(REASONS))[: len(REASONS)]
            if bm is not None:
                kept = np.isfinite(bm(pair.left, pair.right)[0])[scored]
                bm_kept += np.bincount(reason[kept], minlength=len(REASONS))[: len(REASONS)]
        out.append(f"  {name:<44}" + "".join(f"{int(n):>16}" for n in counts))
        if bm is not None and with_bm:
            label = "    of those, BM matches"
            out.append(f"  {label:<44}" + "".join(f"{int(n):>16}" for n in bm_kept))
    return out


def where_bm_answers_table(pairs: list[tuple[Pair, Truths]], cv2: Any) -> list[str]:
    """The density target read off one table: left reference, per pair and pooled, as is and
    with the right image 2 px lower. "cols 4-15": the scored cells of the grid columns where
    OpenCV answers at all (x >= CV_DISPARITIES); "BM's cells": the scored cells StereoBM
    matched. The target: native within 5 points of StereoBM in columns 4-15."""
    bm = opencv_bm(cv2)
    rows = (
        ("native match_both", native_both(ss.StereoConfig())),
        ("  rematch=False", native_both(with_fields(ss.StereoConfig(), rematch=False))),
        ("cv2.StereoBM (block 15)", bm),
    )
    out = [
        "density where StereoBM answers (left reference; matched / scored cells)",
        f"  {'':<34} {'pair':<11} {'cols 4-15':>17} {'BM gap':>8} {'BM cells':>17}",
    ]
    for shift in (0, 2):
        out.append("as is" if shift == 0 else f"right {shift} px lower")
        groups: dict[str, dict[str, list[int]]] = {}
        for pair, t in pairs:
            scored = t.left[1]
            lower = shift_down(pair.right, shift)
            bm_cells = scored & np.isfinite(bm(pair.left, lower)[0])
            inner = scored & INNER[None, :]
            for name, method in rows:
                d, _ = method(pair.left, lower)
                counts = groups.setdefault(pair.source, {}).setdefault(name, [0, 0, 0, 0])
                counts[0] += int((inner & np.isfinite(d)).sum())
                counts[1] += int(inner.sum())
                counts[2] += int((bm_cells & np.isfinite(d)).sum())
                counts[3] += int(bm_cells.sum())
        pooled: dict[str, list[int]] = {}
        for g in groups.values():
            for name, counts in g.items():
                acc = pooled.setdefault(name, [0, 0, 0, 0])
                for i, v in enumerate(counts):
                    acc[i] += v
        groups["pooled"] = pooled
        for source, g in groups.items():
            bm_inner = 100.0 * g[rows[-1][0]][0] / max(g[rows[-1][0]][1], 1)
            for name, (a, n, b, nb) in g.items():
                pct = 100.0 * a / max(n, 1)
                gap = "" if name == rows[-1][0] else f"{pct - bm_inner:+7.1f}"
                out.append(
                    f"  {name:<34} {source:<11} {pct:6.1f} % {a:>4}/{n:<4} {gap:>8}"
                    f" {100.0 * b / max(nb, 1):6.1f} % {b:>4}/{nb:<4}"
                )
    return out


def column_table(pairs: list[tuple[Pair, Truths]], cv2: Any | None) -> list[str]:
    """Scored and matched cells per grid column (left reference, unperturbed pairs): OpenCV's
    matchers leave the first CV_DISPARITIES columns without a disparity, and most of the scored
    cells there have their match (partly) left of the right image."""
    rows: list[tuple[str, Method]] = [("native match_both", native_both(ss.StereoConfig()))]
    if cv2 is not None:
        rows.append(("cv2.StereoBM (block 15)", opencv_bm(cv2)))
    scored = np.zeros(COLS, np.int64)
    for _, t in pairs:
        scored += t.left[1].sum(axis=0)
    out = ["scored cells per grid column and how many each method matched (left reference)"]
    out.append(f"  {'scored':<26}" + "".join(f"{int(n):>4}" for n in scored))
    for name, method in rows:
        matched = np.zeros(COLS, np.int64)
        for pair, t in pairs:
            d, _ = method(pair.left, pair.right)
            matched += (t.left[1] & np.isfinite(d)).sum(axis=0)
        out.append(f"  {name:<26}" + "".join(f"{int(n):>4}" for n in matched))
    return out


def weighted_truth(pair: Pair, r: int, c: int) -> tuple[float, float]:
    """A left cell's truth as a block matcher weighs it, by each pixel's x-gradient (what the
    prefiltered SAD compares), and the spread (10th to 90th percentile) of its truth."""
    y0, x0 = MARGIN_Y + BLOCK * r, BLOCK * c
    win = (slice(y0, y0 + BLOCK), slice(x0, x0 + BLOCK))
    img = pair.left.astype(np.float64)
    gx = np.abs(np.gradient(img, axis=1))[win]
    t = pair.truth_left[win].astype(np.float64)
    known = np.isfinite(t)
    lo, hi = np.percentile(t[known], [10, 90])
    weights = gx[known] + 1e-9
    return float(np.sum(weights * t[known]) / np.sum(weights)), float(hi - lo)


def bad_cell_table(pairs: list[tuple[Pair, Truths]], cv2: Any | None) -> list[str]:
    """The scored cells that the defaults or f830ae6's rules (match_both, left reference) get
    more than 1 px wrong, with the defaults' dy, StereoBM's cell, the brightness offset between
    the cameras on the cell (the template's mean minus the mean of the right block at the
    rounded true disparity), the spread of the cell's truth and its truth weighted by the
    x-gradient (weighted_truth)."""
    now = ss.StereoMatcher(ss.StereoConfig())
    before = ss.StereoMatcher(with_fields(ss.StereoConfig(), **EARLIER))
    bm = opencv_bm(cv2) if cv2 is not None else None
    out = [
        "the cells more than 1 px wrong (left reference; NaN: not matched)",
        f"  {'view':<24} {'cell':>6} {'truth':>7} {'defaults':>9} {'dy':>4} {'f830ae6':>8}"
        f" {'BM':>7} {'offset':>7} {'spread':>7} {'weighted':>9}",
    ]
    for pair, t in pairs:
        truth, scored = t.left
        both = now.match_both(pair.left, pair.right)
        dn, dy = np.asarray(both.left.disparity), np.asarray(both.left.dy)
        db = np.asarray(before.match_both(pair.left, pair.right).left.disparity)
        dbm = bm(pair.left, pair.right)[0] if bm is not None else np.full_like(dn, np.nan)
        bad = scored & ((np.abs(dn - truth) > 1.0) | (np.abs(db - truth) > 1.0))
        for r, c in zip(*np.nonzero(bad), strict=True):
            y0, x0 = MARGIN_Y + BLOCK * r, BLOCK * c
            xr = max(x0 - round(float(truth[r, c])), 0)
            offset = float(pair.left[y0 : y0 + BLOCK, x0 : x0 + BLOCK].mean()) - float(
                pair.right[y0 : y0 + BLOCK, xr : xr + BLOCK].mean()
            )
            weighted, spread = weighted_truth(pair, int(r), int(c))
            out.append(
                f"  {pair.name:<24} {f'{r},{c}':>6} {truth[r, c]:>7.2f} {dn[r, c]:>9.2f}"
                f" {int(dy[r, c]):>4} {db[r, c]:>8.2f} {dbm[r, c]:>7.2f} {offset:>+7.1f}"
                f" {spread:>7.2f} {weighted:>9.2f}"
            )
    return out


def dy_rule_table(
    pairs: list[tuple[Pair, Truths]], label: str, shifts: tuple[int, ...]
) -> list[str]:
    """The matcher's frame-wide dy rule (``max_dy_from_median``; 0 is off) at several bounds,
    the other fields the defaults': match_both, left reference, per pair and pooled. A
    calibration error moves every cell alike; the vertical search's wrong matches on a periodic
    texture (Aloe's cloth) come with scattered dy."""
    out = [f"the dy rule on {label} (match_both, left reference): density, bad-1, mean err"]
    for k in shifts:
        for bound in (0.0, 1.0, 2.0, 3.0, 4.0):
            m = ss.StereoMatcher(with_fields(ss.StereoConfig(), max_dy_from_median=bound))
            groups: dict[str, Score] = {}
            for pair, t in pairs:
                res = m.match_both(pair.left, shift_down(pair.right, k)).left
                groups.setdefault(pair.source, Score()).add(np.array(res.disparity), *t.left)
            pooled = Score()
            for score in groups.values():
                pooled = pooled.plus(score)
            name = f"right {k} px lower, " + ("off" if bound == 0 else f"bound {bound:g} px")
            cells = [
                f"{name} {g.density:5.1f} % {g.bad1_pct:4.2f} % ({g.bad1}/{g.matched})"
                f" {g.mean_err:.3f}"
                for name, g in (*groups.items(), ("pooled", pooled))
            ]
            out.append(f"  {name:<28} " + " | ".join(cells))
    return out


def subpixel_table(pairs: list[tuple[Pair, Truths]], label: str) -> list[str]:
    """match_both with each sub-pixel fit (and none), unperturbed pairs: with the defaults and
    with f830ae6's rules (the pipeline's)."""
    out = [f"sub-pixel fits on {label} (native match_both, left and right references pooled)"]
    for rules, base in (
        ("", ss.StereoConfig()),
        (", f830ae6's rules", with_fields(ss.StereoConfig(), **EARLIER)),
    ):
        for fit, sub in (("equiangular", True), ("parabola", True), ("none (integer)", False)):
            cfg = with_fields(base, subpixel=sub, subpixel_fit=fit if sub else "equiangular")
            sl, sr = evaluate(native_both(cfg), pairs, lambda im: im)
            assert sr is not None
            out.append(fmt(fit + rules, sl.plus(sr)))
    return out


def noise_table(seeds: int = 5) -> list[str]:
    """What sensor noise alone gives the texture and the uniqueness ratio: a flat and a
    shaded scene (a 40 + 20 grey-level ramp) at disparity 6, independent Gaussian noise in each
    camera; every cell of both references, the defaults with min_texture 0 (so that all are
    matched). ``low_texture_uniqueness`` must stay below the least min/second seen here."""
    out = ["sensor noise alone (flat / shaded scene, both references; min/second over all cells)"]
    out.append(
        f"  {'scene':<10} {'sigma':>6} {'texture':>8} {'least':>7} {'1st pct':>8} {'median':>7}"
    )
    m = ss.StereoMatcher(with_fields(ss.StereoConfig(), min_texture=0.0))
    for shaded in (False, True):
        for sigma in (0.5, 1.0, 1.5, 2.0, 3.0):
            rng = np.random.default_rng(int(sigma * 10) + 100 * shaded)
            scene = np.full((H + 8, W + 40), 120.0)
            if shaded:
                scene += np.linspace(0, 40, W + 40)[None, :] + np.linspace(0, 20, H + 8)[:, None]
            ratios, textures = [], []
            for _ in range(seeds):
                left, right = (
                    np.clip(
                        np.rint(scene[4 : 4 + H, x0 : x0 + W] + rng.normal(0, sigma, (H, W))),
                        0,
                        255,
                    ).astype(np.uint8)
                    for x0 in (20, 14)
                )
                both = m.match_both(left, right)
                for res in (both.left, both.right):
                    second = np.maximum(np.asarray(res.second_sad, np.float64), 1.0)
                    ratios.append(np.asarray(res.min_sad, np.float64).ravel() / second.ravel())
                    textures.append(np.asarray(res.texture).ravel())
            r, t = np.concatenate(ratios), np.concatenate(textures)
            out.append(
                f"  {'shaded' if shaded else 'flat':<10} {sigma:>6.1f} {float(t.mean()):>8.2f}"
                f" {float(r.min()):>7.3f} {float(np.percentile(r, 1)):>8.3f}"
                f" {float(np.median(r)):>7.3f}"
            )
    return out


SCREEN: tuple[tuple[str, tuple[float, ...]], ...] = (
    ("low_texture_uniqueness", (0.5, 0.6, 0.7, 0.8)),
    ("min_texture", (2.0, 3.0, 4.0)),
    ("uniqueness", (0.85, 0.9, 0.95)),
)


def screen_table(real: list[tuple[Pair, Truths]], rendered: list[tuple[Pair, Truths]]) -> list[str]:
    """The defaults with one threshold moved (``--screen``): match_both, left reference on the
    real views (as is and right image 2 px lower), both references pooled on the rendered."""
    out = ["thresholds screened one at a time (density / bad-1 / mean err, matched cells)"]
    for field, values in SCREEN:
        for value in values:
            method = native_both(with_fields(ss.StereoConfig(), **{field: value}))
            cells = []
            for perturb in (lambda im: im, functools.partial(shift_down, k=2)):
                s, _ = evaluate(method, real, perturb)
                cells.append(
                    f"{s.density:5.1f} % {s.bad1_pct:4.1f} % {s.mean_err:.3f} {s.matched:>4}"
                )
            if rendered:
                sl, sr = evaluate(method, rendered, lambda im: im)
                assert sr is not None
                s = sl.plus(sr)
                cells.append(f"{s.density:5.1f} % {s.bad1_pct:4.2f} % {s.mean_err:.3f}")
            out.append(f"  {field + '=' + str(value):<28} " + " | ".join(cells))
    return out


def main(argv: list[str] | None = None) -> int:
    """Prints the tables; with ``--write-fixture`` writes the tests' fixture instead."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="where views are cached")
    parser.add_argument("--rendered", type=int, default=0, help="also N rendered pairs")
    parser.add_argument("--write-fixture", type=Path, help="write the whole view as a fixture")
    parser.add_argument("--write-sequence", type=Path, help="write a real pan as a recording")
    parser.add_argument("--frames", type=int, default=40, help="frames of --write-sequence")
    parser.add_argument("--screen", action="store_true", help="only the thresholds' screen")
    parser.add_argument("--no-aloe", action="store_true", help="Motorcycle's views alone")
    args = parser.parse_args(argv)
    if args.write_sequence is not None:
        n = write_sequence(args.write_sequence, args.frames)
        print(f"wrote {n} frames to {args.write_sequence}")
        return 0

    pairs_real = real_pairs(args.cache, aloe=not args.no_aloe)
    if args.write_fixture is not None:
        save_fixture(pairs_real[0], args.write_fixture)
        print(f"wrote {args.write_fixture} ({args.write_fixture.stat().st_size} bytes)")
        return 0
    real = [(p, truths_of(p)) for p in pairs_real]
    if args.screen:
        rendered = [(p, truths_of(p, tr)) for p, tr in rendered_pairs(args.rendered)]
        print("columns: real as is | real, right 2 px lower | rendered (both references)")
        for line in screen_table(real, rendered):
            print(line)
        return 0
    cv2 = load_cv2()
    if cv2 is not None:
        cv2.setNumThreads(1)
    for source, label in (
        ("Motorcycle", "Middlebury 2014 Motorcycle (scikit-image)"),
        ("Aloe", "Middlebury 2006 Aloe (Debian's opencv-doc)"),
    ):
        views = [t for p, t in real if p.source == source]
        if views:
            n_cells = sum(int(t.left[1].sum()) for t in views)
            print(
                f"{label}: {len(views)} views at {W}x{H}, {n_cells} scored cells of"
                f" {len(views) * ROWS * COLS} (left reference)"
            )
    print(f"StereoConfig defaults: {ss.StereoConfig()!r}")
    for line in table(real, methods(cv2)):
        print(line)
    if cv2 is None:
        print("\nOpenCV is not installed: pip install '.[bench]' (or make bench-real)")
    print()
    if cv2 is not None:
        for line in where_bm_answers_table(real, cv2):
            print(line)
        print()
    for line in [
        *reason_table(real, cv2),
        "",
        *column_table(real, cv2),
        "",
        *bad_cell_table(real, cv2),
    ]:
        print(line)
    print()
    for line in dy_rule_table(real, "the real views", (0, 2)):
        print(line)
    print()
    for line in noise_table():
        print(line)
    print()
    for line in subpixel_table(real, "the real views"):
        print(line)
    if args.rendered > 0:
        rendered = [(p, truths_of(p, tr)) for p, tr in rendered_pairs(args.rendered)]
        print()
        for line in subpixel_table(rendered, f"{args.rendered} rendered pairs"):
            print(line)
        print()
        for line in dy_rule_table(rendered, f"{args.rendered} rendered pairs", (0,)):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(recorded("real_stereo", main))
