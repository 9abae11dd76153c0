"""Running a fixed policy on held-out layouts and summarising it with 95% intervals.

The packaged held-out set has 10 layouts per level, too few for a tight interval on a success
rate in a deterministic (oracle) world where each layout gives one outcome. So the evaluation
set is the packaged layouts followed, on request, by more layouts drawn from the *same held-out
seed stream* (:func:`stereo_sketch.sim.scenarios.heldout_rng`), which training never touches:
training layouts come from ``SeedSequence([seed, episode])`` streams.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from stereo_sketch.actions import HOLD_CAP, Wheel, action_of
from stereo_sketch.experiments.curriculum import EasyStarts
from stereo_sketch.learn.stats import Interval, mean_interval, wilson
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.sim.layout import Layout
from stereo_sketch.sim.scenarios import HELDOUT_SEED, generate, heldout_rng, load_heldout
from stereo_sketch.sim.wrappers import HoldUntilChange
from stereo_sketch.states import Appearance, StereoState

PACKAGED_PER_LEVEL = 10
BACK = action_of(Wheel.BACKWARD, Wheel.BACKWARD)


def heldout_layouts(scenario: str, count: int, env_config: EnvConfig | None = None) -> list[Layout]:
    """The first ``count`` held-out layouts of a level: the packaged ones, then the stream's next.

    The extension re-draws the packaged layouts from the stream to reach its continuation.
    Raises :class:`~stereo_sketch.sim.scenarios.HeldoutConfigError` when the packaged file was
    drawn with another scenario config than the env's (``env_config``, the default when None).
    """
    scen = (env_config or EnvConfig()).layouts
    packaged = load_heldout(scenario, scen)
    if count <= len(packaged):
        return packaged[:count]
    rng = heldout_rng(scenario)
    for _ in packaged:
        generate(scenario, rng, scen)
    out = list(packaged)
    for i in range(len(packaged), count):
        lay = generate(scenario, rng, scen)
        out.append(dataclasses.replace(lay, name=f"{scenario}-{i:02d}"))
    return out


EASY_STARTS_STREAM = 99
"""The held-out root's sub-stream that moves the starts of :func:`easy_starts`."""


def easy_starts(layouts: list[Layout], t: float = 0.15) -> list[Layout]:
    """``layouts`` with each start moved 1.2–1.5 m from the target (``t`` of the way from the
    nearest start to the layout's own), within ±60° of the original start's bearing from the
    target and facing it within ±25°: an easy mission, which measures the approach and the
    final manoeuvre apart from getting past the obstacle. The moves come from a sub-stream of
    the held-out seed root, so training never draws them. The wide bearing range and the many
    tries find a free start for every packaged and streamed paper layout; a layout where none
    is found keeps its own start."""
    mover = EasyStarts("paper", t=t)
    rng = np.random.default_rng(np.random.SeedSequence([HELDOUT_SEED, EASY_STARTS_STREAM]))
    return [mover.move(lay, rng) for lay in layouts]


@dataclass(frozen=True, slots=True)
class EpisodeResult:
    """One evaluation episode.

    Attributes:
        layout: the layout's name.
        success: reached the goal state (the true one, ``info["oracle_goal"]``, in vision
            mode, where the episode ends when the vision says goal).
        collision: ended in a collision.
        truncated: ended by the step limit.
        actions: learner actions (held primitives).
        primitives: control periods.
        metres: path length driven (m).
        hit: what a collision touched (``wall``, ``obstacle``, ``target``; None without one).
        backed_up: a straight-back hold (``BB``) was taken while the target was occluded in
            an image that saw it, before the target was first lost from both images: the
            paper's "action for vision" (back up to see the target, then go round). Read off
            the true state of ``info["state"]`` (False in envs without one).
        false_goal: the episode ended on a goal only the vision saw (vision mode: the observed
            state was the goal, the true one was not); a failure, counted apart.
    """

    layout: str
    success: bool
    collision: bool
    truncated: bool
    actions: int
    primitives: int
    metres: float
    false_goal: bool = False
    hit: str | None = None
    backed_up: bool = False

    @property
    def failure(self) -> str | None:
        """Why the episode failed: ``wall``, ``obstacle``, ``target``, ``truncation``, or
        ``other`` (an episode that ended otherwise, e.g. where the vision wrongly said goal);
        None for a success."""
        if self.success:
            return None
        if self.collision:
            return self.hit or "other"
        return "truncation" if self.truncated else "other"


FAILURES = ("wall", "obstacle", "target", "truncation", "other")
"""The causes of a failed episode, in the order the tables print them."""

_HIT_NAMES = {"boundary": "wall", "obstacle": "obstacle", "target": "target"}


@dataclass(frozen=True, slots=True)
class Summary:
    """Rates with Wilson intervals; actions and metres to the goal (successes only) with
    bootstrap intervals. ``false_goal``: episodes that ended on a goal only the vision saw."""

    episodes: int
    success: Interval
    collision: Interval
    actions_to_goal: Interval
    metres_to_goal: Interval
    false_goal: Interval
    failures: dict[str, int] = field(default_factory=dict)
    backed_up: int = 0

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return {
            "episodes": self.episodes,
            "success_rate": self.success.to_json(),
            "collision_rate": self.collision.to_json(),
            "false_goal_rate": self.false_goal.to_json(),
            "mean_actions_to_goal": self.actions_to_goal.to_json(),
            "mean_metres_to_goal": self.metres_to_goal.to_json(),
            "failures": dict(self.failures),
            "successes_backed_up_first": self.backed_up,
        }

    def table(self, title: str = "") -> str:
        """A plain-text table."""
        rows = [
            ("success rate", self.success),
            ("collision rate", self.collision),
            ("false goal rate", self.false_goal),
            ("mean actions to goal", self.actions_to_goal),
            ("mean metres to goal", self.metres_to_goal),
        ]
        head = f"{title} ({self.episodes} episodes)" if title else f"{self.episodes} episodes"
        lines = [head, f"  {'measure':<22} {'value':>8}   95% interval"]
        for name, iv in rows:
            lines.append(f"  {name:<22} {_fmt(iv.value):>8}   [{_fmt(iv.low)}, {_fmt(iv.high)}]")
        causes = ", ".join(f"{k} {self.failures.get(k, 0)}" for k in FAILURES)
        lines.append(f"  failures by cause      {causes}")
        wins = round(self.success.value * self.episodes)
        lines.append(f"  backed up first        {self.backed_up} of {wins} successes")
        return "\n".join(lines)


def _fmt(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.3f}"


def summarise(results: list[EpisodeResult], seed: int = 0) -> Summary:
    """Rates and means with their 95% intervals."""
    n = len(results)
    wins = [r for r in results if r.success]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xB007]))
    return Summary(
        episodes=n,
        success=wilson(len(wins), n),
        collision=wilson(sum(r.collision for r in results), n),
        actions_to_goal=mean_interval([float(r.actions) for r in wins], rng),
        metres_to_goal=mean_interval([r.metres for r in wins], rng),
        failures={k: sum(r.failure == k for r in results) for k in FAILURES},
        backed_up=sum(r.backed_up for r in wins),
        false_goal=wilson(sum(r.false_goal for r in results), n),
    )


Policy = Callable[[int], int]


def run_episode(
    env: gym.Env[int, int],
    policy: Policy,
    layout: Layout,
    seed: int = 0,
    on_step: Callable[[int, int, dict[str, Any]], None] | None = None,
) -> EpisodeResult:
    """One episode of ``policy`` on ``layout`` (``env`` holds actions, e.g. HoldUntilChange).

    ``on_step(obs_before, action, info_after)`` sees every step (for printing and recording).
    A policy with a ``reset()`` (one that remembers, as ``learn.cycle_breaker.CycleBreaker``)
    is reset first.
    """
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset()
    obs, info = env.reset(seed=seed, options={"layout": layout})
    pose = info.get("pose")
    metres = 0.0
    actions = primitives = 0
    terminated = truncated = False
    state, lost_both, backed_up = info.get("state"), False, False
    while not (terminated or truncated):
        action = policy(int(obs))
        before = int(obs)
        if isinstance(state, StereoState):
            seen = [s for s in (state.left, state.right) if s.lost is None]
            lost_both = lost_both or not seen
            occluded = any(s.appearance != Appearance.NO_OCCLUSION for s in seen)
            backed_up = backed_up or (action == BACK and occluded and not lost_both)
        obs, _, terminated, truncated, info = env.step(action)
        state = info.get("state")
        actions += 1
        primitives += int(info.get("primitives", 1))
        new_pose = info.get("pose")
        if pose is not None and new_pose is not None:
            metres += math.hypot(new_pose.x - pose.x, new_pose.y - pose.y)
        pose = new_pose
        if on_step is not None:
            on_step(before, action, info)
    success = bool(info.get("oracle_goal", info.get("goal", False)))
    return EpisodeResult(
        layout=layout.name,
        # In vision mode the env stops when the vision says goal; success is the true goal.
        success=success,
        collision=bool(info.get("collision", False)),
        truncated=bool(truncated),
        actions=actions,
        primitives=primitives,
        metres=metres,
        hit=_HIT_NAMES.get(str(info.get("hit"))) if info.get("collision") else None,
        backed_up=backed_up,
        false_goal=bool(info.get("goal", False)) and not success,
    )


def make_env(
    scenario: str,
    obs_mode: str = "oracle",
    max_repeats: int = HOLD_CAP,
    config: EnvConfig | None = None,
    render_mode: str | None = None,
) -> HoldUntilChange:
    """The training/evaluation env: StereoSketch with the paper's held actions.

    Raises the env's own error for an observation mode that is not available.
    """
    base = StereoSketchEnv(
        render_mode=render_mode, obs_mode=obs_mode, scenario=scenario, config=config
    )
    return HoldUntilChange(base, max_repeats=max_repeats)


def evaluate(
    env: gym.Env[int, int],
    policy: Policy,
    layouts: list[Layout],
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Summary, list[EpisodeResult]]:
    """``policy`` on every layout once; the summary and the per-episode results."""
    results = []
    for i, lay in enumerate(layouts):
        results.append(run_episode(env, policy, lay, seed=seed + i))
        if progress is not None:
            progress(i + 1, len(layouts))
    return summarise(results, seed), results


def results_json(summary: Summary, results: list[EpisodeResult], **extra: Any) -> str:
    """Summary, per-episode results and anything else, as indented JSON."""
    return json.dumps(
        {**extra, "summary": summary.to_json(), "episodes": [asdict(r) for r in results]},
        indent=1,
    )
