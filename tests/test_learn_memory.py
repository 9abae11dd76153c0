"""Memory-augmented states: the map, the warm start, the wrapper, and that one memory for the
confirmed hidden state lets Q-learning solve what the plain states cannot."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.qlearner import QConfig, QLearner
from stereo_sketch.learn.transitions import START, TransitionModel
from tests.learn_envs import S1, S2, AliasEnv, X


def test_map_and_warm_start() -> None:
    memory = MemoryAugmentedStates(5, {3: [1, 0, START], 1: [4]})
    assert memory.n_augmented == 5 + 3
    assert memory.hidden_states == [1, 3]
    assert memory.augment(1, 4) == 5  # hidden state 1 first (sorted), then 3's contexts
    assert memory.augment(3, 0) == 6 and memory.augment(3, 1) == 7
    assert memory.augment(3, 2) == 3 and memory.augment(3, START) == 3  # unknown context
    assert memory.augment(2, 0) == 2
    assert [memory.base(i) for i in range(8)] == [0, 1, 2, 3, 4, 1, 3, 3]
    assert memory.context(7) == 1 and memory.context(2) is None
    q = np.arange(10.0).reshape(5, 2)
    warm = memory.warm_start(q)
    np.testing.assert_array_equal(warm[:5], q)
    np.testing.assert_array_equal(warm[6], q[3])
    again = MemoryAugmentedStates.from_array(5, memory.to_array())
    assert again.table == memory.table
    with pytest.raises(ValueError):
        MemoryAugmentedStates(5, {7: [0]})
    with pytest.raises(ValueError):
        memory.warm_start(np.zeros((4, 2)))


def success(learner: QLearner, env: object, episodes: int = 400) -> float:
    wins = 0
    for i in range(episodes):
        obs, _ = env.reset(seed=10_000 + i)  # type: ignore[attr-defined]
        done = False
        reward = 0.0
        while not done:
            obs, r, terminated, truncated, _ = env.step(learner.greedy(obs))  # type: ignore[attr-defined]
            reward += float(r)
            done = terminated or truncated
        wins += reward > 0
    return wins / episodes


def test_memory_for_the_confirmed_state_solves_the_aliased_env() -> None:
    env = AliasEnv()
    model = TransitionModel(12, 2)
    cfg = QConfig(
        alpha=0.1, gamma=0.9, epsilon_start=1.0, epsilon_end=0.1, epsilon_decay_episodes=1500
    )
    plain = QLearner(12, 2, cfg, seed=0)
    plain.fit(env, episodes=3000, transitions=model)
    report = model.detect()
    assert report.confirmed == [X]
    memory = MemoryAugmentedStates(12, report.contexts)
    assert memory.n_augmented == 14 and memory.augment(X, S1) != memory.augment(X, S2)

    wrapped = memory.wrap(AliasEnv())
    learner = QLearner(memory.n_augmented, 2, cfg, seed=0)
    learner.q = memory.warm_start(plain.q)
    learner.fit(wrapped, episodes=3000)
    # Episodes of kind A (half of them) are now always solved; kind B stays a coin toss
    # after the hint (W needs more than one memory): about 0.5 + 0.5 * 0.8 = 0.9 in all.
    plain_rate = success(plain, AliasEnv())
    memory_rate = success(learner, memory.wrap(AliasEnv()))
    assert plain_rate < 0.8
    assert memory_rate > plain_rate + 0.2
    obs, info = wrapped.reset(seed=1)
    assert info["raw_state"] == obs  # a start state has no memory


class BlindDriveEnv(gym.Env[int, int]):
    """The target lost past an obstacle, as a two-observation POMDP with capped holds.

    Observation 0 ("at the edge"): action 0 loses the target (observation 1, true place A).
    Observation 1 ("lost") is aliased: in A, action 0 drives on blind and the hold ends at the
    cap (``capped``, still observation 1, now true place B past the obstacle), action 1 turns
    back to the edge; in B, action 1 turns to the goal and action 0 drives into the wall (a
    collision: terminal, no reward). The only way is 0 → drive → turn.
    """

    def __init__(self) -> None:
        self.observation_space = spaces.Discrete(2)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(2)  # type: ignore[assignment]
        self._true = "edge"
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self._true, self._steps = "edge", 0
        return 0, {}

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        self._steps += 1
        truncated = self._steps >= 30
        if self._true == "edge":
            if action == 0:
                self._true = "A"
                return 1, 0.0, False, truncated, {"primitives": 1}
            return 0, 0.0, False, truncated, {"primitives": 1, "capped": True}
        if self._true == "A":
            if action == 0:
                self._true = "B"
                return 1, 0.0, False, truncated, {"primitives": 5, "capped": True}
            self._true = "edge"
            return 0, 0.0, False, truncated, {"primitives": 1}
        if action == 1:
            return 1, 1.0, True, False, {"primitives": 1, "goal": True}
        return 1, 0.0, True, False, {"primitives": 1, "collision": True}


def greedy_reaches_goal(learner: QLearner, env: gym.Env[int, int]) -> bool:
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, reward, terminated, truncated, _ = env.step(learner.greedy(int(obs)))
        if terminated or truncated:
            return float(reward) > 0.0
    return False


def test_a_capped_hold_renews_the_context_only_when_asked() -> None:
    memory = MemoryAugmentedStates(2, {1: [0, 1]})  # "lost" from the edge, "lost" after a cap
    for renew in (False, True):
        env = memory.wrap(BlindDriveEnv(), cap_renews_context=renew)
        obs, _ = env.reset(seed=0)
        assert obs == 0
        obs, *_ = env.step(0)
        assert obs == memory.augment(1, 0) == 2  # entered from the edge
        obs, *_, info = env.step(0)  # the blind drive, ended by the cap
        assert info["raw_state"] == 1 and info["capped"]
        # Renewed, the context is now "lost" itself; otherwise the edge is remembered still.
        assert obs == (memory.augment(1, 1) if renew else memory.augment(1, 0))
        assert obs == (3 if renew else 2)


@pytest.mark.parametrize("renew", [False, True])
def test_one_memory_learns_a_bounded_blind_drive_when_the_cap_renews_the_context(
    renew: bool,
) -> None:
    cfg = QConfig(
        alpha=0.3,
        gamma=0.95,
        discount_per_primitive=True,
        epsilon_start=1.0,
        epsilon_end=0.1,
        epsilon_decay_episodes=300,
        cap_renews_context=renew,
    )
    # The transition model sees the self-context only when the cap renews it.
    model = TransitionModel(2, 2)
    QLearner(2, 2, cfg, seed=1).fit(BlindDriveEnv(), episodes=200, transitions=model)
    assert (1 in model.contexts_of(1, 1)) == renew
    memory = MemoryAugmentedStates(2, {1: model.contexts_of(1, 1)})
    learner = QLearner(memory.n_augmented, 2, cfg, seed=1)
    env = memory.wrap(BlindDriveEnv(), cap_renews_context=renew)
    learner.fit(env, episodes=800)
    # Without the renewal "lost" after the blind drive looks like "lost" before it, so no
    # deterministic policy gets through (drive → wall, turn → back to the edge).
    assert greedy_reaches_goal(learner, env) == renew
    plain = QLearner(2, 2, cfg, seed=1)
    plain.fit(BlindDriveEnv(), episodes=800)
    assert not greedy_reaches_goal(plain, BlindDriveEnv())
