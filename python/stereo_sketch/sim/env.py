"""``StereoSketch-v0``: the simulated robot as a gymnasium environment with discrete states.

- Actions: ``Discrete(9)``, the wheel primitives of :mod:`stereo_sketch.actions`
  (``action = 3 * left + right`` with 0 forward, 1 stop, 2 backward); one primitive lasts one
  control period (0.1 s by default).
- Observations: ``Discrete(1444)``, the stereo state id of :mod:`stereo_sketch.states`. With
  ``obs_mode="oracle"`` it is the ground truth read off the renderer's id and depth buffers,
  always on the oracle's sparse pixel grid, so it does not depend on whether images are made.
  With ``obs_mode="vision"`` it is what the native :class:`~stereo_sketch.VisualPipeline` makes
  of the rendered images; the target box of each image is given on the first frame from the
  ground truth, as the paper's operator would give it (:mod:`stereo_sketch.sim.operator`).
  While a camera has no target chosen (it was out of view at the start), its status is lost to
  the side the operator named.
- Reward 1 only on reaching the goal state of Table 1, else 0. ``terminated`` on the goal or on
  a collision (the paper resets without penalty); ``truncated`` at the step limit. The goal is
  the observed state: in vision mode the robot stops when its vision says goal;
  ``info["oracle_goal"]`` says whether the true state was the goal then.
- ``info``: ``state`` (:class:`~stereo_sketch.states.StereoState`), ``left`` and ``right``
  (:class:`~stereo_sketch.sim.oracle.OracleStatus`, with the measurements), ``collision``,
  ``hit`` (the name of what was touched, or None), ``goal``, ``pose``, ``steps``, ``layout``,
  ``idle`` (after a step: the primitive stood still, so in this static scene it changed
  nothing; ``QConfig.idle_reward`` prices a capped hold of it), and ``frame``
  (:class:`~stereo_sketch.sim.camera.StereoFrame`) when ``images=True``. In vision
  mode also ``vision_state`` (the observed :class:`~stereo_sketch.states.StereoState`; ``state``
  stays the true one) and, with ``images=True``, ``vision`` (the
  :class:`~stereo_sketch.PipelineOutput`).

Contact with the target counts as a collision unless the step ends in the goal state: the
robot may touch the target in the very step that it reaches the goal.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from stereo_sketch._native import PipelineOutput
from stereo_sketch.actions import N_ACTIONS, STOP_ACTION
from stereo_sketch.config_types import check_types
from stereo_sketch.rig import CameraConfig
from stereo_sketch.sim.camera import RenderConfig, SceneRenderer, StereoFrame
from stereo_sketch.sim.layout import Layout, Pose
from stereo_sketch.sim.operator import Selection, operator_selection, reset_pipeline, status_or_lost
from stereo_sketch.sim.oracle import OracleStatus, stereo_status
from stereo_sketch.sim.scenarios import SCENARIOS, ScenarioConfig, generate
from stereo_sketch.sim.top_view import compose
from stereo_sketch.sim.world import CollisionType, World, WorldConfig
from stereo_sketch.states import GOAL_ID, N_STATES, StereoState
from stereo_sketch.status_config import StatusConfig
from stereo_sketch.vision import make_pipeline

OBS_MODES = ("oracle", "vision")


@dataclass(frozen=True, slots=True)
class EnvConfig:
    """Everything that defines the simulated task.

    Attributes:
        world: physics stepping and the robot.
        camera: the stereo rig.
        render: the look of the images.
        status: the status class thresholds (shared with the vision pipeline).
        scenario: the layout generator's ranges.
        max_steps: primitives per episode before truncation.
        oracle_stride: the oracle counts every n-th pixel in both directions.
    """

    world: WorldConfig = field(default_factory=WorldConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    render: RenderConfig = field(default_factory=RenderConfig)
    status: StatusConfig = field(default_factory=StatusConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    max_steps: int = 500
    oracle_stride: int = 4

    def __post_init__(self) -> None:
        check_types(self)
        if self.max_steps < 1:
            raise ValueError(f"EnvConfig.max_steps must be >= 1, got {self.max_steps}")
        if self.oracle_stride < 1:
            raise ValueError(f"EnvConfig.oracle_stride must be >= 1, got {self.oracle_stride}")

    @property
    def layouts(self) -> ScenarioConfig:
        """The scenario config the env draws layouts with: ``scenario`` with the env's own
        robot, rig and thresholds, which check paths and hiding (and which a held-out set
        must have been drawn with)."""
        return dataclasses.replace(
            self.scenario, robot=self.world.robot, camera=self.camera, status=self.status
        )


def episode_end(obs: int, true_id: int, hit: CollisionType | None) -> tuple[bool, bool, bool]:
    """``(goal, oracle_goal, collision)`` of a primitive that ended observing ``obs`` (the true
    state being ``true_id``) and hitting ``hit``.

    Touching the target as the goal is observed is arriving; touching anything else, or the
    target before the goal, is a collision, and a collision is never a goal (a primitive that
    reaches the goal while it bumps an obstacle counts once, as a collision).
    """
    collision = hit is not None and not (hit == CollisionType.TARGET and obs == GOAL_ID)
    return obs == GOAL_ID and not collision, true_id == GOAL_ID and not collision, collision


def _midpoint(points: tuple[tuple[float, float], tuple[float, float]]) -> tuple[float, float]:
    """The mean of two top-view points, as ``numpy.mean(axis=0)`` computes it (sum, halve)."""
    (x0, y0), (x1, y1) = points
    return (x0 + x1) / 2.0, (y0 + y1) / 2.0


class StereoSketchEnv(gym.Env[int, int]):
    """The target-reaching task of the paper in the pymunk world, with discrete states.

    Args:
        render_mode: None or ``"rgb_array"`` (top view beside both camera images).
        obs_mode: ``"oracle"`` (ground truth) or ``"vision"`` (the native pipeline on the
            rendered images; images are then rendered every step).
        scenario: the default level for layouts drawn at reset (``open``, ``paper``,
            ``cluttered``); ``reset(options={"scenario": ...})`` overrides it per episode.
        images: render both camera images every step and put them into ``info["frame"]``.
        config: the task definition; defaults follow the paper.
    """

    # gymnasium reads metadata off the class.
    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012

    def __init__(
        self,
        render_mode: str | None = None,
        obs_mode: str = "oracle",
        scenario: str = "paper",
        images: bool = False,
        config: EnvConfig | None = None,
    ) -> None:
        if obs_mode not in OBS_MODES:
            raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
        self.render_mode = render_mode
        self.obs_mode = obs_mode
        self.scenario = scenario
        self.images = images
        self.config = cfg = config or EnvConfig()
        # The generator checks paths and hiding with the env's own robot, rig and thresholds.
        self._scenario = cfg.layouts
        # Discrete is typed over np.int64 but takes and holds Python ints just as well.
        self.action_space = spaces.Discrete(N_ACTIONS)  # type: ignore[assignment]
        self.observation_space = spaces.Discrete(N_STATES)  # type: ignore[assignment]
        self._world: World | None = None
        self._renderer: SceneRenderer | None = None
        self._noise_rng = np.random.default_rng(0)
        self._path: list[Pose] = []
        self._steps = 0
        self._last: tuple[StereoState, OracleStatus, OracleStatus] | None = None
        self._frame: StereoFrame | None = None
        self._pipeline = (
            make_pipeline(cfg.status, camera=cfg.camera) if obs_mode == "vision" else None
        )
        self._last_vision: PipelineOutput | None = None
        self._selection: tuple[Selection, Selection] | None = None

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        """Start an episode on ``options["layout"]`` or on a layout drawn from the level."""
        super().reset(seed=seed)
        opts = options or {}
        unknown = set(opts) - {"scenario", "layout"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}")
        scenario = str(opts.get("scenario", self.scenario))
        # Drawn every reset, whether or not images are rendered, so a seed fixes the layouts.
        self._noise_rng = np.random.default_rng(int(self.np_random.integers(2**63)))
        given = opts.get("layout")
        if given is None:
            layout = generate(scenario, self.np_random, self._scenario)
        elif isinstance(given, Layout):
            layout = given
        elif isinstance(given, Mapping):
            layout = Layout.from_json(given)
        else:
            raise TypeError(f"options['layout'] must be a Layout or a JSON dict, got {given!r}")
        self._world = World(layout, self.config.world)
        cfg = self.config
        self._renderer = SceneRenderer(layout, cfg.camera, cfg.render, cfg.oracle_stride)
        self._steps = 0
        self._path = [layout.robot]
        self._selection = None
        self._last = None
        obs, info = self._observe(collision=None)
        return obs, info

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        """Drive one primitive for one control period and observe."""
        if self._world is None:
            raise RuntimeError("call reset() before step()")
        # A plain int in range is what every caller passes: skip gymnasium's general check.
        plain = type(action) is int and 0 <= action < N_ACTIONS
        if not plain and not self.action_space.contains(action):
            raise ValueError(f"action must be in 0..{N_ACTIONS - 1}, got {action!r}")
        outcome = self._world.step(int(action))
        self._steps += 1
        self._path.append(self._world.pose)
        obs, info = self._observe(collision=outcome.hit)
        goal, oracle_goal, collision = episode_end(obs, info["state"].id, outcome.hit)
        info["goal"] = goal
        info["oracle_goal"] = oracle_goal
        info["collision"] = collision
        info["idle"] = int(action) == STOP_ACTION
        terminated = goal or collision
        truncated = not terminated and self._steps >= self.config.max_steps
        return obs, 1.0 if goal else 0.0, terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:
        """The top view beside both camera images, as an RGB array (None without a mode)."""
        if self.render_mode is None:
            gym.logger.warn("render() without render_mode; pass render_mode='rgb_array'")
            return None
        if self._world is None or self._renderer is None or self._last is None:
            raise RuntimeError("call reset() before render()")
        frame = self._frame
        if frame is None:
            frame = self._renderer.render(self._world.pose, np.random.default_rng(self._steps))
        state, left, right = self._last
        return compose(
            self._world.layout,
            self._path,
            self.config.camera,
            frame,
            state,
            left,
            right,
            self.config.world.robot,
        )

    # ------------------------------------------------------------------ internals
    def _observe(self, collision: CollisionType | None) -> tuple[int, dict[str, Any]]:
        assert self._world is not None and self._renderer is not None
        pose = self._world.pose
        cfg = self.config
        info: dict[str, Any] = {}
        self._frame = None
        if self.images or self._pipeline is not None:
            self._frame = self._renderer.render(pose, self._noise_rng)
        if self.images:
            info["frame"] = self._frame
        geometry = self._renderer.geometry(pose)
        # The episode's previous state gives the position its hysteresis (none after a reset).
        previous = None if self._last is None else self._last[0]
        state, left, right = stereo_status(*geometry, cfg.camera, cfg.status, previous)
        self._last = (state, left, right)
        observed = state
        if self._pipeline is not None:
            observed = self._see(pose, info)
        info.update(
            state=state,
            left=left,
            right=right,
            collision=False,
            hit=None if collision is None else collision.name.lower(),
            goal=observed.id == GOAL_ID,
            oracle_goal=state.id == GOAL_ID,
            pose=pose,
            steps=self._steps,
            layout=self._world.layout,
        )
        return observed.id, info

    def _see(self, pose: Pose, info: dict[str, Any]) -> StereoState:
        """The state the native pipeline makes of this frame (vision mode)."""
        assert self._pipeline is not None and self._frame is not None
        if self._selection is None:
            self._selection = operator_selection(self._frame, self.config.camera)
            reset_pipeline(self._pipeline, self._selection)
        # Odometry: the robot's yaw change since the last frame moves the scene sideways, and
        # the rig's step (in its previous pose's frame: the rig sits ahead of the axle, so a turn
        # moves it too) carries a hidden target as a point that holds still.
        ego = step = None
        if len(self._path) >= 2:
            before = self._path[-2]
            turn = math.remainder(pose.theta - before.theta, math.tau)
            cam = self.config.camera
            ego = cam.focal * math.tan(turn)
            # The rig centre (the cameras' mean) moved by (mx, my); in floats, as numpy's mean.
            ax, ay = _midpoint(cam.centre_points(pose))
            bx, by = _midpoint(cam.centre_points(before))
            mx, my = ax - bx, ay - by
            fx, fy = before.forward
            step = (float(mx * fy - my * fx), float(mx * fx + my * fy))
        out = self._pipeline.step(self._frame.left.image, self._frame.right.image, ego, step)
        seen = StereoState(
            status_or_lost(out.left.status_index, self._selection[0]),
            status_or_lost(out.right.status_index, self._selection[1]),
        )
        self._last_vision = out
        if self.images:
            info["vision"] = out
        info["vision_state"] = seen
        return seen

    @property
    def last_frame(self) -> StereoFrame | None:
        """The images of the latest observation (with ``images=True`` or in vision mode)."""
        return self._frame

    @property
    def last_vision(self) -> PipelineOutput | None:
        """The vision pipeline's output for the latest observation (vision mode only)."""
        return self._last_vision

    @property
    def layout(self) -> Layout:
        """The current episode's layout."""
        if self._world is None:
            raise RuntimeError("call reset() first")
        return self._world.layout

    @property
    def pose(self) -> Pose:
        """The robot's current pose."""
        if self._world is None:
            raise RuntimeError("call reset() first")
        return self._world.pose
