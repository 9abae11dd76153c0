"""The Q-learner: solves a deterministic maze optimally, both exploration rules, reproducible by
seed and across a split (checkpoint and resume), and it refuses what it cannot learn."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from stereo_sketch.learn.baselines import value_iteration
from stereo_sketch.learn.episode import explore
from stereo_sketch.learn.qlearner import QConfig, QLearner, Trace, episode_seed
from stereo_sketch.learn.transitions import TransitionModel
from stereo_sketch.learn.updates import step_size
from tests.learn_envs import GridWorld


def greedy_path_length(env: GridWorld, learner: QLearner, start: int) -> int | None:
    obs, _ = env.reset(options={"start": start})
    for n in range(1, 50):
        obs, _, terminated, _, _ = env.step(learner.greedy(obs))
        if terminated:
            return n
    return None


def traced_gridworld_config(alpha: float, trace: Trace, alpha_by_visits: bool = False) -> QConfig:
    """The traced learner's settings that solve :class:`GridWorld` in 1 500 episodes."""
    return QConfig(
        alpha=alpha,
        gamma=0.9,
        epsilon_start=1.0,
        epsilon_end=0.1,
        epsilon_decay_episodes=300,
        trace_lambda=0.7,
        trace=trace,
        alpha_by_visits=alpha_by_visits,
    )


def assert_solves_gridworld(env: GridWorld, cfg: QConfig) -> None:
    """1 500 episodes from seed 3 give the shortest greedy path from every free cell."""
    learner = QLearner(25, 4, cfg, seed=3)
    learner.fit(env, episodes=1500)
    shortest = env.shortest()
    for start in env.free:
        if start != env.goal:
            assert greedy_path_length(env, learner, start) == shortest[start], start


@pytest.mark.parametrize("exploration", ["epsilon", "boltzmann"])
def test_solves_gridworld_optimally(exploration: str) -> None:
    env = GridWorld()
    cfg = QConfig(
        alpha=0.5,
        gamma=0.9,
        exploration=exploration,  # type: ignore[arg-type]
        epsilon_start=1.0,
        epsilon_end=0.1,
        epsilon_decay_episodes=300,
        temperature_start=0.5,
        temperature_end=0.05,
        temperature_decay_episodes=300,
    )
    learner = QLearner(25, 4, cfg, seed=3)
    learner.fit(env, episodes=1500)
    shortest = env.shortest()
    for start in env.free:
        if start == env.goal:
            continue
        assert greedy_path_length(env, learner, start) == shortest[start], start


def test_value_iteration_on_the_learned_model_is_optimal_too() -> None:
    env = GridWorld()
    learner = QLearner(25, 4, QConfig(epsilon_start=1.0, epsilon_end=1.0), seed=0)
    model = TransitionModel(25, 4)
    learner.fit(env, episodes=400, transitions=model)
    planner = QLearner(25, 4)
    planner.q = value_iteration(model, gamma=0.9)
    shortest = env.shortest()
    for start in env.free:
        if start != env.goal:
            assert greedy_path_length(env, planner, start) == shortest[start]


def test_steps_budget_ends_at_an_episode_boundary() -> None:
    env = GridWorld()
    learner = QLearner(25, 4, seed=0)
    stats = learner.fit(env, steps=200)
    assert learner.steps_done >= 200
    assert learner.steps_done - stats[-1].actions < 200
    assert learner.episodes_done == len(stats) == len(learner.history)


def test_same_seed_same_table_and_split_equals_whole() -> None:
    env = GridWorld()
    whole = QLearner(25, 4, seed=11)
    whole.fit(env, episodes=120)
    again = QLearner(25, 4, seed=11)
    again.fit(env, episodes=120)
    np.testing.assert_array_equal(whole.q, again.q)

    first = QLearner(25, 4, seed=11)
    first.fit(env, episodes=50)
    resumed = QLearner.from_state(first.q, first.visits, first.state_dict())
    resumed.fit(GridWorld(), episodes=70)  # a fresh env: nothing carries over in it
    np.testing.assert_array_equal(resumed.q, whole.q)
    assert resumed.history == whole.history

    other = QLearner(25, 4, seed=12)
    other.fit(env, episodes=120)
    assert not np.array_equal(other.q, whole.q)
    assert episode_seed(11, 5) != episode_seed(12, 5)


def test_bad_arguments() -> None:
    env = GridWorld()
    learner = QLearner(25, 4)
    with pytest.raises(ValueError, match="exactly one"):
        learner.fit(env)
    with pytest.raises(ValueError, match="exactly one"):
        learner.fit(env, episodes=1, steps=1)
    with pytest.raises(ValueError, match="states"):
        QLearner(24, 4).fit(env, episodes=1)
    box = gym.make("MountainCar-v0")
    with pytest.raises(TypeError, match="Discrete"):
        QLearner(2, 3).fit(box, episodes=1)
    assert isinstance(box.action_space, spaces.Discrete)
    with pytest.raises(ValueError):
        QConfig(alpha=0.0)
    with pytest.raises(ValueError):
        QConfig(gamma=1.0)
    with pytest.raises(ValueError):
        QConfig(exploration="greedy")  # type: ignore[arg-type]


def test_works_on_a_stock_gymnasium_env() -> None:
    env = gym.make("FrozenLake-v1", is_slippery=False)
    learner = QLearner(16, 4, QConfig(alpha=0.5, gamma=0.9, epsilon_decay_episodes=300), seed=0)
    learner.fit(env, episodes=800)
    obs, _ = env.reset(seed=0)
    reward = 0.0
    for _ in range(20):
        obs, r, terminated, truncated, _ = env.step(learner.greedy(int(obs)))
        reward += float(r)
        if terminated or truncated:
            break
    assert reward == 1.0


class _TwoActionEnv(gym.Env[int, int]):
    """A tiny episodic env with ``n_states`` states and two actions, reset to state 0."""

    n_states = 1

    def __init__(self) -> None:
        self.observation_space = spaces.Discrete(self.n_states)  # type: ignore[assignment]
        self.action_space = spaces.Discrete(2)  # type: ignore[assignment]
        self._s = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, object] | None = None
    ) -> tuple[int, dict[str, object]]:
        super().reset(seed=seed)
        self._s = 0
        return 0, {}


class StallEnv(_TwoActionEnv):
    """State 0: action 0 moves on to 1, action 1 stalls (a capped hold); state 1 → goal."""

    n_states = 2

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, object]]:
        if self._s == 1:
            return 1, 1.0, True, False, {}
        if action == 1:
            return 0, 0.0, False, True, {"capped": True}
        self._s = 1
        return 1, 0.0, False, False, {}


@pytest.mark.parametrize("cap_is_failure", [False, True])
def test_a_capped_hold_is_a_dead_end_only_when_asked(cap_is_failure: bool) -> None:
    cfg = QConfig(alpha=0.5, gamma=0.9, epsilon_start=1.0, epsilon_end=1.0)
    learner = QLearner(2, 2, dataclasses.replace(cfg, cap_is_failure=cap_is_failure), seed=0)
    learner.fit(StallEnv(), episodes=200)
    assert learner.greedy(0) == 0
    if cap_is_failure:
        assert learner.q[0, 1] == 0.0
    else:
        assert learner.q[0, 1] == pytest.approx(0.9 * 0.9, abs=0.05)


class DurationEnv(_TwoActionEnv):
    """From state 0, action 0 is one long hold (10 primitives) to state 3, one step before the
    goal; action 1 is two short ones (1 primitive each) through states 1 and 2 to the same
    place as state 3. Any action in states 2 and 3 reaches the goal."""

    n_states = 4

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, object]]:
        if self._s in (2, 3):
            return self._s, 1.0, True, False, {"primitives": 1}
        if self._s == 0 and action == 0:
            self._s = 3
            return 3, 0.0, False, False, {"primitives": 10}
        self._s += 1
        return self._s, 0.0, False, False, {"primitives": 1}


@pytest.mark.parametrize("per_primitive", [False, True])
def test_the_discount_counts_actions_or_primitives(per_primitive: bool) -> None:
    cfg = QConfig(alpha=0.5, gamma=0.9, epsilon_start=1.0, epsilon_end=1.0)
    cfg = dataclasses.replace(cfg, discount_per_primitive=per_primitive)
    learner = QLearner(4, 2, cfg, seed=0)
    learner.fit(DurationEnv(), episodes=400)
    assert learner.q[3].max() == pytest.approx(1.0)  # the goal step is terminal: no discount
    if per_primitive:
        # Ten primitives cost 0.9**10; two actions of one primitive each cost 0.9**2.
        assert learner.q[0, 0] == pytest.approx(0.9**10, abs=1e-6)
        assert learner.q[0, 1] == pytest.approx(0.9**2, abs=1e-6)
        assert learner.greedy(0) == 1
    else:
        # Counted per action, the one long hold is the shorter way.
        assert learner.q[0, 0] == pytest.approx(0.9, abs=1e-6)
        assert learner.q[0, 1] == pytest.approx(0.9**2, abs=1e-6)
        assert learner.greedy(0) == 0


class ChainEnv(_TwoActionEnv):
    """States 0 → 1 → 2 → goal, whatever the action (two actions, alike)."""

    n_states = 3

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, object]]:
        if self._s == 2:
            return 2, 1.0, True, False, {}
        self._s += 1
        return self._s, 0.0, False, False, {}


@pytest.mark.parametrize("trace", ["watkins", "sarsa"])
def test_a_trace_carries_the_goal_back_in_one_episode(trace: Trace) -> None:
    # α 0.5, γ 0.9, λ 0.8, greedy with all Q equal: the goal's error δ = 1 at state 2 reaches
    # state 1 with trace γλ = 0.72 and state 0 with (γλ)² = 0.5184.
    cfg = QConfig(alpha=0.5, gamma=0.9, epsilon_start=0.0, epsilon_end=0.0)
    traced = QLearner(3, 2, dataclasses.replace(cfg, trace_lambda=0.8, trace=trace), seed=0)
    traced.fit(ChainEnv(), episodes=1)
    assert traced.q.max(axis=1) == pytest.approx([0.5 * 0.5184, 0.5 * 0.72, 0.5])
    assert int((traced.q > 0).sum()) == 3  # only the pairs taken
    one_step = QLearner(3, 2, cfg, seed=0)
    one_step.fit(ChainEnv(), episodes=1)
    assert one_step.q.max(axis=1) == pytest.approx([0.0, 0.0, 0.5])


def test_watkins_cuts_the_trace_at_an_exploratory_action_sarsa_does_not() -> None:
    out = {}
    kinds: tuple[Trace, ...] = ("watkins", "sarsa")
    for trace in kinds:
        cfg = QConfig(alpha=0.5, gamma=0.9, trace_lambda=0.8, trace=trace)
        learner = QLearner(3, 2, cfg)
        learner.q[1] = [0.4, 0.0]  # action 1 in state 1 is not greedy
        rule = learner.rule
        rule.start_episode()
        # 0 --a0--> 1, then the exploratory action 1 is drawn in state 1.
        rule.update(learner.q, learner.visits, 0, 0, 0.0, 1, False, 1, following=1)
        q00 = learner.q[0, 0]
        # 1 --a1--> 2 with reward 1 at a terminal step.
        rule.update(learner.q, learner.visits, 1, 1, 1.0, 2, True, 1, following=-1)
        out[trace] = (q00, learner.q[0, 0], learner.q[1, 1])
    # Watkins: the first target bootstraps on max Q(1) = 0.4; the trace of (0, a0) is cut,
    # so the goal does not reach it.
    w0, w1, w11 = out["watkins"]
    assert w0 == pytest.approx(0.5 * 0.9 * 0.4)
    assert w1 == w0
    assert w11 == pytest.approx(0.5)
    # Sarsa: the first target is Q(1, a1) = 0, and the goal's δ = 1 reaches (0, a0) with 0.72.
    s0, s1, s11 = out["sarsa"]
    assert s0 == 0.0
    assert s1 == pytest.approx(0.5 * 0.72)
    assert s11 == pytest.approx(0.5)


@pytest.mark.parametrize("trace", ["watkins", "sarsa"])
def test_traces_solve_the_gridworld_and_resume_exactly(trace: Trace) -> None:
    env = GridWorld()
    cfg = traced_gridworld_config(alpha=0.5, trace=trace)
    assert_solves_gridworld(env, cfg)
    # Traces live within an episode, so a split at an episode boundary equals the whole.
    whole = QLearner(25, 4, cfg, seed=5)
    whole.fit(env, episodes=90)
    first = QLearner(25, 4, cfg, seed=5)
    first.fit(env, episodes=40)
    resumed = QLearner.from_state(first.q, first.visits, first.state_dict())
    resumed.fit(GridWorld(), episodes=50)
    np.testing.assert_array_equal(resumed.q, whole.q)


def test_trace_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="trace_lambda"):
        QConfig(trace_lambda=1.0)
    with pytest.raises(ValueError, match="trace_lambda"):
        QConfig(trace_lambda=-0.1)
    with pytest.raises(ValueError, match="trace must"):
        QConfig(trace="tree")  # type: ignore[arg-type]


@pytest.mark.parametrize("trace_lambda", [0.0, 0.8])
def test_alpha_by_visits_averages_the_first_returns(trace_lambda: float) -> None:
    # A pair's n-th update steps max(α, 1/n): targets 1, 0, 1, 1 average to 0.75 at α 0.1;
    # with the constant α the same targets leave 0.1, 0.09, 0.181, 0.2629.
    for by_visits, expected in ((True, [1.0, 0.5, 2 / 3, 0.75]), (False, None)):
        cfg = QConfig(alpha=0.1, gamma=0.9, alpha_by_visits=by_visits, trace_lambda=trace_lambda)
        learner = QLearner(2, 2, cfg)
        rule = learner.rule
        values = []
        for reward in (1.0, 0.0, 1.0, 1.0):
            rule.start_episode()
            rule.update(learner.q, learner.visits, 0, 0, reward, 1, True, 1, following=-1)
            values.append(float(learner.q[0, 0]))
        if expected is None:
            assert values == pytest.approx([0.1, 0.09, 0.181, 0.2629])
        else:
            assert values == pytest.approx(expected)
        assert learner.visits[0, 0] == 4


def test_alpha_by_visits_falls_to_alpha_and_steps_each_traced_pair_by_its_own_count() -> None:
    cfg = QConfig(alpha=0.25, gamma=0.5, alpha_by_visits=True, trace_lambda=0.5, trace="sarsa")
    learner = QLearner(3, 2, cfg)
    learner.visits[0, 0] = 9  # taken often before: its step is α
    rule = learner.rule
    rule.start_episode()
    # 0 --a0--> 1 (target Q(1, a1) = 0: no change), then 1 --a1--> goal with reward 1.
    rule.update(learner.q, learner.visits, 0, 0, 0.0, 1, False, 1, following=1)
    rule.update(learner.q, learner.visits, 1, 1, 1.0, 2, True, 1, following=-1)
    # δ = 1 at (1, a1), its first take: step 1. (0, a0)'s trace is γλ = 0.25, its step α.
    assert learner.q[1, 1] == pytest.approx(1.0)
    assert learner.q[0, 0] == pytest.approx(0.25 * 0.25)
    # Off: the same steps at α everywhere.
    off = QLearner(3, 2, dataclasses.replace(cfg, alpha_by_visits=False))
    off.rule.start_episode()
    off.rule.update(off.q, off.visits, 0, 0, 0.0, 1, False, 1, following=1)
    off.rule.update(off.q, off.visits, 1, 1, 1.0, 2, True, 1, following=-1)
    assert off.q[1, 1] == pytest.approx(0.25)
    assert off.q[0, 0] == pytest.approx(0.25 * 0.25)


def test_prior_visits_weighs_the_starting_value_as_returns() -> None:
    # A warm value 0.5 counted as one return: targets 1, 0, 1 average with it to 0.75, 0.5,
    # 0.625 (steps 1/2, 1/3, 1/4); with prior_visits 0 the first target replaces it (1, 0.5,
    # 2/3). Both fall to α once n + prior_visits passes 1/α, and only with alpha_by_visits.
    for prior, expected in ((1, [0.75, 0.5, 0.625]), (0, [1.0, 0.5, 2 / 3])):
        cfg = QConfig(alpha=0.1, gamma=0.9, alpha_by_visits=True, prior_visits=prior)
        learner = QLearner(2, 2, cfg)
        learner.q[0, 0] = 0.5
        values = []
        for reward in (1.0, 0.0, 1.0):
            learner.rule.update(learner.q, learner.visits, 0, 0, reward, 1, True, 1, -1)
            values.append(float(learner.q[0, 0]))
        assert values == pytest.approx(expected)
    cfg = QConfig(alpha=0.1, alpha_by_visits=True, prior_visits=3)
    assert [step_size(cfg, n) for n in (1, 7, 8)] == pytest.approx([0.25, 0.1, 0.1])
    assert step_size(dataclasses.replace(cfg, alpha_by_visits=False), 1) == 0.1
    with pytest.raises(ValueError, match="prior_visits"):
        QConfig(prior_visits=-1)


def test_alpha_by_visits_still_solves_the_gridworld() -> None:
    cfg = traced_gridworld_config(alpha=0.2, trace="sarsa", alpha_by_visits=True)
    assert_solves_gridworld(GridWorld(), cfg)


@pytest.mark.parametrize("exploration", ["epsilon", "boltzmann"])
def test_greedy_every_plays_every_kth_episode_of_the_schedule_greedily(exploration: str) -> None:
    cfg = QConfig(
        exploration=exploration,  # type: ignore[arg-type]
        epsilon_start=1.0,
        epsilon_end=1.0,
        temperature_start=5.0,
        temperature_end=5.0,
        greedy_every=3,
    )
    learner = QLearner(25, 4, cfg, seed=1)
    learner.schedule_start = 10  # a later phase counts its own episodes from its start
    values = {e: learner.exploration_value(e) for e in range(10, 22)}
    assert [e for e, v in values.items() if v == 0.0] == [12, 15, 18, 21]
    assert all(v > 0.0 for e, v in values.items() if (e - 10) % 3 != 2)
    # A greedy episode takes the row's best action at every step, even at ε (or T) this high.
    row = np.array([0.1, 0.7, 0.3, 0.2])
    assert {explore(row, 0.0, cfg, learner.rng) for _ in range(50)} == {1}
    assert len({explore(row, values[10], cfg, learner.rng) for _ in range(200)}) > 1
    with pytest.raises(ValueError, match="greedy_every"):
        QConfig(greedy_every=-1)


def averaging(collision_reward: float = 0.0, idle_reward: float = 0.0) -> QConfig:
    """A learner whose values are the mean of their returns (α by visits, α tiny) over uniform
    exploration, discounted by 0.9 a primitive: each Q is what its action returned on average."""
    return QConfig(
        alpha=0.001,
        alpha_by_visits=True,
        gamma=0.9,
        discount_per_primitive=True,
        epsilon_start=1.0,
        epsilon_end=1.0,
        collision_reward=collision_reward,
        idle_reward=idle_reward,
    )


class RiskEnv(_TwoActionEnv):
    """State 0: action 0 reaches the goal at once but every 5th time it is taken collides
    (terminated, reward 0, ``info["collision"]``); action 1 is a safe hold of 3 primitives to
    state 1, from which any action reaches the goal."""

    n_states = 2

    def __init__(self) -> None:
        super().__init__()
        self.risky_takes = 0

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, object]]:
        if self._s == 1:
            return 1, 1.0, True, False, {"primitives": 1}
        if action == 1:
            self._s = 1
            return 1, 0.0, False, False, {"primitives": 3}
        self.risky_takes += 1
        if self.risky_takes % 5 == 0:
            return 0, 0.0, True, False, {"primitives": 1, "collision": True}
        return 0, 1.0, True, False, {"primitives": 1}


@pytest.mark.parametrize("collision_reward", [0.0, -0.5])
def test_a_collision_reward_makes_the_risky_shortcut_worth_less_than_the_safe_detour(
    collision_reward: float,
) -> None:
    # Averaged returns (α by visits, α tiny): Q[0, 0] is the shortcut's mean, 0.8 without a
    # penalty and 0.8 - 0.2 * 0.5 = 0.7 with -0.5; the detour is worth 0.9**3 = 0.729 either way.
    cfg = averaging(collision_reward=collision_reward)
    learner = QLearner(2, 2, cfg, seed=0)
    model = TransitionModel(2, 2)
    learner.fit(RiskEnv(), episodes=500, transitions=model)
    assert learner.q[0, 0] == pytest.approx(0.8 + 0.2 * collision_reward, abs=0.01)
    # (its first return bootstrapped on state 1 before state 1 was learned: 0 of n)
    assert learner.q[0, 1] == pytest.approx(0.9**3, abs=0.01)
    assert learner.greedy(0) == (0 if collision_reward == 0.0 else 1)
    # The transition model keeps the env's reward: a collision is recorded as 0, not penalised.
    assert all(r >= 0.0 for r in model.reward_sums.values())


def test_collision_reward_must_be_a_finite_number() -> None:
    for bad in ("-1", float("-inf"), float("nan")):
        with pytest.raises(ValueError, match="collision_reward must be a finite number"):
            QConfig(collision_reward=bad)  # type: ignore[arg-type]


class StandOrRiskEnv(_TwoActionEnv):
    """State 0: action 0 reaches the goal half the time and collides the other half; action 1
    stands still to the cap (``capped`` and ``idle``: nothing changes), 10 primitives. With a
    price on collisions of -4 the move is worth 0.5 - 0.5 * 4 = -1.5 < 0, and standing still,
    a self-transition, is worth 0: the greedy policy stands until the step limit."""

    def __init__(self) -> None:
        super().__init__()
        self.moves = 0
        self.steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, object] | None = None
    ) -> tuple[int, dict[str, object]]:
        self.steps = 0
        return super().reset(seed=seed, options=options)

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, object]]:
        self.steps += 1
        if action == 1:
            info: dict[str, object] = {"primitives": 10, "capped": True, "idle": True}
            return 0, 0.0, False, self.steps >= 20, info
        self.moves += 1
        if self.moves % 2 == 0:
            return 0, 0.0, True, False, {"primitives": 1, "collision": True}
        return 0, 1.0, True, False, {"primitives": 1}


@pytest.mark.parametrize("idle_reward", [0.0, -4.0])
def test_an_idle_reward_makes_standing_still_worth_less_than_a_risky_move(
    idle_reward: float,
) -> None:
    cfg = averaging(collision_reward=-4.0, idle_reward=idle_reward)
    learner = QLearner(1, 2, cfg, seed=0)
    learner.fit(StandOrRiskEnv(), episodes=400)
    assert learner.q[0, 0] == pytest.approx(-1.5, abs=0.15)
    if idle_reward == 0.0:
        # Standing still bootstraps on the state itself: 0.9**10 of the best, never below 0.
        assert learner.q[0, 1] == pytest.approx(0.0, abs=0.05)
        assert learner.greedy(0) == 1
    else:
        # At least the price, below the risky move: the greedy policy moves.
        assert learner.q[0, 1] < idle_reward + 0.9**10 * -1.5 + 0.2
        assert learner.greedy(0) == 0


def test_a_capped_hold_that_moves_is_not_priced() -> None:
    # The same env with the standing hold flagged capped but not idle: no price, Q stays 0.
    class Moving(StandOrRiskEnv):
        def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, object]]:
            obs, r, term, trunc, info = super().step(action)
            return obs, r, term, trunc, {k: v for k, v in info.items() if k != "idle"}

    cfg = QConfig(alpha=0.1, epsilon_start=1.0, epsilon_end=1.0, idle_reward=-4.0)
    learner = QLearner(1, 2, cfg, seed=0)
    learner.fit(Moving(), episodes=100)
    assert learner.q[0, 1] >= 0.0


def test_idle_reward_must_be_a_finite_number() -> None:
    for bad in ("-1", float("-inf"), float("nan")):
        with pytest.raises(ValueError, match="idle_reward must be a finite number"):
            QConfig(idle_reward=bad)  # type: ignore[arg-type]
