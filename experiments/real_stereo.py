"""The matchers on real images, scored against ground truth, side by side with OpenCV.

    .venv/bin/python experiments/real_stereo.py          (or: make bench-real)
    .venv/bin/python experiments/real_stereo.py --rendered 40     (also 40 rendered pairs)
    .venv/bin/python experiments/real_stereo.py --write-fixture tests/data/motorcycle_256x240.npz
    .venv/bin/python experiments/real_stereo.py --write-sequence DIR [--frames 40]   (a real pan,
        in the robot runtime's replay format, for ``python -m stereo_sketch.replay_vision``)

The pairs: Middlebury 2014's *Motorcycle* (Scharstein et al., GCPR 2014), as scikit-image ships
it inside its wheel (``skimage.data.stereo_motorcycle()``: 741×500, left-image ground truth,
NaN where unknown; no download). One scene, so the bench cuts it into several 256×240 views:
the whole scene scaled by 0.48 and crops of it at scales 0.75 and 1 (disparities 3.5–29 px,
5–45 px and 7–60 px). The views are cached as ``.npz`` under ``--cache`` (made once).

Scoring, per fine cell of the 16×10 grid (rows 40..199; the same cells for every method):

- **truth**: the median ground truth over the cell's 16×16 template in its reference image (the
  right image's truth is the left one's forward-warped, the nearer surface winning). A cell is
  *scored* when ground truth covers it cleanly: at least 90 % of its pixels known and the
  spread between their 10th and 90th percentile at most 2 px (one surface, not a depth edge).
- **density**: the share of scored cells that the method matched; **bad-1 / bad-2**: the share
  of the matched scored cells more than 1 / 2 px from the truth; **mean err**: their mean
  absolute error (px).
- The native grid: ``StereoMatcher.match_both`` (both references, the left-right check) and
  ``match`` (one direction, no left-right check), each as is and with the x-Sobel prefilter
  (``StereoConfig(prefilter="xsobel")``); a valid cell is matched. Two more tables: which rule
  rejects the scored cells, and the cells plain SAD gets more than 1 px wrong beside the
  prefilter's answer and the brightness offset between the cameras there.
- OpenCV ``StereoBM`` and ``StereoSGBM``: dense left-referenced disparities, taken per cell as
  the median of the cell's valid pixels; a cell is matched when at least half its pixels are.
  Their disparity range is 64 (covers the views' 60 px; the grid searches up to 96).

Conditions, all in the same run: the pairs as they are; the right image shifted down by 1–4 px
(rough calibration; the ground truth stays horizontal); a gain/offset difference (right image
``0.8·I + 30``). ``--rendered N`` adds N pairs of the simulator (the renderer's depth gives the
truth, both images) for the sub-pixel fits. OpenCV is the optional ``bench`` extra
(``pip install '.[bench]'``); without it only the native rows are printed.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import io
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image as PilImage

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import stereo_sketch as ss
from stereo_sketch.paths import write_atomic
from stereo_sketch.results import recorded

H, W = 240, 256
ROWS, COLS, BLOCK, MARGIN_Y = 10, 16, 16, 40
MIN_KNOWN = 0.9  # share of a cell's pixels with known truth for it to be scored
MAX_SPREAD = 2.0  # px between the 10th and 90th percentile of a scored cell's truth
CV_DISPARITIES = 64
GAIN, OFFSET = 0.8, 30.0
SHIFTS = (1, 2, 3, 4)
Grey = NDArray[np.uint8]
Disp = NDArray[np.float32]
DEFAULT_CACHE = Path(__file__).resolve().parents[1] / "target" / "real-stereo"


@dataclass(frozen=True)
class View:
    """A 256×240 view of the source pair: the crop of ``W/scale × H/scale`` source px at
    ``(x0, y0)``, resized by ``scale``."""

    name: str
    scale: float
    x0: int
    y0: int


# The source is 741×500: the whole scene (its middle 533 columns), then four crops at 0.75 and
# two at 1 (the scale the ground truth was made at).
VIEWS = (
    View("whole x0.48", 0.48, 104, 0),
    View("top-left x0.75", 0.75, 0, 0),
    View("top-right x0.75", 0.75, 400, 0),
    View("bottom-left x0.75", 0.75, 0, 180),
    View("bottom-right x0.75", 0.75, 400, 180),
    View("centre x1", 1.0, 242, 130),
    View("lower-left x1", 1.0, 60, 240),
)


@dataclass
class Pair:
    """A rectified 256×240 grey pair and the left image's ground-truth disparity (NaN unknown)."""

    name: str
    left: Grey
    right: Grey
    truth_left: Disp

    @property
    def truth_right(self) -> Disp:
        """The right image's truth: left pixel ``x`` lands at right ``x − d``, nearest wins."""
        return warp_truth_to_right(self.truth_left)


def warp_truth_to_right(truth_left: Disp) -> Disp:
    """Forward-warps a left disparity map to the right image (z-buffer: larger d wins)."""
    h, w = truth_left.shape
    out = np.full((h, w), np.nan, np.float32)
    ys, xs = np.nonzero(np.isfinite(truth_left))
    d = truth_left[ys, xs]
    xr = np.rint(xs - d).astype(np.int64)
    keep = (xr >= 0) & (xr < w)
    ys, xr, d = ys[keep], xr[keep], d[keep]
    order = np.argsort(d)  # smaller first, so the nearer (larger d) is written last and wins
    out[ys[order], xr[order]] = d[order]
    return out


# ------------------------------------------------------------------------------- the pairs
def load_source() -> tuple[Grey, Grey, Disp]:
    """Middlebury 2014 Motorcycle from scikit-image's wheel, as grey images and truth."""
    try:
        data = importlib.import_module("skimage.data")
    except ImportError:
        raise SystemExit(
            "scikit-image is needed for the real pairs: pip install '.[bench]' (or make bench-real)"
        ) from None
    left, right, disp = data.stereo_motorcycle()
    grey = [np.asarray(PilImage.fromarray(im).convert("L")) for im in (left, right)]
    return grey[0], grey[1], np.asarray(disp, np.float32)


def _resize_grey(image: Grey, size: tuple[int, int]) -> Grey:
    return np.asarray(PilImage.fromarray(image).resize(size, PilImage.Resampling.BOX))


def _resize_truth(truth: Disp, size: tuple[int, int], scale: float) -> Disp:
    """Box-averages the known truth; an output pixel is known only when its whole footprint is.
    Disparities scale with the image."""
    known = np.isfinite(truth).astype(np.float32)
    filled = np.where(known > 0, truth, 0.0).astype(np.float32)

    def box(a: NDArray[np.float32]) -> NDArray[np.float32]:
        img = PilImage.fromarray(a, mode="F").resize(size, PilImage.Resampling.BOX)
        return np.asarray(img, np.float32)

    k, s = box(known), box(filled)
    out = np.where(k > 0.999, s / np.maximum(k, 1e-6) * scale, np.nan)
    return out.astype(np.float32)


def make_view(left: Grey, right: Grey, truth: Disp, view: View) -> Pair:
    """One 256×240 view of the source pair."""
    cw, ch = round(W / view.scale), round(H / view.scale)
    sh, sw = truth.shape
    if view.x0 + cw > sw or view.y0 + ch > sh:
        raise ValueError(f"view {view.name!r} does not fit the {sw}x{sh} source")
    box = (slice(view.y0, view.y0 + ch), slice(view.x0, view.x0 + cw))
    return Pair(
        view.name,
        _resize_grey(np.ascontiguousarray(left[box]), (W, H)),
        _resize_grey(np.ascontiguousarray(right[box]), (W, H)),
        _resize_truth(np.ascontiguousarray(truth[box]), (W, H), view.scale),
    )


def save_pair(pair: Pair, path: Path) -> None:
    """Writes a pair as ``.npz`` atomically; the truth as uint16 sixteenths of a px (0 unknown)."""
    fixed = np.where(np.isfinite(pair.truth_left), np.rint(pair.truth_left * 16) + 1, 0)
    write_atomic(
        path,
        lambda fh: np.savez_compressed(
            fh,
            name=np.array(pair.name),
            left=pair.left,
            right=pair.right,
            truth16=fixed.astype(np.uint16),
        ),
    )


def load_pair(path: Path) -> Pair:
    """Reads a pair written by :func:`save_pair`."""
    with np.load(path) as z:
        t = z["truth16"].astype(np.float32)
        truth = np.where(t > 0, (t - 1) / 16, np.nan).astype(np.float32)
        return Pair(str(z["name"]), z["left"], z["right"], truth)


def real_pairs(cache: Path) -> list[Pair]:
    """The views of :data:`VIEWS`, from the cache when it has them."""
    paths = [cache / f"motorcycle_{i}.npz" for i in range(len(VIEWS))]
    if not all(p.exists() for p in paths):
        left, right, truth = load_source()
        for view, path in zip(VIEWS, paths, strict=True):
            save_pair(make_view(left, right, truth, view), path)
    return [load_pair(p) for p in paths]


def write_sequence(folder: Path, frames: int, step_px: int = 8) -> int:
    """A real stereo sequence in the robot runtime's replay format (``FrameRecorder``): the
    Motorcycle pair seen by a rig that slides sideways, ``step_px`` source px per frame (a 0.6
    crop, so 4.8 px of the 256×240 frame), at 10 frames per second. Returns the frame count."""
    from stereo_sketch.robot.frames import Frame, FrameRecorder

    left, right, truth = load_source()
    scale = 0.6
    cw = round(W / scale)
    frames = min(frames, (truth.shape[1] - cw) // step_px + 1)
    recorder = FrameRecorder(folder)
    try:
        for i in range(frames):
            pair = make_view(left, right, truth, View(f"pan {i}", scale, i * step_px, 60))
            recorder.write(Frame(pair.left, pair.right, i / 10.0, i))
    finally:
        recorder.close()
    return frames


def rendered_pairs(count: int, seed: int = 0) -> Iterator[tuple[Pair, Disp]]:
    """``count`` simulator pairs over the scenario levels, with both images' exact truth."""
    from stereo_sketch.sim.env import StereoSketchEnv

    levels = ("open", "paper", "cluttered")
    rng = np.random.default_rng(seed)
    made = 0
    episode = 0
    while made < count:
        env = StereoSketchEnv(scenario=levels[episode % 3], images=True)
        _, info = env.reset(seed=seed * 1000 + episode)
        for _ in range(8):
            frame = info["frame"]
            cam = env.config.camera
            truths = []
            for side in (frame.left, frame.right):
                depth = side.geometry.depth
                truths.append(
                    np.where(np.isfinite(depth), cam.focal * cam.baseline / depth, np.nan).astype(
                        np.float32
                    )
                )
            yield (
                Pair(f"rendered {made}", frame.left.image, frame.right.image, truths[0]),
                truths[1],
            )
            made += 1
            if made >= count:
                return
            _, _, term, trunc, info = env.step(int(rng.integers(9)))
            if term or trunc:
                break
        episode += 1


# ----------------------------------------------------------------------------- scoring
def cell_truth(truth: Disp) -> tuple[Disp, NDArray[np.bool_]]:
    """Per fine cell: the median truth and whether the cell is scored (covered cleanly)."""
    med = np.full((ROWS, COLS), np.nan, np.float32)
    scored = np.zeros((ROWS, COLS), np.bool_)
    for r in range(ROWS):
        for c in range(COLS):
            block = truth[
                MARGIN_Y + BLOCK * r : MARGIN_Y + BLOCK * (r + 1), BLOCK * c : BLOCK * (c + 1)
            ]
            known = block[np.isfinite(block)]
            if known.size < MIN_KNOWN * block.size:
                continue
            med[r, c] = np.median(known)
            lo, hi = np.percentile(known, [10, 90])
            scored[r, c] = hi - lo <= MAX_SPREAD
    return med, scored


def dense_cells(dense: NDArray[np.float32], valid: NDArray[np.bool_]) -> Disp:
    """A dense disparity map taken per cell: the median of the valid pixels, NaN where fewer
    than half of the cell's pixels are valid."""
    out = np.full((ROWS, COLS), np.nan, np.float32)
    for r in range(ROWS):
        for c in range(COLS):
            win = (
                slice(MARGIN_Y + BLOCK * r, MARGIN_Y + BLOCK * (r + 1)),
                slice(BLOCK * c, BLOCK * (c + 1)),
            )
            ok = valid[win]
            if 2 * int(ok.sum()) >= ok.size:
                out[r, c] = np.median(dense[win][ok])
    return out


@dataclass
class Score:
    """Counts over scored cells, pooled over pairs."""

    scored: int = 0
    matched: int = 0
    bad1: int = 0
    bad2: int = 0
    abs_err: float = 0.0
    scored_inner: int = 0  # the scored cells of columns x ≥ CV_DISPARITIES
    matched_inner: int = 0

    def add(self, disparity: Disp, truth: Disp, scored: NDArray[np.bool_]) -> None:
        """Adds one pair's cells: ``disparity`` NaN where the method did not match."""
        matched = scored & np.isfinite(disparity)
        err = np.abs(disparity[matched].astype(np.float64) - truth[matched])
        inner = np.arange(COLS) * BLOCK >= CV_DISPARITIES
        self.scored += int(scored.sum())
        self.matched += int(matched.sum())
        self.scored_inner += int(scored[:, inner].sum())
        self.matched_inner += int(matched[:, inner].sum())
        self.bad1 += int((err > 1.0).sum())
        self.bad2 += int((err > 2.0).sum())
        self.abs_err += float(err.sum())

    def plus(self, other: Score) -> Score:
        """Both scores' cells pooled."""
        return Score(*(getattr(self, f) + getattr(other, f) for f in self.__dataclass_fields__))

    @property
    def density(self) -> float:
        """Matched share of the scored cells (%)."""
        return 100.0 * self.matched / max(self.scored, 1)

    @property
    def density_inner(self) -> float:
        """Matched share of the scored cells right of the first CV_DISPARITIES columns (%),
        where OpenCV's matchers give disparities at all."""
        return 100.0 * self.matched_inner / max(self.scored_inner, 1)

    @property
    def bad1_pct(self) -> float:
        """Share of the matched scored cells more than 1 px off (%)."""
        return 100.0 * self.bad1 / max(self.matched, 1)

    @property
    def bad2_pct(self) -> float:
        """Share of the matched scored cells more than 2 px off (%)."""
        return 100.0 * self.bad2 / max(self.matched, 1)

    @property
    def mean_err(self) -> float:
        """Mean absolute error of the matched scored cells (px)."""
        return self.abs_err / max(self.matched, 1)


# ------------------------------------------------------------------------ perturbations
def shift_down(image: Grey, k: int) -> Grey:
    """The image moved down by ``k`` px (its top row repeated above): a vertical calibration
    error of the right camera; the grid's rows 40..199 never see the repeated rows."""
    if k == 0:
        return image
    return np.ascontiguousarray(np.concatenate([np.repeat(image[:1], k, axis=0), image[:-k]]))


def gain_offset(image: Grey, gain: float = GAIN, offset: float = OFFSET) -> Grey:
    """``gain·I + offset``, rounded and clipped: a camera with another exposure and black level."""
    out: Grey = np.clip(np.rint(image * gain + offset), 0, 255).astype(np.uint8)
    return out


Condition = tuple[str, Callable[[Grey], Grey]]


def conditions() -> list[Condition]:
    """The right-image perturbations of the table, the unperturbed pair first."""
    out: list[Condition] = [("as is", lambda im: im)]
    for k in SHIFTS:
        out.append((f"right {k} px lower", functools.partial(shift_down, k=k)))
    out.append((f"right {GAIN}·I + {OFFSET:g}", gain_offset))
    return out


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


@dataclass
class Truths:
    """Per-cell truth of a pair, for both references."""

    left: tuple[Disp, NDArray[np.bool_]]
    right: tuple[Disp, NDArray[np.bool_]]


def truths_of(pair: Pair, truth_right: Disp | None = None) -> Truths:
    """The per-cell truths of ``pair`` (the right one warped unless given)."""
    tr = pair.truth_right if truth_right is None else truth_right
    return Truths(cell_truth(pair.truth_left), cell_truth(tr))


def _png(image: Grey) -> NDArray[np.uint8]:
    buf = io.BytesIO()
    PilImage.fromarray(image).save(buf, format="PNG", optimize=True)
    return np.frombuffer(buf.getvalue(), np.uint8)


def _unpng(data: NDArray[np.uint8]) -> Grey:
    with PilImage.open(io.BytesIO(data.tobytes())) as im:
        return np.ascontiguousarray(np.asarray(im.convert("L")))


def save_fixture(pair: Pair, path: Path) -> None:
    """The tests' offline fixture: both images as PNG bytes and the per-cell truths (the
    full-resolution truth is left out to keep the file small)."""
    t = truths_of(pair)
    arrays = {
        "name": np.array(pair.name),
        "left_png": _png(pair.left),
        "right_png": _png(pair.right),
        "truth_left": t.left[0],
        "scored_left": t.left[1],
        "truth_right": t.right[0],
        "scored_right": t.right[1],
    }
    write_atomic(path, lambda fh: np.savez_compressed(fh, **arrays))  # type: ignore[arg-type]


def load_fixture(path: Path) -> tuple[str, Grey, Grey, Truths]:
    """``(name, left, right, per-cell truths)`` of a fixture written by :func:`save_fixture`."""
    with np.load(path) as z:
        return (
            str(z["name"]),
            _unpng(z["left_png"]),
            _unpng(z["right_png"]),
            Truths(
                (z["truth_left"], z["scored_left"]),
                (z["truth_right"], z["scored_right"]),
            ),
        )


def evaluate(
    method: Method,
    pairs: list[tuple[Pair, Truths]],
    perturb: Callable[[Grey], Grey],
) -> tuple[Score, Score | None]:
    """Scores of one method over the pairs with the right image perturbed."""
    sl, sr = Score(), Score()
    has_right = False
    for pair, t in pairs:
        dl, dr = method(pair.left, perturb(pair.right))
        sl.add(dl, *t.left)
        if dr is not None:
            has_right = True
            sr.add(dr, *t.right)
    return sl, (sr if has_right else None)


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
    """The whole table, one block of lines per condition."""
    head = (
        f"  {'method':<50} {'density':>8} {'x >= 64':>8} {'bad-1':>8} {'bad-2':>8}"
        f" {'mean err':>8}   cells"
    )
    out = [head, "  " + "-" * (len(head) - 2)]
    for cname, perturb in conditions():
        out.append(cname)
        for mname, method in rows:
            sl, sr = evaluate(method, pairs, perturb)
            if sr is None:
                out.append(fmt(mname, sl))
            else:
                out.append(fmt(mname + ", left ref", sl))
                out.append(fmt(mname + ", right ref", sr))
    return out


REASONS = ("valid", "out of image", "low texture", "not unique", "LR inconsistent")


def reason_table(pairs: list[tuple[Pair, Truths]]) -> list[str]:
    """Which rule rejects the scored cells (left reference, match_both, unperturbed pairs)."""
    head = "  " + f"{'':<44}" + "".join(f"{r:>16}" for r in REASONS)
    out = ["why the scored cells are not matched (native match_both, left reference)", head]
    cfg = ss.StereoConfig()
    for name, c in (("defaults", cfg), ("f830ae6's rules", with_fields(cfg, **EARLIER))):
        m = ss.StereoMatcher(c)
        counts = np.zeros(len(REASONS), np.int64)
        for pair, t in pairs:
            reason = np.asarray(m.match_both(pair.left, pair.right).left.reason)
            counts += np.bincount(reason[t.left[1]], minlength=len(REASONS))[: len(REASONS)]
        out.append(f"  {name:<44}" + "".join(f"{int(n):>16}" for n in counts))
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


def bad_cell_table(pairs: list[tuple[Pair, Truths]]) -> list[str]:
    """The scored cells that the defaults or f830ae6's rules (match_both, left reference) get
    more than 1 px wrong, with the brightness offset between the cameras on the cell: the
    template's mean minus the mean of the right block at the rounded true disparity."""
    now = ss.StereoMatcher(ss.StereoConfig())
    before = ss.StereoMatcher(with_fields(ss.StereoConfig(), **EARLIER))
    out = [
        "the cells more than 1 px wrong (left reference; NaN: not matched)",
        f"  {'view':<20} {'cell':>8} {'truth':>7} {'defaults':>9} {'f830ae6':>8} {'offset':>7}",
    ]
    for pair, t in pairs:
        truth, scored = t.left
        dn = np.asarray(now.match_both(pair.left, pair.right).left.disparity)
        db = np.asarray(before.match_both(pair.left, pair.right).left.disparity)
        bad = scored & ((np.abs(dn - truth) > 1.0) | (np.abs(db - truth) > 1.0))
        for r, c in zip(*np.nonzero(bad), strict=True):
            y0, x0 = MARGIN_Y + BLOCK * r, BLOCK * c
            xr = max(x0 - round(float(truth[r, c])), 0)
            offset = float(pair.left[y0 : y0 + BLOCK, x0 : x0 + BLOCK].mean()) - float(
                pair.right[y0 : y0 + BLOCK, xr : xr + BLOCK].mean()
            )
            out.append(
                f"  {pair.name:<20} {f'{r},{c}':>8} {truth[r, c]:>7.2f} {dn[r, c]:>9.2f}"
                f" {db[r, c]:>8.2f} {offset:>+7.1f}"
            )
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


def main(argv: list[str] | None = None) -> int:
    """Prints the tables; with ``--write-fixture`` writes the tests' fixture instead."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="where views are cached")
    parser.add_argument("--rendered", type=int, default=0, help="also N rendered pairs")
    parser.add_argument("--write-fixture", type=Path, help="write the whole view as a fixture")
    parser.add_argument("--write-sequence", type=Path, help="write a real pan as a recording")
    parser.add_argument("--frames", type=int, default=40, help="frames of --write-sequence")
    args = parser.parse_args(argv)
    if args.write_sequence is not None:
        n = write_sequence(args.write_sequence, args.frames)
        print(f"wrote {n} frames to {args.write_sequence}")
        return 0

    pairs_real = real_pairs(args.cache)
    if args.write_fixture is not None:
        save_fixture(pairs_real[0], args.write_fixture)
        print(f"wrote {args.write_fixture} ({args.write_fixture.stat().st_size} bytes)")
        return 0
    real = [(p, truths_of(p)) for p in pairs_real]
    cv2 = load_cv2()
    if cv2 is not None:
        cv2.setNumThreads(1)
    n_cells = sum(int(t.left[1].sum()) for _, t in real)
    print(
        f"Middlebury 2014 Motorcycle (scikit-image), {len(real)} views at {W}x{H},"
        f" {n_cells} scored cells of {len(real) * ROWS * COLS} (left reference)"
    )
    print(f"StereoConfig defaults: {ss.StereoConfig()!r}")
    for line in table(real, methods(cv2)):
        print(line)
    if cv2 is None:
        print("\nOpenCV is not installed: pip install '.[bench]' (or make bench-real)")
    print()
    for line in [*reason_table(real), "", *column_table(real, cv2), "", *bad_cell_table(real)]:
        print(line)
    print()
    for line in subpixel_table(real, "the real views"):
        print(line)
    if args.rendered > 0:
        rendered = [(p, truths_of(p, tr)) for p, tr in rendered_pairs(args.rendered)]
        print()
        for line in subpixel_table(rendered, f"{args.rendered} rendered pairs"):
            print(line)
    return 0


if __name__ == "__main__":
    sys.exit(recorded("real_stereo", main))
