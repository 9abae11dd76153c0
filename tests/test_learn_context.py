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

    def spy(state: int, context: int, bounced: bool = False) -> int:
        lookups.append(context)
        return original(state, context, bounced)

    memory.augment = spy  # type: ignore[method-assign]
    for s, c in RUN:
        seen.append(policy.action(s, capped=c))
    assert lookups == [START, *expected]


def test_a_bounce_is_a_return_to_the_state_of_two_decisions_ago() -> None:
    for renews in (False, True):
        tracker = ContextTracker(renews)
        tracker.reset(0)
        seen = []
        for state, capped in [
            (1, False),
            (0, False),
            (1, False),
            (2, False),
            (2, True),
            (1, False),
        ]:
            tracker.enter(state, capped)
            seen.append(tracker.bounced)
        # 0 -> 1 -> 0 and 1 -> 0 -> 1 bounce; 2 is new; a capped hold in 2 is 2 -> 2 (not a
        # bounce: the state in between is the same), and 1 after it was two decisions ago only
        # without the renewal (2, 2 then 1: two decisions back is 2).
        assert seen == [False, True, True, False, False, not renews]
    start = ContextTracker()
    start.reset(0)
    assert not start.bounced


def test_the_wrapper_and_the_robot_use_a_bounce_row_before_the_context_row() -> None:
    from stereo_sketch.learn.context import BOUNCE

    # 2 has a row for "from 3" and a bounce row; RUN ends 3 -> 2 after leaving 2 for 3.
    memory = MemoryAugmentedStates(4, {2: [3, BOUNCE], 3: [BOUNCE]})
    assert memory.hidden_states == [2]  # bounce rows are no hidden-state memory
    bounce, from3 = memory.augment(2, 3, bounced=True), memory.augment(2, 3)
    assert bounce != from3 and memory.base(bounce) == 2 and memory.context(bounce) == BOUNCE
    assert memory.augment(1, 0, bounced=True) == 1  # no bounce row: the plain row
    for renews in (False, True):
        env = memory.wrap(Scripted(), renews)
        env.reset()
        wrapped = [int(env.step(0)[0]) for _ in RUN[1:]]
        assert wrapped[-1] == bounce and bounce not in wrapped[:-1]

        class File:
            q = np.zeros((memory.n_augmented, 9))
            visits = np.ones((memory.n_augmented, 9), dtype=np.int64)
            max_repeats = None
            cap_renews_context = renews

        File.memory = memory  # type: ignore[attr-defined]
        File.q[bounce, 5] = 1.0
        policy = PolicyFilePolicy(File())
        policy.reset()
        actions = [policy.action(s, capped=c) for s, c in RUN]
        assert actions[-1] == 5 and set(actions[:-1]) == {0}
