"""The control loop: frames → perception → policy (held until the state changes) → motors.

One step: read a frame, read the wheel odometry (the base's encoders, or the commanded speeds
of the last period on a base without them: said once at the start), perceive with it, ask the
policy when the state is new (the primitive is held until the state changes, as in training),
send the wheel speeds, check the bumpers, log. The loop holds ``rate_hz`` by sleeping out the
rest of each period (``pace=False`` runs as fast as frames come). Every way out goes through
one ``finally`` that stops the motors, so the stop is the last command sent whatever ended the
run; see :mod:`stereo_sketch.robot.safety`.
"""

from __future__ import annotations

import signal
import statistics
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from stereo_sketch.actions import STOP_ACTION, action_name
from stereo_sketch.robot.bases import MotorBase, SpeedMap
from stereo_sketch.robot.config import LoopSettings
from stereo_sketch.robot.frames import EndOfFrames, Frame, FrameError, FrameRecorder, FrameSource
from stereo_sketch.robot.logs import StepRecord, StepSink, state_name
from stereo_sketch.robot.odometry import Motion, commanded_travel
from stereo_sketch.robot.perception import Perceived, Perception, TargetSelection
from stereo_sketch.robot.policy import NoPolicyEntry, Policy
from stereo_sketch.robot.safety import (
    SERIAL_LIMIT_S,
    Bump,
    CameraFault,
    Fault,
    HoldLimit,
    Latched,
    LateFrame,
    SafeBase,
    SignalGuard,
    SignalStop,
    UnknownState,
    Watchdog,
)
from stereo_sketch.states import GOAL_ID

FIRST_FRAME_S = 5.0
"""How long the first frame may take (cameras start slowly); the motors are idle until then."""
NO_ODOMETRY = (
    "the base reports no wheel odometry: the vision carries a lost or hidden target by the "
    "commanded wheel speeds (wheel base {wheel_base:g} m, [speeds] wheel_base), so wheel slip "
    "is not seen"
)
"""What the run says once at its start when the base has no encoders."""
KEPT_RECORDS = 1000
"""How many of the last step records a run keeps in memory (about 1.4 KB each with the native
pipeline's timings); every step goes to the sinks (the JSONL log on disk) as it happens."""


@dataclass(slots=True)
class RunResult:
    """How a run ended.

    Attributes:
        reason: ``goal``, ``end_of_frames``, ``max_steps``, or a fault's code (``camera``,
            ``late_frame``, ``serial``, ``stalled``, ``unknown_state``, ``bump``,
            ``hold_limit``, ``signal``, ``error``).
        message: what to tell the user.
        exit_code: 0 for the normal ends, non-zero for a fault (128 + n for signal n).
        steps: loop steps completed.
        records: the last ``keep_records`` steps' records (the whole run is in the JSONL log).
        stop_sent: the final stop reached the base.
        elapsed_s: wall time from the first frame to the end.
    """

    reason: str
    message: str
    exit_code: int
    steps: int
    records: list[StepRecord] = field(default_factory=list)
    stop_sent: bool = True
    elapsed_s: float = 0.0

    @property
    def ok(self) -> bool:
        """True for a normal end."""
        return self.exit_code == 0

    @property
    def rate_hz(self) -> float:
        """Steps per second over the run (0 with fewer than two steps)."""
        if self.steps < 2 or self.elapsed_s <= 0:
            return 0.0
        return (self.steps - 1) / self.elapsed_s

    def stage_medians_ms(self) -> dict[str, float]:
        """The median time of every stage over the kept records (ms)."""
        stages: dict[str, list[float]] = {}
        for r in self.records:
            for k, v in r.timings_ms.items():
                stages.setdefault(k, []).append(v)
        return {k: statistics.median(v) for k, v in stages.items()}


class ControlLoop:
    """One run of the robot.

    Args:
        source: the frames.
        perception: the vision (reset with ``selection`` at the start).
        policy: the state → primitive map.
        base: the motors; wrapped in a :class:`SafeBase`.
        speeds: primitive → wheel speeds.
        settings: rate, watchdog limit, hold limit, step limit.
        selection: the target.
        sinks: step logs (JSONL, rerun, console).
        recorder: writes the frames used, for a later replay.
        pace: hold ``rate_hz``; False runs as fast as frames come (replays, benchmarks).
        watchdog: run the watchdog thread (tests of the loop alone may turn it off).
        serial_limit: the longest a base command or reply may take before the watchdog stops
            the motors as a serial fault (whatever the port's own timeout does).
        keep_records: how many of the last step records stay in memory.
        say: where the run's one-off notices go (the missing odometry), besides the sinks'
            events; None: the events only.
    """

    def __init__(
        self,
        source: FrameSource,
        perception: Perception,
        policy: Policy,
        base: MotorBase,
        speeds: SpeedMap,
        settings: LoopSettings,
        selection: TargetSelection,
        sinks: Sequence[StepSink] = (),
        recorder: FrameRecorder | None = None,
        pace: bool = True,
        watchdog: bool = True,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        serial_limit: float = SERIAL_LIMIT_S,
        keep_records: int = KEPT_RECORDS,
        say: Callable[[str], None] | None = None,
    ) -> None:
        self.source = source
        self.perception = perception
        self.policy = policy
        self.guard = SignalGuard()
        self.base = SafeBase(base, self.guard)
        self.speeds = speeds
        self.settings = settings
        self.selection = selection
        self.sinks = list(sinks)
        self.recorder = recorder
        self.pace = pace
        self.use_watchdog = watchdog
        self.clock, self.sleep = clock, sleep
        self.limit = settings.late_periods * settings.period
        self.serial_limit = serial_limit
        self.records: deque[StepRecord] = deque(maxlen=keep_records)
        self.steps_done = 0
        self._elapsed = 0.0
        self._watchdog: Watchdog | None = None
        self.say = say

    # ------------------------------------------------------------------ run
    def run(self) -> RunResult:
        """Run until the goal, the end of the frames, the step limit or a fault."""
        installed = self.guard.install()
        start = self.clock()
        watchdog = None
        if self.use_watchdog:
            watchdog = Watchdog(
                max(FIRST_FRAME_S, self.limit),
                self.base.stop,
                interrupt=self._interrupt if installed else None,
                clock=self.clock,
                serial_limit=self.serial_limit,
            )
        self._watchdog = watchdog
        try:
            self._event("start", f"target: {self.selection.describe()}")
            if not self.base.has_odometry:
                notice = NO_ODOMETRY.format(wheel_base=self.speeds.settings.wheel_base)
                self._event("odometry", notice)
                if self.say is not None:
                    self.say(notice)
            if watchdog is not None:
                watchdog.start()
            self._stage("reset")
            self.perception.reset(self.selection)
            self.policy.reset()
            result = self._steps(watchdog)
        except BaseException as exc:  # every way out stops the motors below
            result = self._fault(exc, watchdog)
        finally:
            self.guard.shutdown()
            if watchdog is not None:
                watchdog.cancel()
            stopped = self.base.stop()
            if installed:
                self.guard.restore()
        result.records = list(self.records)
        result.steps = self.steps_done
        result.stop_sent = stopped
        if not stopped:
            result.message += f" (the final stop could not be sent: {self.base.stop_error})"
            if result.exit_code == 0:
                result.exit_code = 1
        result.elapsed_s = (self.clock() - start) if not self.steps_done else self._elapsed
        self._event(result.reason, result.message)
        for sink in self.sinks:
            sink.close()
        if self.recorder is not None:
            self.recorder.close()
        return result

    @staticmethod
    def _interrupt() -> None:
        """Wake the main thread from a blocking wait with a real SIGINT (see the watchdog)."""
        main = threading.main_thread().ident
        if main is not None:
            signal.pthread_kill(main, signal.SIGINT)

    def _event(self, kind: str, message: str) -> None:
        for sink in self.sinks:
            try:
                sink.event(kind, message)
            except Exception:
                pass  # a failing log must not keep the motors running or hide the fault

    def _stage(self, name: str) -> None:
        """Tell the watchdog where the loop is, so that a trip names the real cause."""
        if self._watchdog is not None:
            self._watchdog.enter(name)

    def _fault(self, exc: BaseException, watchdog: Watchdog | None) -> RunResult:
        tripped = watchdog.tripped if watchdog is not None else None
        # What the watchdog's trip made the loop raise (its wake-up SIGINT, the latch, the
        # loop's own late-frame check) is the trip's fault; a fault the loop found itself
        # (the port's timeout, a bump) keeps its own, more precise, message.
        woken = (SignalStop, KeyboardInterrupt, Latched, LateFrame)
        if tripped is not None and (exc is tripped or isinstance(exc, woken)):
            exc = tripped
        if isinstance(exc, Fault):
            return RunResult(exc.reason, str(exc), exc.exit_code, 0)
        if isinstance(exc, KeyboardInterrupt):
            return RunResult("signal", "stopped by SIGINT", 130, 0)
        detail = "".join(traceback.format_exception_only(type(exc), exc)).strip()
        return RunResult("error", f"unexpected error, motors stopped: {detail}", 1, 0)

    # ------------------------------------------------------------------ steps
    def _decide(self, state: int, capped: bool) -> int:
        try:
            return self.policy.action(state, capped=capped)
        except NoPolicyEntry as exc:
            raise UnknownState(f"unknown state, motors stopped: {exc}") from None

    def _steps(self, watchdog: Watchdog | None) -> RunResult:
        s = self.settings
        held_state: int | None = None
        action = STOP_ACTION
        hold_since = decided_at = 0.0
        cap = self.policy.hold_cap_s
        last_frame_at: float | None = None
        last_frame_t: float | None = None
        commanded = (0.0, 0.0)
        first_at = 0.0
        next_due = 0.0
        self._elapsed = 0.0
        step = 0
        while True:
            self._stage("read")
            t0 = self.clock()
            try:
                frame = self.source.read()
            except EndOfFrames:
                return RunResult("end_of_frames", "the recording ended", 0, step)
            except FrameError as exc:
                raise CameraFault(f"camera failed: {exc}") from None
            t1 = self.clock()
            if watchdog is not None and watchdog.tripped is not None:
                raise watchdog.tripped
            if last_frame_at is not None and t1 - last_frame_at > self.limit:
                raise LateFrame(
                    f"frame late: {t1 - last_frame_at:.3f} s since the last one "
                    f"(limit {self.limit:.3f} s = {s.late_periods:g} loop periods); motors stopped"
                )
            if last_frame_at is None:
                first_at, next_due = t1, t0
                if watchdog is not None:
                    watchdog.limit = self.limit
            last_frame_at = t1
            if watchdog is not None:
                watchdog.kick()
            if self.recorder is not None:
                self._stage("record")
                self.recorder.write(frame)
            t_odo = self.clock()
            self._stage("odometry")
            motion, source = self._motion(frame.timestamp, last_frame_t, commanded)
            last_frame_t = frame.timestamp
            t2 = self.clock()
            self._stage("perceive")
            perceived = self.perception.step(frame.left, frame.right, motion)
            t3 = self.clock()
            self._stage("policy")
            state = perceived.state
            new_action = False
            goal = state == GOAL_ID
            if goal or state is None:
                action, held_state = STOP_ACTION, None
            elif state != held_state:
                action = self._decide(state, capped=False)
                held_state, hold_since, new_action = state, t3, True
                decided_at = frame.timestamp
            elif s.max_hold_s > 0 and t3 - hold_since > s.max_hold_s:
                raise HoldLimit(
                    f"no state change for {t3 - hold_since:.1f} s (limit {s.max_hold_s:g} s) "
                    f"in {state_name(state)}, holding {action_name(action)}"
                )
            elif cap is not None and frame.timestamp - decided_at >= cap:
                # The learner chose again in the same state when a hold reached its cap. On the
                # frames' clock: the simulator's or a replay's time, not the loop's wall clock.
                action = self._decide(state, capped=True)
                decided_at, new_action = frame.timestamp, True
            t4 = self.clock()
            left, right = self.speeds(action)
            commanded = (0.0, 0.0) if goal else self.speeds.body(action)
            if goal:
                self._stage("stop")
                self.base.stop()
            else:
                self._stage("drive")
                self.base.drive(left, right)
            self._stage("sense")
            bumped = not goal and self.base.bumped()
            t5 = self.clock()
            self._stage("log")
            timings = {
                "read": 1e3 * (t1 - t0),
                "record": 1e3 * (t_odo - t1),
                "odometry": 1e3 * (t2 - t_odo),
                "perceive": 1e3 * (t3 - t2),
                "policy": 1e3 * (t4 - t3),
                "command": 1e3 * (t5 - t4),
            }
            timings.update({"vision." + k: v for k, v in perceived.timings_ms.items()})
            record = StepRecord(
                step=step,
                frame=frame.index,
                frame_t=frame.timestamp,
                state=state,
                state_name=state_name(state),
                action=action,
                action_name=action_name(action),
                new_action=new_action,
                left=0.0 if goal else left,
                right=0.0 if goal else right,
                status=perceived.status,
                timings_ms=timings,
                odometry=None
                if motion is None
                else [motion.right_m, motion.forward_m, motion.turn_rad],
                odometry_source=source,
            )
            self._log(record, frame, perceived)
            self._elapsed = self.clock() - first_at
            step += 1
            self.steps_done = step
            if bumped:
                raise Bump("bump sensed: collision, motors stopped")
            if goal:
                return RunResult("goal", f"goal reached in {step} steps", 0, step)
            if s.max_steps and step >= s.max_steps:
                return RunResult("max_steps", f"step limit {s.max_steps} reached", 0, step)
            if self.pace:
                self._stage("pace")
                next_due += s.period
                wait = next_due - self.clock()
                if wait > 0:
                    self.sleep(wait)
                else:
                    next_due = self.clock()  # behind: do not burst to catch up

    def _motion(
        self, now: float, before: float | None, commanded: tuple[float, float]
    ) -> tuple[Motion | None, str]:
        """The robot's motion since the last frame and its source: the base's encoders, or
        the speeds commanded over the frame interval (on the frames' clock)."""
        if self.base.has_odometry:
            return self.base.motion(), "encoders"
        if before is None:
            return None, ""
        dt = max(0.0, now - before)
        wheel_base = self.speeds.settings.wheel_base
        return commanded_travel(commanded[0], commanded[1], dt, wheel_base), "commanded"

    def _log(self, record: StepRecord, frame: Frame, perceived: Perceived) -> None:
        t = self.clock()
        for sink in self.sinks:
            sink.write(record, frame, perceived)
        record.timings_ms["log"] = 1e3 * (self.clock() - t)
        record.timings_ms["total"] = sum(
            v for k, v in record.timings_ms.items() if not k.startswith("vision.")
        )
        self.records.append(record)
