"""The runtime end to end: the simulator in closed loop with a trained policy, a recorded run
replayed to the same state/action log, and ``stereo-sketch run`` under SIGINT/SIGTERM with a
fake Create 2 on a pty."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from stereo_sketch.cli import main as cli_main
from stereo_sketch.learn.policy_file import (
    PolicyFile,
    read_policy,
    stereo_state_space,
    write_policy,
)
from stereo_sketch.learn.qlearner import QConfig, QLearner
from stereo_sketch.robot.bases import CREATE2_STOP, DryRunBase, SpeedMap
from stereo_sketch.robot.config import LoopSettings, SpeedSettings
from stereo_sketch.robot.frames import FrameRecorder, RecordedFrames
from stereo_sketch.robot.logs import JsonlLog, read_jsonl
from stereo_sketch.robot.loop import ControlLoop
from stereo_sketch.robot.perception import TargetSelection
from stereo_sketch.robot.policy import PolicyFilePolicy, TablePolicy
from stereo_sketch.robot.sim_link import SimulatorLink
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose, regular_prism
from stereo_sketch.sim.wrappers import HoldUntilChange
from stereo_sketch.states import GOAL_ID, N_STATES
from stereo_sketch.status_config import StatusConfig
from stereo_sketch.vision import make_pipeline
from tests.experiment_scripts import load
from tests.robot_fakes import FakeCreate2, ImagePerception, write_table_policy

AHEAD = Layout(Pose(1.0, 2.0, 0.0), regular_prism((2.6, 2.0), 0.12, 8, 1.2, 1), ())
ROOT = Path(__file__).resolve().parents[1]


def trained_policy(path: Path) -> Path:
    """Q-learning on the target-ahead layout, saved in the learner's policy file format."""
    learner = QLearner(N_STATES, 9, QConfig(epsilon_decay_episodes=100), seed=0)
    env = HoldUntilChange(StereoSketchEnv(scenario="open"))
    learner.fit(env, episodes=100, reset_options=lambda i, rng: {"layout": AHEAD})
    write_policy(path, PolicyFile.from_learner(learner, state_space=stereo_state_space()))
    return path


def sim_loop(link: SimulatorLink, policy: object, **kwargs: object) -> ControlLoop:
    return ControlLoop(
        link.source,
        kwargs.pop("perception", link.oracle),  # type: ignore[arg-type]
        policy,  # type: ignore[arg-type]
        link.base,
        SpeedMap(SpeedSettings()),
        LoopSettings(rate_hz=20, late_periods=20, max_hold_s=0, max_steps=300),
        TargetSelection(),
        pace=False,
        **kwargs,  # type: ignore[arg-type]
    )


@pytest.mark.slow
def test_a_memory_that_a_capped_hold_renews_is_followed_in_closed_loop(tmp_path: Path) -> None:
    """The trained policy, except that in its start state it first stands still: only the
    memory of a capped hold there (its own context) says drive on. The runtime asks again after
    the training's cap (5 primitives here) with the state as its own context, as the learner
    would, and so reaches the target; a loop that waited for a state change would stand still."""
    import numpy as np

    from stereo_sketch.learn.memory import MemoryAugmentedStates
    from stereo_sketch.learn.policy_file import read_policy

    trained = read_policy(trained_policy(tmp_path / "plain.npz"))
    start = SimulatorLink("open", layout=AHEAD).state
    memory = MemoryAugmentedStates(N_STATES, {start: [start]})
    q = np.vstack([trained.q, trained.q[start : start + 1]])
    visits = np.vstack([trained.visits, trained.visits[start : start + 1]])
    q[start] = 0.0
    q[start, 4] = 1.0  # (start, entered from anywhere else): stand still
    config = {"max_repeats": 5, "memory_q": {"cap_renews_context": True}}
    path = write_policy(
        tmp_path / "memory.npz",
        PolicyFile(q, visits, stereo_state_space(), 9, memory, config=config),
    )
    policy = PolicyFilePolicy.load(path)
    link = SimulatorLink("open", layout=AHEAD)
    result = sim_loop(link, policy).run()
    assert result.reason == "goal", result.message
    assert [r.action for r in result.records[:6]] == [4] * 5 + [trained.greedy(start)]
    assert link.goal and not link.collided


@pytest.mark.slow
def test_closed_loop_with_a_trained_policy_reaches_the_target(tmp_path: Path) -> None:
    policy = PolicyFilePolicy.load(trained_policy(tmp_path / "policy.npz"))
    link = SimulatorLink("open", layout=AHEAD)
    result = sim_loop(link, policy).run()
    assert result.reason == "goal", result.message
    assert result.exit_code == 0 and link.goal and not link.collided
    assert result.records[-1].state == GOAL_ID
    assert link.base.commands[-1] == (0.0, 0.0)
    assert result.steps > 5  # the robot actually drove there, frame by frame


def test_recorded_run_replays_to_the_same_state_action_log(tmp_path: Path) -> None:
    """Run on simulator frames with an image-derived perception, record; replay; compare."""
    policy = TablePolicy({}, default=0)
    link = SimulatorLink("open", layout=AHEAD)
    loop = sim_loop(
        link,
        policy,
        perception=ImagePerception(),
        sinks=[JsonlLog(tmp_path / "live.jsonl")],
        recorder=FrameRecorder(tmp_path / "rec"),
    )
    live = loop.run()
    assert live.steps > 5 and live.reason == "bump"  # it drove into the target
    replay = ControlLoop(
        RecordedFrames(tmp_path / "rec"),
        ImagePerception(),
        TablePolicy({}, default=0),
        DryRunBase(),
        SpeedMap(SpeedSettings()),
        LoopSettings(rate_hz=20, late_periods=20, max_hold_s=0),
        TargetSelection(),
        [JsonlLog(tmp_path / "replay.jsonl")],
        pace=False,
    ).run()
    assert replay.reason == "end_of_frames"

    def key(path: Path) -> list[tuple[object, ...]]:
        steps, _ = read_jsonl(path)
        return [
            (s["step"], s["frame"], s["state"], s["action"], s["left"], s["right"]) for s in steps
        ]

    assert key(tmp_path / "live.jsonl") == key(tmp_path / "replay.jsonl")
    assert len({s for _, _, s, *_ in key(tmp_path / "live.jsonl")}) > 1  # states did change


def write_config(path: Path, base: str, **camera: object) -> Path:
    cam = {"kind": "simulator", "scenario": "open", "seed": 0, **camera}
    lines = ["[camera]"] + [f"{k} = {v!r}".replace("'", '"') for k, v in cam.items()]
    lines += [
        base,
        "[loop]",
        "rate_hz = 20",
        "late_periods = 20",
        "max_hold_s = 0",
        "[perception]",
        'kind = "oracle"',
    ]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_dry_run_on_the_simulator_prints_commands(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    policy = write_table_policy(tmp_path / "p.npz", lambda s: 2)  # FB: spin in place
    config = write_config(tmp_path / "robot.toml", "[base]")
    log = tmp_path / "run.jsonl"
    args = ["--policy", str(policy), "--config", str(config), "--log", str(log)]
    rrd = tmp_path / "run.rrd"
    status = cli_main(
        ["run", *args, "--dry-run", "--fast", "--max-steps", "20", "--rerun", str(rrd)]
    )
    out = capsys.readouterr().out
    assert status == 0, out
    assert "step     0" in out and "FB  left +0.300 right -0.300 m/s" in out
    assert "step limit 20 reached (20 steps" in out
    steps, events = read_jsonl(log)
    assert len(steps) == 20 and events[-1]["event"] == "max_steps"
    assert rrd.stat().st_size > 1000


@pytest.mark.parametrize("kind", ["oracle", "vision"])
def test_the_runtime_classes_positions_with_the_policy_band(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: str
) -> None:
    """A policy trained with another position band runs with that band: the simulator's oracle
    and the vision pipeline define its states as its training did."""
    import stereo_sketch.commands.run as run_command

    bands: list[float] = []

    class Link(SimulatorLink):
        def __init__(self, scenario: str, seed: int, config: EnvConfig | None = None) -> None:
            assert config is not None
            bands.append(config.status.position_band)
            super().__init__(scenario, seed, config=config)

    def pipeline(status: StatusConfig) -> object:
        bands.append(status.position_band)
        return make_pipeline(status)

    monkeypatch.setattr(run_command, "SimulatorLink", Link)
    monkeypatch.setattr(run_command, "make_pipeline", pipeline)
    policy = write_table_policy(tmp_path / "p.npz", lambda s: 2)
    file = read_policy(policy)
    file.config["position_band"] = 0.0
    write_policy(policy, file)
    config = write_config(tmp_path / "robot.toml", "[base]")
    text = config.read_text().replace('kind = "oracle"', f'kind = "{kind}"')
    config.write_text(text)
    args = ["--policy", str(policy), "--config", str(config), "--dry-run", "--fast"]
    assert cli_main(["run", *args, "--max-steps", "3"]) == 0
    assert bands == ([0.0] if kind == "oracle" else [0.0, 0.0])


def test_unknown_port_from_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    policy = write_table_policy(tmp_path / "p.npz", lambda s: 2)
    config = write_config(
        tmp_path / "robot.toml", '[base]\nkind = "create2"\nport = "/dev/no-such-robot"'
    )
    status = cli_main(["run", "--policy", str(policy), "--config", str(config)])
    assert status == 1
    assert "cannot open serial port '/dev/no-such-robot'" in capsys.readouterr().err


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_signal_stops_the_motors_last_and_exits_non_zero(tmp_path: Path, signum: int) -> None:
    """``stereo-sketch run`` in a subprocess drives a fake Create 2; a signal ends it."""
    fake = FakeCreate2()
    try:
        policy = write_table_policy(tmp_path / "p.npz", lambda s: 2)  # FB: spin in place
        config = write_config(
            tmp_path / "robot.toml", f'[base]\nkind = "create2"\nport = "{fake.path}"'
        )
        env = dict(os.environ, PYTHONPATH=str(ROOT / "python"))
        command = ["run", "--policy", str(policy), "--config", str(config)]
        proc = subprocess.Popen(
            [sys.executable, "-m", "stereo_sketch.cli", *command],
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        end = time.monotonic() + 60.0
        while len(fake.drive_commands()) < 3:
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < end, "the run never drove"
            time.sleep(0.01)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=30)
        end = time.monotonic() + 5.0
        while not bytes(fake.raw).endswith(CREATE2_STOP) and time.monotonic() < end:
            time.sleep(0.002)
    finally:
        fake.close()
    assert proc.returncode == 128 + signum
    assert f"stopped by {signal.Signals(signum).name}" in err
    assert bytes(fake.raw).endswith(CREATE2_STOP)
    assert fake.errors == []
    assert fake.drive_commands()[0] == ("drive_direct", -300, 300)
    assert fake.last_motion_command() == ("drive_direct", 0, 0)


def test_native_pipeline_replay_reproduces_the_live_log(tmp_path: Path) -> None:
    """The acceptance check with the real vision: a run on simulator frames through
    ``VisualPipeline``, recorded, then replayed from disk through a fresh pipeline."""
    from stereo_sketch.robot.perception import NativePerception

    selection = TargetSelection(box=(100, 40, 156, 200))
    link = SimulatorLink("open", layout=AHEAD)
    live = ControlLoop(
        link.source,
        NativePerception(),
        TablePolicy({}, default=0),
        link.base,
        SpeedMap(SpeedSettings()),
        LoopSettings(rate_hz=20, late_periods=20, max_hold_s=0, max_steps=25),
        selection,
        [JsonlLog(tmp_path / "live.jsonl")],
        FrameRecorder(tmp_path / "rec"),
        pace=False,
    ).run()
    replay = ControlLoop(
        RecordedFrames(tmp_path / "rec"),
        NativePerception(),
        TablePolicy({}, default=0),
        DryRunBase(),
        SpeedMap(SpeedSettings()),
        LoopSettings(rate_hz=20, late_periods=20, max_hold_s=0),
        selection,
        [JsonlLog(tmp_path / "replay.jsonl")],
        pace=False,
    ).run()
    # Driving straight at the target may end the live run at the goal; the replay then sees
    # the same goal on the last recorded frame, otherwise it runs out of frames.
    assert live.steps >= 10 and live.reason in ("max_steps", "goal")
    assert replay.reason == ("goal" if live.reason == "goal" else "end_of_frames")
    live_steps, _ = read_jsonl(tmp_path / "live.jsonl")
    replay_steps, _ = read_jsonl(tmp_path / "replay.jsonl")
    fields = ("step", "state", "action", "left", "right", "status")
    assert [tuple(s[f] for f in fields) for s in live_steps] == [
        tuple(s[f] for f in fields) for s in replay_steps
    ]
    assert any(s["state"] is not None for s in live_steps)
    assert {"vision.stereo", "vision.total"} <= set(live_steps[-1]["timings_ms"])


@pytest.mark.slow
def test_the_runtime_bench_agrees_with_evaluate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """experiments/runtime_on_simulator.py: the runtime and the evaluation end alike."""
    bench = load("runtime_on_simulator")
    path = trained_policy(tmp_path / "policy.npz")
    assert bench.main(["--policy", str(path), "--count", "2", "--scenario", "open"]) == 0
    out = capsys.readouterr().out
    assert "open-00: runtime" in out and "agrees with evaluate on 2" in out


def test_an_empty_recording_exits_non_zero(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """It used to replay nothing and exit 0."""
    policy = write_table_policy(tmp_path / "p.npz", lambda s: 2)
    FrameRecorder(tmp_path / "rec").close()
    config = tmp_path / "robot.toml"
    config.write_text('[camera]\nkind = "recording"\npath = "rec"\n')
    status = cli_main(["run", "--policy", str(policy), "--config", str(config)])
    err = capsys.readouterr().err
    assert status == 1, err
    assert "cannot start" in err and "the recording holds no frames" in err
    assert "Traceback" not in err


def test_a_create2_on_an_echoing_port_is_refused_before_anything_moves(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``loop://`` sends the bump query back, which read as a bump (and both wheel drops)."""
    policy = write_table_policy(tmp_path / "p.npz", lambda s: 2)
    config = write_config(tmp_path / "robot.toml", '[base]\nkind = "create2"\nport = "loop://"')
    status = cli_main(["run", "--policy", str(policy), "--config", str(config)])
    err = capsys.readouterr().err
    assert status == 2
    assert "bad config" in err and "'loop://' echoes every byte back" in err
