"""``stereo-sketch run``: the learned policy on a robot (or a replay, or the simulator).

    stereo-sketch run --policy policy.npz --config robot.toml [--dry-run]
                      [--target-box x0,y0,x1,y1 [--right-box ...] | --nearest] [--log run.jsonl]
                      [--record DIR] [--replay DIR] [--fast] [--rerun out.rrd|live]

Exit status: 0 on the goal, the end of a replay or the step limit; 1 on a fault (the message
says which); 2 on a bad config, policy file or argument; 128 + n on signal n. The motors are
stopped on every way out, and the stop is the last command sent.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import Any

from stereo_sketch.commands.args import positive_int
from stereo_sketch.commands.common import policy_env_config
from stereo_sketch.paths import output_file, output_folder
from stereo_sketch.robot.bases import (
    BaseError,
    DryRunBase,
    MotorBase,
    SpeedMap,
    TeeBase,
    open_base,
)
from stereo_sketch.robot.config import ConfigError, RunConfig, load_config, validate_box
from stereo_sketch.robot.frames import (
    FrameError,
    FrameRecorder,
    FrameSource,
    Preprocess,
    RecordedFrames,
    SideBySideCamera,
    UsbStereoCameras,
)
from stereo_sketch.robot.logs import JsonlLog, RerunLog, StepRecord, StepSink, describe
from stereo_sketch.robot.loop import ControlLoop, RunResult
from stereo_sketch.robot.perception import NativePerception, Perceived, Perception
from stereo_sketch.robot.perception import TargetSelection as Selection
from stereo_sketch.robot.policy import PolicyFilePolicy
from stereo_sketch.robot.sim_link import SimulatorLink
from stereo_sketch.vision import make_pipeline


class ConsoleSink:
    """Prints every step (dry runs) to stdout."""

    def write(self, record: StepRecord, frame: Any, perceived: Perceived) -> None:
        """One line per step."""
        print(describe(record), flush=True)

    def event(self, kind: str, message: str) -> None:
        """Events go to the final message instead."""

    def close(self) -> None:
        """Nothing held."""


def parse_box(text: str) -> tuple[int, int, int, int]:
    """``x0,y0,x1,y1`` in pixels of the left 256×240 image."""
    try:
        parts = [int(p) for p in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected x0,y0,x1,y1 integers, got {text!r}") from None
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(f"expected 4 numbers x0,y0,x1,y1, got {text!r}")
    try:
        return validate_box((parts[0], parts[1], parts[2], parts[3]))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def apply_arguments(config: RunConfig, args: argparse.Namespace) -> RunConfig:
    """The config with the command line's overrides."""
    target = config.target
    if args.target_box is not None:
        target = dataclasses.replace(
            target, box=args.target_box, nearest=False, right_box=args.right_box
        )
    elif args.nearest:
        target = dataclasses.replace(target, box=None, nearest=True, right_box=None)
    if args.right_box is not None and args.target_box is None:
        raise ConfigError("--right-box needs --target-box (the left image's box)")
    camera = config.camera
    if args.replay is not None:
        camera = dataclasses.replace(camera, kind="recording", path=Path(args.replay))
    if args.fast and camera.kind == "recording":
        camera = dataclasses.replace(camera, realtime=False)
    log = config.log
    if args.log is not None:
        log = dataclasses.replace(log, jsonl=Path(args.log))
    if args.record is not None:
        log = dataclasses.replace(log, record=Path(args.record))
    if args.rerun is not None:
        log = dataclasses.replace(log, rerun=args.rerun)
    loop = config.loop
    if args.max_steps is not None:
        try:
            loop = dataclasses.replace(loop, max_steps=args.max_steps)
        except ValueError as exc:
            raise ConfigError(f"--max-steps: {exc}") from None
    if config.perception == "oracle" and camera.kind != "simulator":
        raise ConfigError("[perception] kind = 'oracle' needs [camera] kind = 'simulator'")
    return dataclasses.replace(config, target=target, camera=camera, log=log, loop=loop)


def check_outputs(config: RunConfig, args: argparse.Namespace) -> None:
    """Every file and folder the run will write, checked before the policy, the cameras or the
    port are opened (:mod:`stereo_sketch.paths`); names the flag, or the config key it came from."""
    log = config.log
    output_file(log.jsonl, "--log" if args.log is not None else "[log] jsonl")
    output_folder(log.record, "--record" if args.record is not None else "[log] record")
    if log.rerun != "live":
        output_file(log.rerun, "--rerun" if args.rerun is not None else "[log] rerun")


def open_source(config: RunConfig, link: SimulatorLink | None) -> FrameSource:
    """The frame source the config names."""
    cam = config.camera
    if link is not None:
        return link.source
    preprocess = Preprocess.from_settings(cam)
    if cam.kind == "usb_pair":
        return UsbStereoCameras(cam, preprocess)
    if cam.kind == "side_by_side":
        return SideBySideCamera(cam, preprocess)
    assert cam.path is not None
    return RecordedFrames(cam.path, cam.realtime, preprocess, cam.recording_fps)


def execute(config: RunConfig, policy_path: Path, dry_run: bool, pace: bool) -> RunResult:
    """Build everything the config describes and run the loop; raises on setup errors."""
    policy = PolicyFilePolicy.load(policy_path)
    # The policy's states were defined with its position band: the perception uses the same.
    task = policy_env_config(policy.file)
    link = None
    if config.camera.kind == "simulator":
        link = SimulatorLink(config.camera.scenario, config.camera.seed, config=task)
    perception: Perception
    if config.perception == "oracle":
        assert link is not None
        perception = link.oracle
    else:
        pipeline = make_pipeline(task.status)
        perception = NativePerception(pipeline, mount_forward_m=config.camera.mount_forward)
    source = open_source(config, link)
    sinks: list[StepSink] = []
    base: MotorBase | None = None
    recorder = None
    try:
        if config.log.jsonl is not None:
            sinks.append(JsonlLog(config.log.jsonl))
        if config.log.rerun is not None:
            sinks.append(RerunLog(config.log.rerun))
        if dry_run:
            sinks.append(ConsoleSink())
        if config.log.record is not None:
            recorder = FrameRecorder(config.log.record)
        if dry_run:
            base = DryRunBase() if link is None else link.base
        else:
            base = open_base(config.base, config.speeds)
            if link is not None:  # a bench test: simulated frames, real (lifted) wheels
                base = TeeBase(link.base, base)
        loop = ControlLoop(
            source,
            perception,
            policy,
            base,
            SpeedMap(config.speeds),
            config.loop,
            Selection.from_settings(config.target),
            sinks,
            recorder,
            pace=pace,
            say=lambda notice: print(f"stereo-sketch run: {notice}", file=sys.stderr),
        )
        return loop.run()
    finally:
        source.close()
        if base is not None:
            # The loop has sent its stop already; this one covers a setup that failed (or a
            # Ctrl-C) after the port opened, so a stop is the last command in every case.
            try:
                base.stop()
            except BaseError:
                pass
            base.close()


def run(args: argparse.Namespace) -> int:
    """The ``run`` subcommand; returns the exit status."""
    try:
        config = apply_arguments(load_config(args.config), args)
    except ConfigError as exc:
        print(f"stereo-sketch run: bad config: {exc}", file=sys.stderr)
        return 2
    check_outputs(config, args)  # an OutputPathError: one line, status 2 (cli.run_guarded)
    try:
        result = execute(config, Path(args.policy), args.dry_run, pace=not args.fast)
    except ConfigError as exc:
        print(f"stereo-sketch run: bad config: {exc}", file=sys.stderr)
        return 2
    except (BaseError, FrameError) as exc:
        print(f"stereo-sketch run: cannot start: {exc}", file=sys.stderr)
        return 1
    except (ValueError, RuntimeError) as exc:  # PolicyFileError is a ValueError
        print(f"stereo-sketch run: cannot start: {exc}", file=sys.stderr)
        return 2
    summary = f"{result.steps} steps, {result.rate_hz:.1f} Hz"
    if result.ok:
        print(f"stereo-sketch run: {result.message} ({summary})")
    else:
        print(f"stereo-sketch run: stopped ({result.reason}): {result.message}", file=sys.stderr)
        print(f"stereo-sketch run: {summary}; motors stopped", file=sys.stderr)
    return result.exit_code


def register(subparsers: Any) -> None:
    """Adds the ``run`` subcommand."""
    p = subparsers.add_parser(
        "run",
        help="run a learned policy on a robot, a recording or the simulator",
        description=__doc__.split("\n\n")[0] if __doc__ else None,
    )
    p.add_argument("--policy", required=True, help="the policy file (stereo-sketch train)")
    p.add_argument("--config", required=True, help="the robot config (TOML); see docs/robot.md")
    p.add_argument("--dry-run", action="store_true", help="print the commands, send none")
    which = p.add_mutually_exclusive_group()
    which.add_argument(
        "--target-box",
        type=parse_box,
        metavar="x0,y0,x1,y1",
        help="the target's box in the left 256x240 image (overrides [target])",
    )
    which.add_argument("--nearest", action="store_true", help="the target is the nearest region")
    p.add_argument(
        "--right-box",
        type=parse_box,
        metavar="x0,y0,x1,y1",
        help="the target's box in the right image (default: the left box)",
    )
    p.add_argument("--log", help="write the per-step JSONL log here")
    p.add_argument("--record", help="record the frames into this new folder (replayable)")
    p.add_argument("--replay", help="replay a recording folder instead of the cameras")
    p.add_argument("--fast", action="store_true", help="replay as fast as possible, no pacing")
    p.add_argument("--rerun", metavar="FILE.rrd|live", help="log to rerun (a file or a viewer)")
    p.add_argument("--max-steps", type=positive_int, help="stop after this many steps")
    p.set_defaults(run=run)
