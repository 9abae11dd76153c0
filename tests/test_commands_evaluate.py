"""``stereo-sketch evaluate`` and ``episode``: tables, JSON, intervals, baselines, Table 2 rows,
snapshots, and clear errors for a bad policy file."""

from __future__ import annotations

import argparse
import itertools
import json
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from stereo_sketch.actions import Wheel, action_of
from stereo_sketch.cli import main
from stereo_sketch.commands.episode import (
    SnapshotRecorder,
    layout_from_args,
    outcome_name,
    play,
    table2,
)
from stereo_sketch.experiments.evaluation import (
    EpisodeResult,
    easy_starts,
    heldout_layouts,
    run_episode,
    summarise,
)
from stereo_sketch.learn.policy_file import PolicyFile, write_policy
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.sim.scenarios import load_heldout
from stereo_sketch.states import (
    N_STATES,
    Appearance,
    Disparity,
    ImageStatus,
    Position,
    Side,
    StereoState,
)
from tests.hand_policies import write_stereo_policy

BACK_LEFT = action_of(Wheel.STOP, Wheel.BACKWARD)


@pytest.fixture()
def policy_path(tmp_path: Path) -> Path:
    """A hand-made policy: back up with the right wheel first, otherwise drive ahead."""
    learner = QLearner(N_STATES, 9)
    learner.q[:, action_of(Wheel.FORWARD, Wheel.FORWARD)] = 0.5
    learner.q[:40, BACK_LEFT] = 0.9
    return write_stereo_policy(tmp_path / "policy.npz", learner, 20)


@pytest.mark.slow
def test_evaluate_prints_a_table_and_writes_json(
    policy_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "eval.json"
    args = ["evaluate", "--policy", str(policy_path), "--count", "3", "--json", str(out)]
    assert main([*args, "--baseline", "privileged", "--baseline", "random"]) == 0
    text = capsys.readouterr().out
    assert "success rate" in text and "95% interval" in text and "metres to goal" in text
    data = json.loads(out.read_text())
    assert data["layouts"] == 3 and set(data["results"]) == {
        f"policy {policy_path}",
        "privileged",
        "random",
    }
    priv = data["results"]["privileged"]["summary"]
    assert priv["success_rate"]["value"] == 1.0  # the map-based controller reaches every goal
    assert priv["mean_metres_to_goal"]["low"] <= priv["mean_metres_to_goal"]["value"]
    names = [e["layout"] for e in data["results"]["random"]["episodes"]]
    assert names == ["paper-00", "paper-01", "paper-02"]


def test_bad_policy_files_give_a_clear_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04 not really")
    assert main(["evaluate", "--policy", str(broken), "--count", "1"]) == 2
    assert "truncated or corrupt" in capsys.readouterr().err
    other = tmp_path / "other.npz"
    write_policy(other, PolicyFile.from_learner(QLearner(10, 9)))
    assert main(["episode", "--policy", str(other)]) == 2
    assert "another state space" in capsys.readouterr().err


def test_episode_prints_table_2(
    policy_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    snaps = tmp_path / "snaps"
    json_out = tmp_path / "ep.json"
    args = ["episode", "--policy", str(policy_path), "--heldout", "paper-01"]
    assert main([*args, "--snapshots", str(snaps), "--json", str(json_out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("layout paper-01:")
    assert lines[1].split() == ["state", "step", "left", "right", "L", "R"]
    first = lines[2].split()
    assert first[0].startswith("1*(1") and len(first) == 5
    assert first[3] in "FSB" and first[4] in "FSB"
    data = json.loads(json_out.read_text())
    assert len(list(snaps.glob("step_*.png"))) == len(data["steps"]) == len(lines) - 2


def test_play_rows_cover_every_primitive(policy_path: Path) -> None:
    layout = load_heldout("paper")[2]
    steps, result = play(policy_path, layout)
    assert steps[0].first_primitive == 1
    for a, b in itertools.pairwise(steps):
        assert b.first_primitive == a.last_primitive + 1
    assert steps[-1].last_primitive == result["primitives"]
    assert table2(steps).splitlines()[0].startswith("state step")
    assert not steps[0].marked  # no recorder, no marks
    assert isinstance(SnapshotRecorder, type)


def test_summary_intervals() -> None:
    results = [
        EpisodeResult(f"l{i}", i < 8, i == 9, i == 8, 10 + i, 50, 2.0 + 0.1 * i) for i in range(10)
    ]
    s = summarise(results)
    assert s.success.value == 0.8 and s.success.low < 0.8 < s.success.high
    assert s.collision.value == 0.1
    assert s.actions_to_goal.value == pytest.approx(np.mean([10 + i for i in range(8)]))
    assert "mean actions to goal" in s.table()


def test_failures_are_counted_by_cause() -> None:
    def result(success: bool, hit: str | None = None, truncated: bool = False) -> EpisodeResult:
        return EpisodeResult(
            "l", success, hit is not None, truncated, 3, 9, 1.0, hit=hit, backed_up=success
        )

    results = [
        result(True),
        result(True),
        result(False, "wall"),
        result(False, "obstacle"),
        result(False, "obstacle"),
        result(False, truncated=True),
        result(False),  # stopped where the vision said goal
    ]
    s = summarise(results)
    assert s.failures == {"wall": 1, "obstacle": 2, "target": 0, "truncation": 1, "other": 1}
    assert s.backed_up == 2 and s.to_json()["successes_backed_up_first"] == 2
    assert "wall 1, obstacle 2, target 0, truncation 1, other 1" in s.table()
    assert "backed up first        2 of 2 successes" in s.table()


class _Scripted(gym.Env[int, int]):
    """Reports a scripted true state per step, for the backed-up rule."""

    def __init__(self, states: list[StereoState]) -> None:
        # Discrete is typed over np.int64 but holds Python ints just as well (as in the env).
        self.observation_space = spaces.Discrete(N_STATES)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(9)  # type: ignore[assignment]
        self.states = states
        self.t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        self.t = 0
        return 0, {"state": self.states[0]}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        self.t += 1
        done = self.t == len(self.states) - 1
        info = {"state": self.states[self.t], "oracle_goal": done, "collision": False}
        return self.t, float(done), done, False, info


def test_an_episode_backed_up_first_only_while_the_target_is_occluded_before_it_is_lost() -> None:
    back = action_of(Wheel.BACKWARD, Wheel.BACKWARD)
    occluded = StereoState(
        ImageStatus.seen(Appearance.COMPLETELY_OCCLUDED, Position.RIGHT, Disparity.MIDDLE),
        ImageStatus.seen(Appearance.RIGHT_OCCLUDED, Position.CENTRE, Disparity.MIDDLE),
    )
    clear = StereoState(
        ImageStatus.seen(Appearance.NO_OCCLUSION, Position.RIGHT, Disparity.NEAR),
        ImageStatus.seen(Appearance.NO_OCCLUSION, Position.LEFT, Disparity.NEAR),
    )
    lost = StereoState(ImageStatus.lost_into(Side.LEFT), ImageStatus.lost_into(Side.LEFT))
    layout = load_heldout("paper")[0]

    def backing(_obs: int) -> int:
        return back

    # Backing up from the occluded start counts; from a clear view, or once lost, it does not.
    for states, expected in (
        ([occluded, clear, clear], True),
        ([clear, occluded, clear], True),
        ([clear, clear, clear], False),
        ([lost, occluded, clear], False),
    ):
        r = run_episode(_Scripted(states), backing, layout)
        assert r.success and r.backed_up is expected, states
    assert not run_episode(_Scripted([occluded, clear]), lambda _o: 0, layout).backed_up


def test_heldout_extension_continues_the_packaged_set() -> None:
    packaged = load_heldout("paper")
    more = heldout_layouts("paper", 12)
    assert more[:10] == packaged
    assert [lay.name for lay in more[10:]] == ["paper-10", "paper-11"]
    assert more[10] not in packaged


def test_easy_starts_move_the_robot_near_the_target_reproducibly() -> None:
    layouts = heldout_layouts("paper", 6)
    easy = easy_starts(layouts)
    assert easy == easy_starts(layouts)  # a fixed held-out sub-stream
    moved = 0
    for far, near in zip(layouts, easy, strict=True):
        assert near.target == far.target and near.obstacles == far.obstacles
        if near == far:
            continue  # no valid start near this target: the layout's own start is kept
        moved += 1
        tx, ty = near.target.centre
        d_far = float(np.hypot(far.robot.x - tx, far.robot.y - ty))
        d_near = float(np.hypot(near.robot.x - tx, near.robot.y - ty))
        assert 1.2 <= d_near <= 1.2 + 0.15 * max(d_far - 1.2, 0.0) + 1e-9
    assert moved == len(layouts)


@pytest.mark.slow
def test_episode_from_an_easy_start(
    policy_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    json_out = tmp_path / "ep.json"
    args = ["episode", "--policy", str(policy_path), "--heldout", "paper-04", "--easy-start"]
    assert main([*args, "--json", str(json_out)]) == 0
    assert capsys.readouterr().out.startswith("layout paper-04:")
    moved = easy_starts(heldout_layouts("paper", 5))[4]
    assert moved.robot != load_heldout("paper")[4].robot
    ns = argparse.Namespace(scenario="paper", heldout="paper-04", easy_start=True, seed=0)
    assert layout_from_args(ns) == moved
    assert main(["episode", "--policy", str(policy_path), "--easy-start"]) == 2
    assert "--easy-start needs --heldout" in capsys.readouterr().err


def test_episode_outcome_names() -> None:
    base = {"success": False, "collision": False, "truncated": False}
    assert outcome_name({**base, "success": True}) == "goal"
    assert outcome_name({**base, "collision": True}) == "collision"
    assert outcome_name({**base, "truncated": True}) == "truncated"
    assert "vision said goal" in outcome_name(base)


def test_evaluate_refuses_a_heldout_set_drawn_for_another_room(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from stereo_sketch.sim import scenarios

    packaged = scenarios._packaged()
    stale = {**packaged, "scenario_config": {**packaged["scenario_config"], "arena": [4.0, 4.0]}}
    monkeypatch.setattr(scenarios, "_packaged", lambda: stale)
    assert main(["evaluate", "--baseline", "random", "--count", "2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stereo-sketch evaluate: the held-out layouts were drawn with another")
    assert "arena: [4.0, 4.0] in the file, [8.0, 8.0] here" in err


class _EndsAtOnce(gym.Env[int, int]):
    """One step, ending with the given ``info`` (what the vision-mode env reports at its end)."""

    def __init__(self, info: dict[str, bool]) -> None:
        self.observation_space = spaces.Discrete(2)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(1)  # type: ignore[assignment]
        self.info = info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        return 0, {}

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        return 1, float(self.info.get("goal", False)), True, False, dict(self.info)


@pytest.mark.parametrize(
    ("info", "success", "false_goal"),
    [
        ({"goal": True, "oracle_goal": False, "collision": False}, False, True),  # vision only
        ({"goal": True, "oracle_goal": True, "collision": False}, True, False),
        ({"goal": False, "oracle_goal": False, "collision": True}, False, False),
        ({"goal": True, "collision": False}, True, False),  # oracle mode: no oracle_goal key
    ],
)
def test_a_goal_only_the_vision_saw_is_a_false_goal(
    info: dict[str, bool], success: bool, false_goal: bool
) -> None:
    layout = load_heldout("paper")[0]
    r = run_episode(_EndsAtOnce(info), lambda _s: 0, layout)
    assert (r.success, r.false_goal) == (success, false_goal)


def test_false_goals_are_counted_in_the_summary_table_and_json() -> None:
    results = [
        EpisodeResult(f"l{i}", i < 5, False, False, 3, 30, 1.0, false_goal=i >= 7)
        for i in range(10)
    ]
    s = summarise(results)
    assert s.false_goal.value == pytest.approx(0.3)
    assert s.false_goal.low < 0.3 < s.false_goal.high
    assert s.to_json()["false_goal_rate"]["value"] == pytest.approx(0.3)
    assert "false goal rate" in s.table()
    assert summarise(results[:5]).false_goal.value == 0.0


def test_evaluate_in_vision_mode_reports_false_goals(
    policy_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "eval.json"
    args = ["evaluate", "--policy", str(policy_path), "--count", "1", "--obs-mode", "vision"]
    assert main([*args, "--json", str(out)]) == 0
    assert "false goal rate" in capsys.readouterr().out
    data = json.loads(out.read_text())
    (result,) = data["results"].values()
    episode = result["episodes"][0]
    assert "false_goal_rate" in result["summary"] and isinstance(episode["false_goal"], bool)
    assert not (episode["false_goal"] and episode["success"])
