"""Every fault stops the motors within 0.2 s of its onset, with the real cause as the reason.

Each test injects one fault into a paced :class:`ControlLoop` on a fake device (a pty) and
asserts on the device's own receive stamps: the stop it received minus the fault's onset (see
tests/robot_fault_scenarios.py for each onset). The expected times are a fraction of the 0.2 s
bound by design (a 0.1 s reply timeout, a 0.075 s frame limit, a 0.1 s serial limit), so a
loaded machine's scheduling delays fit in the margin. The serial faults keep a 1 s frame limit
so that only the base's own deadline can trip.
"""

from __future__ import annotations

import signal

import pytest

from stereo_sketch.robot.config import (
    MAX_REPLY_TIMEOUT_S,
    BaseSettings,
    LoopSettings,
)
from stereo_sketch.robot.safety import POLL_S, SERIAL_LIMIT_S
from tests import robot_fault_scenarios as scenarios
from tests.robot_fault_scenarios import FaultRun

BOUND_S = 0.2
"""The issue's bound: motors stopped within 0.2 s of any fault."""
SERIAL_ONLY = LoopSettings(rate_hz=20, late_periods=20)
"""A 1 s frame limit: in the serial tests only the base's own deadline trips."""
FAST_FRAMES = LoopSettings(rate_hz=40, late_periods=3)
"""A 0.075 s frame limit for the stall tests."""


def assert_stopped_in_time(run: FaultRun, low: float = 0.0) -> None:
    assert run.onset is not None and run.stopped_at is not None, run
    assert run.stop_sent, run.message
    assert low <= run.to_stop_s < BOUND_S, (run.to_stop_s, run.message)  # type: ignore[operator]


def test_the_default_deadlines_fit_in_the_bound() -> None:
    """The longest reply timeout a config may give, then the watchdog's backstop and its
    poll: a port that ignores its own timeout still has its motors stopped within 0.2 s."""
    assert BaseSettings().timeout <= MAX_REPLY_TIMEOUT_S < SERIAL_LIMIT_S
    assert SERIAL_LIMIT_S + POLL_S < BOUND_S


def test_create2_that_stops_answering_the_bump_query_is_stopped_by_the_reply_timeout() -> None:
    """The default reply timeout (0.1 s; 0.5 s before, when the motors ran 0.55 s)."""
    run = scenarios.create2_silent(SERIAL_ONLY)
    assert run.reason == "serial" and run.exit_code == 1
    assert "no reply to the bump sensor query (packet 7) within 0.1 s" in run.message
    assert_stopped_in_time(run, low=0.09)  # the timeout, not some earlier accident


def test_create2_whose_port_ignores_its_timeout_is_stopped_by_the_watchdog() -> None:
    """The read blocks for good: the watchdog's stop goes out anyway (it used to wait behind
    the read, holding the motors' lock) and the reason is the base, not the frames."""
    run = scenarios.create2_silent(SERIAL_ONLY, hang=True, serial_limit=0.1)
    assert run.reason == "serial" and run.exit_code == 1
    assert "the base has not answered for" in run.message
    assert "waiting for the base's reply; limit 0.100 s" in run.message
    assert_stopped_in_time(run, low=0.09)


def test_a_hung_base_is_named_as_the_cause_even_when_the_frame_limit_passes_first() -> None:
    """The frame limit (0.3 s here, 0.15 s by default) passes before the serial limit (1 s
    here) while the loop waits for the base, which is still the cause (it used to be
    reported as ``late_frame``)."""
    run = scenarios.create2_silent(
        LoopSettings(rate_hz=20, late_periods=6), hang=True, serial_limit=1.0
    )
    assert run.reason == "serial", run.message
    assert "the base has not answered for" in run.message
    assert "(waiting for the base's reply), no frame for" in run.message
    assert "(limit 0.300 s)" in run.message
    assert run.stopped_at is not None


def test_ascii_firmware_that_stops_sending_ok_is_stopped_by_the_reply_timeout() -> None:
    run = scenarios.ascii_silent(SERIAL_ONLY)
    assert run.reason == "serial" and run.exit_code == 1
    assert "expected OK after 'm 300 300', got nothing (timeout 0.1 s)" in run.message
    assert_stopped_in_time(run, low=0.09)


def test_ascii_firmware_whose_port_ignores_its_timeout_is_stopped_by_the_watchdog() -> None:
    run = scenarios.ascii_silent(SERIAL_ONLY, hang=True, serial_limit=0.1)
    assert run.reason == "serial" and "the base has not answered" in run.message
    assert_stopped_in_time(run, low=0.09)


def test_camera_that_stalls_is_stopped_at_the_frame_limit() -> None:
    run = scenarios.camera_stalls(FAST_FRAMES)
    assert run.reason == "late_frame" and run.exit_code == 1
    assert "frame late: no frame for" in run.message and "limit 0.075 s" in run.message
    assert_stopped_in_time(run)


def test_vision_that_stalls_is_named_as_the_cause() -> None:
    """A pipeline that hangs: the frames were fine, so not ``late_frame``."""
    run = scenarios.vision_stalls(FAST_FRAMES)
    assert run.reason == "stalled" and run.exit_code == 1
    assert "stuck in 'perceive'" in run.message
    assert_stopped_in_time(run)


def test_camera_with_no_frame_bump_and_signals_stop_at_once() -> None:
    for run, reason, code in (
        (scenarios.camera_no_frame(SERIAL_ONLY), "camera", 1),
        (scenarios.bump(SERIAL_ONLY), "bump", 1),
        (scenarios.signal_stop(signal.SIGINT, SERIAL_ONLY), "signal", 130),
        (scenarios.signal_stop(signal.SIGTERM, SERIAL_ONLY), "signal", 143),
    ):
        assert (run.reason, run.exit_code) == (reason, code), run.message
        assert_stopped_in_time(run)


def test_unplugged_device_cannot_take_the_stop_and_says_so() -> None:
    run = scenarios.device_unplugged(SERIAL_ONLY)
    assert run.reason == "serial" and run.exit_code == 1
    assert not run.stop_sent and "the final stop could not be sent" in run.message
    assert run.stopped_at is None


@pytest.mark.parametrize("name", sorted(scenarios.SCENARIOS))
def test_every_scenario_of_the_fault_table_ends_non_zero(name: str) -> None:
    """The table's runs at the default settings (the bench prints their times)."""
    run = scenarios.SCENARIOS[name]()
    assert run.exit_code != 0 and run.message
    assert run.stopped_at is not None or not run.stop_sent
