"""The cycle breaker: greedy play that leaves a cycle of holds after it has run N times."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from numpy.typing import NDArray

from stereo_sketch.actions import N_ACTIONS, Wheel, action_name, action_of
from stereo_sketch.experiments.evaluation import heldout_layouts, run_episode
from stereo_sketch.learn.cycle_breaker import FORWARD_DRIVE, CycleBreaker

# Two states that send the greedy policy to each other; state 0's next-best action is the way out.
Q = np.array(
    [
        [0.1, 0.9, 0.5],  # greedy 1 (to state 1), next-best 2 (the goal)
        [0.8, 0.2, 0.0],  # greedy 0 (back to state 0)
    ]
)


def test_off_it_is_the_plain_greedy_policy() -> None:
    player = CycleBreaker(Q, repeats=0)
    assert [player(s) for s in [0, 1] * 20] == [1, 0] * 20
    assert player.breaks == 0


def test_a_two_hold_cycle_is_left_on_its_fourth_start() -> None:
    player = CycleBreaker(Q, repeats=3)
    actions = [player(s) for s in [0, 1, 0, 1, 0, 1, 0]]
    assert actions == [1, 0, 1, 0, 1, 0, 2]  # three full cycles, then the next-best action
    assert player.breaks == 1


def test_fewer_repeats_than_the_limit_are_played_greedily() -> None:
    player = CycleBreaker(Q, repeats=3)
    # Two cycles, then a different state: the history is no cycle of three.
    assert [player(s) for s in [0, 1, 0, 1, 1, 0, 1, 0]] == [1, 0, 1, 0, 0, 1, 0, 1]
    assert player.breaks == 0


def test_a_state_repeated_with_the_same_action_is_a_cycle_of_one() -> None:
    # A hold that ends at its cap in the same state (standing still, a blind drive into nothing).
    player = CycleBreaker(Q, repeats=3)
    assert [player(0) for _ in range(4)] == [1, 1, 1, 2]


def test_longer_cycles_up_to_the_longest_are_found() -> None:
    q = np.eye(4)[[1, 2, 3, 0]] + 0.5 * np.eye(4)[[2, 3, 0, 1]]  # 0→1→2→3→0, next-best +2
    player = CycleBreaker(q, repeats=2, max_period=4)
    assert [player(s) for s in [0, 1, 2, 3] * 2 + [0]][-1] == 2
    short = CycleBreaker(q, repeats=2, max_period=3)
    assert [short(s) for s in [0, 1, 2, 3] * 2 + [0]][-1] == 1  # period 4 not looked for


def test_a_table_of_one_action_has_no_way_out_to_take() -> None:
    player = CycleBreaker(np.ones((1, 1)), repeats=1)
    assert [player(0) for _ in range(3)] == [0, 0, 0] and player.breaks == 0


def test_ties_take_the_lowest_index_for_the_greedy_and_the_next_best() -> None:
    q = np.array([[0.5, 0.5, 0.5]])
    player = CycleBreaker(q, repeats=1)
    assert player(0) == 0
    assert player(0) == 1  # the cycle of one ran once: the next action of the tie


def test_reset_forgets_the_history() -> None:
    player = CycleBreaker(Q, repeats=3)
    for s in [0, 1, 0, 1, 0, 1]:
        player(s)
    player.reset()
    assert player(0) == 1 and player.breaks == 0


@pytest.mark.parametrize("repeats", [-1, 1.5, True, "3"])
def test_repeats_must_be_a_non_negative_integer(repeats: Any) -> None:
    with pytest.raises(ValueError, match="cycle repeats must be an integer >= 0"):
        CycleBreaker(Q, repeats=repeats)


class Moves(gym.Env[int, int]):
    """A table of moves: ``(state, action) -> next state`` (else ``stay``: the same state, or
    the one given), ``goal`` the (state, action) that reaches the goal; 100 steps truncate."""

    def __init__(
        self,
        n_states: int,
        moves: dict[tuple[int, int], int],
        goal: tuple[int, int],
        stay: int | None = None,
    ) -> None:
        self.observation_space = gym.spaces.Discrete(n_states)  # type: ignore[assignment]
        self.action_space = gym.spaces.Discrete(3)  # type: ignore[assignment]
        self.moves, self.goal, self.stay = moves, goal, stay
        self.state = self.t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> Any:
        self.state, self.t = 0, 0
        return 0, {}

    def step(self, action: int) -> Any:
        self.t += 1
        goal = (self.state, action) == self.goal
        stay = self.state if self.stay is None else self.stay
        self.state = self.moves.get((self.state, action), stay)
        return self.state, float(goal), goal, self.t >= 100, {"goal": goal}


def ping() -> Moves:
    """State 0 --a1--> 1 --a0--> 0; a2 in state 0 reaches the goal."""
    return Moves(2, {(0, 1): 1, (1, 0): 0}, goal=(0, 2))


def test_an_episode_that_loops_greedily_reaches_the_goal_with_the_breaker() -> None:
    layout = heldout_layouts("paper", 1)[0]  # only passed through to reset
    stuck = run_episode(ping(), CycleBreaker(Q, repeats=0), layout)
    assert stuck.truncated and not stuck.success
    out = run_episode(ping(), CycleBreaker(Q, repeats=3), layout)
    assert out.success and out.actions == 7


def detour() -> Moves:
    """As :func:`ping`, but state 0's next-best action (a2) only leads through state 2 back to
    state 0; its third-best (a0) reaches the goal."""
    return Moves(3, {(0, 1): 1, (0, 2): 2}, goal=(0, 0), stay=0)


def test_each_later_break_of_a_state_takes_the_next_action_down_the_ranking() -> None:
    q = np.array([[0.3, 0.9, 0.5], [0.8, 0.2, 0.0], [0.8, 0.0, 0.0]])
    layout = heldout_layouts("paper", 1)[0]
    player = CycleBreaker(q, repeats=3)
    out = run_episode(detour(), player, layout)
    # Three cycles, the next-best (through state 2 and back), three cycles again, the third-best.
    assert out.success and out.actions == 6 + 2 + 6 + 1
    assert player.breaks == 2


def _nine(greedy: dict[int, str], next_best: str = "SS") -> NDArray[np.float64]:
    """A two-state table of the paper's 9 primitives with the given greedy actions."""
    names = [action_name(a) for a in range(N_ACTIONS)]
    q = np.zeros((2, N_ACTIONS))
    for state, name in greedy.items():
        q[state, names.index(name)] = 1.0
        q[state, names.index(next_best)] = 0.5
    return q


def test_a_cycle_that_drives_forward_is_played_on() -> None:
    # The final approach weaves between two position classes while it closes in.
    weave = CycleBreaker(_nine({0: "SF", 1: "FS"}), repeats=3)
    assert [action_name(weave(s)) for s in [0, 1] * 6] == ["SF", "FS"] * 6
    assert weave.breaks == 0
    # Back and forth on the spot (a spin each way) is a limit cycle.
    spin = CycleBreaker(_nine({0: "FB", 1: "BF"}), repeats=3)
    assert [action_name(spin(s)) for s in [0, 1] * 3 + [0]][-1] == "SS"
    # So is a step forward and a step back.
    step = CycleBreaker(_nine({0: "SF", 1: "SB"}), repeats=3)
    assert [action_name(step(s)) for s in [0, 1] * 3 + [0]][-1] == "SS"
    assert FORWARD_DRIVE[action_of(Wheel.FORWARD, Wheel.FORWARD)] == 2


def test_a_drive_per_action_is_needed() -> None:
    with pytest.raises(ValueError, match="one drive per action"):
        CycleBreaker(Q, drive=(1, 0))
