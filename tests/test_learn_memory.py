"""Memory-augmented states: the map, the warm start, the wrapper, and that one memory for the
confirmed hidden state lets Q-learning solve what the plain states cannot."""

from __future__ import annotations

import numpy as np
import pytest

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
