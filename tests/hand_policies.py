"""Hand-made policy files over the stereo state space, for the tests of the commands and benches
that read one (a learner's table set by hand, written as ``train`` writes a policy)."""

from __future__ import annotations

from pathlib import Path

from stereo_sketch.learn.policy_file import PolicyFile, stereo_state_space, write_policy
from stereo_sketch.learn.qlearner import QLearner


def write_stereo_policy(path: Path, learner: QLearner, max_repeats: int) -> Path:
    """``learner``'s table as a policy file at ``path`` with the hold cap ``max_repeats``."""
    write_policy(
        path,
        PolicyFile.from_learner(
            learner, state_space=stereo_state_space(), config={"max_repeats": max_repeats}
        ),
    )
    return path
