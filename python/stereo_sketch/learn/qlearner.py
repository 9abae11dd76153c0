"""Tabular Q-learning (paper §4.1) for any gymnasium env with Discrete spaces: the Q table, the
exploration schedule and the online loop.

The update rule is the config's (:func:`~stereo_sketch.learn.updates.make_rule`): one-step Q
(the paper's, and :class:`QConfig`'s default), Watkins's Q(λ) or Sarsa(λ), which is what
``train`` uses. The episode loop is :func:`~stereo_sketch.learn.episode.play_episode`.

Reproducibility is a design goal: all exploration draws come from one ``numpy`` Generator owned
by the learner, and every episode's ``reset`` is seeded from ``(seed, episode index)``. So the
learner's whole state is the Q table, the visit counts, the Generator's state and the counters,
and a run split at any episode boundary (checkpoint, then resume) equals the uninterrupted run.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from stereo_sketch.learn.episode import (
    EpisodeStats,
    ResetOptions,
    Step,
    episode_seed,
    explore,
    play_episode,
    reset_options_of,
)
from stereo_sketch.learn.qconfig import Exploration, QConfig, Trace
from stereo_sketch.learn.transitions import TransitionModel
from stereo_sketch.learn.updates import UpdateRule, make_rule, stalled

__all__ = [
    "EpisodeStats",
    "Exploration",
    "QConfig",
    "QLearner",
    "ResetOptions",
    "Trace",
    "episode_seed",
    "success_rate",
]


def _linear(start: float, end: float, length: int, episode: int) -> float:
    if length <= 0 or episode >= length:
        return end
    return start + (end - start) * episode / length


class QLearner:
    """A Q table over ``n_states × n_actions`` and the loop that learns it.

    Args:
        n_states, n_actions: the sizes of the Discrete spaces.
        config: learning parameters.
        seed: fixes exploration and every episode's reset.
    """

    def __init__(self, n_states: int, n_actions: int, config: QConfig | None = None, seed: int = 0):
        if n_states < 1 or n_actions < 1:
            raise ValueError("n_states and n_actions must be >= 1")
        self.config = config or QConfig()
        self.seed = int(seed)
        self.q: NDArray[np.float64] = np.full((n_states, n_actions), self.config.q_init)
        self.visits: NDArray[np.int64] = np.zeros((n_states, n_actions), dtype=np.int64)
        self.rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x51]))
        self.episodes_done = 0
        self.steps_done = 0
        # The episode at which the exploration schedule starts (a later phase counts anew).
        self.schedule_start = 0
        self.history: list[EpisodeStats] = []
        self.rule: UpdateRule = make_rule(self.config)

    @property
    def n_states(self) -> int:
        """Rows of the Q table."""
        return int(self.q.shape[0])

    @property
    def n_actions(self) -> int:
        """Columns of the Q table."""
        return int(self.q.shape[1])

    # ------------------------------------------------------------------ policy
    def greedy(self, state: int) -> int:
        """The action of largest Q (lowest index on ties): deterministic, for evaluation."""
        return int(np.argmax(self.q[state]))

    def exploration_value(self, episode: int | None = None) -> float:
        """ε (or the temperature) at ``episode`` (default: the next one); 0 for the greedy
        episodes of ``QConfig.greedy_every``."""
        c = self.config
        e = (self.episodes_done if episode is None else episode) - self.schedule_start
        if c.greedy_every > 0 and e >= 0 and (e + 1) % c.greedy_every == 0:
            return 0.0
        if c.exploration == "epsilon":
            return _linear(c.epsilon_start, c.epsilon_end, c.epsilon_decay_episodes, e)
        return _linear(c.temperature_start, c.temperature_end, c.temperature_decay_episodes, e)

    def act(self, state: int, exploration: float) -> int:
        """A training action: ε-greedy or Boltzmann, ties among the best broken at random."""
        return explore(self.q[state], exploration, self.config, self.rng)

    def learn(self, step: Step, transitions: TransitionModel | None = None) -> None:
        """Apply the update rule to one step (and record it in ``transitions``)."""
        terminal = step.terminated or stalled(self.config, step.capped)
        reward = step.reward + (self.config.collision_reward if step.collision else 0.0)
        reward += self.config.idle_reward if step.idle else 0.0
        self.rule.update(
            self.q,
            self.visits,
            step.state,
            step.action,
            reward,
            step.next_state,
            terminal,
            step.primitives,
            step.following,
        )
        if transitions is not None:
            # Known flaw, kept so that a run's results stay those of the loop before the rules
            # were split out: with a rule that draws ahead (the traced ones, ``train``'s
            # default), that loop recorded the action drawn for the *next* state (-1 at the
            # episode's end), not the one taken. Fixing it changes the detected hidden states
            # and every learning figure (CHANGELOG.md, issue 15 part 3).
            recorded = step.following if self.rule.draws_ahead else step.action
            transitions.record(
                step.context2,
                step.context,
                step.state,
                recorded,
                step.next_state,
                step.terminated,
                step.reward,
            )

    # ------------------------------------------------------------------ training
    def fit(
        self,
        env: gym.Env[Any, Any],
        episodes: int | None = None,
        steps: int | None = None,
        *,
        reset_options: ResetOptions | None = None,
        transitions: TransitionModel | None = None,
        on_episode: Callable[[EpisodeStats], None] | None = None,
        max_seconds: float | None = None,
    ) -> list[EpisodeStats]:
        """Learn for ``episodes`` more episodes or ``steps`` more learner steps.

        A step budget ends at the end of the episode in which it runs out, so that the learner
        only ever stops at an episode boundary (where checkpoints are exact). ``transitions``
        records every step with its context for hidden-state detection; ``on_episode`` sees each
        episode's stats (progress, checkpoints); ``max_seconds`` stops early at an episode
        boundary after that much of this process's CPU time (``time.process_time``: a busy
        machine then changes the wall time, not the experience a box buys; still not
        reproducible, so for time-boxed runs only).
        """
        if (episodes is None) == (steps is None):
            raise ValueError("give exactly one of episodes= or steps=")
        if not isinstance(env.observation_space, spaces.Discrete):
            raise TypeError("QLearner needs a Discrete observation space")
        if not isinstance(env.action_space, spaces.Discrete):
            raise TypeError("QLearner needs a Discrete action space")
        if int(env.observation_space.n) != self.n_states:
            raise ValueError(
                f"env has {int(env.observation_space.n)} states, the Q table {self.n_states}"
            )
        if int(env.action_space.n) != self.n_actions:
            raise ValueError(
                f"env has {int(env.action_space.n)} actions, the Q table {self.n_actions}"
            )
        start = time.process_time()
        out: list[EpisodeStats] = []
        first_step = self.steps_done
        first_episode = self.episodes_done
        while True:
            if episodes is not None and self.episodes_done - first_episode >= episodes:
                break
            if steps is not None and self.steps_done - first_step >= steps:
                break
            if max_seconds is not None and time.process_time() - start >= max_seconds:
                break
            stats = self._episode(env, reset_options, transitions)
            out.append(stats)
            self.history.append(stats)
            if on_episode is not None:
                on_episode(stats)
        return out

    def _episode(
        self,
        env: gym.Env[Any, Any],
        reset_options: ResetOptions | None,
        transitions: TransitionModel | None,
    ) -> EpisodeStats:
        index = self.episodes_done
        options = reset_options_of(reset_options, self.seed, index)
        explore_at = self.exploration_value(index)
        self.rule.start_episode()
        actions, primitives, total, terminated, truncated, collision = play_episode(
            env,
            episode_seed(self.seed, index),
            options,
            lambda s: self.act(s, explore_at),
            lambda step: self.learn(step, transitions),
            draws_ahead=self.rule.draws_ahead,
            cap_renews_context=self.config.cap_renews_context,
        )
        return self.count_episode(
            index, (actions, primitives, total, terminated, truncated, collision), explore_at
        )

    def count_episode(
        self,
        index: int,
        outcome: tuple[int, int, float, bool, bool, bool],
        exploration: float,
    ) -> EpisodeStats:
        """Count a finished episode (played here or by an actor): its statistics, and the
        learner's episode and step counters moved on. ``outcome`` is :func:`play_episode`'s."""
        actions, primitives, total, terminated, truncated, collision = outcome
        self.episodes_done += 1
        self.steps_done += actions
        return EpisodeStats(
            episode=index,
            actions=actions,
            primitives=primitives,
            reward=total,
            success=bool(terminated and total > 0.0),
            collision=collision,
            truncated=bool(truncated),
            exploration=exploration,
        )

    # ------------------------------------------------------------------ state for checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything but the tables, JSON-ready (the Generator's state included)."""
        return {
            "config": self.config.to_json(),
            "seed": self.seed,
            "episodes_done": self.episodes_done,
            "steps_done": self.steps_done,
            "schedule_start": self.schedule_start,
            "rng": self.rng.bit_generator.state,
            "history": [asdict(h) for h in self.history],
        }

    @classmethod
    def from_state(
        cls, q: NDArray[np.float64], visits: NDArray[np.int64], state: dict[str, Any]
    ) -> QLearner:
        """Rebuild a learner from its tables and :meth:`state_dict`."""
        learner = cls(q.shape[0], q.shape[1], QConfig.from_json(state["config"]), state["seed"])
        learner.q = np.array(q, dtype=np.float64)
        learner.visits = np.array(visits, dtype=np.int64)
        learner.episodes_done = int(state["episodes_done"])
        learner.steps_done = int(state["steps_done"])
        learner.schedule_start = int(state["schedule_start"])
        learner.rng.bit_generator.state = state["rng"]
        learner.history = [EpisodeStats(**h) for h in state["history"]]
        return learner


def success_rate(history: list[EpisodeStats], window: int = 200) -> float:
    """The success fraction over the last ``window`` episodes (nan with none)."""
    recent = history[-window:]
    if not recent:
        return math.nan
    return sum(h.success for h in recent) / len(recent)
