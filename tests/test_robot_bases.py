"""Motor bases: the Create 2 Open Interface on a fake pty robot, the ASCII firmware, URLs,
speed mapping and the hard cap."""

from __future__ import annotations

import struct
from collections.abc import Iterator
from pathlib import Path

import pytest

from stereo_sketch.actions import N_ACTIONS, action_name
from stereo_sketch.robot.bases import (
    CREATE2_STOP,
    AsciiBase,
    BaseError,
    Create2Base,
    SpeedMap,
    drive_direct,
    open_base,
    open_port,
)
from stereo_sketch.robot.config import BaseSettings, SpeedSettings
from tests.robot_fakes import FakeArduino, FakeCreate2


@pytest.fixture
def create2() -> Iterator[FakeCreate2]:
    fake = FakeCreate2()
    yield fake
    fake.close()


def wait_for(predicate: object, timeout: float = 2.0) -> None:
    """Poll until the fake's thread has decoded what was sent (no fixed sleeps)."""
    import time

    end = time.monotonic() + timeout
    while not predicate():  # type: ignore[operator]
        if time.monotonic() > end:
            raise AssertionError("the fake device did not see the bytes in time")
        time.sleep(0.002)


def test_speed_map_follows_the_primitives_and_the_cap() -> None:
    speeds = SpeedMap(SpeedSettings(wheel_speed=0.3, max_speed=0.5))
    assert speeds(0) == (0.3, 0.3)
    assert speeds(4) == (0.0, 0.0)
    assert speeds(8) == (-0.3, -0.3)
    assert speeds(2) == (0.3, -0.3)  # FB: spin right
    assert speeds(6) == (-0.3, 0.3)
    inverted = SpeedMap(SpeedSettings(invert_left=True))
    assert inverted(0) == (-0.3, 0.3)
    for wheel_speed in (0.05, 0.3, 0.5):
        capped = SpeedMap(SpeedSettings(wheel_speed=wheel_speed, max_speed=0.5))
        for a in range(N_ACTIONS):
            left, right = capped(a)
            assert abs(left) <= 0.5 and abs(right) <= 0.5, action_name(a)


def test_drive_direct_is_right_first_big_endian_and_clamped() -> None:
    assert drive_direct(100, -200) == bytes([145]) + struct.pack(">hh", -200, 100)
    assert drive_direct(-300, 300) == bytes([145, 0x01, 0x2C, 0xFE, 0xD4])
    assert drive_direct(9000, -9000) == bytes([145]) + struct.pack(">hh", -500, 500)
    assert CREATE2_STOP == bytes([145, 0, 0, 0, 0])


def test_create2_on_loop_url_sends_start_safe_then_drive_direct() -> None:
    port = open_port("loop://", 115200, 0.2)
    base = Create2Base(port, cap=0.5, bump_check=False)
    assert port.read(2) == bytes([128, 131])
    base.drive(0.3, -0.25)
    assert port.read(5) == bytes([145]) + struct.pack(">hh", -250, 300)
    base.drive(2.0, -2.0)  # beyond the cap: 500 mm/s at most
    assert port.read(5) == bytes([145]) + struct.pack(">hh", -500, 500)
    base.stop()
    assert port.read(5) == CREATE2_STOP
    base.close()


def test_create2_fake_robot_decodes_every_byte(create2: FakeCreate2) -> None:
    base = open_base(BaseSettings(kind="create2", port=create2.path), SpeedSettings(max_speed=0.4))
    for a in range(N_ACTIONS):
        base.drive(*SpeedMap(SpeedSettings(wheel_speed=0.3, max_speed=0.4))(a))
        assert base.bumped() is False
    base.drive(1.0, 1.0)  # the base clamps to its own cap too
    base.stop()
    wait_for(lambda: create2.last_motion_command() == ("drive_direct", 0, 0))
    base.close()
    assert create2.errors == []
    assert create2.commands[:2] == [("start",), ("safe",)]
    drives = create2.drive_commands()
    assert drives[0] == ("drive_direct", 300, 300)
    assert drives[2] == ("drive_direct", -300, 300)  # FB: right wheel back, sent first
    assert drives[-2] == ("drive_direct", 400, 400)
    assert ("sensors", 7) in create2.commands


def test_create2_bump_is_read_from_packet_7() -> None:
    fake = FakeCreate2(bump_after=2)
    try:
        base = Create2Base(open_port(fake.path, 115200, 1.0), cap=0.5)
        base.drive(0.3, 0.3)
        assert base.bumped() is False
        base.drive(0.3, 0.3)
        assert base.bumped() is True
        base.stop()
        base.close()
    finally:
        fake.close()
    assert fake.errors == []


def test_create2_without_a_sensor_reply_is_an_error() -> None:
    port = open_port("loop://", 115200, 0.05)
    base = Create2Base(port, cap=0.5, bump_check=True)
    port.read(2)

    class Silent:
        def __getattr__(self, name: str) -> object:
            return getattr(port, name)

        def read(self, n: int) -> bytes:
            return b""

    base.port = Silent()
    with pytest.raises(BaseError, match="no reply to the bump sensor query"):
        base.bumped()


@pytest.mark.parametrize(
    ("units", "expected"),
    [("mm/s", ("300", "-300")), ("m/s", ("0.300", "-0.300")), ("pwm", ("128", "-128"))],
)
def test_ascii_base_units_and_ok_replies(units: str, expected: tuple[str, str]) -> None:
    fake = FakeArduino()
    try:
        settings = BaseSettings(kind="ascii", port=fake.path, units=units)
        base = open_base(settings, SpeedSettings())
        base.drive(0.3, -0.3)
        assert base.bumped() is False  # the step's read: the OK came
        base.drive(5.0, 5.0)  # clamped to the cap, 0.5 m/s
        assert base.bumped() is False
        base.stop()  # written without waiting for its OK
        wait_for(lambda: len(fake.commands) == 3)
        base.close()
    finally:
        fake.close()
    assert fake.errors == []
    cap = {"mm/s": ("500", "500"), "m/s": ("0.500", "0.500"), "pwm": ("212", "212")}[units]
    stop = {"mm/s": ("0", "0"), "m/s": ("0.000", "0.000"), "pwm": ("0", "0")}[units]
    assert fake.commands == [expected, cap, stop]


def test_ascii_base_rejects_a_wrong_or_missing_reply() -> None:
    """The drive only writes; the step's read (``bumped``) checks its OK."""
    for reply, message in ((b"ERR busy", "got 'ERR busy'"), (None, "got nothing")):
        fake = FakeArduino(reply_with=reply)
        try:
            base = AsciiBase(open_port(fake.path, 115200, 0.1), cap=0.5)
            base.drive(0.1, 0.1)
            with pytest.raises(BaseError, match=message + r" \(timeout 0.1 s\)"):
                base.bumped()
            assert base.bumped() is False  # nothing more owed
            base.close()
        finally:
            fake.close()


def test_ascii_drive_and_stop_never_wait_for_a_reply() -> None:
    """A firmware that never answers: writes return at once (a stop from the watchdog thread
    must not wait for an OK), only the step's read waits its timeout."""
    import time

    fake = FakeArduino(reply_with=None)
    try:
        base = AsciiBase(open_port(fake.path, 115200, 0.1), cap=0.5)
        t0 = time.monotonic()
        base.drive(0.3, 0.3)
        base.stop()
        t1 = time.monotonic()
        wait_for(lambda: len(fake.commands) == 2)
        base.close()
    finally:
        fake.close()
    assert fake.commands == [("300", "300"), ("0", "0")]
    # No read happened, so no 0.1 s timeout was waited out (a generous bound on a loaded CPU).
    assert t1 - t0 < 0.08


def test_create2_that_echoes_its_request_is_a_fault_not_a_bump() -> None:
    """``loop://`` sends the sensor query (142, 7) back: 142 = 0x8e would read as a bump and
    both wheel drops. Its reserved bits (4-7) say it is not packet 7."""
    port = open_port("loop://", 115200, 0.05)
    base = Create2Base(port, cap=0.5, bump_check=True)
    with pytest.raises(BaseError, match=r"0x8e, is not packet 7 .*echoes what is sent"):
        base.bumped()


def test_the_reply_timeout_is_bounded_however_the_settings_are_made() -> None:
    for timeout in (0.0, 0.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"timeout: must be > 0 and <= 0\.15 s"):
            BaseSettings(timeout=timeout)


def test_unknown_port_and_url_give_clear_errors() -> None:
    with pytest.raises(BaseError, match=r"cannot open serial port '/dev/no-such-robot'"):
        open_base(BaseSettings(kind="create2", port="/dev/no-such-robot"), SpeedSettings())
    with pytest.raises(BaseError, match="cannot open serial port 'bogus://x'"):
        open_port("bogus://x", 115200, 0.1)


def test_spy_url_logs_the_traffic(tmp_path: Path, create2: FakeCreate2) -> None:
    log = tmp_path / "spy.txt"
    port = open_port(f"spy://{create2.path}?file={log}", 115200, 0.5)
    base = Create2Base(port, cap=0.5, bump_check=False)
    base.stop()
    base.close()
    wait_for(lambda: create2.last_motion_command() == ("drive_direct", 0, 0))
    text = log.read_text()
    assert "91 00 00 00 00" in text  # 145 = 0x91, Drive Direct 0 0
