"""``StereoSketch-v0``: gymnasium conformance, episodes, rewards, determinism, the hold wrapper,
rendering and the snapshot command."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from PIL import Image

import stereo_sketch.sim  # registers the env
from stereo_sketch.cli import main as cli_main
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv, episode_end
from stereo_sketch.sim.layout import Layout, Pose, box, regular_prism
from stereo_sketch.sim.scenarios import load_heldout
from stereo_sketch.sim.world import CollisionType
from stereo_sketch.sim.wrappers import HoldUntilChange
from stereo_sketch.states import GOAL_ID, N_STATES, Appearance

AHEAD = Layout(Pose(1.0, 2.0, 0.0), regular_prism((2.6, 2.0), 0.12, 8, 1.2, 1), ())


def test_check_env_passes() -> None:
    check_env(gym.make(stereo_sketch.sim.ENV_ID).unwrapped, skip_render_check=False)
    check_env(
        gym.make(stereo_sketch.sim.ENV_ID, render_mode="rgb_array", scenario="cluttered").unwrapped
    )


def test_registered_and_spaces() -> None:
    env = gym.make(stereo_sketch.sim.ENV_ID, scenario="open")
    assert env.action_space == spaces.Discrete(9)
    assert env.observation_space == spaces.Discrete(N_STATES)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    assert info["state"].id == obs
    assert info["layout"].scenario == "open"
    env.close()


def test_bad_modes_and_calls_are_rejected() -> None:
    with pytest.raises(ValueError):
        StereoSketchEnv(obs_mode="sonar")
    with pytest.raises(ValueError):
        StereoSketchEnv(scenario="maze")
    env = StereoSketchEnv()
    with pytest.raises(RuntimeError):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.step(9)
    with pytest.raises(ValueError):
        env.reset(options={"layuot": AHEAD})


def _run(seed: int, actions: list[int]) -> list[tuple[Any, ...]]:
    env = StereoSketchEnv(scenario="cluttered")
    obs, info = env.reset(seed=seed)
    out: list[tuple[Any, ...]] = [(obs, info["pose"])]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs, info["pose"], reward, terminated, truncated))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs, info["pose"]))
    return out


def test_same_seed_same_run() -> None:
    actions = np.random.default_rng(2).integers(0, 9, size=150).tolist()
    assert _run(7, actions) == _run(7, actions)
    assert _run(7, actions) != _run(8, actions)


def test_images_do_not_change_the_run_and_come_in_info() -> None:
    plain = StereoSketchEnv(scenario="paper")
    imaging = StereoSketchEnv(scenario="paper", images=True)
    o1, _ = plain.reset(seed=3)
    o2, info = imaging.reset(seed=3)
    assert o1 == o2
    frame = info["frame"]
    for cam in (frame.left, frame.right):
        assert cam.image.shape == (240, 256) and cam.image.dtype == np.uint8
        assert cam.geometry.ids.shape == (240, 256)
        assert cam.geometry.depth.dtype == np.float32
    for a in (0, 0, 3, 3, 4):
        r1 = plain.step(a)
        r2 = imaging.step(a)
        assert r1[0] == r2[0] and r1[4]["pose"] == r2[4]["pose"]
    assert "frame" in r2[4] and "frame" not in r1[4]


def test_driving_straight_at_a_target_ahead_reaches_the_goal() -> None:
    env = StereoSketchEnv()
    obs, info = env.reset(seed=0, options={"layout": AHEAD})
    assert info["left"].status.appearance is Appearance.NO_OCCLUSION
    rewards = []
    for _ in range(60):
        obs, reward, terminated, truncated, info = env.step(0)
        rewards.append(reward)
        if terminated:
            break
    assert terminated and not truncated
    assert obs == GOAL_ID and info["goal"] and not info["collision"]
    assert float(rewards[-1]) == 1.0 and sum(float(r) for r in rewards[:-1]) == 0.0
    # The goal comes before the footprint touches the target (front 0.2 m ahead of centre).
    assert info["pose"].x + 0.2 < 2.6 - 0.11


def test_collision_ends_the_episode_without_reward() -> None:
    wall = box((2.0, 2.0), (0.1, 1.0), 0.0, 0.5, 2)
    layout = Layout(Pose(1.0, 2.0, 0.0), regular_prism((3.4, 2.0), 0.12, 8, 1.2, 1), (wall,))
    env = StereoSketchEnv()
    env.reset(seed=0, options={"layout": layout.to_json()})  # a JSON dict works too
    for _ in range(60):
        _, reward, terminated, truncated, info = env.step(0)
        if terminated:
            break
    assert terminated and not truncated
    assert info["collision"] and info["hit"] == "obstacle" and reward == 0.0


def test_touching_the_target_before_the_goal_is_a_collision() -> None:
    # The target is 0.25 m left of the path: the footprint's corner clips it, and the left
    # camera never sees it right of centre, as the goal needs.
    layout = Layout(Pose(1.0, 2.0, 0.0), regular_prism((1.8, 2.25), 0.12, 8, 1.2, 1), ())
    env = StereoSketchEnv()
    env.reset(seed=0, options={"layout": layout})
    for _ in range(60):
        _, reward, terminated, _, info = env.step(0)
        if terminated:
            break
    assert info["hit"] == "target" and info["collision"] and reward == 0.0


def test_step_limit_truncates() -> None:
    env = StereoSketchEnv(config=EnvConfig(max_steps=3))
    env.reset(seed=0, options={"layout": AHEAD})
    flags = [env.step(4)[2:4] for _ in range(3)]
    assert flags == [(False, False), (False, False), (False, True)]


def test_scenario_option_and_heldout_layout() -> None:
    env = StereoSketchEnv(scenario="open")
    _, info = env.reset(seed=0, options={"scenario": "cluttered"})
    assert len(info["layout"].obstacles) == 3
    held = load_heldout("paper")[0]
    _, info = env.reset(options={"layout": held})
    assert info["layout"] == held
    assert info["pose"] == held.robot


def test_render_rgb_array_shows_top_view_and_both_cameras() -> None:
    env = StereoSketchEnv(render_mode="rgb_array")
    env.reset(seed=0, options={"layout": AHEAD})
    env.step(0)
    picture = env.render()
    assert picture is not None
    assert picture.dtype == np.uint8 and picture.ndim == 3 and picture.shape[2] == 3
    assert picture.shape[0] >= 240 and picture.shape[1] >= 240 + 2 * 256
    top = picture[:240, :240].astype(int)
    red = (top[..., 0] > 180) & (top[..., 1] < 100)
    assert red.any()  # the target
    with pytest.warns(UserWarning, match="render_mode"):
        assert StereoSketchEnv().render() is None


class _Counter(gym.Env[int, int]):
    """A toy discrete env: action 1 advances the observation every ``period`` steps, action 0
    leaves it alone; observation 3 ends the episode."""

    def __init__(self, period: int) -> None:
        self.observation_space = spaces.Discrete(100)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(2)  # type: ignore[assignment]
        self.period = period
        self.t = 0
        self.pushes = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self.t = self.pushes = 0
        return 0, {}

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        self.t += 1
        self.pushes += action
        obs = self.pushes // self.period
        return obs, 0.5, obs >= 3, False, {"t": self.t}


def test_hold_until_change_repeats_until_the_observation_changes() -> None:
    env = HoldUntilChange(_Counter(period=4), max_repeats=10)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(1)
    assert (obs, info["primitives"], info["t"], reward) == (1, 4, 4, 2.0)
    assert not terminated and not truncated and not info["capped"]
    obs, _, terminated, _, info = env.step(1)
    assert (obs, info["primitives"]) == (2, 4)
    # Action 0 never changes the observation: the cap ends the hold, not the episode.
    obs, reward, terminated, truncated, info = env.step(0)
    assert info["primitives"] == 10 and info["capped"] and not truncated and not terminated
    assert (obs, reward) == (2, 5.0)
    obs, _, _, _, info = env.step(1)  # the learner chooses again in the same state
    assert (obs, info["primitives"], info["capped"]) == (3, 4, False)
    env.reset()
    for _ in range(2):
        env.step(1)
    obs, _, terminated, truncated, info = env.step(1)  # the episode's end stops the hold
    assert (obs, terminated, truncated, info["capped"]) == (3, True, False, False)
    with pytest.raises(TypeError):
        HoldUntilChange(gym.make("CartPole-v1"))


def test_hold_until_change_on_the_robot() -> None:
    env = HoldUntilChange(StereoSketchEnv(), max_repeats=30)
    obs, _ = env.reset(seed=0, options={"layout": AHEAD})
    new, _, terminated, truncated, info = env.step(0)
    assert new != obs or terminated or truncated
    assert 1 <= info["primitives"] <= 30
    assert info["steps"] == info["primitives"]


def test_sim_snapshot_writes_a_picture_of_a_paper_layout(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "snap.png"
    assert cli_main(["sim-snapshot", "--scenario", "paper", "--seed", "0", "--out", str(out)]) == 0
    picture = np.asarray(Image.open(out))
    assert picture.shape[0] >= 240 and picture.shape[2] == 3
    printed = capsys.readouterr().out
    assert "wrote" in printed and ("LO" in printed or "RO" in printed or "CO" in printed)
    held = tmp_path / "held.png"
    assert (
        cli_main(
            [
                "sim-snapshot",
                "--heldout",
                "cluttered-01",
                "--action",
                "0",
                "--steps",
                "3",
                "--light-patches",
                "3",
                "--out",
                str(held),
            ]
        )
        == 0
    )
    assert held.exists()
    assert cli_main(["sim-snapshot", "--heldout", "nope", "--out", str(held)]) == 2
    assert math.isfinite(picture.mean())


def test_a_collision_is_never_a_goal() -> None:
    other = GOAL_ID + 1
    assert episode_end(GOAL_ID, GOAL_ID, None) == (True, True, False)
    assert episode_end(GOAL_ID, GOAL_ID, CollisionType.TARGET) == (True, True, False)
    assert episode_end(GOAL_ID, GOAL_ID, CollisionType.OBSTACLE) == (False, False, True)
    assert episode_end(GOAL_ID, GOAL_ID, CollisionType.BOUNDARY) == (False, False, True)
    assert episode_end(other, other, CollisionType.TARGET) == (False, False, True)
    # In vision mode the observation is the vision's: a false goal is not the true one.
    assert episode_end(GOAL_ID, other, None) == (True, False, False)
    assert episode_end(other, GOAL_ID, None) == (False, True, False)


def test_standing_still_is_idle_and_a_capped_hold_of_it_is_learned_as_idle() -> None:
    from stereo_sketch.actions import STOP_ACTION
    from stereo_sketch.learn.episode import Step, play_episode

    env = StereoSketchEnv()
    env.reset(seed=0, options={"layout": AHEAD})
    _, _, _, _, info = env.step(STOP_ACTION)
    assert info["idle"] is True
    _, _, _, _, info = env.step(0)
    assert info["idle"] is False
    # Held to the cap, standing still changes nothing: the learner's step is idle; a drive
    # that changes the state is not.
    held = HoldUntilChange(StereoSketchEnv(), max_repeats=5)
    plan = iter([STOP_ACTION, 0] + [0] * 500)
    steps: list[Step] = []
    play_episode(
        held,
        0,
        {"layout": AHEAD},
        lambda s: next(plan),
        steps.append,
        draws_ahead=False,
        cap_renews_context=True,
    )
    assert steps[0].action == STOP_ACTION and steps[0].capped and steps[0].idle
    assert steps[0].primitives == 5 and steps[0].next_state == steps[0].state
    assert not any(s.idle for s in steps[1:])
