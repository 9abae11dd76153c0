"""stereo-sketch: stereo-vision target reaching with occlusion detection, after Nakamura & Asada.

The native vision core lives in :mod:`stereo_sketch._native`; this package re-exports its public
names and adds the simulator, the learner and the robot runtime.

Importing it registers the simulated task with gymnasium as ``StereoSketch-v0`` (gymnasium's
convention: the package's own import registers its environments), so
``gymnasium.make("StereoSketch-v0", scenario="paper")`` works after ``import stereo_sketch``.
The registration names the env by an entry-point string: the simulator (pymunk, the renderer)
is imported only when an env is made.
"""

from gymnasium.envs.registration import register, registry

from stereo_sketch._native import (
    NO_SAD,
    REASON_LOW_TEXTURE,
    REASON_LR_INCONSISTENT,
    REASON_NOT_UNIQUE,
    REASON_OUT_OF_IMAGE,
    REASON_VALID,
    CameraOutput,
    MotionConfig,
    MotionMatcher,
    MotionResult,
    PipelineOutput,
    StereoConfig,
    StereoMatcher,
    StereoPairResult,
    StereoResult,
    VisionError,
    VisualPipeline,
    simd_available,
)

#: The gymnasium id of :class:`stereo_sketch.sim.env.StereoSketchEnv`.
ENV_ID = "StereoSketch-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="stereo_sketch.sim.env:StereoSketchEnv")

__all__ = [
    "ENV_ID",
    "NO_SAD",
    "REASON_LOW_TEXTURE",
    "REASON_LR_INCONSISTENT",
    "REASON_NOT_UNIQUE",
    "REASON_OUT_OF_IMAGE",
    "REASON_VALID",
    "CameraOutput",
    "MotionConfig",
    "MotionMatcher",
    "MotionResult",
    "PipelineOutput",
    "StereoConfig",
    "StereoMatcher",
    "StereoPairResult",
    "StereoResult",
    "VisionError",
    "VisualPipeline",
    "simd_available",
]
__version__ = "0.1.0"
