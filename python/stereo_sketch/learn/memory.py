"""One memory for each confirmed hidden state: the state becomes (state, previous state).

Only the confirmed hidden states are split, and only by the contexts they were seen entered
from often enough; every other state, and a hidden state entered from an unknown context or at
an episode start, keeps its own id. So the augmented space is the plain one plus a few rows,
and a plain Q table warm-starts it by copying each split state's row into its new rows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from stereo_sketch.learn.context import START, ContextTracker


class MemoryAugmentedStates:
    """The map (state, context) → augmented id.

    Args:
        n_states: the plain Discrete size; ids below it keep their meaning.
        contexts: for each hidden state, the contexts that get a row of their own.
    """

    def __init__(self, n_states: int, contexts: Mapping[int, Sequence[int]]) -> None:
        self.n_states = n_states
        self.table: dict[tuple[int, int], int] = {}
        next_id = n_states
        for state in sorted(contexts):
            if not 0 <= state < n_states:
                raise ValueError(f"hidden state {state} outside 0..{n_states - 1}")
            for c in sorted(set(contexts[state])):
                if c == START:
                    continue
                self.table[(state, c)] = next_id
                next_id += 1
        self._base = {aug: s for (s, _), aug in self.table.items()}

    @property
    def n_augmented(self) -> int:
        """The size of the augmented space."""
        return self.n_states + len(self.table)

    @property
    def hidden_states(self) -> list[int]:
        """The states that have a memory."""
        return sorted({s for s, _ in self.table})

    def augment(self, state: int, context: int) -> int:
        """The augmented id of ``state`` entered from ``context``."""
        return self.table.get((state, context), state)

    def base(self, augmented: int) -> int:
        """The plain state of an augmented id."""
        return self._base.get(augmented, augmented)

    def context(self, augmented: int) -> int | None:
        """The remembered context of an augmented id (None for a plain id)."""
        for (_, c), aug in self.table.items():
            if aug == augmented:
                return c
        return None

    def warm_start(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """The plain Q table extended: each new row starts as its base state's row."""
        if q.shape[0] != self.n_states:
            raise ValueError(f"Q table has {q.shape[0]} rows, the plain space {self.n_states}")
        rows = [self.base(i) for i in range(self.n_augmented)]
        out: NDArray[np.float64] = np.array(q[rows], dtype=np.float64)
        return out

    def to_array(self) -> NDArray[np.int64]:
        """(k, 3) rows of (state, context, augmented id)."""
        rows = [(s, c, aug) for (s, c), aug in sorted(self.table.items(), key=lambda kv: kv[1])]
        return np.array(rows, dtype=np.int64).reshape(-1, 3)

    @classmethod
    def from_array(cls, n_states: int, rows: NDArray[np.int64]) -> MemoryAugmentedStates:
        """The inverse of :meth:`to_array`; the ids must be the ones it would assign."""
        contexts: dict[int, list[int]] = {}
        for s, c, _ in rows.tolist():
            contexts.setdefault(int(s), []).append(int(c))
        out = cls(n_states, contexts)
        if not np.array_equal(out.to_array(), rows.reshape(-1, 3)):
            raise ValueError("memory table ids are not in canonical order")
        return out

    def wrap(self, env: gym.Env[int, int], cap_renews_context: bool = False) -> MemoryEnv:
        """``env`` with augmented observations (see :class:`MemoryEnv`)."""
        return MemoryEnv(env, self, cap_renews_context)


class MemoryEnv(gym.Wrapper[int, int, int, int]):
    """Observations become augmented ids; ``info["raw_state"]`` keeps the plain one.

    The context follows :class:`~stereo_sketch.learn.context.ContextTracker`, the rule the
    learner records transitions with; ``cap_renews_context`` must be the learner's
    ``QConfig.cap_renews_context``.
    """

    def __init__(
        self,
        env: gym.Env[int, int],
        memory: MemoryAugmentedStates,
        cap_renews_context: bool = False,
    ) -> None:
        if not isinstance(env.observation_space, spaces.Discrete):
            raise TypeError("MemoryEnv needs a Discrete observation space")
        if int(env.observation_space.n) != memory.n_states:
            raise ValueError("the memory table was built for another state space")
        super().__init__(env)
        self.memory = memory
        self.cap_renews_context = cap_renews_context
        self.observation_space = spaces.Discrete(memory.n_augmented)  # type: ignore[assignment]
        self._context = ContextTracker(cap_renews_context)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        """Reset; the first state has no context."""
        obs, info = self.env.reset(seed=seed, options=options)
        state = int(obs)
        self._context.reset(state)
        return self.memory.augment(state, START), dict(info, raw_state=state)

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step and augment the observation with the remembered context."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        nxt = int(obs)
        context = self._context.enter(nxt, bool(info.get("capped", False)))
        aug = self.memory.augment(nxt, context)
        return aug, reward, terminated, truncated, dict(info, raw_state=nxt)
