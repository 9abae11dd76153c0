"""What the ``evaluate`` and ``episode`` commands share: loading a policy and building its env."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import gymnasium as gym

from stereo_sketch.experiments.evaluation import make_env
from stereo_sketch.learn.policy_file import PolicyFile, read_policy, stereo_state_space
from stereo_sketch.sim.env import EnvConfig


def load_policy(path: str | Path) -> PolicyFile:
    """A policy file checked against this program's state space."""
    return read_policy(path, expected_space=stereo_state_space())


def policy_env_config(policy: PolicyFile, config: EnvConfig | None = None) -> EnvConfig:
    """``config`` (the default task when None) with the position band the policy's states were
    defined with, so that its oracle and vision class positions as in training."""
    base = config or EnvConfig()
    status = dataclasses.replace(base.status, position_band=policy.position_band)
    return dataclasses.replace(base, status=status)


def policy_env(
    policy: PolicyFile,
    scenario: str,
    obs_mode: str,
    render_mode: str | None = None,
    config: EnvConfig | None = None,
) -> gym.Env[int, int]:
    """The env a policy runs in: held actions (its training cap), its task
    (:func:`policy_env_config`) and its memory, if any."""
    config = policy_env_config(policy, config)
    env: gym.Env[int, int] = make_env(scenario, obs_mode, policy.max_repeats, config, render_mode)
    if policy.memory is not None:
        env = policy.memory.wrap(env, policy.cap_renews_context)
    return env


def describe(policy: PolicyFile) -> dict[str, Any]:
    """A few facts about a policy, for the JSON outputs."""
    return {
        "states": int(policy.q.shape[0]),
        "hidden_states": policy.memory.hidden_states if policy.memory is not None else [],
        "training": policy.training,
    }
