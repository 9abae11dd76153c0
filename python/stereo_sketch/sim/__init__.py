"""The simulated world: pymunk physics, a stereo camera renderer, ground truth, a gymnasium env.

Importing this package registers ``StereoSketch-v0`` with gymnasium, so
``gymnasium.make("StereoSketch-v0", scenario="paper")`` works after ``import stereo_sketch.sim``.
"""

from gymnasium.envs.registration import register, registry

from stereo_sketch.sim.camera import CameraConfig, RenderConfig, SceneRenderer, StereoFrame
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose, Prism
from stereo_sketch.sim.oracle import OracleStatus, stereo_status
from stereo_sketch.sim.scenarios import SCENARIOS, ScenarioConfig, generate, load_heldout
from stereo_sketch.sim.world import RobotConfig, World, WorldConfig
from stereo_sketch.sim.wrappers import HoldUntilChange

ENV_ID = "StereoSketch-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="stereo_sketch.sim.env:StereoSketchEnv")

__all__ = [
    "ENV_ID",
    "SCENARIOS",
    "CameraConfig",
    "EnvConfig",
    "HoldUntilChange",
    "Layout",
    "OracleStatus",
    "Pose",
    "Prism",
    "RenderConfig",
    "RobotConfig",
    "ScenarioConfig",
    "SceneRenderer",
    "StereoFrame",
    "StereoSketchEnv",
    "World",
    "WorldConfig",
    "generate",
    "load_heldout",
    "stereo_status",
]
