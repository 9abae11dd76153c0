"""The update rules of a tabular learner: one-step Q, Watkins's Q(λ) and Sarsa(λ).

A rule sees one step at a time, in episode order, and changes the Q table and the visit counts
in place. It never draws actions and never touches an env, so the same rule serves the online
loop (:class:`~stereo_sketch.learn.qlearner.QLearner`) and a learner replaying an actor's
recorded episode (:mod:`.actors`).

The hold rules are the two things a held action changes: with ``discount_per_primitive`` the
discount of a hold of k primitives is γ**k (semi-Markov), and with ``cap_is_failure`` a capped
hold is learned as a dead end (:func:`stalled`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.learn.qconfig import QConfig

TRACE_FLOOR = 1e-3
"""A trace below this is dropped: its share of any later update is under 0.1 %."""


def hold_discount(config: QConfig, primitives: int) -> float:
    """The discount of one learner step that held its action for ``primitives`` primitives."""
    return config.gamma ** max(primitives, 1) if config.discount_per_primitive else config.gamma


def step_size(config: QConfig, visits: int) -> float:
    """The step of a pair's update after ``visits`` takes of it: ``alpha``, or with
    ``alpha_by_visits`` max(alpha, 1/(visits + prior_visits)) (a sample average, the starting
    value counted as ``prior_visits`` returns, until it falls to alpha)."""
    if config.alpha_by_visits and visits > 0:
        return max(config.alpha, 1.0 / (visits + config.prior_visits))
    return config.alpha


def stalled(config: QConfig, capped: bool) -> bool:
    """Whether a step is learned as a dead end: a capped hold under ``cap_is_failure``."""
    return config.cap_is_failure and capped


class UpdateRule(ABC):
    """One update per step; ``draws_ahead``: the loop must draw the next action before the
    update and pass it as ``following`` (the traced rules need it)."""

    draws_ahead = False

    def __init__(self, config: QConfig) -> None:
        self.config = config

    def start_episode(self) -> None:  # noqa: B027 - a rule with no episode state keeps this
        """Forget the episode so far (the traces)."""

    @abstractmethod
    def update(
        self,
        q: NDArray[np.float64],
        visits: NDArray[np.int64],
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminal: bool,
        primitives: int,
        following: int,
    ) -> None:
        """Learn one step; ``terminal``: no bootstrap (a goal, a collision or a dead end);
        ``following``: the action drawn for ``next_state`` (-1 at the episode's end)."""


class OneStepQ(UpdateRule):
    """``Q(s,a) += α [r + γ max_a' Q(s',a') - Q(s,a)]`` (paper §4.1), no bootstrap past a
    terminal step but through a truncation."""

    def update(
        self,
        q: NDArray[np.float64],
        visits: NDArray[np.int64],
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminal: bool,
        primitives: int,
        following: int = -1,
    ) -> None:
        """One Watkins update."""
        discount = hold_discount(self.config, primitives)
        target = reward if terminal else reward + discount * float(q[next_state].max())
        visits[state, action] += 1
        alpha = step_size(self.config, int(visits[state, action]))
        q[state, action] += alpha * (target - q[state, action])


class _Traced(UpdateRule):
    """Replacing eligibility traces (revisiting a state resets its trace to 1 and clears its
    other actions'), each decayed by γλ per step (γ**k λ per hold of k primitives)."""

    draws_ahead = True

    def __init__(self, config: QConfig) -> None:
        super().__init__(config)
        self.traces: dict[tuple[int, int], float] = {}

    def start_episode(self) -> None:
        """The traces start empty."""
        self.traces = {}

    def _target(
        self, row: NDArray[np.float64], reward: float, discount: float, following: int
    ) -> float:
        return reward + discount * float(row.max())

    def _cuts(self, row: NDArray[np.float64], following: int) -> bool:
        return False

    def update(
        self,
        q: NDArray[np.float64],
        visits: NDArray[np.int64],
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminal: bool,
        primitives: int,
        following: int,
    ) -> None:
        """One Q(λ) or Sarsa(λ) step; a truncation (``following`` -1, not terminal)
        bootstraps on max Q, as the one-step rule does."""
        c = self.config
        traces = self.traces
        discount = hold_discount(c, primitives)
        row = q[next_state]
        if terminal:
            target = reward
        elif following >= 0:
            target = self._target(row, reward, discount, following)
        else:
            target = reward + discount * float(row.max())
        # Judged on Q before this update.
        cut = terminal or following < 0 or self._cuts(row, following)
        delta = target - float(q[state, action])
        for other in range(q.shape[1]):
            traces.pop((state, other), None)
        traces[(state, action)] = 1.0
        visits[state, action] += 1
        if c.alpha_by_visits:
            for (s, a), e in traces.items():
                q[s, a] += step_size(c, int(visits[s, a])) * delta * e
        else:
            step = c.alpha * delta
            for (s, a), e in traces.items():
                q[s, a] += step * e
        if cut:
            traces.clear()
            return
        decay = discount * c.trace_lambda
        for key in list(traces):
            e = traces[key] * decay
            if e < TRACE_FLOOR:
                del traces[key]
            else:
                traces[key] = e


class WatkinsQLambda(_Traced):
    """Watkins's Q(λ): the target bootstraps on max Q, and an exploratory next action (worse
    than the best; ties count as greedy) cuts the traces, so they follow the greedy policy."""

    def _cuts(self, row: NDArray[np.float64], following: int) -> bool:
        return bool(row[following] < row.max())


class SarsaLambda(_Traced):
    """Sarsa(λ): the target is the Q of the action actually drawn next, so the values are those
    of the exploring policy; the traces are never cut before the episode's end."""

    def _target(
        self, row: NDArray[np.float64], reward: float, discount: float, following: int
    ) -> float:
        return reward + discount * float(row[following])


def make_rule(config: QConfig) -> UpdateRule:
    """The rule ``config`` names: one-step Q with ``trace_lambda`` 0, else its ``trace``."""
    if config.trace_lambda <= 0.0:
        return OneStepQ(config)
    if config.trace == "sarsa":
        return SarsaLambda(config)
    return WatkinsQLambda(config)
