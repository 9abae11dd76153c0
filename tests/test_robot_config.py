"""The robot config: the shipped example, defaults, and a clear error for every malformed file."""

from __future__ import annotations

from pathlib import Path

import pytest

from stereo_sketch.cli import main as cli_main
from stereo_sketch.robot.config import (
    BaseSettings,
    CameraSettings,
    ConfigError,
    LoopSettings,
    SpeedSettings,
    example_config_path,
    load_config,
    parse_config,
)


def test_example_config_parses_and_matches_the_defaults_it_documents() -> None:
    cfg = load_config(example_config_path())
    assert cfg.camera.kind == "usb_pair" and cfg.camera.fourcc == "MJPG"
    assert cfg.base.kind == "create2" and cfg.base.port == "/dev/ttyUSB0"
    assert cfg.speeds == SpeedSettings()
    assert cfg.loop == LoopSettings()
    assert cfg.target.nearest and cfg.target.box is None
    assert cfg.perception == "vision"


def test_empty_config_is_all_defaults_and_paths_are_relative_to_the_file(tmp_path: Path) -> None:
    assert parse_config("").camera == CameraSettings()
    assert parse_config("").base == BaseSettings()
    p = tmp_path / "robot.toml"
    p.write_text('[camera]\nkind = "recording"\npath = "runs/a"\ncalibration = "c.npz"\n')
    cfg = load_config(p)
    assert cfg.camera.path == tmp_path / "runs" / "a"
    assert cfg.camera.calibration == tmp_path / "c.npz"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[camera\nkind = 1", "not valid TOML"),
        ("[motors]\nx = 1", r"unknown table \[motors\]"),
        ("[camera]\nknd = 'usb_pair'", r"\[camera\] knd: unknown key"),
        ("[camera]\nkind = 'webcam'", r"\[camera\] kind: must be one of usb_pair"),
        ("[camera]\nwidth = 'wide'", r"\[camera\] width: expected an integer, got 'wide'"),
        ("[camera]\nwidth = true", r"\[camera\] width: expected an integer"),
        ("[camera]\nfourcc = 'MJPEG'", "fourcc: must be 4 characters"),
        ("[camera]\nkind = 'recording'", "a recording needs the folder"),
        ("[base]\nkind = 'create2'", "needs a serial port"),
        ("[base]\nbaud = 0", r"\[base\] baud: must be >= 1"),
        ("[base]\nkind = 'ascii'\nport = 'loop://'\nunits = 'rpm'", "units: must be one of"),
        ("[speeds]\nwheel_speed = 0.7\nmax_speed = 0.5", "exceeds the hard cap"),
        ("[speeds]\nwheel_speed = -0.1", r"wheel_speed: must be > 0"),
        ("[loop]\nrate_hz = 0", r"\[loop\] rate_hz: must be >= 5, got 0"),
        ("[loop]\nrate_hz = 0.5", r"\[loop\] rate_hz: must be >= 5, got 0.5"),
        ("[loop]\nrate_hz = 1e6", r"\[loop\] rate_hz: must be <= 1000"),
        ("[loop]\nrate_hz = nan", r"rate_hz: expected a number"),
        # A watchdog that never trips is no watchdog: 1e308 periods used to turn it off.
        ("[loop]\nlate_periods = 1e308", r"\[loop\] late_periods: must be <= 20, got 1e\+308"),
        ("[loop]\nlate_periods = inf", r"\[loop\] late_periods: expected a number"),
        ("[loop]\nlate_periods = 1", r"\[loop\] late_periods: must be >= 1.5"),
        (
            "[loop]\nrate_hz = 5\nlate_periods = 10",
            r"\[loop\] late_periods: 10 periods at 5 Hz is 2 s",
        ),
        ("[base]\ntimeout = 0.5", r"\[base\] timeout: must be <= 0.15, got 0.5"),
        (
            "[base]\nkind = 'create2'\nport = 'loop://'",
            r"\[base\] port: 'loop://' echoes every byte back, so the Create 2 would read its own "
            r"bump query \(142\) as a bump",
        ),
        ("[base]\nkind = 'ascii'\nport = 'LOOP://'", r"\[base\] port: .* the firmware's OK never"),
        ("[target]\nbox = [0, 0, 300, 10]", r"\[target\] box: expected \[x0, y0, x1, y1\]"),
        ("[target]\nbox = [10, 10, 5, 20]", r"\[target\] box"),
        ("[target]\nbox = [0, 0, 10, 10]\nnearest = true", "either box or nearest"),
        ("[target]\nnearest = false", "needs a box or nearest"),
        ("[perception]\nkind = 'oracle'", "oracle.*needs \\[camera\\] kind = 'simulator'"),
        ("camera = 3", "camera must be a table"),
    ],
)
def test_malformed_configs_name_the_key(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_config(text, "robot.toml")


def test_loop_url_is_a_sink_for_a_create2_without_bump_checks() -> None:
    cfg = parse_config("[base]\nkind = 'create2'\nport = 'loop://'\nbump_check = false")
    assert cfg.base.port == "loop://" and not cfg.base.bump_check
    assert cfg.base.timeout == pytest.approx(0.1)  # the default reply timeout


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"late_periods": 1e308}, "late_periods: must be between 1.5 and 20"),
        ({"late_periods": float("nan")}, "late_periods: must be finite"),
        ({"rate_hz": 1.0}, "rate_hz: must be between 5 and 1000 Hz, got 1"),
        ({"rate_hz": True}, "rate_hz: expected a number"),
        ({"rate_hz": 10.0, "late_periods": 15.0}, "1.5 s without a frame"),
        ({"max_hold_s": -1.0}, "max_hold_s: must be >= 0"),
        ({"max_steps": -1}, "max_steps: must be >= 0"),
    ],
)
def test_loop_settings_are_bounded_however_they_are_made(
    fields: dict[str, float], message: str
) -> None:
    """The dataclass checks itself, so no path (a config, a test, a script) can turn the
    watchdog off."""
    from stereo_sketch.robot.config import LoopSettings

    with pytest.raises(ValueError, match=message):
        LoopSettings(**fields)  # type: ignore[arg-type]


def test_missing_config_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such config file"):
        load_config(tmp_path / "nope.toml")


def test_run_command_reports_a_malformed_config_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = tmp_path / "robot.toml"
    p.write_text("[speeds]\nwheel_speed = 0.9\nmax_speed = 0.6\n")
    status = cli_main(["run", "--policy", str(tmp_path / "p.npz"), "--config", str(p)])
    assert status == 2
    err = capsys.readouterr().err
    assert "bad config" in err and "exceeds the hard cap" in err and str(p) in err


def test_target_box_argument_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli_main(["run", "--policy", "p", "--config", "c", "--target-box", "1,2,3"])
    assert exc.value.code == 2
    assert "expected 4 numbers" in capsys.readouterr().err
