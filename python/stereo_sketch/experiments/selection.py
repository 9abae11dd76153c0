"""Checkpoint selection: the greedy policy scored on validation layouts of the run's own seed.

Tabular Sarsa(λ) with ε held at its floor keeps changing its greedy policy to the last episode:
one state's Q crossing another action's flips a whole detour, so the final table is one draw of
that oscillation, and the seeds' spread is mostly where each run happened to stop. A standard
remedy is to score the greedy policy at regular points of the memory phase on a fixed set of
validation layouts and keep the best one (``train --select-every N``, ``Trainer``'s selector).

The validation layouts are drawn with the scenario's generator from a sub-stream of the
*training* seed that training itself never draws (``SeedSequence(seed, spawn_key=(…,))``; the
training episodes use ``SeedSequence([seed, episode])``), never from the held-out stream, so the
held-out figures stay an unbiased measure of the chosen policy. Half of the score is the
layouts' own starts, half the same layouts with the start moved near the target as
``evaluate --easy-starts`` moves them (the two targets); ties go to fewer collisions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from stereo_sketch.experiments.curriculum import EasyStarts
from stereo_sketch.experiments.evaluation import run_episode
from stereo_sketch.learn.cycle_breaker import CycleBreaker
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.trainer import EnvFactory
from stereo_sketch.sim.env import EnvConfig
from stereo_sketch.sim.layout import Layout
from stereo_sketch.sim.scenarios import generate

#: The validation layouts' spawn key under the run seed (training never spawns).
VALIDATION_STREAM = 0x5E1EC7


def validation_layouts(
    scenario: str, seed: int, count: int, env_config: EnvConfig | None = None
) -> tuple[list[Layout], list[Layout]]:
    """``count`` layouts of the run seed's validation stream, and the same with easy starts."""
    config = env_config or EnvConfig()
    root = np.random.SeedSequence(seed, spawn_key=(VALIDATION_STREAM,))
    draw, move = (np.random.default_rng(s) for s in root.spawn(2))
    own = [generate(scenario, draw, config.layouts) for _ in range(count)]
    mover = EasyStarts(scenario, config)
    return own, [mover.move(lay, move) for lay in own]


@dataclass(slots=True)
class ValidationSet:
    """The selector :class:`~stereo_sketch.learn.trainer.Trainer` calls: greedy episodes on
    :func:`validation_layouts` in an env of its own (so training's env is never touched).

    Args:
        scenario, seed, count: which layouts, and how many of each kind (own, easy starts).
        env_factory: builds the env (the training env's factory: same cap, band and mode).
        env_config: the config the layouts are drawn for (the training env's).
        cycle_repeats: how the greedy policy is played (``TrainConfig.cycle_repeats``).
    """

    scenario: str
    seed: int
    count: int
    env_factory: EnvFactory
    env_config: EnvConfig | None = None
    cycle_repeats: int = 0
    _env: gym.Env[Any, Any] | None = None
    _layouts: tuple[list[Layout], list[Layout]] | None = None

    def __post_init__(self) -> None:
        if self.count < 1:
            raise ValueError(f"the validation set needs >= 1 layout, got {self.count}")

    @property
    def layouts(self) -> tuple[list[Layout], list[Layout]]:
        """The own-start and the easy-start layouts (drawn on first use)."""
        if self._layouts is None:
            self._layouts = validation_layouts(
                self.scenario, self.seed, self.count, self.env_config
            )
        return self._layouts

    def score(
        self,
        q: NDArray[np.float64],
        memory: MemoryAugmentedStates | None,
        cap_renews_context: bool,
    ) -> dict[str, Any]:
        """The greedy policy of ``q`` (played as evaluation plays it: ``cycle_repeats``) once on
        every validation layout: successes per kind, collisions, and ``score`` (the successes,
        then the fewer collisions), what the trainer maximises."""
        if self._env is None:
            self._env = self.env_factory()
        env: gym.Env[Any, Any] = self._env
        if memory is not None:
            env = memory.wrap(env, cap_renews_context)
        policy = CycleBreaker(q.copy(), self.cycle_repeats)
        own, easy = self.layouts
        wins, crashes = [], 0
        for layouts in (own, easy):
            ok = 0
            for i, lay in enumerate(layouts):
                policy.reset()
                result = run_episode(env, policy, lay, seed=i)
                ok += result.success
                crashes += result.collision
            wins.append(ok)
        n = 2 * self.count
        return {
            "own": wins[0],
            "easy": wins[1],
            "collisions": crashes,
            "layouts": self.count,
            "score": (wins[0] + wins[1] + (n - crashes) / (n + 1)) / n,
        }
