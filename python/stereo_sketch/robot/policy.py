"""What the loop needs of a policy: ``action(state) -> int``, or :class:`NoPolicyEntry`.

A state the policy never learned anything for must stop the robot, not pick action 0 by an
``argmax`` over a row of initial values; so "no entry" is an exception the watchdog catches.
:class:`PolicyFilePolicy` adapts the learner's policy file, hidden-state memory included.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from stereo_sketch.actions import N_ACTIONS, PRIMITIVE_PERIOD
from stereo_sketch.learn.context import ContextTracker
from stereo_sketch.learn.cycle_breaker import CycleBreaker
from stereo_sketch.learn.policy_file import read_policy, stereo_state_space
from stereo_sketch.states import StereoState


class NoPolicyEntry(LookupError):
    """The policy has no entry for a state."""

    def __init__(self, state: int, why: str = "no entry") -> None:
        try:
            name = StereoState.from_id(state).short
        except ValueError:
            name = "outside the state space"
        super().__init__(f"the policy has {why} for state {state} {name}")
        self.state = state


class Policy(Protocol):
    """A fixed policy over state ids.

    ``hold_cap_s``: after a primitive has been held this long with no state change the loop
    asks again (``action(state, capped=True)``), as the learner chose again when its held
    action reached the cap; None: only a new state is asked about.
    """

    hold_cap_s: float | None

    def reset(self) -> None:
        """Forget the run so far (the memory of hidden states)."""

    def action(self, state: int, capped: bool = False) -> int:
        """The primitive (0..8) for a new state, or for the same one after a capped hold;
        raises :class:`NoPolicyEntry`."""


class TablePolicy:
    """A hand-written policy: a mapping from state id to action (for dry runs and tests)."""

    def __init__(
        self, table: Mapping[int, int], default: int | None = None, hold_cap_s: float | None = None
    ) -> None:
        for a in [*table.values(), *([] if default is None else [default])]:
            if not 0 <= a < N_ACTIONS:
                raise ValueError(f"action must be in 0..{N_ACTIONS - 1}, got {a}")
        if hold_cap_s is not None and not hold_cap_s > 0.0:
            raise ValueError(f"hold_cap_s must be positive or None, got {hold_cap_s}")
        self.table = dict(table)
        self.default = default
        self.hold_cap_s = hold_cap_s

    def reset(self) -> None:
        """Nothing to forget."""

    def action(self, state: int, capped: bool = False) -> int:
        """The table's action, else the default, else :class:`NoPolicyEntry`."""
        if state in self.table:
            return self.table[state]
        if self.default is None:
            raise NoPolicyEntry(state)
        return self.default


class PolicyFilePolicy:
    """The greedy policy of a learner's policy file (issue 5), with its hidden-state memory.

    A state with no visits in its Q row is "no entry": the learner never tried anything there.
    The context of a hidden state follows the learner's rule
    (:class:`~stereo_sketch.learn.context.ContextTracker`, with the file's
    ``cap_renews_context``). The hold cap is the training's (``max_repeats`` primitives of
    ``actions.PRIMITIVE_PERIOD``): the learned blind drives are that long, at the simulator's
    wheel speed. The policy is played as evaluation plays it: greedy, leaving a cycle of holds
    that has run the file's ``cycle_repeats`` times (:mod:`stereo_sketch.learn.cycle_breaker`).

    Uses ``stereo_sketch.learn.policy_file``: ``read_policy(path, expected_space)`` returning a
    ``PolicyFile`` with ``q``, ``visits``, ``memory`` (``augment(state, context)``) and
    ``greedy(augmented)``; and ``stereo_state_space()`` for the check that the file was made
    for this state space.
    """

    def __init__(self, policy: Any) -> None:
        self.file = policy
        self.q = np.asarray(policy.q)
        self.visits = np.asarray(policy.visits)
        if self.q.ndim != 2 or self.q.shape[1] != N_ACTIONS:
            raise ValueError(f"policy Q table must be (states, {N_ACTIONS}), got {self.q.shape}")
        self.memory = policy.memory
        self.cap_renews_context = bool(getattr(policy, "cap_renews_context", False))
        repeats = getattr(policy, "max_repeats", None)
        self.hold_cap_s: float | None = (
            None if repeats is None else float(repeats) * PRIMITIVE_PERIOD
        )
        self._context = ContextTracker(self.cap_renews_context)
        self._player = CycleBreaker(self.q, int(getattr(policy, "cycle_repeats", 0)))

    @classmethod
    def load(cls, path: str | Path) -> PolicyFilePolicy:
        """Read and check a policy file (``PolicyFileError``, a ValueError, on a bad one)."""
        return cls(read_policy(path, expected_space=stereo_state_space()))

    def reset(self) -> None:
        """A new run: the first state has no context, and no cycle is remembered."""
        self._context.reset()
        self._player.reset()

    def action(self, state: int, capped: bool = False) -> int:
        """The greedy action of the (memory-augmented) state."""
        n_plain = self.q.shape[0] if self.memory is None else int(self.memory.n_states)
        if not 0 <= state < n_plain:
            raise NoPolicyEntry(state, "no row")
        context = self._context.enter(state, capped)
        aug = state if self.memory is None else int(self.memory.augment(state, context))
        if not self.visits[aug].any():
            raise NoPolicyEntry(state, "no learned entry (never visited in training)")
        return self._player(aug)
