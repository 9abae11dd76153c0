"""stereo-sketch: stereo-vision target reaching with occlusion detection, after Nakamura & Asada.

The native vision core lives in :mod:`stereo_sketch._native`; this package re-exports its public
names and adds the simulator, the learner and the robot runtime.
"""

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

__all__ = [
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
