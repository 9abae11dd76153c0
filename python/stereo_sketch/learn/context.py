"""The one rule for a state's context: the state it was entered from.

Training records transitions with it, :class:`~stereo_sketch.learn.memory.MemoryEnv` augments
observations with it, and the robot's policy looks its memory up with it; all three must agree,
or a memory learned in training means something else on the robot.

The context is the last *different* state of the episode (:data:`START` before there is one).
With ``cap_renews_context`` a capped hold (the held action ran to its cap and the state did not
change) counts as entering the state anew, from itself: the context is then always the state of
the previous decision, and a memory can tell the first hold in a state from the ones after it.
"""

from __future__ import annotations

START = -1
"""The context of an episode's first state (nothing before it)."""


class ContextTracker:
    """The current state, its context and the context before that, through one episode."""

    __slots__ = ("cap_renews_context", "context", "context2", "state")

    def __init__(self, cap_renews_context: bool = False) -> None:
        self.cap_renews_context = cap_renews_context
        self.state = START
        self.context = START
        self.context2 = START

    def reset(self, state: int = START) -> None:
        """A new episode whose first state is ``state`` (START: not seen yet)."""
        self.state = state
        self.context = self.context2 = START

    def enter(self, state: int, capped: bool = False) -> int:
        """Move to ``state`` (``capped``: the step was a capped hold); returns its context."""
        if state != self.state or (capped and self.cap_renews_context):
            self.context2, self.context = self.context, self.state
        self.state = state
        return self.context
