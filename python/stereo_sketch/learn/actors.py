"""Parallel training with one learner: actor processes play, the learner learns in a fixed order.

How it changes the algorithm (docs/learning.md, "Parallel training"): the episodes are played in
*rounds* of ``workers × sync_every`` episodes. Every episode of a round acts on the snapshot of
the Q table (and the memory) taken at the round's start; the learner then applies each episode's
recorded steps with the phase's update rule (one-step Q, Watkins's Q(λ) or Sarsa(λ)), episode by
episode in index order, exactly as the online learner would have had it played them itself. It
learns each episode as soon as it and every earlier one of the round are back, while the actors
play the rest of the round: the order, and so the result, is that of learning them all at the
round's end, but only the last few episodes' updates keep the actors waiting. So within a round
the policy that acts is stale by up to ``workers × sync_every - 1`` episodes of learning:
Sarsa's target is the Q of the action the stale policy drew, and Watkins's cut judges that
action against the learner's current Q. The curriculum (reset options) is drawn at the round's
start too, from the outcomes of the rounds before: the actors draw each episode's options from
the schedule as pickled then (generating layouts is most of what the learner's process did
otherwise), the learner only where the schedule cannot be pickled. With ``workers=1`` the
trainer does not come here: it runs the online learner, today's exact algorithm.

Why it is reproducible for a given seed, workers and sync_every: an episode's reset seed, its
reset options and its exploration generator depend only on the run seed and its index; the
snapshot depends only on the rounds before; and the learner applies the episodes in index order,
whichever actor finished first. A run also stops only at round ends (or, with a step budget, at
the episode in which it ran out), and checkpoints are taken at round ends only, so a resume
continues the same rounds.

Actors start with the ``spawn`` method, as ``experiments/parallel.py``'s evaluation workers do: no
state of the learner's process is copied into them. Each builds its env once, from the picklable
env factory, and reports its CPU seconds per episode (the run's time box counts them).
"""

from __future__ import annotations

import multiprocessing
import pickle
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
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
from stereo_sketch.learn.memory import MemoryAugmentedStates
from stereo_sketch.learn.qconfig import QConfig
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.learn.transitions import TransitionModel
from stereo_sketch.learn.updates import make_rule

EnvFactory = Callable[[], gym.Env[Any, Any]]

#: Mixed into an actor episode's exploration seed (the learner's own Generator uses 0x51).
ACTOR_STREAM = 0x52


def actor_rng(seed: int, episode: int) -> np.random.Generator:
    """The exploration generator of episode ``episode`` played by an actor."""
    return np.random.default_rng(np.random.SeedSequence([seed, ACTOR_STREAM, episode]))


# The actor's env: built from its factory on the first episode, kept for the next ones.
_actor_env: tuple[EnvFactory, gym.Env[Any, Any]] | None = None


def _env_of(factory: EnvFactory) -> gym.Env[Any, Any]:
    global _actor_env
    if _actor_env is None or _actor_env[0] != factory:
        _actor_env = (factory, factory())
    return _actor_env[1]


def play(
    env: gym.Env[Any, Any],
    q: NDArray[np.float64],
    config: QConfig,
    seed: int,
    index: int,
    exploration: float,
    options: dict[str, Any] | None,
) -> tuple[list[Step], tuple[int, int, float, bool, bool, bool]]:
    """One episode acting on the Q table ``q`` (not learned from): its steps and outcome."""
    rng = actor_rng(seed, index)
    steps: list[Step] = []
    outcome = play_episode(
        env,
        episode_seed(seed, index),
        options,
        lambda s: explore(q[s], exploration, config, rng),
        steps.append,
        draws_ahead=make_rule(config).draws_ahead,
        cap_renews_context=config.cap_renews_context,
    )
    return steps, outcome


def _actor_episode(
    factory: EnvFactory,
    memory: MemoryAugmentedStates | None,
    q: NDArray[np.float64],
    config: QConfig,
    seed: int,
    index: int,
    exploration: float,
    options: dict[str, Any] | None,
    schedule: bytes | None = None,
) -> tuple[list[Step], tuple[int, int, float, bool, bool, bool], float]:
    """An actor's task: :func:`play` on its cached env, with the CPU seconds it took.

    With ``schedule`` (the reset-options schedule as it was at the round's start, pickled),
    the actor draws the episode's options itself, as the learner would have."""
    start = time.process_time()
    if schedule is not None:
        options = reset_options_of(pickle.loads(schedule), seed, index)
    env = _env_of(factory)
    if memory is not None:
        env = memory.wrap(env, config.cap_renews_context)
    steps, outcome = play(env, q, config, seed, index, exploration, options)
    return steps, outcome, time.process_time() - start


def apply_episode(
    learner: QLearner,
    index: int,
    exploration: float,
    steps: list[Step],
    outcome: tuple[int, int, float, bool, bool, bool],
    transitions: TransitionModel | None,
) -> EpisodeStats:
    """Learn an actor's episode with the learner's rule, as if the learner had played it."""
    learner.rule.start_episode()
    for step in steps:
        learner.learn(step, transitions)
    stats = learner.count_episode(index, outcome, exploration)
    learner.history.append(stats)
    return stats


def _snapshot(reset_options: ResetOptions | None) -> bytes | None:
    """The reset-options schedule pickled as it is now (the round's start), or None when it
    cannot be (a lambda): then the learner draws each episode's options itself. The bytes
    are the snapshot: the learner goes on observing outcomes while later tasks wait to be sent.
    """
    if reset_options is None:
        return None
    try:
        return pickle.dumps(reset_options)
    except (pickle.PicklingError, AttributeError, TypeError):
        return None


@dataclass(frozen=True, slots=True)
class RoundTimes:
    """CPU seconds of one round (``benches/parallel_train.py`` schedules them on free cores)."""

    episodes: list[float]
    """Each episode's in the actor that played it, in index order."""
    applies: list[float]
    """The learner's for learning each episode, in index order (those it learnt)."""
    learner: float
    """The learner process's for the whole round (the applies, hand-outs and hand-backs)."""


def run_parallel(
    learner: QLearner,
    env_factory: EnvFactory,
    memory: MemoryAugmentedStates | None,
    *,
    workers: int,
    sync_every: int,
    episodes: int | None,
    steps: int | None,
    reset_options: ResetOptions | None,
    transitions: TransitionModel | None,
    on_episode: Callable[[EpisodeStats], None],
    on_round: Callable[[], None],
    max_seconds: float | None,
    timings: list[RoundTimes] | None = None,
) -> float:
    """Learn for ``episodes`` more episodes or ``steps`` more learner steps in rounds of
    ``workers × sync_every`` episodes (see the module text); returns the actors' CPU seconds.

    ``on_episode`` sees each applied episode in order; ``on_round`` is called at each round's
    end (where checkpoints are exact); ``max_seconds`` stops at a round end after that much
    CPU time of this process and the actors. ``timings`` gets each round's :class:`RoundTimes`
    (``benches/parallel_train.py`` bounds the speed-up on free cores with them).
    """
    if (episodes is None) == (steps is None):
        raise ValueError("give exactly one of episodes= or steps=")
    if workers < 1 or sync_every < 1:
        raise ValueError(f"workers and sync_every must be >= 1, got {workers}, {sync_every}")
    config, seed = learner.config, learner.seed
    first_episode, first_step = learner.episodes_done, learner.steps_done
    start = time.process_time()
    actor_seconds = 0.0
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        while True:
            done = learner.episodes_done - first_episode
            if episodes is not None and done >= episodes:
                break
            if steps is not None and learner.steps_done - first_step >= steps:
                break
            spent = time.process_time() - start + actor_seconds
            if max_seconds is not None and spent >= max_seconds:
                break
            size = workers * sync_every
            if episodes is not None:
                size = min(size, episodes - done)
            base = learner.episodes_done
            round_start = time.process_time()
            q = learner.q.copy()
            schedule = _snapshot(reset_options)
            pending: dict[Future[Any], int] = {}
            plan: dict[int, float] = {}
            for index in range(base, base + size):
                explore_at = learner.exploration_value(index)
                plan[index] = explore_at
                # The options are a pure function of the schedule's state and the index, so
                # the actor draws them (layout generation is most of the learner's CPU else).
                options = (
                    None if schedule is not None else reset_options_of(reset_options, seed, index)
                )
                task = (env_factory, memory, q, config, seed, index, explore_at, options, schedule)
                pending[pool.submit(_actor_episode, *task)] = index
            results: dict[int, tuple[list[Step], tuple[int, int, float, bool, bool, bool]]] = {}
            cpus: dict[int, float] = {}
            applies: list[float] = []
            next_index, stopped = base, False
            try:
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        played, outcome, cpu = fut.result()
                        index = pending.pop(fut)
                        results[index] = (played, outcome)
                        cpus[index] = cpu
                        actor_seconds += cpu
                    # Learn every episode whose predecessors are all learnt, while the actors
                    # play the round's later ones: the same updates in the same order as at
                    # the round's end, only no longer all on the round's critical path.
                    while not stopped and next_index in results:
                        played, outcome = results.pop(next_index)
                        t0 = time.process_time()
                        stats = apply_episode(
                            learner, next_index, plan[next_index], played, outcome, transitions
                        )
                        applies.append(time.process_time() - t0)
                        next_index += 1
                        on_episode(stats)
                        stopped = steps is not None and learner.steps_done - first_step >= steps
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise
            if timings is not None:
                timings.append(
                    RoundTimes(
                        [cpus[i] for i in sorted(cpus)], applies, time.process_time() - round_start
                    )
                )
            on_round()
    return actor_seconds
