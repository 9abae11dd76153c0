"""The 9 action primitives of power-wheeled steering (paper §5.1), shared by the sim and the robot.

Each wheel is driven forward, stopped or backward. A primitive is numbered
``action = 3 * left_index + right_index`` with the wheel index ``0 = forward``, ``1 = stop``,
``2 = backward``. So 0 is (F, F) straight ahead, 4 is (S, S) standing still, 8 is (B, B) straight
back, 2 is (F, B) a spin to the right (clockwise seen from above), 6 is (B, F) a spin to the left.
"""

from __future__ import annotations

from enum import IntEnum

N_ACTIONS = 9

PRIMITIVE_PERIOD = 0.1
"""How long one action primitive lasts (s): the simulator's control period by default
(``WorldConfig.control_period``), and the unit of the robot's hold cap (``HOLD_CAP`` primitives
of it)."""

HOLD_CAP = 75
"""The default cap of a held action (primitives). Training, evaluation, the random baseline,
``HoldUntilChange`` and the policy file (so the robot runtime too) all take it from here. 75
primitives (7.5 s; a blind drive of 2.25 m at the simulator's wheel speed) was the best of the
caps measured with the hand-written reference policies in the 8 x 8 m room (docs/learning.md,
"The hold cap")."""

STOP_ACTION = 4
"""(S, S): the primitive that drives neither wheel."""


class Wheel(IntEnum):
    """One wheel's command; the value is its index in the action number."""

    FORWARD = 0
    STOP = 1
    BACKWARD = 2

    @property
    def sign(self) -> int:
        """+1, 0 or -1: the direction of the wheel's surface speed."""
        return (1, 0, -1)[self.value]

    @property
    def letter(self) -> str:
        """The paper's one-letter name (Table 2): F, S or B."""
        return "FSB"[self.value]


def action_of(left: Wheel, right: Wheel) -> int:
    """The primitive number of a (left, right) wheel command pair."""
    return 3 * int(left) + int(right)


def wheels_of(action: int) -> tuple[Wheel, Wheel]:
    """The (left, right) wheel commands of a primitive number in 0..8."""
    if not 0 <= action < N_ACTIONS:
        raise ValueError(f"action must be in 0..{N_ACTIONS - 1}, got {action}")
    return Wheel(action // 3), Wheel(action % 3)


def wheel_speeds(action: int, speed: float) -> tuple[float, float]:
    """The (left, right) wheel surface speeds in m/s for a primitive at the given wheel speed."""
    left, right = wheels_of(action)
    return left.sign * speed, right.sign * speed


def action_name(action: int) -> str:
    """A two-letter name such as ``"FB"`` (left wheel forward, right wheel backward)."""
    left, right = wheels_of(action)
    return left.letter + right.letter
