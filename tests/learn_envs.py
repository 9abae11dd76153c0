"""Small gymnasium envs with known answers for the learner's tests.

- :class:`GridWorld`: a deterministic maze; the optimal policy is the BFS shortest path.
- :class:`AliasEnv`: two kinds of episode with known perceptual aliasing, or (``markov=True``)
  the same observations and the same marginal successor distributions without any aliasing.
"""

from __future__ import annotations

from collections import deque
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

MAZE = (
    "S...#",
    ".##.#",
    ".....",
    "#.#..",
    "...#G",
)
"""S start, G goal, # wall; moves 0 up, 1 right, 2 down, 3 left; bumping a wall stays put."""

MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))


class GridWorld(gym.Env[int, int]):
    """A deterministic maze with reward 1 at the goal; ``options={"start": cell}`` picks a start."""

    def __init__(self, maze: tuple[str, ...] = MAZE, max_steps: int = 100) -> None:
        self.maze = maze
        self.rows, self.cols = len(maze), len(maze[0])
        self.observation_space = spaces.Discrete(self.rows * self.cols)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(4)  # type: ignore[assignment]
        self.max_steps = max_steps
        self.free = [
            r * self.cols + c
            for r in range(self.rows)
            for c in range(self.cols)
            if maze[r][c] != "#"
        ]
        self.goal = next(
            r * self.cols + c
            for r in range(self.rows)
            for c in range(self.cols)
            if maze[r][c] == "G"
        )
        self._cell = 0
        self._steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        start = (options or {}).get("start")
        if start is None:
            choices = [c for c in self.free if c != self.goal]
            start = int(self.np_random.choice(choices))
        self._cell, self._steps = int(start), 0
        return self._cell, {}

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        r, c = divmod(self._cell, self.cols)
        dr, dc = MOVES[action]
        nr, nc = r + dr, c + dc
        if 0 <= nr < self.rows and 0 <= nc < self.cols and self.maze[nr][nc] != "#":
            self._cell = nr * self.cols + nc
        self._steps += 1
        goal = self._cell == self.goal
        return self._cell, float(goal), goal, self._steps >= self.max_steps, {}

    def shortest(self) -> dict[int, int]:
        """BFS distance (moves) from every free cell to the goal."""
        dist = {self.goal: 0}
        queue = deque([self.goal])
        while queue:
            cell = queue.popleft()
            r, c = divmod(cell, self.cols)
            for dr, dc in MOVES:
                nr, nc = r + dr, c + dc
                if 0 <= nr < self.rows and 0 <= nc < self.cols and self.maze[nr][nc] != "#":
                    n = nr * self.cols + nc
                    if n not in dist:
                        dist[n] = dist[cell] + 1
                        queue.append(n)
        return dist


# Observations of AliasEnv.
S1, S2, X, Y, Z, T1, T2, M1, M2, W, GOOD, BAD = range(12)
ALIASED_ONE_STEP = X
"""Entered from S1 or S2; its successor depends on which: one memory resolves it."""
ALIASED_LONGER = W
"""Entered from M1 or M2, which only hint at T1/T2 that decide its successor: one memory is
not enough, so it is a candidate but not confirmed."""


class AliasEnv(gym.Env[int, int]):
    """Two episode kinds, 50/50, two actions.

    - A: S1 or S2 (50/50) → X (any action). At X, action 0 leads to Y from S1 and to Z from S2,
      action 1 the other way round. Y is rewarded; Y and Z end the episode.
    - B: T1 or T2 (50/50) → M1 or M2 (80/20 after T1, 20/80 after T2) → W. At W the outcome is
      GOOD after T1 with action 0 (or T2 with action 1), else BAD; both end the episode.

    ``markov=True`` keeps the observations and every marginal successor distribution but
    draws the branches independently of the history, so nothing is aliased: X and W are
    stochastic Markov states with two likely successors.
    """

    def __init__(self, markov: bool = False) -> None:
        self.markov = markov
        self.observation_space = spaces.Discrete(12)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(2)  # type: ignore[assignment]
        self._obs = S1
        self._origin = S1

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        rng = self.np_random
        if rng.random() < 0.5:
            self._obs = S1 if rng.random() < 0.5 else S2
        else:
            self._obs = T1 if rng.random() < 0.5 else T2
        self._origin = self._obs
        return self._obs, {}

    def _first(self, origin: int) -> bool:
        """Whether the branch behaves as after S1/T1 (independent of it when Markov)."""
        if self.markov:
            return bool(self.np_random.random() < 0.5)
        return origin in (S1, T1)

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        rng: np.random.Generator = self.np_random
        o = self._obs
        if o in (S1, S2):
            self._obs = X
            return X, 0.0, False, False, {}
        if o == X:
            nxt = Y if self._first(self._origin) == (action == 0) else Z
            self._obs = nxt
            return nxt, float(nxt == Y), True, False, {}
        if o in (T1, T2):
            hint = 0.5 if self.markov else (0.8 if o == T1 else 0.2)
            self._obs = M1 if rng.random() < hint else M2
            return self._obs, 0.0, False, False, {}
        if o in (M1, M2):
            self._obs = W
            return W, 0.0, False, False, {}
        if o == W:
            nxt = GOOD if self._first(self._origin) == (action == 0) else BAD
            self._obs = nxt
            return nxt, float(nxt == GOOD), True, False, {}
        raise RuntimeError("step after the end")


class GridWorldFactory:
    """A picklable factory of :class:`GridWorld` that compares equal by value (for actors)."""

    def __call__(self) -> GridWorld:
        return GridWorld()

    def __eq__(self, other: object) -> bool:
        return isinstance(other, GridWorldFactory)

    def __hash__(self) -> int:
        return 0


class StartSchedule:
    """Picklable reset options for :class:`GridWorld` that, like the curriculum, change with the
    outcomes observed: a random free start until ``level`` successes, then the far corner."""

    def __init__(self, level: int = 5) -> None:
        self.level = level
        self.successes = 0

    def observe(self, success: bool) -> None:
        self.successes += int(success)

    def __call__(self, episode: int, rng: np.random.Generator) -> dict[str, Any]:
        if self.successes >= self.level:
            return {"start": 0}
        return {"start": int(rng.choice(GridWorld().free[:-1]))}
