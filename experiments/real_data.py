"""The real pairs of ``experiments/real_stereo.py`` and how they are scored: Middlebury 2014
*Motorcycle* (scikit-image's wheel) and Middlebury 2006 *Aloe* (OpenCV's sample data, as
Debian's ``opencv-doc`` ships it) cut into 256×240 views and cached, the rendered pairs with
their exact truth, the per-cell truth and score, the right-image perturbations, the tests'
fixture and a real pan in the runtime's replay format. The scoring rules are in
``real_stereo.py``'s docstring."""

from __future__ import annotations

import functools
import importlib
import io
import shutil
import subprocess
import tarfile
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from PIL import Image as PilImage

from stereo_sketch.paths import write_atomic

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


# Aloe is 1282×1110 (disparities 43–211 px): the whole scene (its middle 1184 columns) at
# 240/1110, then the four corner crops at 0.3 and at 0.25 (disparities up to 63 and 53 px).
ALOE_VIEWS = (
    View("aloe whole x0.22", 240 / 1110, 49, 0),
    *(
        View(f"aloe {corner} x{scale:g}", scale, x0, y0)
        for scale, (right, bottom) in ((0.3, (429, 310)), (0.25, (258, 150)))
        for corner, x0, y0 in (
            ("top-left", 0, 0),
            ("bottom-left", 0, bottom),
            ("top-right", right, 0),
            ("bottom-right", right, bottom),
        )
    ),
)


@dataclass
class Pair:
    """A rectified 256×240 grey pair and the left image's ground-truth disparity (NaN unknown)."""

    name: str
    left: Grey
    right: Grey
    truth_left: Disp
    source: str = "Motorcycle"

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


ALOE_FILES = ("aloeL.jpg", "aloeR.jpg", "aloeGT.png")
ALOE_PACKAGE = "opencv-doc"  # Debian's: OpenCV's samples/data, Aloe among them
ALOE_INSTALLED = Path("/usr/share/doc/opencv-doc/examples/data")


def aloe_folder(cache: Path) -> Path:
    """A folder holding Aloe's three files: the installed ``opencv-doc`` package's, or the
    cache's, filled once from that package (``apt-get download``; only the three files are
    kept). SystemExit with what to do when neither works."""
    for folder in (ALOE_INSTALLED, cache / "aloe"):
        if all((folder / f).is_file() for f in ALOE_FILES):
            return folder
    out = cache / "aloe"
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            subprocess.run(
                ["apt-get", "download", ALOE_PACKAGE], cwd=tmp, check=True, capture_output=True
            )
            (deb,) = Path(tmp).glob(f"{ALOE_PACKAGE}_*.deb")
            with subprocess.Popen(
                ["dpkg-deb", "--fsys-tarfile", str(deb)], stdout=subprocess.PIPE
            ) as proc:
                assert proc.stdout is not None
                with tarfile.open(fileobj=proc.stdout, mode="r|") as tar:
                    for member in tar:
                        name = Path(member.name).name
                        if member.isfile() and name in ALOE_FILES:
                            src = tar.extractfile(member)
                            assert src is not None
                            with src, (out / name).open("wb") as dst:
                                shutil.copyfileobj(src, dst)
        except (OSError, ValueError, subprocess.CalledProcessError) as exc:
            raise SystemExit(
                f"the Aloe pair comes from Debian's {ALOE_PACKAGE} package ({exc}):"
                f" apt-get install {ALOE_PACKAGE}, or pass --no-aloe"
            ) from None
    if not all((out / f).is_file() for f in ALOE_FILES):
        raise SystemExit(f"{ALOE_PACKAGE} did not hold {', '.join(ALOE_FILES)}")
    return out


def load_aloe(cache: Path) -> tuple[Grey, Grey, Disp]:
    """Middlebury 2006 Aloe (full size; the left image's truth in whole px, 0 unknown)."""
    folder = aloe_folder(cache)
    grey = [np.asarray(PilImage.open(folder / f).convert("L")) for f in ALOE_FILES[:2]]
    gt = np.asarray(PilImage.open(folder / ALOE_FILES[2]), np.float32)
    return grey[0], grey[1], np.where(gt > 0, gt, np.nan).astype(np.float32)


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


def load_pair(path: Path, source: str = "Motorcycle") -> Pair:
    """Reads a pair written by :func:`save_pair`."""
    with np.load(path) as z:
        t = z["truth16"].astype(np.float32)
        truth = np.where(t > 0, (t - 1) / 16, np.nan).astype(np.float32)
        return Pair(str(z["name"]), z["left"], z["right"], truth, source)


def _cached_views(
    cache: Path,
    source: str,
    views: tuple[View, ...],
    load: Callable[[], tuple[Grey, Grey, Disp]],
) -> list[Pair]:
    paths = [cache / f"{source.lower()}_{i}.npz" for i in range(len(views))]
    if not all(p.exists() for p in paths):
        left, right, truth = load()
        for view, path in zip(views, paths, strict=True):
            save_pair(make_view(left, right, truth, view), path)
    return [load_pair(p, source) for p in paths]


def real_pairs(cache: Path, aloe: bool = True) -> list[Pair]:
    """The views of :data:`VIEWS` (Motorcycle) and, with ``aloe``, :data:`ALOE_VIEWS`, from
    the cache when it has them."""
    out = _cached_views(cache, "Motorcycle", VIEWS, load_source)
    if aloe:
        out += _cached_views(cache, "Aloe", ALOE_VIEWS, functools.partial(load_aloe, cache))
    return out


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
                Pair(
                    f"rendered {made}", frame.left.image, frame.right.image, truths[0], "rendered"
                ),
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
