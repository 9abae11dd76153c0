"""A progress line on stderr and the learning-curve PNG (Pillow only; no plotting dependency)."""

from __future__ import annotations

import io
import sys
import time
from collections.abc import Sequence
from typing import TextIO

import numpy as np
from PIL import Image, ImageDraw

from stereo_sketch.learn.qlearner import EpisodeStats


class ProgressLine:
    """Rewrites one stderr line at most every ``interval`` seconds: episodes, running success
    and collision rates over the last ``window`` episodes, exploration, elapsed time.

    On a non-terminal stream it prints a new line each time instead of rewriting (by default
    every 10 s rather than every second).
    """

    def __init__(
        self,
        label: str,
        total: int | None,
        window: int = 200,
        interval: float | None = None,
        stream: TextIO | None = None,
    ) -> None:
        self.label = label
        self.total = total
        self.window = window
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()
        self._last = 0.0
        self._recent: list[EpisodeStats] = []
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        # A log file gets a line every 10 s, a terminal a fresh one every second.
        self.interval = interval if interval is not None else (1.0 if self._tty else 10.0)

    def __call__(self, stats: EpisodeStats, done: int) -> None:
        """Account for one episode; ``done`` is the count so far in this phase."""
        self._recent.append(stats)
        del self._recent[: -self.window]
        now = time.perf_counter()
        if now - self._last >= self.interval or (self.total is not None and done >= self.total):
            self._last = now
            self._write(done, now)

    def _write(self, done: int, now: float) -> None:
        n = len(self._recent)
        succ = sum(s.success for s in self._recent) / max(n, 1)
        coll = sum(s.collision for s in self._recent) / max(n, 1)
        total = f"/{self.total}" if self.total is not None else ""
        explore = self._recent[-1].exploration if self._recent else 0.0
        text = (
            f"{self.label}: episode {done}{total}  success {succ:5.1%}  collisions {coll:5.1%} "
            f"(last {n})  explore {explore:.3f}  {now - self.start:6.1f} s"
        )
        if self._tty:
            self.stream.write("\r" + text + "\x1b[K")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        """End the line."""
        if self._tty:
            self.stream.write("\n")
            self.stream.flush()


def running_mean(values: Sequence[float], window: int) -> np.ndarray:
    """The trailing mean over up to ``window`` values at every index."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        return v
    c = np.concatenate([[0.0], np.cumsum(v)])
    idx = np.arange(1, v.size + 1)
    lo = np.maximum(idx - window, 0)
    out: np.ndarray = (c[idx] - c[lo]) / (idx - lo)
    return out


def learning_curve_png(
    history: Sequence[EpisodeStats],
    window: int = 200,
    marks: Sequence[tuple[int, str]] = (),
    size: tuple[int, int] = (720, 360),
) -> bytes:
    """Running success and collision rates against the episode, as PNG bytes.

    ``marks`` draws labelled vertical lines (phase boundaries such as "memory").
    """
    w, h = size
    left, right, top, bottom = 50, 20, 30, 40
    img = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(img)
    pw, ph = w - left - right, h - top - bottom
    draw.rectangle([left, top, left + pw, top + ph], outline="black")
    n = max(len(history), 1)
    for frac in (0.25, 0.5, 0.75, 1.0):
        y = top + ph * (1 - frac)
        draw.line([(left, y), (left + pw, y)], fill="#dddddd")
        draw.text((8, y - 6), f"{frac:.2f}", fill="black")
    draw.text((left, 8), f"running rates over {window} episodes", fill="black")
    draw.text((left + pw - 90, h - 20), f"episode {len(history)}", fill="black")
    series = [
        ("success", [float(s.success) for s in history], "#1f77b4"),
        ("collision", [float(s.collision) for s in history], "#d62728"),
    ]
    for k, (name, values, colour) in enumerate(series):
        curve = running_mean(values, window)
        if curve.size > 1:
            xs = left + pw * np.arange(curve.size) / (n - 1 if n > 1 else 1)
            ys = top + ph * (1 - curve)
            draw.line(list(zip(xs.tolist(), ys.tolist(), strict=True)), fill=colour, width=2)
        draw.text((left + 10 + 90 * k, top + 6), name, fill=colour)
    for episode, label in marks:
        x = left + pw * episode / (n - 1 if n > 1 else 1)
        draw.line([(x, top), (x, top + ph)], fill="#2ca02c")
        draw.text((x + 3, top + ph - 14), label, fill="#2ca02c")
    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()
