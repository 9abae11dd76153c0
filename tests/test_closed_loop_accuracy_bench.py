"""The closed-loop accuracy bench (experiments/closed_loop_accuracy.py): its counting on hand-made
frames, its oracle-driven env, the scripted search, and a tiny run of every kind."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from types import ModuleType

import pytest

from stereo_sketch.actions import Wheel, action_of
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.rig import CameraConfig
from stereo_sketch.sim.env import EnvConfig
from stereo_sketch.sim.scenarios import load_heldout
from stereo_sketch.states import N_STATES, Appearance, Disparity, ImageStatus, Position, Side
from tests.experiment_scripts import EXPERIMENTS, load
from tests.hand_policies import write_stereo_policy


@pytest.fixture()
def bench(monkeypatch: pytest.MonkeyPatch) -> ModuleType:
    monkeypatch.syspath_prepend(str(EXPERIMENTS))  # it imports state_accuracy.py beside it
    return load("closed_loop_accuracy")


@pytest.fixture()
def policy_path(tmp_path: Path) -> Path:
    """A hand-made policy: back up with the right wheel in the first states, else drive ahead."""
    learner = QLearner(N_STATES, 9)
    learner.q[:, action_of(Wheel.FORWARD, Wheel.FORWARD)] = 0.5
    learner.q[:40, action_of(Wheel.STOP, Wheel.BACKWARD)] = 0.9
    return write_stereo_policy(tmp_path / "policy.npz", learner, 20)


NO_C_M = ImageStatus.seen(Appearance.NO_OCCLUSION, Position.CENTRE, Disparity.MIDDLE)
LO_C_M = ImageStatus.seen(Appearance.LEFT_OCCLUDED, Position.CENTRE, Disparity.MIDDLE)
NO_R_M = ImageStatus.seen(Appearance.NO_OCCLUSION, Position.RIGHT, Disparity.MIDDLE)
NO_C_N = ImageStatus.seen(Appearance.NO_OCCLUSION, Position.CENTRE, Disparity.NEAR)
LOST_L = ImageStatus.lost_into(Side.LEFT)
LOST_R = ImageStatus.lost_into(Side.RIGHT)


def test_error_runs_are_the_maximal_runs_of_wrong_frames(bench: ModuleType) -> None:
    wrong = [False, True, True, False, True, False, False, True, True, True]
    assert bench.error_runs(wrong) == [2, 1, 3]
    assert bench.error_runs([]) == [] and bench.error_runs([False]) == []


def test_each_wrong_frame_has_one_cause(bench: ModuleType) -> None:
    frame = bench.ImageFrame
    assert bench.cause_of(frame(NO_C_M, NO_C_M)) is None
    assert bench.cause_of(frame(LO_C_M, LOST_L)) == "in view (LO), said lost"
    unselected = frame(LO_C_M, LOST_L, track="unselected")
    assert bench.cause_of(unselected) == "in view, no target chosen"
    assert bench.cause_of(frame(LOST_L, NO_C_M)) == "lost, said in view"
    assert bench.cause_of(frame(LOST_L, LOST_R, 90.0)) == "lost side, turned < 180°"
    assert bench.cause_of(frame(LOST_L, LOST_R, 200.0)) == "lost side, turned ≥ 180°"
    # Appearance first, then position, then disparity.
    assert bench.cause_of(frame(NO_C_M, LO_C_M)) == "appearance"
    assert bench.cause_of(frame(NO_C_M, NO_R_M)) == "position"
    assert bench.cause_of(frame(NO_C_M, NO_C_N)) == "disparity"
    far_off = frame(NO_C_M, NO_R_M, 0.0, 100.0, 200.0)  # 100 px off: an obstacle, say
    assert bench.cause_of(far_off) == "another region tracked"
    assert bench.cause_of(frame(NO_C_M, NO_R_M, 0.0, 150.0, 180.0)) == "position"


def test_summary_counts_agreement_runs_and_causes(bench: ModuleType) -> None:
    frame = bench.ImageFrame
    # One image: 25 frames said lost while in view, one right, one with the wrong lost side.
    seq = [frame(NO_C_M, LOST_L)] * 25 + [frame(NO_C_M, NO_C_M), frame(LOST_L, LOST_R, 10.0)]
    # The other: four frames seen by both, one of them at the wrong position (180 px, oracle
    # 150 px: 30 px outward, right of the centre of the 256-px image).
    other = [frame(NO_C_M, NO_C_M, 0.0, 150.0, 150.0, 30.0, 30.0)] * 3
    other.append(frame(NO_C_M, NO_R_M, 0.0, 150.0, 180.0, 30.0, 31.0))
    s = bench.summarise([seq, other], CameraConfig())
    assert s["images"] == 31 and s["wrong_images"] == 27
    assert s["whole_status_pct"] == round(100 * 4 / 31, 1)
    assert s["both_seen_images"] == 5 and s["position_pct"] == 80.0
    assert s["appearance_pct"] == s["disparity_pct"] == 100.0
    assert s["lost_both_images"] == 1 and s["lost_side_pct"] == 0.0
    assert s["lost_side_pct_by_turn"]["< 180°"] == 0.0
    assert math.isnan(s["lost_side_pct_by_turn"]["≥ 180°"])
    assert s["in_view_said_lost_pct"] == round(100 * 25 / 30, 1)
    assert s["error_runs"] == 3 and s["longest_run"] == 25
    assert s["runs_le_3_pct"] == round(100 * 2 / 3, 1)
    assert s["wrong_in_runs_gt_20_pct"] == round(100 * 25 / 27, 1)
    assert s["run_lengths"]["1"] == 2 and s["run_lengths"]["21-100"] == 1
    causes = s["causes"]
    assert causes["in view (NO), said lost"] == {
        "images": 25,
        "share_of_wrong_pct": round(100 * 25 / 27, 1),
        "in_runs_gt_20_pct": 100.0,
    }
    assert causes["position"]["images"] == 1 and causes["position"]["in_runs_gt_20_pct"] == 0.0
    assert s["outward_px_median"]["position class wrong"] == 30.0
    assert s["outward_px_median"]["disparity < 60 px"] == 0.0  # median of 0, 0, 0, 30


def test_the_oracle_driven_env_observes_the_truth_with_the_vision_alongside(
    bench: ModuleType,
) -> None:
    env = bench.OracleDrivenEnv(EnvConfig(max_steps=5))
    obs, info = env.reset(seed=0, options={"layout": load_heldout("paper")[0]})
    assert obs == info["state"].id and info["goal"] == info["oracle_goal"]
    for _ in range(3):
        obs, _, terminated, _, info = env.step(action_of(Wheel.FORWARD, Wheel.STOP))
        assert obs == info["state"].id and "vision_state" in info
        assert env.last_vision is not None and not terminated
    assert env.last_vision.frame >= 3


def test_the_scripted_search_turns_full_circles_both_ways_and_reaches_the_goal(
    bench: ModuleType,
) -> None:
    cfg = EnvConfig()
    robot = cfg.world.robot
    turn = bench.full_turn_primitives(cfg)
    assert turn * 2 * robot.wheel_speed / robot.track * cfg.world.control_period >= math.tau
    schedule = bench.search_schedule(cfg)
    assert (bench.SPIN_LEFT, turn) in schedule and (bench.SPIN_RIGHT, turn) in schedule
    assert {a for a, _ in schedule} >= {bench.BACK, bench.STAND, bench.APPROACH}
    log = bench.FrameLog(bench.OracleDrivenEnv(cfg), "scripted")
    bench.run_scripted(log, load_heldout("paper")[0], seed=0)
    (episode,) = log.episodes
    # The spins lose the target; the planner's approaches pass the obstacle to the true goal.
    assert episode.outcome == "goal"
    assert episode.primitives > 2 * turn
    left = episode.images["left"]
    assert len(left) == episode.primitives + 1
    assert max(f.turned_deg for f in left) >= 180.0  # lost during a full turn


@pytest.mark.slow
def test_a_tiny_run_of_every_kind(
    bench: ModuleType, policy_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "closed.json"
    args = ["--policy", str(policy_path), "--count", "2", "--max-steps", "30"]
    args += ["--short-episodes", "2", "--short-steps", "4", "--json", str(out)]
    assert bench.main(args) == 0
    r = json.loads(out.read_text())
    assert list(r["kinds"]) == ["vision", "oracle", "scripted", "short"]
    assert r["layouts"] == ["paper-00", "paper-01"]
    for kind, k in r["kinds"].items():
        episodes = k["per_episode"]
        assert len(episodes) == k["episodes"] == 2
        frames = sum(e["primitives"] for e in episodes) + len(episodes)
        if kind == "short":
            frames -= len(episodes)  # counted before each step, as state_accuracy.py does
        assert k["images"] == 2 * frames
        assert all(e["primitives"] <= 30 for e in episodes)
        assert sum(k["outcomes"].values()) == 2
        for confusion, n in k["appearance_confusions"].items():  # the episodes' add up
            assert sum(e["appearance_confusions"].get(confusion, 0) for e in episodes) == n
    assert r["kinds"]["scripted"]["outcomes"] == {"truncated": 2}
    printed = capsys.readouterr().out
    assert "whole per-image status" in printed and "wrong frames in runs > 20" in printed


def test_the_short_kind_is_the_short_bench(bench: ModuleType) -> None:
    """Its figures equal experiments/state_accuracy.py's on the same episodes."""
    theirs = load("state_accuracy").run(
        argparse.Namespace(episodes=3, steps=6, seed=[2], dump_disagreements=None, dump_limit=0)
    )
    args = ["--kinds", "short", "--short-episodes", "3", "--short-steps", "6", "--short-seed", "2"]
    ours = bench.run(bench.parse_args(args))["kinds"]["short"]
    for key in (
        "images",
        "whole_status_pct",
        "both_seen_images",
        "appearance_pct",
        "position_pct",
        "disparity_pct",
        "lost_side_pct",
        "seen_vs_lost_disagreements",
    ):
        assert ours[key] == pytest.approx(theirs[key], nan_ok=True), key


def test_bad_arguments_are_refused(bench: ModuleType, capsys: pytest.CaptureFixture[str]) -> None:
    for argv in (["--count", "0"], ["--max-steps", "0"], ["--first", "-1"]):
        with pytest.raises(SystemExit) as exc:
            bench.main(argv)
        assert exc.value.code == 2
    assert "--first must be >= 0" in capsys.readouterr().err


def test_easy_starts_move_the_scripted_start_near_the_target(bench: ModuleType) -> None:
    args = ["--kinds", "scripted", "--count", "1", "--max-steps", "3", "--easy-starts"]
    r = bench.run(bench.parse_args(args))
    assert r["easy_starts"] and r["kinds"]["scripted"]["episodes"] == 1
    layout = bench.easy_starts(load_heldout("paper")[:1])[0]
    tx, ty = layout.target.centre
    assert math.hypot(tx - layout.robot.x, ty - layout.robot.y) < 1.6


def test_take_backs_time_the_vision_after_each_true_re_entry(bench: ModuleType) -> None:
    frame = bench.ImageFrame
    seq = [
        frame(NO_C_M, NO_C_M),
        frame(LOST_L, LOST_L, 30.0),
        frame(LOST_L, LOST_L, 200.0),
        frame(NO_C_M, LOST_L),  # back in view after 200°: the vision takes it back 2 later
        frame(NO_C_M, LOST_L),
        frame(NO_C_M, NO_C_M),
        frame(LOST_R, LOST_R, 10.0),
        frame(NO_C_M, LOST_R),  # back after 10°, lost again before the vision has it
        frame(LOST_R, LOST_R, 5.0),
        frame(NO_C_M, NO_C_M),  # back after 5°, taken back at once
    ]
    assert bench.take_backs(seq) == [(200.0, 2), (10.0, None), (5.0, 0)]
    s = bench.summarise([seq], CameraConfig())["take_back"]
    assert s["all"]["re_entries"] == 3 and s["all"]["never_pct"] == round(100 / 3, 1)
    assert s["turned < 180°"]["within_3_frames_pct"] == 50.0
    assert s["turned ≥ 180°"] == {
        "re_entries": 1,
        "within_3_frames_pct": 100.0,
        "never_pct": 0.0,
        "median_delay_frames": 2.0,
    }


def test_layout_seed_draws_fresh_paper_layouts_of_its_own(bench: ModuleType) -> None:
    cfg = EnvConfig()
    fresh = bench.fresh_layouts(1, 3, cfg)
    assert [lay.name for lay in fresh] == ["seed1-00", "seed1-01", "seed1-02"]
    assert all(lay.scenario == "paper" and lay.obstacles for lay in fresh)
    assert bench.fresh_layouts(1, 3, cfg) == fresh  # the seed fixes them
    assert bench.fresh_layouts(2, 3, cfg) != fresh
    held = load_heldout("paper", cfg.layouts)
    assert {lay.robot for lay in fresh}.isdisjoint(lay.robot for lay in held)
    args = bench.parse_args(["--layout-seed", "1", "--count", "2"])
    assert args.layout_seed == 1
