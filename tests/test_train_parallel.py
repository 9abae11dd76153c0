"""Parallel training with one learner (``train --workers N --sync-every K``): reproducible for a
given seed, N and K; it learns; a resume continues the same rounds; workers 1 is the online
learner."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stereo_sketch.cli import main
from stereo_sketch.learn.actors import _snapshot, apply_episode, play, run_parallel
from stereo_sketch.learn.policy_file import read_policy
from stereo_sketch.learn.qlearner import QConfig, QLearner
from tests.learn_envs import GridWorld, GridWorldFactory, StartSchedule

CFG = QConfig(alpha=0.5, gamma=0.9, epsilon_decay_episodes=150, trace_lambda=0.8, trace="sarsa")


def parallel_run(workers: int, sync_every: int, episodes: int = 200) -> QLearner:
    learner = QLearner(25, 4, CFG, seed=3)
    rounds: list[int] = []
    run_parallel(
        learner,
        GridWorldFactory(),
        None,
        workers=workers,
        sync_every=sync_every,
        episodes=episodes,
        steps=None,
        reset_options=None,
        transitions=None,
        on_episode=lambda s: None,
        on_round=lambda: rounds.append(learner.episodes_done),
        max_seconds=None,
    )
    assert rounds == list(range(workers * sync_every, episodes + 1, workers * sync_every))
    return learner


def test_a_parallel_run_is_reproducible_and_learns_the_maze() -> None:
    a, b = parallel_run(2, 5), parallel_run(2, 5)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    assert [h.episode for h in a.history] == list(range(200))
    assert a.history == b.history
    # Another K is another algorithm (a staler snapshot), so other values.
    assert not np.array_equal(a.q, parallel_run(2, 10).q)
    # The greedy policy walks the shortest path (8 moves) to the goal.
    env = GridWorld()
    state, _ = env.reset(seed=0)
    for _ in range(8):
        state, reward, terminated, _, _ = env.step(int(np.argmax(a.q[state])))
    assert terminated and reward == 1.0


def test_one_actor_per_round_of_one_is_the_online_rule_on_its_own_draws() -> None:
    # K = 1 with one worker: every episode acts on the Q after all the episodes before it, so
    # the learner learns exactly what an online learner with the actor's draws would.
    learner = parallel_run(1, 1, episodes=30)
    again = QLearner(25, 4, CFG, seed=3)
    env = GridWorld()
    for i in range(30):
        steps, outcome = play(env, again.q, CFG, 3, i, again.exploration_value(i), None)
        apply_episode(again, i, again.exploration_value(i), steps, outcome, None)
    np.testing.assert_array_equal(learner.q, again.q)


def test_two_actors_learn_what_rounds_played_on_the_round_start_snapshot_give() -> None:
    # The learner learns each episode as soon as it and the round's earlier ones are back,
    # while the actors play on: the same as playing the whole round on the snapshot taken at
    # its start and learning its episodes in index order afterwards.
    learner = parallel_run(2, 5, episodes=40)
    again = QLearner(25, 4, CFG, seed=3)
    env = GridWorld()
    for base in range(0, 40, 10):
        snapshot = again.q.copy()
        played = [
            play(env, snapshot, CFG, 3, i, again.exploration_value(i), None)
            for i in range(base, base + 10)
        ]
        for i, (steps, outcome) in enumerate(played, start=base):
            apply_episode(again, i, again.exploration_value(i), steps, outcome, None)
    np.testing.assert_array_equal(learner.q, again.q)
    assert learner.history == again.history


def test_actors_draw_the_reset_options_the_learner_would_have() -> None:
    # A picklable schedule goes to the actors as it was at the round's start and they draw
    # each episode's options; a lambda cannot, so the learner draws them: the same run.
    def run(schedule: StartSchedule, shipped: bool) -> QLearner:
        learner = QLearner(25, 4, CFG, seed=3)
        options = schedule if shipped else lambda i, rng: schedule(i, rng)
        assert (_snapshot(options) is not None) == shipped
        run_parallel(
            learner,
            GridWorldFactory(),
            None,
            workers=2,
            sync_every=4,
            episodes=48,
            steps=None,
            reset_options=options,
            transitions=None,
            on_episode=lambda s: schedule.observe(s.success),
            on_round=lambda: None,
            max_seconds=None,
        )
        return learner

    a, b = run(StartSchedule(), True), run(StartSchedule(), False)
    assert a.history == b.history
    np.testing.assert_array_equal(a.q, b.q)


SHORT = ["--episodes", "24", "--memory-episodes", "12", "--checkpoint-every", "8", "--quiet"]
SHORT += ["--detect-min-samples", "12", "--detect-min-context", "4", "--max-repeats", "10"]
SHORT += ["--workers", "2", "--sync-every", "3"]


@pytest.fixture(scope="module")
def whole(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("parallel")
    assert main(["train", *SHORT, "--out", str(out)]) == 0
    return out


def test_train_with_two_workers_is_reproducible_and_resumes_exactly(
    whole: Path, tmp_path: Path
) -> None:
    again, split = tmp_path / "again", tmp_path / "split"
    assert main(["train", *SHORT, "--out", str(again)]) == 0
    a, b = read_policy(whole / "policy.npz"), read_policy(again / "policy.npz")
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    # Interrupted in the plain phase's third round, resumed from the checkpoint at its
    # second round's end (episode 12, the first round end after 8).
    assert main(["train", *SHORT, "--out", str(split), "--interrupt-after", "15"]) == 130
    assert read_policy(split / "checkpoint.npz").to_learner().episodes_done == 12
    assert main(["train", *SHORT, "--out", str(split), "--resume"]) == 0
    c = read_policy(split / "policy.npz")
    np.testing.assert_array_equal(a.q, c.q)
    np.testing.assert_array_equal(a.visits, c.visits)
    ja = json.loads((whole / "train.json").read_text())
    jc = json.loads((split / "train.json").read_text())
    assert ja["episodes"] == jc["episodes"] == 24 + (12 if a.memory is not None else 0)


@pytest.mark.slow
def test_checkpoint_selection_with_two_workers_leaves_the_learning_alone(tmp_path: Path) -> None:
    # 80 plain episodes: enough for this seed's hidden states, so the memory phase runs.
    args = [*SHORT, "--episodes", "80"]
    plain, selected = tmp_path / "plain", tmp_path / "selected"
    assert main(["train", *args, "--out", str(plain)]) == 0
    assert main(["train", *args, "--select-every", "6", "--select-layouts", "1",
                 "--out", str(selected)]) == 0  # fmt: skip
    a, last = read_policy(plain / "policy.npz"), read_policy(selected / "policy_last.npz")
    assert a.memory is not None, "no hidden state: the memory phase and the selection did not run"
    np.testing.assert_array_equal(a.q, last.q)
    np.testing.assert_array_equal(a.visits, last.visits)
    log = json.loads((selected / "train.json").read_text())["selection"]["log"]
    assert [e["episode"] for e in log] == [6, 12]
