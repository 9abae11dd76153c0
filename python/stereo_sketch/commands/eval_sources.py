"""What ``evaluate`` runs in each worker: picklable factories of an env and its policies.

Each is a frozen dataclass, so a worker can tell that a task's factory is the one it has
already built (see :mod:`stereo_sketch.experiments.parallel`), and each builds everything inside the
worker: the policy is read from its file there rather than pickled from the parent.
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from stereo_sketch.actions import HOLD_CAP
from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.evaluation import Policy, make_env
from stereo_sketch.experiments.parallel import PolicyFor
from stereo_sketch.experiments.privileged import PrivilegedController
from stereo_sketch.learn.baselines import RandomPolicy
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.layout import Layout


@dataclass(frozen=True, slots=True)
class PolicySource:
    """A policy file's greedy policy in its own env (held actions with its cap, its memory),
    played with ``cycle_repeats`` (None: the file's own)."""

    path: str
    scenario: str
    obs_mode: str
    cycle_repeats: int | None = None

    def __call__(self) -> tuple[gym.Env[int, int], PolicyFor]:
        """The env and, per episode, a fresh player of the policy (its cycle history empty)."""
        policy = load_policy(self.path)
        env = policy_env(policy, self.scenario, self.obs_mode)
        return env, lambda _index, _layout: policy.player(self.cycle_repeats)


@dataclass(frozen=True, slots=True)
class RandomSource:
    """Uniform random held actions; each episode's generator is seeded by its index, so an
    episode's actions do not depend on which episodes ran before it in the same worker."""

    scenario: str
    obs_mode: str
    seed: int = 0
    max_repeats: int = HOLD_CAP

    def __call__(self) -> tuple[gym.Env[int, int], PolicyFor]:
        """The env and a fresh random policy per episode."""
        env = make_env(self.scenario, self.obs_mode, self.max_repeats)
        n = int(env.action_space.n)  # type: ignore[attr-defined]
        return env, lambda index, _layout: RandomPolicy(n, self.seed + index)


@dataclass(frozen=True, slots=True)
class PrivilegedSource:
    """The map-and-pose controller, one primitive per step (not held), planned per layout."""

    scenario: str

    def __call__(self) -> tuple[gym.Env[int, int], PolicyFor]:
        """The env and, per episode, a controller planned on that episode's layout."""
        env = StereoSketchEnv(scenario=self.scenario)

        def policy_for(_index: int, layout: Layout) -> Policy:
            controller = PrivilegedController(
                layout, env.config.world.robot, env.config.world.control_period
            )
            return lambda _state: controller(env.pose)

        return env, policy_for
