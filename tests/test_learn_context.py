"""One context rule: the training loop's recorded contexts, the memory wrapper's and the robot
policy's are the same for the same run of states."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from stereo_sketch.learn.context import START, ContextTracker
from stereo_sketch.learn.episode import Step, play_episode
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.robot.policy import PolicyFilePolicy

# (state, capped) as an episode sees them: a capped hold in 2, then 3, back to 2.
RUN = [(0, False), (1, False), (1, False), (2, False), (2, True), (3, False), (2, False)]


class Scripted(gym.Env[int, int]):
    def __init__(self) -> None:
        self.observation_space = spaces.Discrete(4)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(9)  # type: ignore[assignment]
        self.k = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        self.k = 0
        return RUN[0][0], {}

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        self.k += 1
        state, capped = RUN[self.k]
        return state, 0.0, False, self.k == len(RUN) - 1, {"capped": capped}


@pytest.mark.parametrize("renews", [False, True])
def test_the_loop_the_wrapper_and_the_robot_agree(renews: bool) -> None:
    tracker = ContextTracker(renews)
    tracker.reset(RUN[0][0])
    expected = [tracker.enter(s, c) for s, c in RUN[1:]]
    if renews:
        assert expected == [0, 0, 1, 2, 2, 3]
    else:
        assert expected == [0, 0, 1, 1, 2, 3]
    # The training loop: each step's context is that of the state it left.
    steps: list[Step] = []
    play_episode(
        Scripted(), 0, None, lambda s: 0, steps.append, draws_ahead=False, cap_renews_context=renews
    )
    assert [s.context for s in steps[1:]] == expected[:-1]
    # The memory wrapper: one row for every (state, context) seen.
    contexts = {s: list(range(-1, 4)) for s in range(4)}
    memory = MemoryAugmentedStates(4, contexts)
    env = memory.wrap(Scripted(), renews)
    env.reset()
    wrapped = [int(env.step(0)[0]) for _ in RUN[1:]]
    assert wrapped == [memory.augment(s, c) for (s, _), c in zip(RUN[1:], expected, strict=True)]

    # The robot's policy: the same augmented rows are looked up.
    class File:
        q = np.zeros((memory.n_augmented, 9))
        visits = np.ones((memory.n_augmented, 9), dtype=np.int64)
        max_repeats = None
        cap_renews_context = renews

    File.memory = memory  # type: ignore[attr-defined]
    seen: list[int] = []
    policy = PolicyFilePolicy(File())
    policy.q = np.tile(np.arange(memory.n_augmented)[:, None] * 0.0, (1, 9))
    policy.reset()
    lookups = []
    original = memory.augment

    def spy(state: int, context: int) -> int:
        lookups.append(context)
        return original(state, context)

    memory.augment = spy  # type: ignore[method-assign]
    for s, c in RUN:
        seen.append(policy.action(s, capped=c))
    assert lookups == [START, *expected]
