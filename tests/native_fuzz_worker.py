"""The worker process of ``tests/test_native_fuzz.py``: runs one fuzz case at a time on the native
module and answers how each call ended.

A case is a plain, picklable description (a list of calls with their arguments, images given as
specs to build here), so the parent can kill this process when a call never returns (a native
loop that holds no interpreter lock cannot be interrupted from inside), report the case and
start a fresh worker.
"""

from __future__ import annotations

from functools import cache
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from numpy.typing import NDArray

import stereo_sketch._native as native
from tests.scenes import quantise, texture

Image = NDArray[np.uint8]

# How a call ended: ("ok", None), ("vision", message) or ("other", "Type: message").
Outcome = tuple[str, str | None]


@cache
def _layer(seed: int, height: int, width: int) -> Image:
    return quantise(texture(np.random.default_rng(seed), height, width))


def scene(height: int, width: int, seed: int, box_x: int, disparity: int, pan: int) -> Image:
    """One image of a stereo scene: a far textured wall (disparity 8) with a near textured box
    (columns ``box_x .. box_x + 64`` of the left image, rows 70..190 scaled to the height) at
    ``disparity``, all shifted right by ``pan``; a negative ``seed`` asks for the right image
    of seed ``-seed - 1``."""
    right = seed < 0
    seed = -seed - 1 if right else seed
    wall = _layer(seed, height, width + 2 * 512)
    box = _layer(seed + 1000, height, width + 2 * 512)
    xs = np.arange(width) - pan + 512
    shift = 1 if right else 0
    out = wall[:, np.clip(xs + shift * 8, 0, wall.shape[1] - 1)]
    cols = xs + shift * disparity
    in_box = (cols - 512 >= box_x) & (cols - 512 < box_x + 64)
    y0, y1 = 70 * height // 240, 190 * height // 240
    patch = box[y0:y1, np.clip(cols, 0, box.shape[1] - 1)]
    out[y0:y1] = np.where(in_box[None, :], patch, out[y0:y1])
    return np.ascontiguousarray(out)


def build(spec: Any) -> Any:
    """An argument from its spec: ``("scene", h, w, seed, box_x, d, pan)``, ``("zeros", shape,
    dtype)``, ``("strided", h, w)``, ``("value", v)`` (anything else, as is)."""
    kind = spec[0]
    if kind == "scene":
        return scene(*spec[1:])
    if kind == "zeros":
        return np.zeros(spec[1], dtype=spec[2])
    if kind == "flat":
        return np.full(spec[1], spec[2], dtype=np.uint8)
    if kind == "strided":
        return np.zeros((spec[1], 2 * spec[2]), np.uint8)[:, ::2]
    if kind == "value":
        return spec[1]
    raise ValueError(f"unknown spec {spec!r}")


def _call(fn: Any, *args: Any, **kwargs: Any) -> tuple[Outcome, Any]:
    try:
        return ("ok", None), fn(*args, **kwargs)
    except native.VisionError as e:
        return ("vision", str(e)), None
    except Exception as e:  # the parent judges every other kind
        return ("other", f"{type(e).__name__}: {e}"), None


def run(case: dict[str, Any]) -> list[Outcome]:
    """Runs a case's calls in order; one outcome per call."""
    out: list[Outcome] = []
    if case["kind"] == "pipeline":
        res, p = _call(native.VisualPipeline, **case["ctor"])
        out.append(res)
        if p is None:
            return out
        for call in case["calls"]:
            if call[0] == "reset":
                res, _ = _call(p.reset, *call[1], **call[2])
            else:
                left, right = build(call[1]), build(call[2])
                res, _ = _call(p.step, left, right, **call[3])
            out.append(res)
        return out
    ctor = native.StereoConfig if case["kind"] == "stereo" else native.MotionConfig
    res, cfg = _call(ctor, **case["kwargs"])
    out.append(res)
    if cfg is None:
        return out
    for field, value in case["assign"]:
        res, _ = _call(setattr, cfg, field, value)
        out.append(res)
    a, b = build(case["images"][0]), build(case["images"][1])
    if case["kind"] == "stereo":
        res, m = _call(native.StereoMatcher, cfg)
        out.append(res)
        if m is not None:
            out.append(_call(m.match_both, a, b)[0])
    else:
        res, m = _call(native.MotionMatcher, cfg)
        out.append(res)
        if m is not None:
            out.append(_call(m.match, a, b)[0])
    return out


def serve(conn: Connection) -> None:
    """Answers cases until the parent closes the pipe."""
    while True:
        try:
            case = conn.recv()
        except EOFError:
            return
        conn.send(run(case))
