"""The learner's parameters: the update rule, its step sizes and the exploration schedule.

Apart from :mod:`.qlearner` so that the update rules (:mod:`.updates`) and the episode loop
both read it without importing each other.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

from stereo_sketch.config_types import check_types

Exploration = Literal["epsilon", "boltzmann"]
Trace = Literal["watkins", "sarsa"]


@dataclass(frozen=True, slots=True)
class QConfig:
    """Learning and exploration parameters.

    The defaults are the paper's one-step Q-learning (``trace_lambda`` 0); ``train`` runs
    Sarsa(λ) (``commands.train.phase_learner``). :func:`~stereo_sketch.learn.updates.make_rule`
    turns ``trace_lambda`` and ``trace`` into the update rule.

    Attributes:
        alpha: learning rate in (0, 1]; larger follows recent outcomes faster and averages
            stochastic (or aliased) transitions less.
        alpha_by_visits: the step of a pair's n-th update is max(alpha, 1/n) (n counts the
            times the pair was taken, this one included): its first targets are averaged
            instead of weighed from the initial Q, so an action tried a few times is valued at
            the mean of its returns, not at (1 - (1 - alpha)**n) of it; after 1/alpha visits the
            step is alpha. Why: in the states where the ``back-up`` policy backs up, backing
            up is taken a median 3-5 times in a default run against about 300 for the state's
            other actions, and its Q sits at 0.14-0.27 of the row's best while its one-step
            target under the same table is 0.83-0.94 of it (docs/learning.md).
        prior_visits: with ``alpha_by_visits``, the value a pair starts from counts as that
            many returns: the n-th update steps max(alpha, 1/(n + prior_visits)). 0 (the
            default): the first return replaces the starting value. Why: the memory phase
            starts from the plain phase's values with its counts at 0, so with 0 the first
            memory-phase return of a pair replaces a warm value, and a rarely visited row's
            greedy choice is then one return's luck (the limit cycles of
            docs/learning.md "Where the learner fails"); 1 weighs that return half.
        gamma: discount in [0, 1); with reward only at the goal, larger prefers short paths less
            sharply but propagates the goal's value farther.
        discount_per_primitive: discount by ``gamma ** k`` for a held action of ``k``
            primitives (``info["primitives"]``; semi-Markov Q-learning) instead of once per
            action, so that a long hold costs what its time costs: a stall at the cap or a
            long blind drive is worth much less than a short move to the same state.
        exploration: ``"epsilon"`` (ε-greedy) or ``"boltzmann"`` (softmax over Q / temperature).
        epsilon_start, epsilon_end, epsilon_decay_episodes: ε falls linearly from start to end
            over that many episodes, then stays.
        temperature_start, temperature_end, temperature_decay_episodes: the same for Boltzmann.
        greedy_every: every that many episodes of the schedule, the K-th, 2K-th ..., is
            played greedily (ε 0, or the temperature 0) and learned from as any other; 0
            (the default): none. Why: Sarsa(λ) values an action by what the ε-greedy policy
            returns after it, so a limit cycle between two states that exploration leaves
            after a few turns is valued as highly as the way out; the greedy policy then keeps
            to the cycle to the step limit (docs/learning.md, "Where the learner fails"). A
            greedy episode that enters the cycle stays in it and drives its values down, while
            the ε-greedy episodes keep the margins exploration teaches.
        collision_reward: what the learner adds to the reward of a step that ends in a
            collision (the env's reward stays the paper's 0: a collision resets without
            penalty, and the transition model records the env's reward). 0 (the default) is the
            paper's; below 0 a collision costs more than the time it ends, so a detour that
            risks the obstacle is worth less against a longer safe one. Why: the learner's
            failures from the own starts are obstacle collisions (7-10 %), where the ``back-up``
            ceiling collides in 1 % (docs/learning.md "Where the learner fails").
        idle_reward: what the learner adds to the reward of a capped hold that changed
            nothing (``info["idle"]``: standing still, which in a static scene never changes
            the state). 0 (the default) is the paper's: such a hold costs only its discount.
            Why: with ``collision_reward`` below 0, every move in a state where collisions
            were frequent can be valued below 0 while standing still, a self-transition, keeps
            0; the greedy policy then stands until the step limit (docs/learning.md, "A price
            on standing still"). Below 0 a standing hold costs at least that, so a move that
            can still reach the goal is worth more.
        q_init: the initial Q value; a value above 0 is optimistic and drives the learner to
            try every action once in a state before it settles.
        cap_is_failure: learn a step whose ``info["capped"]`` is set (a held action that
            never changed the state, e.g. standing still) as a dead end with no value,
            instead of bootstrapping through the self-transition (which costs one discount);
            the episode goes on either way.
        trace_lambda: λ of eligibility traces in [0, 1); 0 is one-step learning. With λ > 0 a
            step's error also updates the steps before it, each weighted by the product of
            γ (γ^k per hold with ``discount_per_primitive``) and λ since it was taken
            (replacing traces: revisiting a state resets its trace to 1 and clears its other
            actions'). Larger carries an outcome farther back in one episode, which in
            aliased states weighs the real returns of an action more than the bootstrapped
            value of the aliased state it leads to (Loch & Singh 1998).
        trace: ``"watkins"`` (Watkins's Q(λ): the target bootstraps on max Q, and an
            exploratory action cuts the traces) or ``"sarsa"`` (Sarsa(λ): the target is the Q of
            the action actually taken next, so the values are those of the exploring policy).
            Unused with ``trace_lambda`` 0.
        cap_renews_context: a capped hold (``info["capped"]``: the state did not change)
            counts as entering the state anew, from itself: the context recorded for the next
            step (and the memory of :class:`~stereo_sketch.learn.memory.MemoryEnv` built with
            the same rule) is then the state itself. The context is so always the state of
            the previous decision, and a memory can tell the first hold in a state (a blind
            drive just after the target was lost) from the holds after it; without it a
            remembered context outlives any number of capped holds.
    """

    alpha: float = 0.2
    alpha_by_visits: bool = False
    prior_visits: int = 0
    gamma: float = 0.95
    discount_per_primitive: bool = False
    exploration: Exploration = "epsilon"
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay_episodes: int = 2000
    temperature_start: float = 0.2
    temperature_end: float = 0.01
    temperature_decay_episodes: int = 2000
    greedy_every: int = 0
    collision_reward: float = 0.0
    idle_reward: float = 0.0
    q_init: float = 0.0
    cap_is_failure: bool = False
    trace_lambda: float = 0.0
    trace: Trace = "watkins"
    cap_renews_context: bool = False

    def __post_init__(self) -> None:
        check_types(self)
        if not 0.0 < self.alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if self.prior_visits < 0:
            raise ValueError(f"prior_visits must be >= 0, got {self.prior_visits}")
        if not 0.0 <= self.gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {self.gamma}")
        if self.exploration not in ("epsilon", "boltzmann"):
            raise ValueError(
                f"exploration must be 'epsilon' or 'boltzmann', got {self.exploration}"
            )
        if not (0.0 <= self.epsilon_end <= 1.0 and 0.0 <= self.epsilon_start <= 1.0):
            raise ValueError("epsilon_start and epsilon_end must be in [0, 1]")
        if self.temperature_end <= 0.0 or self.temperature_start <= 0.0:
            raise ValueError(
                "temperature_start and temperature_end must be > 0, got "
                f"{self.temperature_start} and {self.temperature_end}"
            )
        if self.epsilon_decay_episodes < 0 or self.temperature_decay_episodes < 0:
            raise ValueError(
                "epsilon_decay_episodes and temperature_decay_episodes must be >= 0, got "
                f"{self.epsilon_decay_episodes} and {self.temperature_decay_episodes}"
            )
        if self.greedy_every < 0:
            raise ValueError(f"greedy_every must be >= 0, got {self.greedy_every}")
        if not 0.0 <= self.trace_lambda < 1.0:
            raise ValueError(f"trace_lambda must be in [0, 1), got {self.trace_lambda}")
        if self.trace not in ("watkins", "sarsa"):
            raise ValueError(f"trace must be 'watkins' or 'sarsa', got {self.trace}")

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict; :meth:`from_json` reads it back."""
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> QConfig:
        """Parse :meth:`to_json`'s dict (unknown keys are an error)."""
        return cls(**data)
