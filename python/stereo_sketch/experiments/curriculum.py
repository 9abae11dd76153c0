"""Learning from easy missions (Asada et al.): start near the goal, then farther.

With reward only at a goal state that needs the robot close to and square on the target, a
random walk from 2–3 m away, behind an obstacle, almost never earns the first reward, so plain
Q-learning has nothing to propagate. The curriculum draws a layout of the level as usual and
then, for a share of the episodes that shrinks to nothing over ``episodes``, moves the robot's
start to a point ``d`` from the target on the side of the original start, facing the target
within a jitter, where ``d`` grows from ``start_distance`` to the layout's own distance. The
value learned near the goal then carries to the farther starts.

It plugs into :meth:`QLearner.fit` as ``reset_options``: every episode's layout depends only on
the run seed and the episode index, so it keeps runs reproducible and resumable.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from stereo_sketch.config_types import check_types
from stereo_sketch.sim.env import EnvConfig
from stereo_sketch.sim.layout import Layout, Pose
from stereo_sketch.sim.scenarios import ScenarioConfig, generate, is_valid


@dataclass(frozen=True, slots=True)
class CurriculumConfig:
    """The easy-missions schedule.

    Attributes:
        episodes: length of the curriculum; after it every episode starts as generated.
        start_distance: the nearest start (m, robot centre to target centre).
        easy_share: the share of episodes with a moved start at episode 0; falls linearly to 0.
        bearing_jitter_deg: how far around the original start's bearing a moved start may lie.
        heading_jitter_deg: how far from facing the target a moved start may point.
        tries: draws of a moved start before falling back to the generated one.
        adaptive: instead of the fixed schedule, step through ``levels`` of difficulty and move
            to the next one when the success rate over the last ``level_window`` episodes at
            this level reaches ``advance_at`` (the schedule then follows the learner, and
            ``episodes`` only bounds it: after that many episodes the curriculum ends anyway).
        levels, advance_at, level_window: see ``adaptive``.
        after_share: once the curriculum is over, the share of episodes that still start
            moved, anywhere from ``start_distance`` to the layout's own distance (``t`` = 1):
            so the starts close behind the obstacle, where backing up pays and which the
            layouts' own starts pass through only on the way, stay in the practice. The
            default 0.2: over seeds 0-4 of the default budget it gave an own-start success of
            0.87 on average against 0.82 at 0, with a spread of 9 points against 30
            (docs/learning.md, "Targets (measured)"). 0 ends the moved starts with the
            curriculum (the earlier default).
    """

    episodes: int = 20_000
    start_distance: float = 0.7
    easy_share: float = 0.9
    adaptive: bool = True
    levels: int = 10
    advance_at: float = 0.4
    level_window: int = 200
    bearing_jitter_deg: float = 40.0
    heading_jitter_deg: float = 25.0
    tries: int = 20
    after_share: float = 0.2

    def __post_init__(self) -> None:
        check_types(self)
        if self.episodes < 0:
            raise ValueError(f"CurriculumConfig.episodes must be >= 0, got {self.episodes}")
        if not 0.0 <= self.easy_share <= 1.0:
            raise ValueError(
                f"CurriculumConfig.easy_share must be in [0, 1], got {self.easy_share}"
            )
        if not 0.0 <= self.after_share <= 1.0:
            raise ValueError(
                f"CurriculumConfig.after_share must be in [0, 1], got {self.after_share}"
            )
        if self.start_distance <= 0:
            raise ValueError(
                f"CurriculumConfig.start_distance must be > 0, got {self.start_distance}"
            )


class Curriculum:
    """``reset_options`` for :meth:`QLearner.fit` that implement the easy-missions schedule.

    Args:
        scenario: the level the layouts are drawn from.
        config: the schedule.
        env_config: the env's task definition (its robot, rig and thresholds check layouts).
    """

    def __init__(
        self,
        scenario: str,
        config: CurriculumConfig | None = None,
        env_config: EnvConfig | None = None,
    ) -> None:
        self.scenario = scenario
        self.config = config or CurriculumConfig()
        cfg = env_config or EnvConfig()
        self.scenario_config: ScenarioConfig = cfg.layouts

        self.level = 0
        self._at_level: list[bool] = []

    def observe(self, success: bool) -> None:
        """Account for a finished episode (adaptive mode): maybe move to the next level.

        Call it for every episode in order (``QLearner.fit``'s ``on_episode``); replaying a
        history through it restores the level exactly, which is how a resume rebuilds it.
        """
        c = self.config
        if not c.adaptive or self.level >= c.levels:
            return
        self._at_level.append(success)
        recent = self._at_level[-c.level_window :]
        if len(recent) >= c.level_window and sum(recent) / len(recent) >= c.advance_at:
            self.level += 1
            self._at_level = []

    def progress(self, episode: int) -> float:
        """0 at the start, 1 when the curriculum is over."""
        c = self.config
        if c.episodes == 0 or episode >= c.episodes:
            return 1.0
        if c.adaptive:
            return min(1.0, self.level / c.levels)
        return min(1.0, episode / c.episodes)

    def __call__(self, episode: int, rng: np.random.Generator) -> dict[str, Any]:
        """The reset options of ``episode``: a layout, possibly with a moved start."""
        layout = generate(self.scenario, rng, self.scenario_config)
        t = self.progress(episode)
        share = self.config.easy_share if self.config.adaptive else self.config.easy_share * (1 - t)
        if t >= 1.0:
            after = self.config.after_share
            if after > 0.0 and rng.random() < after:
                return {"layout": self.easy(layout, 1.0, rng)}
            return {"layout": layout}
        if rng.random() >= share:
            return {"layout": layout}
        return {"layout": self.easy(layout, t, rng)}

    def easy(self, layout: Layout, t: float, rng: np.random.Generator) -> Layout:
        """``layout`` with the robot moved nearer the target (``t`` in [0, 1] sets how near)."""
        c = self.config
        tx, ty = layout.target.centre
        dx, dy = layout.robot.x - tx, layout.robot.y - ty
        full = math.hypot(dx, dy)
        bearing = math.atan2(dy, dx)
        for _ in range(c.tries):
            far = c.start_distance + t * max(full - c.start_distance, 0.0)
            d = rng.uniform(c.start_distance, max(far, c.start_distance + 1e-6))
            phi = bearing + math.radians(rng.uniform(-c.bearing_jitter_deg, c.bearing_jitter_deg))
            x, y = tx + d * math.cos(phi), ty + d * math.sin(phi)
            heading = (
                phi
                + math.pi
                + math.radians(rng.uniform(-c.heading_jitter_deg, c.heading_jitter_deg))
            )
            heading = (heading + math.pi) % (2.0 * math.pi) - math.pi
            moved = dataclasses.replace(layout, robot=Pose(x, y, heading))
            if is_valid(moved, self.scenario_config):
                return moved
        return layout


EASY_STARTS = CurriculumConfig(start_distance=1.2, bearing_jitter_deg=60.0, tries=200)
"""The moved starts of ``evaluate --easy-starts`` and ``finetune --easy-starts``: 1.2–1.5 m
(robot centre to target centre) from the target, within ±60° of the original start's bearing
from it, facing it within ±25°. The goal state begins about 0.8 m from the target's centre, so
the robot has to drive half a metre and line up; the obstacle is mostly not in the way. The
wide bearing range and the many tries find a free start for every paper layout tried."""


class EasyStarts:
    """``reset_options`` for :meth:`QLearner.fit`: generated layouts, each start moved near the
    target as :data:`EASY_STARTS` says (``t`` of the way from 1.2 m to the layout's own)."""

    def __init__(self, scenario: str, env_config: EnvConfig | None = None, t: float = 0.15):
        self.curriculum = Curriculum(scenario, EASY_STARTS, env_config)
        self.t = t

    def move(self, layout: Layout, rng: np.random.Generator) -> Layout:
        """``layout`` with its start moved (its own start when no free one is found)."""
        return self.curriculum.easy(layout, self.t, rng)

    def __call__(self, episode: int, rng: np.random.Generator) -> dict[str, Any]:
        """The reset options of ``episode``: a drawn layout with its start moved."""
        cur = self.curriculum
        return {"layout": self.move(generate(cur.scenario, rng, cur.scenario_config), rng)}
