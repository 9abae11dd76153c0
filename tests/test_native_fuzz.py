"""Hostile input to the native core, fuzzed (issue 16): the pipeline's ``reset`` / ``step`` with
adversarial boxes, disparity hints, odometry and image sizes, and the matchers' configs with
adversarial fields, each of every type.

Each case runs in a worker process (``tests/native_fuzz_worker.py``) and the test waits at most
``CASE_TIMEOUT_S`` for its answer: a hang (a native loop that never returns, which holds no
interpreter lock and which neither Ctrl-C nor a hypothesis deadline can stop) fails the test with
the case that caused it; the worker is then killed. The limit is far above any case's work, so
it is a watchdog, not a timing assertion (hypothesis' own deadline is off for the same reason).

Every call must either return or raise ``VisionError`` whose message names one of the arguments
that were bad; for the pipeline a model of the documented bounds also says which calls are
valid, and those must return: valid input never trips an internal check.

``NATIVE_FUZZ_EXAMPLES`` sets the cases per test (default 120); ``make fuzz`` runs thousands.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import re
from collections.abc import Iterator
from multiprocessing.process import BaseProcess
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests import native_fuzz_worker

EXAMPLES = int(os.environ.get("NATIVE_FUZZ_EXAMPLES", "120"))
CASE_TIMEOUT_S = float(os.environ.get("NATIVE_FUZZ_TIMEOUT_S", "60"))
SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=os.environ.get("NATIVE_FUZZ_RANDOM") is None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

MAX_OFFSET_PX = 4096.0  # sketch_vision::motion::MAX_OFFSET_PX
MAX_EGO_STEP_M = 10.0  # sketch_vision::pipeline::MAX_EGO_STEP_M
W, H = 256, 240
RIG = (221.7, 0.17, 0.6, 10.0, 128.0, 120.0)


class Worker:
    """One worker process and its pipe; :meth:`run` kills it when a case outlives the limit, and
    starts a fresh one for the next case."""

    def __init__(self) -> None:
        self.proc: BaseProcess | None = None
        self.conn: Any = None

    def _start(self) -> None:
        ctx = mp.get_context("spawn")
        conn, child = ctx.Pipe()
        proc = ctx.Process(target=native_fuzz_worker.serve, args=(child,), daemon=True)
        proc.start()
        child.close()
        self.proc, self.conn = proc, conn

    def run(self, case: dict[str, Any]) -> list[tuple[str, str | None]]:
        if self.proc is None:
            self._start()
        try:
            self.conn.send(case)
            answered = self.conn.poll(CASE_TIMEOUT_S)
        except OSError:  # the worker is gone: the recv below says so
            answered = True
        if not answered:
            self.close()
            pytest.fail(f"no answer in {CASE_TIMEOUT_S} s (a hang) for the case {case!r}")
        try:
            answer: list[tuple[str, str | None]] = self.conn.recv()
        except (EOFError, OSError):
            code = self.proc.exitcode if self.proc else None
            self.close()
            pytest.fail(f"the worker died (exit {code}) on the case {case!r}")
        return answer

    def close(self) -> None:
        if self.proc is not None:
            if self.proc.is_alive():
                self.proc.kill()
            self.proc.join(10)
            self.conn.close()
        self.proc = None


@pytest.fixture(scope="module")
def worker() -> Iterator[Worker]:
    w = Worker()
    yield w
    w.close()


def names(message: str | None, wanted: set[str]) -> bool:
    """Whether ``message`` names one of ``wanted`` as a whole word."""
    return message is not None and any(
        re.search(rf"(?<![\w.]){re.escape(n)}(?!\w)", message) for n in wanted
    )


def judge(what: str, outcome: tuple[str, str | None], bad: set[str], case: Any) -> None:
    """Valid input (``bad`` empty) returns; bad input raises VisionError naming a bad one."""
    kind, message = outcome
    assert kind != "other", f"{what}: not a VisionError: {message} in {case!r}"
    if not bad:
        assert kind == "ok", f"{what}: valid input refused: {message} in {case!r}"
    else:
        assert kind == "vision", f"{what}: bad {sorted(bad)} accepted in {case!r}"
        assert names(message, bad), f"{what}: {message!r} names none of {sorted(bad)}"


# --------------------------------------------------------------------------------------------
# Values
# --------------------------------------------------------------------------------------------

NASTY_FLOATS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e20, -1e20, 1e10, -1e10]
WRONG_TYPES: list[Any] = [None, "1", b"1", [1.0], {}, 1j, object()]


def floats_near(*edges: float) -> st.SearchStrategy[float]:
    """Finite floats around the given edges (on, just inside, just outside) and in between."""
    around = [
        v
        for e in edges
        for v in (e, math.nextafter(e, -math.inf), math.nextafter(e, math.inf), e - 0.5, e + 0.5)
    ]
    return st.one_of(
        st.sampled_from(around),
        st.floats(min(edges) - 10, max(edges) + 10),
        st.sampled_from(NASTY_FLOATS),
    )


def is_real(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, complex)


# --------------------------------------------------------------------------------------------
# The pipeline
# --------------------------------------------------------------------------------------------


@st.composite
def boxes(draw: st.DrawFn, w: int, h: int) -> Any:
    """None, a box near the image's edges (valid or not), or something that is not a box."""
    pick = draw(st.integers(0, 9))
    if pick == 0:
        return None
    if pick == 1:
        return draw(
            st.sampled_from([*WRONG_TYPES, (1.0, 2.0, 3.0), (0, 0, 10, 10, 5), [0, 0, 10, 10]])
        )
    xs = st.one_of(floats_near(0.0, 1.0, float(w)), st.sampled_from([5e-324, -5e-324]))
    ys = st.one_of(floats_near(0.0, 1.0, float(h)), st.sampled_from([5e-324, -5e-324]))
    if pick <= 4:  # mostly valid boxes of every size
        x0 = draw(st.floats(0, w - 1))
        y0 = draw(st.floats(0, h - 1))
        return (x0, y0, draw(st.floats(x0 + 1.0, w)), draw(st.floats(y0 + 1.0, h)))
    return (draw(xs), draw(ys), draw(xs), draw(ys))


def box_ok(b: Any, w: int, h: int) -> bool:
    if b is None:
        return True
    if not (isinstance(b, tuple) and len(b) == 4 and all(is_real(v) for v in b)):
        return False
    x0, y0, x1, y1 = (float(v) for v in b)
    return 0.0 <= x0 and x0 + 1.0 <= x1 <= w and 0.0 <= y0 and y0 + 1.0 <= y1 <= h


def disparities(w: int) -> st.SearchStrategy[Any]:
    return st.one_of(
        st.none(), floats_near(0.0, float(w)), st.floats(0, 160), st.sampled_from(WRONG_TYPES)
    )


def disparity_ok(d: Any, w: int) -> bool:
    return d is None or (is_real(d) and 0.0 <= float(d) <= w)


@st.composite
def images(draw: st.DrawFn, w: int, h: int, frame: int) -> tuple[Any, bool]:
    """An image spec and whether it is a valid image for a ``w`` x ``h`` pipeline."""
    pick = draw(st.integers(0, 11))
    seed = draw(st.integers(0, 3))
    if pick <= 6:  # a scene: the near box at several disparities, panned from frame to frame
        d = draw(st.sampled_from([0, 4, 21, 40, 90, 160, 200]))
        box_x = draw(st.integers(-80, w + 16))
        pan = draw(st.integers(-40, 40)) * frame
        return ("scene", h, w, seed, box_x, d, pan), True
    if pick == 7:
        return ("flat", (h, w), draw(st.sampled_from([0, 128, 255]))), True
    shapes = [(1, 1), (h, w - 1), (h - 1, w), (2 * h, 2 * w), (w, h), (0, w), (h, w, 1)]
    if pick == 8:
        return ("zeros", draw(st.sampled_from(shapes)), "uint8"), False
    if pick == 9:
        return (
            "zeros",
            (h, w),
            draw(st.sampled_from(["float32", "int16", "bool", "uint16"])),
        ), False
    if pick == 10:
        return ("strided", h, w), False
    return ("value", draw(st.sampled_from([None, "img", [[0]], 3.0]))), False


def right_of(spec: Any) -> Any:
    """The right image of a left scene spec (the same scene seen from the right camera)."""
    if spec[0] != "scene":
        return spec
    _, h, w, seed, box_x, d, pan = spec
    return ("scene", h, w, -seed - 1, box_x, d, pan)


def ego_shifts() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.none(),
        floats_near(-MAX_OFFSET_PX, 0.0, MAX_OFFSET_PX),
        st.floats(-60, 60),
        st.sampled_from(WRONG_TYPES),
    )


def shift_ok(e: Any) -> bool:
    return e is None or (is_real(e) and abs(float(e)) <= MAX_OFFSET_PX)


def ego_steps() -> st.SearchStrategy[Any]:
    comp = st.one_of(floats_near(-MAX_EGO_STEP_M, 0.0, MAX_EGO_STEP_M), st.floats(-0.5, 0.5))
    return st.one_of(
        st.none(),
        st.tuples(comp, comp),
        st.sampled_from([*WRONG_TYPES, 0.3, (0.1,), (0.0, 0.1, 0.2)]),
    )


def step_ok(s: Any) -> bool:
    if s is None:
        return True
    return (
        isinstance(s, tuple)
        and len(s) == 2
        and all(is_real(v) and abs(float(v)) <= MAX_EGO_STEP_M for v in s)
    )


SIZES: list[Any] = [(W, H), (W, H), (W, H), (2 * W, 2 * H), (W + 16, H)]
BAD_SIZES: list[Any] = [
    (0, H),
    (W, -1),
    (200, H),
    (W, 100),
    (1, 1),
    ("256", H),
    (None, H),
    (2**64, H),
]


@st.composite
def pipeline_cases(draw: st.DrawFn) -> tuple[dict[str, Any], list[set[str]]]:
    """A case and, per call, the set of its bad arguments (empty: the call must return)."""
    expect: list[set[str]] = []
    ctor: dict[str, Any] = {}
    w, h = W, H
    if draw(st.integers(0, 5)) == 0:
        bw, bh = draw(st.sampled_from(BAD_SIZES))
        ctor = {"image_width": bw, "image_height": bh}
        expect.append({"image_width", "image_height"})
        return {"kind": "pipeline", "ctor": ctor, "calls": []}, expect
    w, h = draw(st.sampled_from(SIZES))
    if (w, h) != (W, H):
        ctor = {"image_width": w, "image_height": h}
    if draw(st.booleans()):
        ctor["rig"] = RIG
    expect.append(set())
    calls: list[Any] = []
    frame = 0
    reset_done = False
    for _ in range(draw(st.integers(1, 6))):
        if not reset_done or draw(st.integers(0, 4)) == 0:
            left, right = draw(boxes(w, h)), draw(boxes(w, h))
            kw: dict[str, Any] = {}
            bad: set[str] = set()
            for side, b in (("left", left), ("right", right)):
                if not box_ok(b, w, h):
                    bad.add(side)
                if draw(st.booleans()):
                    d = draw(disparities(w))
                    kw[f"{side}_disparity_px"] = d
                    if not disparity_ok(d, w) or (b is None and d is not None):
                        bad.add(f"{side}_disparity_px")
            calls.append(("reset", (left, right), kw))
            expect.append(bad)
            if not bad:
                reset_done, frame = True, 0
            continue
        left, left_ok = draw(images(w, h, frame))
        right, right_ok = (
            (right_of(left), left_ok) if draw(st.integers(0, 3)) else draw(images(w, h, frame))
        )
        kw = {}
        bad = set()
        if not left_ok:
            bad.add("left")
        if not right_ok:
            bad.add("right")
        if draw(st.booleans()):
            kw["ego_shift_px"] = e = draw(ego_shifts())
            if not shift_ok(e):
                bad.add("ego_shift_px")
        if draw(st.booleans()):
            kw["ego_step_m"] = s = draw(ego_steps())
            if not step_ok(s):
                bad.add("ego_step_m")
        calls.append(("step", left, right, kw))
        expect.append(bad)
        if not bad:
            frame += 1
    return {"kind": "pipeline", "ctor": ctor, "calls": calls}, expect


@pytest.mark.slow
@SETTINGS
@given(pipeline_cases())
def test_pipeline_reset_and_step_return_or_name_the_bad_argument(
    worker: Worker, case_expect: tuple[dict[str, Any], list[set[str]]]
) -> None:
    case, expect = case_expect
    outcomes = worker.run(case)
    assert len(outcomes) == len(expect), (outcomes, case)
    calls = ["VisualPipeline()"] + [c[0] for c in case["calls"]]
    for i, (call, outcome, bad) in enumerate(zip(calls, outcomes, expect, strict=True)):
        judge(f"call {i} ({call})", outcome, bad, case)


# --------------------------------------------------------------------------------------------
# The matchers' configs
# --------------------------------------------------------------------------------------------

NASTY_INTS: list[Any] = [
    -(2**70),
    -(2**63),
    -1,
    0,
    1,
    2,
    3,
    15,
    16,
    17,
    24,
    32,
    64,
    96,
    121,
    129,
    257,
    10_000,
    2**31,
    2**63,
    2**70,
]
STEREO_INT = [
    "coarse_cols",
    "coarse_rows",
    "coarse_block",
    "coarse_search_w",
    "coarse_search_h",
    "fine_cols",
    "fine_rows",
    "fine_block",
    "fine_search_w",
    "fine_search_h",
    "lr_tolerance",
]
MOTION_INT = ["cols", "rows", "block", "search_w", "search_h"]
FLOAT_FIELDS = ["min_texture", "uniqueness"]
STEREO_FLOAT = ["low_texture_uniqueness"]
BOOL_FIELDS = ["parallel"]


def field_values(field: str) -> st.SearchStrategy[Any]:
    if field in FLOAT_FIELDS or field in STEREO_FLOAT:
        return st.one_of(floats_near(0.0, 1.0), st.sampled_from([3.0, 8.0, 0.95, *WRONG_TYPES]))
    if field in ("subpixel", "parallel"):
        return st.sampled_from([True, False, 0, 1, None, "yes"])
    if field == "kernel":
        return st.sampled_from(["auto", "scalar", "simd", "gpu", "", "AUTO", None, 3, b"auto"])
    return st.one_of(st.sampled_from(NASTY_INTS), st.sampled_from([1.5, "16", None, [16]]))


@st.composite
def config_cases(draw: st.DrawFn) -> dict[str, Any]:
    kind = draw(st.sampled_from(["stereo", "motion"]))
    fields = (
        [*STEREO_INT, *FLOAT_FIELDS, *STEREO_FLOAT, "subpixel", *BOOL_FIELDS, "kernel"]
        if kind == "stereo"
        else [*MOTION_INT, *FLOAT_FIELDS, *BOOL_FIELDS, "kernel"]
    )
    chosen = draw(st.lists(st.sampled_from(fields), max_size=3, unique=True))
    kwargs = {f: draw(field_values(f)) for f in chosen}
    assign = [
        (f, draw(field_values(f))) for f in draw(st.lists(st.sampled_from(fields), max_size=2))
    ]
    seed = draw(st.integers(0, 3))
    a = ("scene", H, W, seed, 100, 21, 0)
    b = right_of(a) if kind == "stereo" else ("scene", H, W, seed, 100, 21, 5)
    return {"kind": kind, "kwargs": kwargs, "assign": assign, "images": [a, b]}


@SETTINGS
@given(config_cases())
def test_configs_return_or_name_the_bad_field(worker: Worker, case: dict[str, Any]) -> None:
    """Construction, assignment and matching either work or raise VisionError naming a field
    that was given (or, when the levels do not fit the image, the image)."""
    outcomes = worker.run(case)
    given_fields = set(case["kwargs"])
    for i, (kind, message) in enumerate(outcomes):
        assert kind != "other", f"outcome {i}: not a VisionError: {message} in {case!r}"
        if kind == "vision":
            if i == 0:
                wanted = given_fields
            elif i <= len(case["assign"]):
                wanted = {case["assign"][i - 1][0]}
            else:  # the matcher or its match: a field, or the image it does not fit
                wanted = given_fields | {f for f, _ in case["assign"]} | {"left", "prev"}
            assert names(message, wanted), (
                f"outcome {i}: {message!r} names none of {sorted(wanted)}"
            )
