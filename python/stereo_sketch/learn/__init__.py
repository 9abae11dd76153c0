"""Behaviour learning (paper §4, §5.1): Q-learning over the occlusion-status states with held
actions, the MLE transition model and hidden-state detection, memory-augmented states,
baselines, the easy-missions curriculum and the policy file."""

from stereo_sketch.learn.baselines import (
    PrivilegedConfig,
    PrivilegedController,
    RandomPolicy,
    value_iteration,
)
from stereo_sketch.learn.curriculum import Curriculum, CurriculumConfig
from stereo_sketch.learn.memory import MemoryAugmentedStates, MemoryEnv
from stereo_sketch.learn.policy_file import (
    PolicyFile,
    PolicyFileError,
    read_policy,
    stereo_state_space,
    write_policy,
)
from stereo_sketch.learn.qlearner import EpisodeStats, QConfig, QLearner
from stereo_sketch.learn.transitions import (
    START,
    ActionEvidence,
    DetectionConfig,
    HiddenStateReport,
    TransitionModel,
)

__all__ = [
    "START",
    "ActionEvidence",
    "Curriculum",
    "CurriculumConfig",
    "DetectionConfig",
    "EpisodeStats",
    "HiddenStateReport",
    "MemoryAugmentedStates",
    "MemoryEnv",
    "PolicyFile",
    "PolicyFileError",
    "PrivilegedConfig",
    "PrivilegedController",
    "QConfig",
    "QLearner",
    "RandomPolicy",
    "TransitionModel",
    "read_policy",
    "stereo_state_space",
    "value_iteration",
    "write_policy",
]
