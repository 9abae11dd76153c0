"""Bad input to every entry point raises ``VisionError`` naming the problem, never a crash; and the
matchers release the interpreter lock while they work."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, cast

import numpy as np
import pytest
from numpy.typing import NDArray

import stereo_sketch as ss
from tests.scenes import quantise, texture

H, W = 240, 256
Image = NDArray[np.uint8]


def good(h: int = H, w: int = W, seed: int = 0) -> Image:
    return quantise(texture(np.random.default_rng(seed), h, w))


GOOD_L, GOOD_R = good(seed=1), good(seed=2)


def _step() -> Any:
    return np.zeros((H, 2 * W), np.uint8)[:, ::2]  # right shape, strided


def _transposed() -> Any:
    return np.zeros((W, H), np.uint8).T  # right shape, column-major view


# (case id, a factory for the bad image, a regex the message must match)
BAD_IMAGES: list[tuple[str, Callable[[], Any], str]] = [
    ("float32", lambda: np.zeros((H, W), np.float32), "dtype"),
    ("float64", lambda: np.zeros((H, W), np.float64), "dtype"),
    ("int16", lambda: np.zeros((H, W), np.int16), "dtype"),
    ("int8", lambda: np.zeros((H, W), np.int8), "dtype"),
    ("uint16", lambda: np.zeros((H, W), np.uint16), "dtype"),
    ("bool", lambda: np.zeros((H, W), np.bool_), "dtype"),
    ("ndim1", lambda: np.zeros(H * W, np.uint8), "ndim|dimension"),
    ("ndim3", lambda: np.zeros((H, W, 3), np.uint8), "ndim|dimension"),
    ("ndim3-single-channel", lambda: np.zeros((H, W, 1), np.uint8), "ndim|dimension"),
    ("strided", _step, "contiguous"),
    ("transposed", _transposed, "contiguous"),
    ("fortran", lambda: np.asfortranarray(np.zeros((H, W), np.uint8)), "contiguous"),
    ("none", lambda: None, "array|None|NoneType"),
    ("list", lambda: np.zeros((H, W), np.uint8).tolist(), "array|list"),
    ("bytes", lambda: bytes(H * W), "array|bytes"),
]
# Bad for the pair as a whole: both images get it, so no shape mismatch hides the problem.
BAD_PAIRS: list[tuple[str, Callable[[], Any], str]] = [
    ("empty", lambda: np.zeros((0, 0), np.uint8), "empty"),
    ("empty-rows", lambda: np.zeros((0, W), np.uint8), "empty"),
    ("empty-cols", lambda: np.zeros((H, 0), np.uint8), "empty"),
    ("too-small-for-fine-grid", lambda: np.zeros((H, 200), np.uint8), "too small"),
    ("too-small-for-rows", lambda: np.zeros((150, W), np.uint8), "too small"),
    ("one-px-narrow", lambda: np.zeros((H, W - 1), np.uint8), "too small"),
    ("tiny", lambda: np.zeros((3, 3), np.uint8), "too small"),
]

STEREO = ss.StereoMatcher(ss.StereoConfig())
MOTION = ss.MotionMatcher(ss.MotionConfig())

# Each entry point as a function of (first image, second image).
ENTRY_POINTS: dict[str, Callable[[Any, Any], object]] = {
    "match-left": lambda a, b: STEREO.match(a, b, reference="left"),
    "match-right": lambda a, b: STEREO.match(a, b, reference="right"),
    "match_both": lambda a, b: STEREO.match_both(a, b),
    "motion": lambda a, b: MOTION.match(a, b),
    "motion-predicted": lambda a, b: MOTION.match(a, b, predicted=np.zeros((10, 16, 2))),
}


def _alive() -> None:
    """The interpreter and the matchers still work after an error."""
    r = STEREO.match(GOOD_L, GOOD_R)
    assert r.dx.shape == (10, 16)
    assert MOTION.match(GOOD_L, GOOD_L).dx.shape == (10, 16)


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
@pytest.mark.parametrize("position", ["first", "second"])
@pytest.mark.parametrize(("case", "make", "pattern"), BAD_IMAGES, ids=[c for c, _, _ in BAD_IMAGES])
def test_bad_image(
    entry: str, position: str, case: str, make: Callable[[], Any], pattern: str
) -> None:
    bad = make()
    args = (bad, GOOD_R) if position == "first" else (GOOD_L, bad)
    with pytest.raises(ss.VisionError, match=f"(?i){pattern}"):
        ENTRY_POINTS[entry](*args)
    _alive()


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
@pytest.mark.parametrize(("case", "make", "pattern"), BAD_PAIRS, ids=[c for c, _, _ in BAD_PAIRS])
def test_bad_pair(entry: str, case: str, make: Callable[[], Any], pattern: str) -> None:
    with pytest.raises(ss.VisionError, match=f"(?i){pattern}"):
        ENTRY_POINTS[entry](make(), make())
    _alive()


@pytest.mark.parametrize("entry", list(ENTRY_POINTS))
@pytest.mark.parametrize("other", [(H, W + 1), (H + 1, W), (W, H), (H + 16, W + 16)])
def test_shape_mismatch(entry: str, other: tuple[int, int]) -> None:
    with pytest.raises(ss.VisionError, match=r"(?i)shape|mismatch"):
        ENTRY_POINTS[entry](GOOD_L, np.zeros(other, np.uint8))
    _alive()


def test_contiguous_row_slice_and_read_only_views_are_accepted() -> None:
    """A C-contiguous view (a band of rows) and a read-only array are valid input."""
    big = good(H + 20, W, seed=3)
    band = big[10 : 10 + H]
    assert band.flags.c_contiguous and not band.flags.owndata
    ro = GOOD_R.copy()
    ro.flags.writeable = False
    r = STEREO.match(band, ro)
    want = STEREO.match(np.array(band), GOOD_R)
    np.testing.assert_array_equal(r.dx, want.dx)
    np.testing.assert_array_equal(r.min_sad, want.min_sad)


@pytest.mark.parametrize("which", ["coarse_left", "coarse_right"])
@pytest.mark.parametrize(("case", "make", "pattern"), BAD_IMAGES, ids=[c for c, _, _ in BAD_IMAGES])
def test_bad_coarse_image(which: str, case: str, make: Callable[[], Any], pattern: str) -> None:
    if case == "none":
        return  # None means "make the coarse level inside"; covered by the reference tests
    coarse: dict[str, Any] = {
        "coarse_left": good(H // 2, W // 2, 4),
        "coarse_right": good(H // 2, W // 2, 5),
    }
    coarse[which] = make()
    with pytest.raises(ss.VisionError, match=f"(?i){pattern}"):
        STEREO.match(GOOD_L, GOOD_R, **coarse)
    _alive()


def test_bad_coarse_pair() -> None:
    cl = good(H // 2, W // 2, 4)
    for shape in [(H // 2, W // 2 + 1), (H // 2 - 1, W // 2), (H // 4, W // 4), (H, W)]:
        with pytest.raises(ss.VisionError, match=r"(?i)shape|mismatch"):
            STEREO.match(GOOD_L, GOOD_R, coarse_left=cl, coarse_right=np.zeros(shape, np.uint8))
        with pytest.raises(ss.VisionError, match=r"(?i)shape|mismatch"):
            STEREO.match(GOOD_L, GOOD_R, coarse_left=np.zeros(shape, np.uint8), coarse_right=cl)
    empty = np.zeros((0, 0), np.uint8)
    with pytest.raises(ss.VisionError, match=r"(?i)empty"):
        STEREO.match(GOOD_L, GOOD_R, coarse_left=empty, coarse_right=empty)
    halves: list[dict[str, Any]] = [{"coarse_left": cl}, {"coarse_right": cl}]
    for kw in halves:
        with pytest.raises(ss.VisionError, match="coarse"):
            STEREO.match(GOOD_L, GOOD_R, **kw)
    _alive()


@pytest.mark.parametrize(
    "kwargs",
    [{"coarse_cols": 9}, {"coarse_rows": 8}, {"coarse_search_w": 129}, {"coarse_search_h": 121}],
)
def test_image_too_small_for_the_coarse_level_only(kwargs: dict[str, Any]) -> None:
    """The fine level fits 256x240 but the 128x120 coarse level does not hold this grid."""
    m = ss.StereoMatcher(ss.StereoConfig(**kwargs))
    for call in (lambda: m.match(GOOD_L, GOOD_R), lambda: m.match_both(GOOD_L, GOOD_R)):
        with pytest.raises(ss.VisionError, match=r"(?i)too small.*coarse"):
            call()
    _alive()


def test_image_too_small_for_the_search_area() -> None:
    """The grid fits but the search area is larger than the image."""
    calls: list[Callable[[], object]] = [
        lambda: ss.MotionMatcher(ss.MotionConfig(search_w=W + 1)).match(GOOD_L, GOOD_R),
        lambda: ss.MotionMatcher(ss.MotionConfig(search_h=H + 1)).match(GOOD_L, GOOD_R),
        lambda: ss.StereoMatcher(ss.StereoConfig(fine_search_w=W + 1)).match(GOOD_L, GOOD_R),
        lambda: ss.StereoMatcher(ss.StereoConfig(fine_search_h=H + 1)).match_both(GOOD_L, GOOD_R),
    ]
    for call in calls:
        with pytest.raises(ss.VisionError, match=r"(?i)too small.*search"):
            call()
    _alive()


@pytest.mark.parametrize("reference", ["middle", "", "both", "l", "LEFT "])
def test_bad_reference(reference: str) -> None:
    with pytest.raises(ss.VisionError, match=r"(?i)reference"):
        STEREO.match(GOOD_L, GOOD_R, reference=cast(Any, reference))
    _alive()


BAD_PREDICTED: list[tuple[str, Callable[[], Any], str]] = [
    ("2d", lambda: np.zeros((10, 16)), "predicted"),
    ("last-axis-3", lambda: np.zeros((10, 16, 3)), "predicted"),
    ("rows-cols-swapped", lambda: np.zeros((16, 10, 2)), "predicted"),
    ("too-few-rows", lambda: np.zeros((9, 16, 2)), "predicted"),
    ("flat", lambda: np.zeros(320), "predicted"),
    ("empty", lambda: np.zeros((0, 16, 2)), "predicted"),
    ("nan", lambda: np.full((10, 16, 2), np.nan), "predicted"),
    ("inf", lambda: np.full((10, 16, 2), np.inf), "predicted"),
    ("complex", lambda: np.zeros((10, 16, 2), np.complex128), "predicted|dtype"),
    ("string", lambda: np.full((10, 16, 2), "a"), "predicted|dtype"),
    ("text", lambda: "zero", "predicted|array"),
]


@pytest.mark.parametrize(
    ("case", "make", "pattern"), BAD_PREDICTED, ids=[c for c, _, _ in BAD_PREDICTED]
)
def test_bad_predicted(case: str, make: Callable[[], Any], pattern: str) -> None:
    with pytest.raises(ss.VisionError, match=f"(?i){pattern}"):
        MOTION.match(GOOD_L, GOOD_R, predicted=make())
    _alive()


STEREO_BAD_CONFIG: list[tuple[dict[str, Any], str]] = [
    ({"fine_cols": 0}, "cols"),
    ({"fine_rows": 0}, "rows"),
    ({"coarse_cols": 0}, "cols"),
    ({"coarse_rows": 0}, "rows"),
    ({"fine_block": 0}, "block"),
    ({"fine_block": 1}, "block"),
    ({"coarse_block": 0}, "block"),
    ({"coarse_block": 10_000}, "block"),
    ({"fine_search_w": 15}, "search_w"),
    ({"fine_search_h": 0}, "search_h"),
    ({"coarse_search_w": 8}, "search_w"),
    ({"coarse_search_h": 15}, "search_h"),
    ({"fine_cols": -1}, "cols"),
    ({"fine_block": -16}, "block"),
    ({"coarse_search_w": -64}, "search_w"),
    ({"lr_tolerance": -1}, "lr_tolerance"),
    ({"min_texture": -1.0}, "min_texture"),
    ({"min_texture": float("nan")}, "min_texture"),
    ({"min_texture": float("inf")}, "min_texture"),
    ({"uniqueness": 0.0}, "uniqueness"),
    ({"uniqueness": -0.5}, "uniqueness"),
    ({"uniqueness": 1.0000001}, "uniqueness"),
    ({"uniqueness": 1.5}, "uniqueness"),
    ({"uniqueness": float("nan")}, "uniqueness"),
    ({"kernel": "gpu"}, "kernel"),
    ({"kernel": ""}, "kernel"),
    ({"uniqueness_span": "dy"}, "uniqueness_span"),
    ({"uniqueness_span": 1}, "uniqueness_span"),
    ({"lr_rule": "both"}, "lr_rule"),
    ({"lr_rule": None}, "lr_rule"),
    ({"reject_cut_edge": "yes"}, "reject_cut_edge"),
    ({"max_dy_from_median": -1.0}, "max_dy_from_median"),
    ({"max_dy_from_median": float("nan")}, "max_dy_from_median"),
    ({"max_dy_from_median": float("inf")}, "max_dy_from_median"),
    ({"max_dy_from_median": "2"}, "max_dy_from_median"),
    ({"rematch": "yes"}, "rematch"),
]


@pytest.mark.parametrize(
    ("kwargs", "pattern"), STEREO_BAD_CONFIG, ids=[str(k) for k, _ in STEREO_BAD_CONFIG]
)
def test_bad_stereo_config(kwargs: dict[str, Any], pattern: str) -> None:
    with pytest.raises(ss.VisionError, match=f"(?i){pattern}"):
        ss.StereoMatcher(ss.StereoConfig(**kwargs)).match(GOOD_L, GOOD_R)
    _alive()


MOTION_BAD_CONFIG: list[tuple[dict[str, Any], str]] = [
    ({"cols": 0}, "cols"),
    ({"rows": 0}, "rows"),
    ({"block": 0}, "block"),
    ({"block": 1}, "block"),
    ({"block": -4}, "block"),
    ({"search_w": 8}, "search_w"),
    ({"search_h": 15}, "search_h"),
    ({"search_h": -24}, "search_h"),
    ({"rows": -10}, "rows"),
    ({"min_texture": -0.5}, "min_texture"),
    ({"min_texture": float("nan")}, "min_texture"),
    ({"uniqueness": 0.0}, "uniqueness"),
    ({"uniqueness": 2.0}, "uniqueness"),
    ({"uniqueness": float("nan")}, "uniqueness"),
    ({"kernel": "fast"}, "kernel"),
]


@pytest.mark.parametrize(
    ("kwargs", "pattern"), MOTION_BAD_CONFIG, ids=[str(k) for k, _ in MOTION_BAD_CONFIG]
)
def test_bad_motion_config(kwargs: dict[str, Any], pattern: str) -> None:
    with pytest.raises(ss.VisionError, match=f"(?i){pattern}"):
        ss.MotionMatcher(ss.MotionConfig(**kwargs)).match(GOOD_L, GOOD_R)
    _alive()


def test_vision_error_is_a_value_error() -> None:
    assert issubclass(ss.VisionError, ValueError)
    with pytest.raises(ValueError, match=r"(?i)dtype"):
        STEREO.match(np.zeros((H, W), np.float32), GOOD_R)


def test_the_interpreter_survives_every_bad_input_in_a_fresh_process() -> None:
    """Run the whole catalogue of bad calls in a child interpreter: a crash (segfault, abort,
    Rust panic across the boundary) would show as a non-zero exit, not as a test error here."""
    root = Path(__file__).resolve().parents[1]
    script = textwrap.dedent(
        """
        import numpy as np
        import stereo_sketch as ss
        from tests import test_matchers_errors as t

        n = 0
        def expect(fn, *args, **kw):
            global n
            try:
                fn(*args, **kw)
            except ss.VisionError:
                n += 1
            else:
                raise SystemExit(f"no error for {fn} {kw}")

        for case, make, _ in t.BAD_IMAGES + t.BAD_PAIRS:
            for name, entry in t.ENTRY_POINTS.items():
                expect(entry, make(), make())
                expect(entry, t.GOOD_L, make())
        for _, make, _ in t.BAD_PREDICTED:
            expect(t.MOTION.match, t.GOOD_L, t.GOOD_R, predicted=make())
        for kw, _ in t.STEREO_BAD_CONFIG:
            expect(lambda: ss.StereoMatcher(ss.StereoConfig(**kw)).match(t.GOOD_L, t.GOOD_R))
        for kw, _ in t.MOTION_BAD_CONFIG:
            expect(lambda: ss.MotionMatcher(ss.MotionConfig(**kw)).match(t.GOOD_L, t.GOOD_R))
        t._alive()
        print("survived", n)
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", script], cwd=root, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:] + proc.stdout[-2000:]
    assert proc.stdout.startswith("survived ")
    assert int(proc.stdout.split()[1]) > 200


# --------------------------------------------------------------------------------------------
# The interpreter lock
# --------------------------------------------------------------------------------------------


def test_matchers_run_concurrently_from_threads_with_identical_results() -> None:
    pairs = [(good(seed=10 + i), good(seed=20 + i)) for i in range(4)]
    want = [STEREO.match_both(a, b) for a, b in pairs]
    got: dict[int, Any] = {}

    def work(i: int) -> None:
        for _ in range(3):
            got[i] = STEREO.match_both(*pairs[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert sorted(got) == [0, 1, 2, 3]
    for i in range(4):
        for side in ("left", "right"):
            a, b = getattr(got[i], side), getattr(want[i], side)
            np.testing.assert_array_equal(a.dx, b.dx)
            np.testing.assert_array_equal(a.min_sad, b.min_sad)
            np.testing.assert_array_equal(a.reason, b.reason)


@pytest.mark.slow
def test_the_interpreter_lock_is_released_while_matching() -> None:
    """While a worker thread runs long native matches, this thread keeps running Python.

    With the lock held, this thread could not run at all during a call, so the longest stall it
    sees inside each call would cover the whole call. The check compares that stall with the
    call's own length, so no absolute timing is assumed; only that the scheduler gives a runnable
    thread some time within half of a call of 50 ms or more.
    """
    # A huge search area and the scalar kernel make one call long (tens to hundreds of ms).
    m = ss.MotionMatcher(ss.MotionConfig(search_w=W, search_h=H, kernel="scalar"))
    prev, curr = good(seed=30), good(seed=31)
    spans: list[tuple[float, float]] = []
    done = threading.Event()

    def worker() -> None:
        try:
            for _ in range(3):
                t0 = time.perf_counter()
                m.match(prev, curr)
                spans.append((t0, time.perf_counter()))
        finally:
            done.set()

    stalls: list[tuple[float, float]] = []
    thread = threading.Thread(target=worker)
    last = time.perf_counter()
    thread.start()
    while not done.is_set():
        now = time.perf_counter()
        if now - last > 0.002:
            stalls.append((last, now))
        last = now
    thread.join()
    assert len(spans) == 3
    for t0, t1 in spans:
        length = t1 - t0
        assert length >= 0.05, f"a call took only {length * 1e3:.1f} ms; make the work larger"
        worst = max((min(t1, s1) - max(t0, s0) for s0, s1 in stalls), default=0.0)
        assert worst < 0.5 * length, (
            f"this thread stalled {worst * 1e3:.1f} of {length * 1e3:.1f} ms"
        )
