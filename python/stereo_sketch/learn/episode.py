"""One training episode: the loop that draws actions, steps the env and hands each step on.

The loop knows nothing of how Q is learned. It calls ``learn(step)`` after every env step (the
online learner applies its update rule there; an actor only keeps the step), with the step's
contexts (:class:`~stereo_sketch.learn.context.ContextTracker`) for the transition model. With
``draws_ahead`` (the traced rules) the next action is drawn before ``learn`` sees the step,
since Sarsa's target needs it and Watkins's cut is judged on it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from stereo_sketch.learn.context import ContextTracker
from stereo_sketch.learn.qconfig import QConfig


@dataclass(frozen=True, slots=True)
class EpisodeStats:
    """What one training episode did.

    Attributes:
        episode: its index over the learner's whole life (resumes included).
        actions: learner steps (held actions).
        primitives: env primitives, when the env reports them in ``info["primitives"]``.
        reward: the summed reward.
        success: the episode ended terminated with a positive reward.
        collision: ``info["collision"]`` at the end.
        truncated: ended by truncation.
        exploration: ε or temperature used.
    """

    episode: int
    actions: int
    primitives: int
    reward: float
    success: bool
    collision: bool
    truncated: bool
    exploration: float


class Step(NamedTuple):
    """One learner step as the episode loop saw it (all a rule or the transition model needs)."""

    state: int
    action: int
    reward: float
    next_state: int
    terminated: bool
    capped: bool
    primitives: int
    following: int
    """The action drawn for ``next_state`` before this step was learned (-1: none drawn)."""
    context: int
    context2: int
    collision: bool = False
    """The step ended in a collision (``info["collision"]``)."""
    idle: bool = False
    """A capped hold that changed nothing (``info["idle"]`` at the cap: standing still)."""


ResetOptions = Callable[[int, np.random.Generator], dict[str, Any] | None]
"""``(episode, rng) -> options`` for ``env.reset``; ``rng`` is seeded from the episode only."""


def episode_seed(seed: int, episode: int) -> int:
    """The env reset seed of an episode: depends on nothing but the run seed and the index."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1, np.uint64)[0] >> 1)


def reset_options_of(reset_options: ResetOptions | None, seed: int, index: int) -> Any:
    """Episode ``index``'s reset options: drawn from a generator seeded by its reset seed."""
    if reset_options is None:
        return None
    return reset_options(index, np.random.default_rng(episode_seed(seed, index)))


def _best(row: NDArray[np.float64], rng: np.random.Generator) -> int:
    """The row's best action, ties among the best at random."""
    best = np.flatnonzero(row == row.max())
    return int(best[0] if best.size == 1 else rng.choice(best))


def explore(
    row: NDArray[np.float64], exploration: float, config: QConfig, rng: np.random.Generator
) -> int:
    """A training action for a Q row: ε-greedy or Boltzmann, ties among the best at random."""
    n = row.shape[0]
    if config.exploration == "epsilon":
        if rng.random() < exploration:
            return int(rng.integers(n))
        return _best(row, rng)
    if exploration <= 0.0:  # a greedy episode (QConfig.greedy_every)
        return _best(row, rng)
    z = (row - row.max()) / exploration
    p = np.exp(z)
    p /= p.sum()
    return int(rng.choice(n, p=p))


def play_episode(
    env: gym.Env[Any, Any],
    reset_seed: int,
    options: dict[str, Any] | None,
    act: Callable[[int], int],
    learn: Callable[[Step], None],
    *,
    draws_ahead: bool,
    cap_renews_context: bool,
) -> tuple[int, int, float, bool, bool, bool]:
    """Run one episode; returns (actions, primitives, reward, terminated, truncated,
    collision)."""
    obs, info = env.reset(seed=reset_seed, options=options)
    state = int(obs)
    ctx = ContextTracker(cap_renews_context)
    ctx.reset(state)
    actions = primitives = 0
    total = 0.0
    terminated = truncated = False
    action = act(state) if draws_ahead else -1
    while not (terminated or truncated):
        if not draws_ahead:
            action = act(state)
        obs, reward, terminated, truncated, info = env.step(action)
        nxt = int(obs)
        r = float(reward)
        capped = bool(info.get("capped", False))
        taken = int(info.get("primitives", 1))
        following = act(nxt) if draws_ahead and not (terminated or truncated) else -1
        learn(
            Step(
                state,
                action,
                r,
                nxt,
                terminated,
                capped,
                taken,
                following,
                ctx.context,
                ctx.context2,
                bool(info.get("collision", False)),
                capped and bool(info.get("idle", False)),
            )
        )
        actions += 1
        primitives += taken
        total += r
        ctx.enter(nxt, capped)
        state = nxt
        action = following
    return actions, primitives, total, terminated, truncated, bool(info.get("collision", False))
