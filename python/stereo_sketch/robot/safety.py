"""Safety: faults, a base wrapper whose last command is always a stop, a watchdog, signals.

- :class:`SafeBase` serialises every command through one lock (the watchdog thread and the loop
  both send), latches after a stop so nothing can drive again, and remembers what it sent.
- :class:`Watchdog` is a thread that stops the motors when the loop has not finished a step
  for ``limit`` seconds: a stalled camera blocks ``read()``, and only another thread can still
  act. It then interrupts the main thread so the run ends with the fault.
- :class:`SignalGuard` turns SIGINT/SIGTERM into :class:`SignalStop`, deferred while a command
  is being written so the stop is never spliced into half a packet.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

from stereo_sketch.robot.bases import BaseError, MotorBase


class Fault(RuntimeError):
    """A reason to stop the robot and exit non-zero; ``reason`` is a short code for the log."""

    reason = "fault"
    exit_code = 1


class CameraFault(Fault):
    """The frame source failed."""

    reason = "camera"


class LateFrame(Fault):
    """No frame within ``late_periods`` loop periods."""

    reason = "late_frame"


class SerialFault(Fault):
    """The base could not be written or read."""

    reason = "serial"


class UnknownState(Fault):
    """The policy has no entry for the state."""

    reason = "unknown_state"


class Bump(Fault):
    """The base sensed a collision."""

    reason = "bump"


class HoldLimit(Fault):
    """A primitive was held too long with no state change."""

    reason = "hold_limit"


class SignalStop(Fault):
    """SIGINT or SIGTERM; exits 128 + the signal number, as a shell expects."""

    reason = "signal"

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum
        self.exit_code = 128 + signum


class SignalGuard:
    """SIGINT/SIGTERM handlers for the run, restored on exit; only in the main thread."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self._critical = 0
        self._shutdown = False
        self.pending: int | None = None
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._critical or self._shutdown:
            self.pending = signum
            return
        raise SignalStop(signum)

    def install(self) -> bool:
        """Install the handlers; False (and nothing done) outside the main thread."""
        if threading.current_thread() is not threading.main_thread():
            return False
        for s in self.SIGNALS:
            self._old[s] = signal.signal(s, self._handle)
        return True

    def shutdown(self) -> None:
        """From now on signals are only recorded: the run is already stopping."""
        self._shutdown = True

    def restore(self) -> None:
        """Put the previous handlers back."""
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old.clear()

    @contextmanager
    def critical(self) -> Iterator[None]:
        """Defer signals to the end of the block."""
        self._critical += 1
        try:
            yield
        finally:
            self._critical -= 1
        if not self._critical and not self._shutdown and self.pending is not None:
            signum, self.pending = self.pending, None
            raise SignalStop(signum)


class SafeBase:
    """A :class:`MotorBase` that can be stopped from any thread and whose last word is a stop.

    After :meth:`stop` (by the loop at the end or by the watchdog) the base is latched and
    :meth:`drive` refuses, so a drive racing the watchdog's stop cannot follow it.
    ``sent`` keeps the commands attempted, in order, as (left, right) speeds.
    """

    def __init__(self, base: MotorBase, guard: SignalGuard | None = None) -> None:
        self.base = base
        self.guard = guard or SignalGuard()
        self._lock = threading.RLock()
        self.latched = False
        self.sent: list[tuple[float, float]] = []
        self.stop_error: str | None = None

    def drive(self, left: float, right: float) -> None:
        """Send a drive command unless latched; :class:`SerialFault` when it fails."""
        with self.guard.critical(), self._lock:
            if self.latched:
                raise Fault("motors were stopped by the watchdog")
            self.sent.append((left, right))
            try:
                self.base.drive(left, right)
            except BaseError as exc:
                raise SerialFault(str(exc)) from None

    def bumped(self) -> bool:
        """The base's bump sensors; :class:`SerialFault` when the query fails."""
        with self.guard.critical(), self._lock:
            try:
                return self.base.bumped()
            except BaseError as exc:
                raise SerialFault(str(exc)) from None

    def stop(self) -> bool:
        """Send the stop and latch; never raises. False when the stop could not be sent."""
        with self.guard.critical(), self._lock:
            self.latched = True
            self.sent.append((0.0, 0.0))
            try:
                self.base.stop()
            except Exception as exc:
                self.stop_error = str(exc)
                return False
            return True

    def close(self) -> None:
        """Stop (always the last command), then release the port."""
        with self.guard.critical(), self._lock:
            self.stop()
            try:
                self.base.close()
            except Exception as exc:
                self.stop_error = self.stop_error or str(exc)


class Watchdog(threading.Thread):
    """Stops the motors when :meth:`kick` has not been called for ``limit`` seconds.

    On a trip it calls ``on_trip`` (the base stop) from its own thread, records why in
    ``tripped``, then calls ``interrupt`` (the loop sends its main thread a real SIGINT, which
    wakes a blocking wait); the loop reads ``tripped`` to report the late frame rather than a
    signal. ``limit`` may be changed while it runs (the first frame gets longer).
    """

    def __init__(
        self,
        limit: float,
        on_trip: Callable[[], object],
        interrupt: Callable[[], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(name="stereo-sketch-watchdog", daemon=True)
        self.limit = limit
        self.on_trip = on_trip
        self.interrupt = interrupt
        self.clock = clock
        self._last = clock()
        self._done = threading.Event()
        self.tripped: str | None = None

    def kick(self) -> None:
        """The loop is alive."""
        self._last = self.clock()

    def run(self) -> None:
        while not self._done.wait(max(min(self.limit / 10.0, 0.05), 0.001)):
            silent = self.clock() - self._last
            if silent > self.limit:
                self.tripped = (
                    f"no frame for {silent:.3f} s (limit {self.limit:.3f} s); motors stopped"
                )
                self.on_trip()
                if self.interrupt is not None and not self._done.is_set():
                    self.interrupt()
                return

    def cancel(self) -> None:
        """End the thread (without tripping)."""
        self._done.set()
        if self.is_alive() and self is not threading.current_thread():
            self.join(timeout=1.0)
