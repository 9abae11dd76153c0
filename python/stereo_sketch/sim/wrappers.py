"""The paper's action: a primitive repeated until the observed state changes (paper §5.1).

One change of the image often needs several control periods far from the target and only one
near it (the "state-action deviation problem"); holding the primitive until the state changes
makes one learner step one state transition. A cap bounds the hold: a primitive that never
changes the state (driving into open space, turning with the target lost) ends the *action*
after ``max_repeats`` primitives, and the learner chooses again in the same state. The episode
goes on: moving blind for a while (past an obstacle, with the target lost) is a legitimate
step, and only the env's own step limit truncates an episode. The learner sees a capped hold as
a self-transition, which costs it a discount (γ per action, or γ^k for k primitives), so
standing still never beats a move that makes progress.
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
from gymnasium import spaces

from stereo_sketch.actions import HOLD_CAP


class HoldUntilChange(gym.Wrapper[int, int, int, int]):
    """Repeat each action until the discrete observation changes, or the episode ends.

    Works on any env with ``Discrete`` observation and action spaces. The reward is the sum of
    the primitives' rewards; ``info`` is the last primitive's, plus ``primitives`` (how many
    were taken) and ``capped`` (True when the cap ended the hold; the episode goes on).

    Args:
        env: the wrapped environment.
        max_repeats: the cap on primitives per action (:data:`HOLD_CAP` by default).
    """

    def __init__(self, env: gym.Env[int, int], max_repeats: int = HOLD_CAP) -> None:
        if not isinstance(env.observation_space, spaces.Discrete):
            raise TypeError("HoldUntilChange needs a Discrete observation space")
        if not isinstance(env.action_space, spaces.Discrete):
            raise TypeError("HoldUntilChange needs a Discrete action space")
        if max_repeats < 1:
            raise ValueError("max_repeats must be >= 1")
        super().__init__(env)
        self.max_repeats = max_repeats
        self._obs: int | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        """Reset the wrapped env and remember its first observation."""
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = int(obs)
        return obs, info

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold ``action`` until the observation differs from the one before the call."""
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        total = 0.0
        taken = 0
        capped = True
        while taken < self.max_repeats:
            obs, reward, terminated, truncated, info = self.env.step(action)
            taken += 1
            total += float(reward)
            if terminated or truncated or int(obs) != self._obs:
                capped = False
                break
        self._obs = int(obs)
        info = dict(info, primitives=taken, capped=capped)
        return obs, total, terminated, truncated, info
