"""The greedy policy of a Q table, played with a way out of limit cycles.

A tabular policy over the paper's states is deterministic, and the states alias many poses: in
some of them the greedy action leads to a state whose greedy action leads straight back (behind
the obstacle, a one-primitive step across a class boundary and back), and the robot repeats the
pair until the episode ends. A player that remembers its last few holds sees the repetition:
when the last ``repeats`` periods of its (state, action) history are one cycle of at most
``max_period`` holds, and the greedy action would start it again, it takes the state's
next-best action instead, and at each later break of the same state the next one down the
ranking (a way out can lead back into the cycle; the next break then tries another). A cycle
whose actions drive the robot forward on the whole is left alone: the final approach weaves
between two position classes (``SF``, ``FS``, ``SF``, ...) while it closes in, and the distance
class ends it (``drive``; the paper's 9 primitives by default). Everywhere else it is the plain
greedy policy (lowest index on ties), and ``repeats = 0`` is exactly that (the paper's greedy
execution).

The rule sees only what the robot has (its states and its own actions), so evaluation, the
checkpoint selection of training, ``episode`` and the robot runtime all play it the same way
(docs/learning.md, "A way out of limit cycles").
"""

from __future__ import annotations

from collections import Counter, deque
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.actions import N_ACTIONS, wheels_of

CYCLE_REPEATS = 3
"""Default :attr:`CycleBreaker.repeats`: a cycle is left on its fourth start (docs/learning.md)."""

MAX_CYCLE_PERIOD = 8
"""The longest cycle (holds) looked for: the limit cycles measured have periods 1, 2 and 4, and
a way out that leads back into a cycle of 2 makes one of up to 8 (docs/learning.md)."""


FORWARD_DRIVE = tuple(sum(w.sign for w in wheels_of(a)) for a in range(N_ACTIONS))
"""Each primitive's forward drive, the sum of its wheels' signs (``FF`` 2, ``SF`` 1, ``FB`` 0,
``BB`` -2): a cycle whose sum is positive moves the robot on, one of 0 or less does not."""


class CycleBreaker:
    """Greedy actions of ``q`` for one episode; call :meth:`reset` before the next.

    Args:
        q: the Q table (states × actions), read, not copied: a learner's live table plays its
            current values.
        repeats: how many times a cycle may run before it is left; 0 turns the rule off.
        max_period: the longest cycle looked for, in holds.
        drive: each action's forward drive (:data:`FORWARD_DRIVE` for a table of the paper's
            9 primitives, else none: every cycle is left); a cycle whose actions sum to more
            than 0 is played on.
    """

    def __init__(
        self,
        q: NDArray[np.float64],
        repeats: int = CYCLE_REPEATS,
        max_period: int = MAX_CYCLE_PERIOD,
        drive: Sequence[int] | None = None,
    ) -> None:
        if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 0:
            raise ValueError(f"cycle repeats must be an integer >= 0, got {repeats!r}")
        if isinstance(max_period, bool) or not isinstance(max_period, int) or max_period < 1:
            raise ValueError(f"max_period must be an integer >= 1, got {max_period!r}")
        self.q = q
        if drive is None:
            drive = FORWARD_DRIVE if q.shape[1] == N_ACTIONS else (0,) * q.shape[1]
        if len(drive) != q.shape[1]:
            raise ValueError(f"need one drive per action ({q.shape[1]}), got {len(drive)}")
        self.drive = tuple(drive)
        self.repeats = repeats
        self.max_period = max_period
        self.breaks = 0
        self._history: deque[tuple[int, int]] = deque(maxlen=repeats * max_period)
        self._breaks_in: Counter[int] = Counter()

    def reset(self) -> None:
        """A new episode: no history."""
        self._history.clear()
        self._breaks_in.clear()
        self.breaks = 0

    def __call__(self, state: int) -> int:
        row = self.q[state]
        action = int(np.argmax(row))
        if self.repeats and len(row) > 1 and self._repeats_cycle(state, action):
            # The next-best action (lowest index on ties), then at each later break of this
            # state the next one down, round the ranking without the greedy one.
            ranking = np.argsort(-row, kind="stable")
            action = int(ranking[1 + self._breaks_in[state] % (len(ranking) - 1)])
            self._breaks_in[state] += 1
            self.breaks += 1
        self._history.append((state, action))
        return action

    def _repeats_cycle(self, state: int, action: int) -> bool:
        """Whether ``(state, action)`` would start a cycle that has run ``repeats`` times."""
        h = list(self._history)
        for period in range(1, self.max_period + 1):
            span = period * self.repeats
            if len(h) < span or h[-period] != (state, action):
                continue
            tail = h[-span:]
            if all(tail[i] == tail[i + period] for i in range(span - period)):
                return sum(self.drive[a] for _, a in tail[-period:]) <= 0
        return False
