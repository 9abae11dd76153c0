"""The control loop with doubles and fake hardware: the hold rule, the goal, and every fault
of the watchdog, each ending with the stop as the last command."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from stereo_sketch.robot.bases import CREATE2_STOP, Create2Base, DryRunBase, SpeedMap, open_port
from stereo_sketch.robot.config import LoopSettings, SpeedSettings
from stereo_sketch.robot.logs import JsonlLog, RerunLog, read_jsonl
from stereo_sketch.robot.loop import ControlLoop
from stereo_sketch.robot.perception import TargetSelection
from stereo_sketch.robot.policy import NoPolicyEntry, PolicyFilePolicy, TablePolicy
from stereo_sketch.states import GOAL_ID
from tests.robot_fakes import FakeCreate2, ListSource, ScriptedPerception, write_table_policy

SPEEDS = SpeedMap(SpeedSettings(wheel_speed=0.3, max_speed=0.5))
FF, FB, SS = 0, 2, 4


def make_loop(
    perception: ScriptedPerception,
    source: ListSource,
    base: object | None = None,
    policy: object | None = None,
    **settings: float,
) -> ControlLoop:
    # A generous late-frame limit (1 s) unless a test is about lateness: a loaded machine
    # must not trip the watchdog in tests of something else.
    defaults = {"rate_hz": 20.0, "late_periods": 20.0}
    loop_settings = LoopSettings(**{**defaults, **settings})  # type: ignore[arg-type]
    return ControlLoop(
        source,
        perception,
        policy or TablePolicy({10: FF, 11: FB, 12: FF}),  # type: ignore[arg-type]
        base or DryRunBase(),  # type: ignore[arg-type]
        SPEEDS,
        loop_settings,
        TargetSelection(box=(96, 60, 176, 180)),
        pace=False,
    )


@pytest.fixture
def create2() -> Iterator[FakeCreate2]:
    fake = FakeCreate2()
    yield fake
    fake.close()


def assert_stopped_last(fake: FakeCreate2) -> None:
    """The last bytes the fake robot received are Drive Direct 0 0, decoded without error.

    Call after the base is closed (nothing more is sent); the fake's thread reads the pty
    asynchronously, so wait for the bytes rather than for a fixed time.
    """
    end = time.monotonic() + 5.0
    while not bytes(fake.raw).endswith(CREATE2_STOP) and time.monotonic() < end:
        time.sleep(0.002)
    assert bytes(fake.raw).endswith(CREATE2_STOP)
    assert fake.last_motion_command() == ("drive_direct", 0, 0)
    assert fake.errors == []


def test_primitive_is_held_until_the_state_changes() -> None:
    class CountingPolicy(TablePolicy):
        calls: list[int]

        def action(self, state: int, capped: bool = False) -> int:
            self.calls.append(state)
            return super().action(state, capped)

    policy = CountingPolicy({10: FF, 11: FB, 12: FF})
    policy.calls = []
    perception = ScriptedPerception([10, 10, 10, 11, 11, None, 11, 12, 12])
    base = DryRunBase()
    result = make_loop(perception, ListSource(9), base, policy).run()
    assert result.reason == "end_of_frames" and result.exit_code == 0
    assert policy.calls == [10, 11, 11, 12]  # asked again after a step with no state
    assert [r.action for r in result.records] == [FF, FF, FF, FB, FB, SS, FB, FF, FF]
    assert [r.new_action for r in result.records][:4] == [True, False, False, True]
    assert base.commands[-1] == (0.0, 0.0)
    assert base.commands[3] == (0.3, -0.3)
    assert perception.selection == TargetSelection(box=(96, 60, 176, 180))


def test_goal_stops_and_exits_zero(create2: FakeCreate2, tmp_path: Path) -> None:
    base = Create2Base(open_port(create2.path, 115200, 1.0), cap=0.5)
    loop = make_loop(ScriptedPerception([10, 10, 12, GOAL_ID, 10]), ListSource(10), base)
    loop.sinks.append(JsonlLog(tmp_path / "run.jsonl"))
    result = loop.run()
    base.close()
    assert result.reason == "goal" and result.exit_code == 0 and result.steps == 4
    assert_stopped_last(create2)
    steps, events = read_jsonl(tmp_path / "run.jsonl")
    assert [s["state"] for s in steps] == [10, 10, 12, GOAL_ID]
    assert [s["action_name"] for s in steps] == ["FF", "FF", "FF", "SS"]
    assert steps[0]["state_name"] == "(NO,L,F) (LO,L,M)"
    assert {"read", "perceive", "policy", "command", "vision.fake"} <= set(steps[0]["timings_ms"])
    assert events[-1] == {"event": "goal", "message": "goal reached in 4 steps"}


def test_unknown_state_stops_with_a_clear_message() -> None:
    base = DryRunBase()
    result = make_loop(ScriptedPerception([10, 10, 999]), ListSource(5), base).run()
    assert result.reason == "unknown_state" and result.exit_code == 1
    assert "no entry for state 999" in result.message
    assert base.commands[-1] == (0.0, 0.0) and len(base.commands) == 3


def test_camera_returning_no_frame_stops(create2: FakeCreate2) -> None:
    base = Create2Base(open_port(create2.path, 115200, 1.0), cap=0.5)
    source = ListSource(3)
    source.frames.insert(2, None)
    result = make_loop(ScriptedPerception([10]), source, base).run()
    base.close()
    assert result.reason == "camera" and result.exit_code == 1
    assert "camera failed: camera 0 returned no frame" in result.message
    assert_stopped_last(create2)
    assert create2.drive_commands() == [("drive_direct", 300, 300)] * 2 + [("drive_direct", 0, 0)]


def test_stalled_frames_trip_the_watchdog(create2: FakeCreate2) -> None:
    """The source blocks for good after 3 frames: only the watchdog thread can act."""
    base = Create2Base(open_port(create2.path, 115200, 1.0), cap=0.5)
    never = threading.Event()

    def block(i: int) -> None:
        if i == 3:
            never.wait()

    # rate 40 Hz, 3 periods: the watchdog stops the motors 75 ms after the last frame.
    loop = make_loop(
        ScriptedPerception([11]), ListSource(10, on_read=block), base, rate_hz=40, late_periods=3
    )
    result = loop.run()
    base.close()
    assert result.reason == "late_frame" and result.exit_code == 1
    assert "no frame for" in result.message and "limit 0.075 s" in result.message
    assert_stopped_last(create2)
    assert create2.drive_commands()[0] == ("drive_direct", -300, 300)  # FB


def test_late_frame_seen_by_the_loop_itself() -> None:
    now = [0.0]

    def late(i: int) -> None:
        now[0] += 0.04 if i < 4 else 0.2  # the 5th frame comes 4 periods late

    loop = make_loop(ScriptedPerception([10]), ListSource(10, on_read=late), late_periods=3)
    loop.clock = lambda: now[0]
    loop.use_watchdog = False
    result = loop.run()
    assert result.reason == "late_frame" and result.steps == 4
    assert "0.200 s since the last one (limit 0.150 s = 3 loop periods)" in result.message


def test_serial_device_vanishing_mid_run() -> None:
    fake = FakeCreate2(vanish_after=3)

    def device_keeps_up(frame: int) -> None:
        # The device unplugs after decoding its 3rd drive, but it decodes what it reads in
        # chunks: without waiting, the loop can write all 200 frames' drives into the pty
        # before the device has read the first, and nothing ever fails. So each frame waits
        # until the device has decoded the drives sent so far (or is gone).
        deadline = time.monotonic() + 0.5
        while fake.drives < frame and not fake.vanished and time.monotonic() < deadline:
            time.sleep(0.001)

    try:
        base = Create2Base(open_port(fake.path, 115200, 0.5), cap=0.5, bump_check=False)
        source = ListSource(200, on_read=device_keeps_up)
        loop = make_loop(ScriptedPerception([10]), source, base)
        result = loop.run()
        base.close()
    finally:
        fake.close()
    assert fake.vanished and fake.errors == []
    assert result.reason == "serial" and result.exit_code == 1, result.message
    assert "serial write failed" in result.message
    assert not result.stop_sent and "the final stop could not be sent" in result.message
    assert loop.base.sent[-1] == (0.0, 0.0)  # the stop was the last thing tried


def test_bump_stops_the_robot(create2: FakeCreate2) -> None:
    create2.bump_after = 2
    base = Create2Base(open_port(create2.path, 115200, 1.0), cap=0.5)
    result = make_loop(ScriptedPerception([10]), ListSource(10), base).run()
    base.close()
    assert result.reason == "bump" and result.exit_code == 1 and result.steps == 2
    assert_stopped_last(create2)


def test_exception_anywhere_stops() -> None:
    base = DryRunBase()
    result = make_loop(ScriptedPerception([10], fail_at=2), ListSource(5), base).run()
    assert result.reason == "error" and result.exit_code == 1
    assert "ZeroDivisionError: perception blew up" in result.message
    assert list(base.commands) == [(0.3, 0.3), (0.3, 0.3), (0.0, 0.0)]


def test_hold_limit() -> None:
    now = [0.0]

    def tick(i: int) -> None:
        now[0] += 0.05

    loop = make_loop(ScriptedPerception([10]), ListSource(100, on_read=tick), max_hold_s=1.0)
    loop.clock = lambda: now[0]
    result = loop.run()
    assert result.reason == "hold_limit"
    assert "no state change for 1.0" in result.message and "holding FF" in result.message


def test_a_hold_reaching_the_policys_cap_asks_again_and_the_hold_limit_still_counts() -> None:
    """As the learner chose again when a hold reached its cap: asked with ``capped`` after
    every ``hold_cap_s`` (0.5 s) in the same state; the 1.2 s hold limit counts from the last
    state change, not from the last decision."""
    now = [0.0]
    asked: list[tuple[int, bool]] = []

    class CappedPolicy(TablePolicy):
        def action(self, state: int, capped: bool = False) -> int:
            asked.append((state, capped))
            return FB if capped else FF

    def tick(i: int) -> None:
        now[0] += 0.05

    policy = CappedPolicy({}, default=FF, hold_cap_s=0.5)
    loop = make_loop(
        ScriptedPerception([10]), ListSource(100, on_read=tick), policy=policy, max_hold_s=1.2
    )
    loop.clock = lambda: now[0]
    result = loop.run()
    assert asked == [(10, False), (10, True), (10, True)]
    assert result.reason == "hold_limit" and "holding FB" in result.message
    assert [r.new_action for r in result.records].count(True) == 3
    with pytest.raises(ValueError, match="hold_cap_s"):
        TablePolicy({}, hold_cap_s=0.0)


def test_the_hold_cap_runs_on_the_frames_clock() -> None:
    """Unpaced (a replay, the simulator) the loop's own clock hardly moves; the cap counts the
    frames' time (0.05 s apart here), as the simulator's primitives do."""
    asked: list[bool] = []

    class CappedPolicy(TablePolicy):
        def action(self, state: int, capped: bool = False) -> int:
            asked.append(capped)
            return FF

    policy = CappedPolicy({}, default=FF, hold_cap_s=0.5)
    loop = make_loop(ScriptedPerception([10]), ListSource(40), policy=policy, max_hold_s=0)
    loop.clock = lambda: 0.0
    result = loop.run()
    assert result.reason == "end_of_frames"
    assert asked == [False, True, True, True]  # frames 0, 10, 20, 30
    assert [r.step for r in result.records if r.new_action] == [0, 10, 20, 30]


def test_pacing_holds_the_rate() -> None:
    now = [0.0]
    sleeps: list[float] = []

    def sleep(s: float) -> None:
        sleeps.append(s)
        now[0] += s

    def work(i: int) -> None:
        now[0] += 0.01  # 10 ms per frame read

    loop = make_loop(ScriptedPerception([10]), ListSource(6, on_read=work))
    loop.pace, loop.clock, loop.sleep = True, (lambda: now[0]), sleep
    loop.use_watchdog = False
    result = loop.run()
    assert sleeps == pytest.approx([0.04] * 6)  # 50 ms periods, the last before the end
    assert result.rate_hz == pytest.approx(20.0)


def test_policy_file_adapter(tmp_path: Path) -> None:
    path = write_table_policy(tmp_path / "p.npz", lambda s: FB if s % 2 else None)
    policy = PolicyFilePolicy.load(path)
    assert policy.action(11) == FB
    with pytest.raises(NoPolicyEntry, match="never visited"):
        policy.action(10)
    with pytest.raises(NoPolicyEntry, match="no row"):
        policy.action(5000)
    (tmp_path / "junk.npz").write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="not a policy file"):
        PolicyFilePolicy.load(tmp_path / "junk.npz")


def test_policy_file_adapter_plays_the_file_as_evaluate_does(tmp_path: Path) -> None:
    """A file that says ``cycle_repeats = 2``: a spin back and forth between two states that has
    run twice is left by the next-best action, and a new run starts with no history."""
    from stereo_sketch.learn.policy_file import read_policy, write_policy

    path = write_table_policy(tmp_path / "p.npz", lambda s: FB if s in (11, 13) else None)
    file = read_policy(path)
    file.config["cycle_repeats"] = 2
    write_policy(path, file)
    policy = PolicyFilePolicy.load(path)
    assert [policy.action(s) for s in (11, 13, 11, 13)] == [FB] * 4
    assert policy.action(11) != FB  # the cycle's third start: the way out
    policy.reset()
    assert policy.action(11) == FB


def test_policy_file_with_a_hidden_state_memory(tmp_path: Path) -> None:
    """State 20 entered from 10 has its own row (memory), from anywhere else the plain row."""
    import numpy as np

    from stereo_sketch.learn.memory import MemoryAugmentedStates
    from stereo_sketch.learn.policy_file import PolicyFile, stereo_state_space, write_policy
    from stereo_sketch.states import N_STATES

    memory = MemoryAugmentedStates(N_STATES, {20: [10]})
    q = np.zeros((memory.n_augmented, 9))
    visits = np.ones_like(q, dtype=np.int64)
    q[10, FF] = q[11, FF] = 1.0
    q[20, SS] = 1.0
    q[memory.augment(20, 10), FB] = 1.0
    write_policy(tmp_path / "m.npz", PolicyFile(q, visits, stereo_state_space(), 9, memory))
    policy = PolicyFilePolicy.load(tmp_path / "m.npz")
    assert policy.hold_cap_s == pytest.approx(7.5)  # HOLD_CAP, 75 primitives of 0.1 s
    assert [policy.action(s) for s in (10, 20)] == [FF, FB]
    policy.reset()
    assert [policy.action(s) for s in (11, 20)] == [FF, SS]
    # Without cap_renews_context a capped hold keeps the context: still entered from 11.
    assert policy.action(20, capped=True) == SS


def test_policy_file_whose_memory_a_capped_hold_renews(tmp_path: Path) -> None:
    """State 20 after a capped hold in 20 (its own context) has a row of its own: the
    second decision of a blind drive differs from the first."""
    import numpy as np

    from stereo_sketch.learn.memory import MemoryAugmentedStates
    from stereo_sketch.learn.policy_file import PolicyFile, stereo_state_space, write_policy
    from stereo_sketch.states import N_STATES

    memory = MemoryAugmentedStates(N_STATES, {20: [10, 20]})
    q = np.zeros((memory.n_augmented, 9))
    visits = np.ones_like(q, dtype=np.int64)
    q[10, FF] = 1.0
    q[memory.augment(20, 10), FF] = 1.0
    q[memory.augment(20, 20), FB] = 1.0
    config = {"max_repeats": 30, "memory_q": {"cap_renews_context": True}}
    file = PolicyFile(q, visits, stereo_state_space(), 9, memory, config=config)
    write_policy(tmp_path / "c.npz", file)
    policy = PolicyFilePolicy.load(tmp_path / "c.npz")
    assert policy.hold_cap_s == pytest.approx(3.0)
    assert [policy.action(10), policy.action(20)] == [FF, FF]
    assert policy.action(20, capped=True) == FB
    assert policy.action(20, capped=True) == FB


def test_rerun_recording_is_written(tmp_path: Path) -> None:
    import numpy as np

    from stereo_sketch.robot.frames import Frame
    from stereo_sketch.robot.logs import StepRecord
    from stereo_sketch.robot.perception import Perceived

    log = RerunLog(str(tmp_path / "run.rrd"))
    img = np.zeros((240, 256), dtype=np.uint8)
    record = StepRecord(0, 0, 0.0, 10, "x", FF, "FF", True, 0.3, 0.3, "ok", {})
    disparity = np.full((10, 16), np.nan, dtype=np.float32)
    perceived = Perceived(10, "ok", {}, disparity, (96.0, 60.0, 176.0, 180.0))
    log.write(record, Frame(img, img, 0.0, 0), perceived)
    log.event("goal", "done")
    log.close()
    assert (tmp_path / "run.rrd").stat().st_size > 1000


@pytest.mark.slow
def test_a_long_run_keeps_its_memory_flat_and_streams_every_step_to_disk(tmp_path: Path) -> None:
    """4,000 steps: the run keeps its last 1,000 records (each step used to stay in memory,
    about 1.4 KB with the native pipeline's timings, 100 MB an hour at 20 Hz) and the JSONL
    log on disk has all 4,000. Traced memory from step 1,500 to the end stays flat."""
    import gc
    import tracemalloc

    import numpy as np

    from stereo_sketch.robot.frames import EndOfFrames, Frame
    from stereo_sketch.robot.loop import KEPT_RECORDS

    n = 4000
    blank = np.zeros((240, 256), dtype=np.uint8)
    memory: dict[int, int] = {}

    class Generated:
        """Frames made on demand, so the source itself holds nothing."""

        def __init__(self) -> None:
            self.i = 0

        def read(self) -> Frame:
            if self.i in (1500, n - 1):
                gc.collect()  # live memory only: garbage awaiting a collection is not growth
                memory[self.i] = tracemalloc.get_traced_memory()[0]
            if self.i >= n:
                raise EndOfFrames
            self.i += 1
            return Frame(blank, blank, 0.05 * self.i, self.i - 1)

        def close(self) -> None:
            pass

    # No hold limit: the steps take real time (slower under tracemalloc on a loaded machine).
    loop = make_loop(ScriptedPerception([10, 11]), ListSource(0), DryRunBase(), max_hold_s=0)
    loop.source = Generated()
    loop.sinks.append(JsonlLog(tmp_path / "run.jsonl"))
    tracemalloc.start()
    try:
        result = loop.run()
    finally:
        tracemalloc.stop()
    assert result.reason == "end_of_frames" and result.steps == n
    assert len(result.records) == len(loop.records) == KEPT_RECORDS
    assert result.records[-1].step == n - 1
    assert len(loop.base.sent) <= 1000 and len(loop.base.base.commands) <= 1000  # type: ignore[attr-defined]
    steps, events = read_jsonl(tmp_path / "run.jsonl")
    assert [s["step"] for s in steps] == list(range(n)) and events[-1]["event"] == "end_of_frames"
    growth = memory[n - 1] - memory[1500]
    assert growth < 100_000, f"{growth} bytes over {n - 1 - 1500} steps"


def test_the_watchdog_names_the_stage_the_loop_is_stuck_in() -> None:
    """On a fake clock: the frame limit in a camera stage is a late frame, in a base stage a
    serial fault, elsewhere a stall; a base stage also has its own, shorter, limit."""
    from stereo_sketch.robot.safety import LateFrame, SerialFault, Stalled, Watchdog

    now = [0.0]
    dog = Watchdog(0.15, lambda: None, clock=lambda: now[0], serial_limit=0.1)
    dog.kick()
    for stage, kind in (("read", LateFrame), ("pace", LateFrame), ("perceive", Stalled)):
        dog.enter(stage)
        assert dog.overdue(0.149) is None
        assert isinstance(dog.overdue(0.151), kind), stage
    assert "stuck in 'perceive' for 0.151 s" in str(dog.overdue(0.151))
    now[0] = 0.05
    dog.enter("sense")  # the base's reply, entered 50 ms after the frame
    assert dog.overdue(0.149) is None
    fault = dog.overdue(0.151)  # 0.101 s in the stage: its own limit first
    assert isinstance(fault, SerialFault)
    assert "has not answered for 0.101 s (waiting for the base's reply; limit 0.100 s)" in str(
        fault
    )
    dog.serial_limit = 1.0  # now the frame limit comes first, and it is still the base
    assert isinstance(dog.overdue(0.151), SerialFault)


def test_a_signal_is_never_deferred_to_another_threads_critical_block() -> None:
    """The watchdog's stop runs in its own thread; a SIGINT meanwhile must still reach the
    main thread at once (it used to be deferred, then raised in the watchdog's thread)."""
    import os
    import signal

    from stereo_sketch.robot.safety import SignalGuard, SignalStop

    guard = SignalGuard()
    assert guard.install()
    inside, release = threading.Event(), threading.Event()
    errors: list[BaseException] = []

    def worker() -> None:
        try:
            with guard.critical():
                inside.set()
                release.wait(2.0)
        except BaseException as exc:
            errors.append(exc)

    t = threading.Thread(target=worker)
    t.start()
    try:
        assert inside.wait(2.0)
        with pytest.raises(SignalStop):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(2.0)
    finally:
        release.set()
        t.join()
        guard.restore()
    assert errors == []
