"""How often the vision's per-image status agrees with the oracle's on whole closed-loop episodes.

    .venv/bin/python experiments/closed_loop_accuracy.py [--policy FILE] [--count 5] [--first 0]
        [--easy-starts] [--kinds vision oracle scripted short] [--max-steps 500]
        [--short-episodes 30] [--short-steps 40] [--short-seed 0]
        [--train-episodes 1000] [--train-memory-episodes 500] [--out runs/closed_loop]
        [--layout-seed S] [--json out.json]

The short-episode bench (experiments/state_accuracy.py) drives 40-primitive scripted episodes
towards the target; what breaks on the trajectories a policy drives (long searches with the
target lost, one-primitive zig-zags near the goal) does not show there. This bench counts the
same agreement (per image: the whole status; appearance, position and disparity where both the
oracle and the vision see the target; the lost side where both say lost) on four kinds of
trajectory, each over the held-out paper layouts, every episode to its end (goal, collision or
``--max-steps`` primitives, 500 by default as in evaluation; ``--easy-starts`` moves the starts
1.2-1.5 m from the target as ``evaluate --easy-starts`` does):

- ``vision``: the policy driven by the vision, as ``evaluate --obs-mode vision`` runs it (held
  actions, its memory); the episode ends when the vision says goal, so a goal only the vision
  saw ends it as a *false goal*;
- ``oracle``: the same policy driven by the oracle's states while the vision runs alongside on
  every frame (the trajectories the policy was trained on); the episode ends on the true goal;
- ``scripted``: a search that the policy would not drive by itself: a full turn left, backing
  up, standing still, an approach along the map-based planner's path (which passes the
  obstacle), a full turn right, another approach, and again, until the true goal or the end
  (a spin or a back-up waits, approaching, until there is room for it);
- (``--layout-seed S`` drives the first three kinds on paper layouts drawn from seed ``S``'s
  own stream instead of the held-out set: the held-out check on layouts no bench used);
- ``short``: the short-episode bench's own episodes (state_accuracy.py's seeds, levels and
  scripted driving, ``--short-episodes`` × ``--short-steps``), counted the same way, so every
  table shows its figures beside the closed-loop ones.

Besides the agreement, each kind reports the length distribution of *error runs* (maximal runs
of consecutive frames of one image whose whole status is wrong): the share of runs of at most 3
frames, and the share of wrong frames that sit in runs longer than 20 frames (the paper:
"errors do not occur continuously"). And it sorts every wrong frame into one cause (the target
in view said lost, a lost target said in view, a wrong lost side after less or more than half a
turn since the target was last in view, then appearance, position, disparity), with each
cause's share of the wrong frames and of the long runs, so a fix can go after the largest.

Without ``--policy`` a small policy is trained first (``stereo-sketch train --episodes
--train-episodes --memory-episodes --train-memory-episodes``, into ``--out``/train), enough to
drive the trajectories, not the final policy: measure the final one with ``--policy``.

(Over 700 lines: one experiment, its four kinds of episode and the tables it prints.)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

import state_accuracy
from stereo_sketch.actions import N_ACTIONS, Wheel, action_of
from stereo_sketch.commands.common import describe, load_policy
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.experiments.privileged import PrivilegedController
from stereo_sketch.learn.policy_file import PolicyFile
from stereo_sketch.paths import write_text_atomic
from stereo_sketch.results import recorded
from stereo_sketch.rig import CameraConfig
from stereo_sketch.sim.env import EnvConfig, StereoSketchEnv
from stereo_sketch.sim.layout import Layout, Pose
from stereo_sketch.sim.oracle import OracleStatus
from stereo_sketch.sim.planner import polygon_distance
from stereo_sketch.sim.scenarios import generate
from stereo_sketch.sim.world import CollisionType
from stereo_sketch.sim.wrappers import HoldUntilChange
from stereo_sketch.states import GOAL_ID, ImageStatus

KINDS = ("vision", "oracle", "scripted", "short")
SIDES = ("left", "right")
LONG_RUN = 20
"""Error runs longer than this many frames count as long."""
SHORT_RUN = 3
"""Error runs of at most this many frames count as short (the issue's target: 95 % of runs)."""
OTHER_REGION_PX = 48.0
"""A wrong frame whose target column lies farther than this (three grid cells) from the
oracle's is sorted under "another region tracked" (an obstacle taken for the target)."""
HELD_OUT_CHECK_STREAM = 7_000_014
"""The root of ``--layout-seed``'s streams, apart from training's and the held-out set's."""
RUN_BUCKETS = ((1, 1), (2, 3), (4, 10), (11, 20), (21, 100), (101, 10**9))


class OracleDrivenEnv(StereoSketchEnv):
    """The vision runs on every frame (``info["vision_state"]``, ``last_vision``), but the
    observation, the goal and the end of the episode are the oracle's: the policy drives the
    trajectories it was trained on while the vision is measured along them.

    (A wrapper cannot do this: the vision-mode env ends the episode when the vision says goal.)
    """

    def __init__(self, config: EnvConfig | None = None) -> None:
        super().__init__(obs_mode="vision", config=config)

    def _observe(self, collision: CollisionType | None) -> tuple[int, dict[str, Any]]:
        _, info = super()._observe(collision)
        info["goal"] = info["oracle_goal"]
        return int(info["state"].id), info


@dataclass(frozen=True, slots=True)
class ImageFrame:
    """One image of one frame: both statuses and the measurements behind them.

    Attributes:
        truth, seen: the oracle's and the vision's status.
        turned_deg: the robot's net turn (degrees, unsigned) since the oracle last had the
            target in this image's view (0 while it is in view).
        truth_col, seen_col: the target's centre column (px), where each has one.
        truth_disp, seen_disp: the target's disparity (px), where each has one.
        track: the vision tracker's own state (``CameraOutput.track_state``): ``unselected``
            while the camera has no target chosen (it was out of view at the start).
    """

    truth: ImageStatus
    seen: ImageStatus
    turned_deg: float = 0.0
    truth_col: float | None = None
    seen_col: float | None = None
    truth_disp: float | None = None
    seen_disp: float | None = None
    track: str = "visible"


@dataclass
class EpisodeLog:
    """One episode's frames per image and how it ended."""

    kind: str
    layout: str
    images: dict[str, list[ImageFrame]] = field(default_factory=lambda: {s: [] for s in SIDES})
    vision_only_goal: list[bool] = field(default_factory=list)
    outcome: str = "stopped"
    primitives: int = 0


def outcome_of(info: dict[str, Any], truncated: bool) -> str:
    """``goal`` (the true one), ``false goal`` (the observed goal only), ``collision``,
    ``truncated`` or ``stopped`` (the script's own end)."""
    if info.get("collision"):
        return "collision"
    if info.get("oracle_goal"):
        return "goal"
    if info.get("goal"):
        return "false goal"
    return "truncated" if truncated else "stopped"


class FrameLog(gym.Wrapper[int, int, int, int]):
    """Records both images of every frame (the reset's and each primitive's) into ``episodes``.

    Sits directly on the env, below any held-action wrapper, so it sees every primitive.
    """

    def __init__(self, env: StereoSketchEnv, kind: str) -> None:
        super().__init__(env)
        self.base = env
        self.kind = kind
        self.episodes: list[EpisodeLog] = []
        self._turned = dict.fromkeys(SIDES, 0.0)
        self._theta = 0.0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        """Reset and start a new episode's record."""
        obs, info = self.env.reset(seed=seed, options=options)
        self.episodes.append(EpisodeLog(self.kind, info["layout"].name))
        self._turned = dict.fromkeys(SIDES, 0.0)
        self._theta = info["pose"].theta
        self._record(info)
        return obs, info

    def step(self, action: int) -> tuple[int, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step and record; the last step also records the outcome."""
        obs, reward, terminated, truncated, info = self.env.step(action)
        log = self.episodes[-1]
        log.primitives += 1
        turn = math.degrees(math.remainder(info["pose"].theta - self._theta, math.tau))
        self._theta = info["pose"].theta
        for side in SIDES:
            self._turned[side] += turn
        self._record(info)
        log.outcome = outcome_of(info, truncated) if terminated or truncated else "stopped"
        return obs, reward, terminated, truncated, info

    def _record(self, info: dict[str, Any]) -> None:
        log = self.episodes[-1]
        vision = self.base.last_vision
        assert vision is not None, "the bench needs the vision running"
        width = self.base.config.camera.width
        log.vision_only_goal.append(
            info["vision_state"].id == GOAL_ID and info["state"].id != GOAL_ID
        )
        for side in SIDES:
            truth: ImageStatus = getattr(info["state"], side)
            seen: ImageStatus = getattr(info["vision_state"], side)
            oracle: OracleStatus = info[side]
            cam = getattr(vision, side)
            if truth.lost is None:
                self._turned[side] = 0.0
            m = oracle.measure
            fraction = cam.position_fraction if seen.lost is None else None
            log.images[side].append(
                ImageFrame(
                    truth,
                    seen,
                    abs(self._turned[side]),
                    None if m is None else m.centre_column,
                    None if fraction is None else fraction * width,
                    None if m is None else m.disparity_px,
                    cam.disparity_px if seen.lost is None else None,
                    cam.track_state,
                )
            )


# ---------------------------------------------------------------------------- the drivers
SPIN_LEFT = action_of(Wheel.BACKWARD, Wheel.FORWARD)
SPIN_RIGHT = action_of(Wheel.FORWARD, Wheel.BACKWARD)
BACK = action_of(Wheel.BACKWARD, Wheel.BACKWARD)
STAND = action_of(Wheel.STOP, Wheel.STOP)
APPROACH = -1
"""Marks the schedule's segments that follow the map-based planner's path."""


def full_turn_primitives(config: EnvConfig) -> int:
    """Primitives of a spin on the spot that turn the robot at least once round."""
    robot = config.world.robot
    per_primitive = 2.0 * robot.wheel_speed / robot.track * config.world.control_period
    return math.ceil(math.tau / per_primitive)


def search_schedule(config: EnvConfig) -> list[tuple[int, int]]:
    """The scripted search's cycle of (primitive or APPROACH, count), repeated to the end."""
    turn = full_turn_primitives(config)
    return [
        (SPIN_LEFT, turn),
        (BACK, 8),
        (STAND, 10),
        (APPROACH, 30),
        (SPIN_RIGHT, turn),
        (APPROACH, 30),
    ]


ROOM_MARGIN = 0.05
"""Spins and backing up wait for this much room (m) beyond the footprint's circumradius."""


def has_room(layout: Layout, config: EnvConfig, pose: Pose, back: float = 0.0) -> bool:
    """Whether the robot can spin on the spot at ``pose`` (and at ``back`` m behind it)
    without touching the target, an obstacle or the arena's wall."""
    radius = config.world.robot.circumradius + ROOM_MARGIN
    fx, fy = pose.forward
    w, h = layout.arena
    for t in (0.0, back):
        x, y = np.array([pose.x - t * fx]), np.array([pose.y - t * fy])
        if not (radius <= x[0] <= w - radius and radius <= y[0] <= h - radius):
            return False
        for prism in (layout.target, *layout.obstacles):
            if polygon_distance(prism, x, y)[0] < radius:
                return False
    return True


def run_scripted(env: FrameLog, layout: Layout, seed: int) -> None:
    """The scripted search on ``layout`` until the true goal, a collision or the step limit.

    A spin or a back-up waits for room (:func:`has_room`): until then the approach goes on, so
    near the obstacle and at the target the planner drives (and the episode ends at the goal).
    """
    cfg = env.base.config
    planner = PrivilegedController(layout, cfg.world.robot, cfg.world.control_period)
    robot = cfg.world.robot
    env.reset(seed=seed, options={"layout": layout})
    while True:
        for action, count in search_schedule(cfg):
            back = count * robot.wheel_speed * cfg.world.control_period if action == BACK else 0.0
            waits = action in (SPIN_LEFT, SPIN_RIGHT, BACK)
            n = 0
            while n < count:
                pose: Pose = env.base.pose
                if action == APPROACH or (waits and not has_room(layout, cfg, pose, back)):
                    primitive = planner(pose)
                else:
                    primitive, n = action, n + 1
                    waits = False  # a spin once begun goes round
                if action == APPROACH:
                    n += 1
                _, _, terminated, truncated, _ = env.step(primitive)
                if terminated or truncated:
                    return


def run_policy(env: gym.Env[int, int], policy: PolicyFile, layout: Layout, seed: int) -> None:
    """The policy's held actions, played as ``evaluate`` plays them (``PolicyFile.player``),
    on ``layout`` to the episode's end."""
    obs, _ = env.reset(seed=seed, options={"layout": layout})
    player = policy.player()
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, _ = env.step(player(int(obs)))


def policy_stack(log: FrameLog, policy: PolicyFile) -> gym.Env[int, int]:
    """``log`` with the policy's held actions and memory (as ``commands.common.policy_env``)."""
    env: gym.Env[int, int] = HoldUntilChange(log, max_repeats=policy.max_repeats)
    if policy.memory is not None:
        env = policy.memory.wrap(env, policy.cap_renews_context)
    return env


def run_short(env: FrameLog, episodes: int, steps: int, seed: int) -> None:
    """The short-episode bench's episodes (experiments/state_accuracy.py, one seed): the same
    resets, levels and scripted driving, drawn from the same generator."""
    rng = np.random.default_rng(seed)
    for ep in range(episodes):
        level = state_accuracy.LEVELS[ep % len(state_accuracy.LEVELS)]
        env.reset(seed=seed * 100_000 + ep, options={"scenario": level})
        held, action = 0, 0
        for _ in range(steps):
            if held <= 0:
                if rng.random() < 0.6:
                    action, held = state_accuracy.steer(env.base, rng), 1
                else:
                    action, held = int(rng.integers(N_ACTIONS)), int(rng.integers(1, 6))
            held -= 1
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        # state_accuracy.py counts each frame before it steps, so never an episode's last one.
        log = env.episodes[-1]
        log.vision_only_goal.pop()
        for side in SIDES:
            log.images[side].pop()


# ---------------------------------------------------------------------------- the counting
def error_runs(wrong: Iterable[bool]) -> list[int]:
    """Lengths of the maximal runs of True, in order."""
    runs, n = [], 0
    for w in wrong:
        if w:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    if n:
        runs.append(n)
    return runs


def cause_of(frame: ImageFrame) -> str | None:
    """The one cause a wrong frame is sorted into (None when the whole status agrees), in this
    order: seen against lost, the lost side, another region tracked, appearance, position,
    disparity."""
    truth, seen = frame.truth, frame.seen
    if truth == seen:
        return None
    if truth.lost is None and seen.lost is not None:
        assert truth.appearance is not None
        if frame.track == "unselected":
            return "in view, no target chosen"
        return f"in view ({truth.appearance.short}), said lost"
    if truth.lost is not None and seen.lost is None:
        return "lost, said in view"
    if truth.lost is not None:
        return (
            "lost side, turned < 180°" if frame.turned_deg < 180.0 else "lost side, turned ≥ 180°"
        )
    if (
        frame.truth_col is not None
        and frame.seen_col is not None
        and abs(frame.seen_col - frame.truth_col) > OTHER_REGION_PX
    ):
        return "another region tracked"
    if truth.appearance != seen.appearance:
        return "appearance"
    if truth.position != seen.position:
        return "position"
    return "disparity"


def _pct(a: float, b: float) -> float:
    return round(100.0 * a / b, 1) if b else float("nan")


def _outward(frame: ImageFrame, width: int) -> float | None:
    """How far (px) the vision's centre column lies outward of the oracle's (away from the
    image centre), where both have one."""
    if frame.truth_col is None or frame.seen_col is None:
        return None
    direction = 1.0 if frame.truth_col >= width / 2.0 else -1.0
    return direction * (frame.seen_col - frame.truth_col)


def _median(values: list[float]) -> float:
    return round(float(np.median(values)), 1) if values else float("nan")


def take_backs(seq: list[ImageFrame]) -> list[tuple[float, int | None]]:
    """For each true re-entry (the target lost in the oracle's previous frame, in view in this
    one): the robot's turn (degrees) while it was lost, and how many frames later the vision
    has it in view again, or None when it does not before the oracle loses it again or the
    episode ends."""
    out: list[tuple[float, int | None]] = []
    for k in range(1, len(seq)):
        if seq[k - 1].truth.lost is None or seq[k].truth.lost is not None:
            continue
        delay = None
        for j in range(k, len(seq)):
            if seq[j].truth.lost is not None:
                break
            if seq[j].seen.lost is None:
                delay = j - k
                break
        out.append((seq[k - 1].turned_deg, delay))
    return out


def _take_back_summary(events: list[tuple[float, int | None]]) -> dict[str, Any]:
    def part(ev: list[tuple[float, int | None]]) -> dict[str, Any]:
        delays = [d for _, d in ev if d is not None]
        return {
            "re_entries": len(ev),
            "within_3_frames_pct": _pct(sum(d <= SHORT_RUN for d in delays), len(ev)),
            "never_pct": _pct(len(ev) - len(delays), len(ev)),
            "median_delay_frames": _median([float(d) for d in delays]),
        }

    return {
        "all": part(events),
        "turned < 180°": part([e for e in events if e[0] < 180.0]),
        "turned ≥ 180°": part([e for e in events if e[0] >= 180.0]),
    }


def summarise(sequences: list[list[ImageFrame]], camera: CameraConfig) -> dict[str, Any]:
    """Agreement, error runs and causes over image sequences (one per image per episode).

    Rates are percent; the attribute rates count the frames where both see the target, the
    lost side those where both say lost (as in experiments/state_accuracy.py).
    """
    c: Counter[str] = Counter()
    runs: list[int] = []
    causes: Counter[str] = Counter()
    causes_long: Counter[str] = Counter()
    confusions: Counter[str] = Counter()
    lost_turn: dict[str, list[int]] = {"< 180°": [0, 0], "≥ 180°": [0, 0]}
    outward_near: list[float] = []
    outward_rest: list[float] = []
    outward_wrong_pos: list[float] = []
    disp_error: list[float] = []
    near_px = 60.0
    events: list[tuple[float, int | None]] = []
    for seq in sequences:
        events += take_backs(seq)
        wrong = [f.truth != f.seen for f in seq]
        lengths = error_runs(wrong)
        runs += lengths
        # Each frame's run length (0 where right), for the causes' long-run shares.
        run_at = np.zeros(len(seq), dtype=np.int64)
        i = 0
        for k, w in enumerate(wrong):
            if w and (k == 0 or not wrong[k - 1]):
                run_at[k : k + lengths[i]] = lengths[i]
                i += 1
        for f, w, length in zip(seq, wrong, run_at, strict=True):
            truth, seen = f.truth, f.seen
            c["images"] += 1
            c["whole"] += not w
            if truth.lost is None:
                c["in_view"] += 1
                c["in_view_said_lost"] += seen.lost is not None
            if truth.lost is None and seen.lost is None:
                c["both_seen"] += 1
                c["appearance"] += truth.appearance == seen.appearance
                c["position"] += truth.position == seen.position
                c["disparity"] += truth.disparity == seen.disparity
                confusion = appearance_confusion(f)
                if confusion is not None:
                    confusions[confusion] += 1
                out = _outward(f, camera.width)
                if out is not None and f.truth_disp is not None:
                    (outward_near if f.truth_disp >= near_px else outward_rest).append(out)
                    if truth.position != seen.position:
                        outward_wrong_pos.append(out)
                if truth.disparity != seen.disparity and f.seen_disp is not None:
                    assert f.truth_disp is not None
                    disp_error.append(f.seen_disp - f.truth_disp)
            elif truth.lost is not None and seen.lost is not None:
                c["lost_both"] += 1
                c["lost_side"] += truth.lost == seen.lost
                bucket = lost_turn["< 180°" if f.turned_deg < 180.0 else "≥ 180°"]
                bucket[0] += truth.lost == seen.lost
                bucket[1] += 1
            else:
                c["seen_vs_lost"] += 1
            cause = cause_of(f)
            if cause is not None:
                causes[cause] += 1
                causes_long[cause] += int(length) > LONG_RUN
    wrong_frames = c["images"] - c["whole"]
    long_frames = sum(r for r in runs if r > LONG_RUN)
    return {
        "images": c["images"],
        "whole_status_pct": _pct(c["whole"], c["images"]),
        "both_seen_images": c["both_seen"],
        "appearance_pct": _pct(c["appearance"], c["both_seen"]),
        "position_pct": _pct(c["position"], c["both_seen"]),
        "disparity_pct": _pct(c["disparity"], c["both_seen"]),
        "lost_both_images": c["lost_both"],
        "lost_side_pct": _pct(c["lost_side"], c["lost_both"]),
        "lost_side_pct_by_turn": {k: _pct(a, b) for k, (a, b) in lost_turn.items()},
        "lost_both_images_by_turn": {k: b for k, (_, b) in lost_turn.items()},
        "seen_vs_lost_disagreements": c["seen_vs_lost"],
        "in_view_said_lost_pct": _pct(c["in_view_said_lost"], c["in_view"]),
        "error_runs": len(runs),
        "runs_le_3_pct": _pct(sum(r <= SHORT_RUN for r in runs), len(runs)),
        "wrong_in_runs_gt_20_pct": _pct(long_frames, wrong_frames),
        "longest_run": max(runs, default=0),
        "run_lengths": {
            (f"{lo}" if lo == hi else f"{lo}-{hi}" if hi < 10**9 else f">{lo - 1}"): sum(
                lo <= r <= hi for r in runs
            )
            for lo, hi in RUN_BUCKETS
        },
        "wrong_images": wrong_frames,
        "causes": {
            k: {
                "images": n,
                "share_of_wrong_pct": _pct(n, wrong_frames),
                "in_runs_gt_20_pct": _pct(causes_long[k], n),
            }
            for k, n in causes.most_common()
        },
        "appearance_confusions": dict(confusions.most_common(6)),
        "outward_px_median": {
            f"disparity >= {near_px:.0f} px": _median(outward_near),
            f"disparity < {near_px:.0f} px": _median(outward_rest),
            "position class wrong": _median(outward_wrong_pos),
        },
        "disparity_error_px_median_where_wrong": _median(disp_error),
        "take_back": _take_back_summary(events),
    }


def appearance_confusion(frame: ImageFrame) -> str | None:
    """``true→seen`` of an image where both see the target and their appearances differ."""
    truth, seen = frame.truth, frame.seen
    if truth.lost is not None or seen.lost is not None or truth.appearance == seen.appearance:
        return None
    assert truth.appearance is not None and seen.appearance is not None
    return f"{truth.appearance.short}→{seen.appearance.short}"


def appearance_confusions(log: EpisodeLog) -> dict[str, int]:
    """One episode's appearance errors (both images): to find which episodes a kind's
    confusions come from."""
    counts = Counter(appearance_confusion(f) for s in SIDES for f in log.images[s])
    return {k: n for k, n in counts.most_common() if k is not None}


def episodes_summary(logs: list[EpisodeLog]) -> dict[str, Any]:
    """Outcomes, lengths and the frames where only the vision saw the goal."""
    outcomes = Counter(e.outcome for e in logs)
    return {
        "episodes": len(logs),
        "outcomes": dict(outcomes.most_common()),
        "false_goals": outcomes.get("false goal", 0),
        "mean_primitives": round(float(np.mean([e.primitives for e in logs])), 1) if logs else 0,
        "vision_only_goal_frames": sum(sum(e.vision_only_goal) for e in logs),
    }


def train_small(args: argparse.Namespace) -> Path:
    """A small policy for the bench's default run (``stereo-sketch train``)."""
    from stereo_sketch.cli import main as cli

    out = Path(args.out) / "train"
    argv = ["train", "--episodes", str(args.train_episodes), "--seed", str(args.train_seed)]
    argv += ["--memory-episodes", str(args.train_memory_episodes), "--out", str(out), "--quiet"]
    print(f"training a small policy: stereo-sketch {' '.join(argv)}", flush=True)
    if cli(argv) != 0:
        raise SystemExit("training failed")
    return out / "policy.npz"


def fresh_layouts(seed: int, count: int, cfg: EnvConfig) -> list[Layout]:
    """``count`` paper layouts drawn from ``seed``'s own stream (named ``seedS-NN``): the
    held-out check on layouts that neither training nor the held-out set ever used."""
    rng = np.random.default_rng([HELD_OUT_CHECK_STREAM, seed])
    return [
        dataclasses.replace(generate("paper", rng, cfg.layouts), name=f"seed{seed}-{i:02d}")
        for i in range(count)
    ]


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Drives every kind and returns the summary per kind (and the configuration)."""
    cfg = EnvConfig(max_steps=args.max_steps)
    if args.layout_seed is None:
        layouts = heldout_layouts("paper", args.first + args.count, cfg)[args.first :]
    else:
        layouts = fresh_layouts(args.layout_seed, args.first + args.count, cfg)[args.first :]
    if args.easy_starts:
        layouts = easy_starts(layouts)
    needs_policy = {"vision", "oracle"} & set(args.kinds)
    policy_path: Path | None = None
    policy: PolicyFile | None = None
    if needs_policy:
        policy_path = args.policy or train_small(args)
        policy = load_policy(policy_path)
    result: dict[str, Any] = {
        "policy": str(policy_path) if policy_path else None,
        "policy_facts": describe(policy) if policy is not None else None,
        "layouts": [lay.name for lay in layouts],
        "easy_starts": bool(args.easy_starts),
        "max_steps": args.max_steps,
        "short": {"episodes": args.short_episodes, "steps": args.short_steps},
        "kinds": {},
    }
    drivers: dict[str, Callable[[FrameLog], None]] = {}
    if policy is not None:
        pol = policy

        def drive_policy(log: FrameLog) -> None:
            env = policy_stack(log, pol)
            for i, lay in enumerate(layouts):
                run_policy(env, pol, lay, args.seed + i)
                _progress(log)

        drivers["vision"] = drivers["oracle"] = drive_policy

    def drive_scripted(log: FrameLog) -> None:
        for i, lay in enumerate(layouts):
            run_scripted(log, lay, args.seed + i)
            _progress(log)

    drivers["scripted"] = drive_scripted
    drivers["short"] = lambda log: run_short(
        log, args.short_episodes, args.short_steps, args.short_seed
    )
    for kind in args.kinds:
        start = time.perf_counter()
        base = StereoSketchEnv(obs_mode="vision", config=cfg)
        if kind in ("oracle", "scripted"):
            base = OracleDrivenEnv(config=cfg)
        if kind == "short":
            base = StereoSketchEnv(obs_mode="vision", images=True)  # state_accuracy.py's env
        log = FrameLog(base, kind)
        drivers[kind](log)
        sequences = [e.images[s] for e in log.episodes for s in SIDES]
        result["kinds"][kind] = {
            **summarise(sequences, base.config.camera),
            **episodes_summary(log.episodes),
            "seconds": round(time.perf_counter() - start, 1),
            "per_episode": [
                {
                    "layout": e.layout,
                    "outcome": e.outcome,
                    "primitives": e.primitives,
                    "appearance_confusions": appearance_confusions(e),
                }
                for e in log.episodes
            ],
        }
        print(f"  {kind}: done in {result['kinds'][kind]['seconds']} s", flush=True)
    return result


def _progress(log: FrameLog) -> None:
    e = log.episodes[-1]
    print(f"  {log.kind} {e.layout}: {e.outcome} after {e.primitives} primitives", flush=True)


def tables(r: dict[str, Any]) -> str:
    """The agreement, error-run and cause tables, one column per kind."""
    kinds = list(r["kinds"])
    out = []

    def row(name: str, values: list[Any]) -> str:
        return f"  {name:<38}" + "".join(f"{v!s:>14}" for v in values)

    head = row("", kinds)
    ks = [r["kinds"][k] for k in kinds]
    out.append("agreement with the oracle (percent of images)")
    out.append(head)
    for name, key in (
        ("whole per-image status", "whole_status_pct"),
        ("appearance (both see it)", "appearance_pct"),
        ("position (both see it)", "position_pct"),
        ("disparity (both see it)", "disparity_pct"),
        ("lost side (both say lost)", "lost_side_pct"),
        ("in view, said lost", "in_view_said_lost_pct"),
        ("images", "images"),
        ("episodes", "episodes"),
        ("mean primitives per episode", "mean_primitives"),
        ("false goals (episodes)", "false_goals"),
        ("frames with a vision-only goal", "vision_only_goal_frames"),
    ):
        out.append(row(name, [k[key] for k in ks]))
    for turn in ("< 180°", "≥ 180°"):
        vals = [
            f"{k['lost_side_pct_by_turn'][turn]} ({k['lost_both_images_by_turn'][turn]})"
            for k in ks
        ]
        out.append(row(f"lost side, turned {turn} (images)", vals))
    out.append("")
    out.append("take-back: the target re-enters the view (oracle); the vision has it again")
    out.append(head)
    for part in ("all", "turned < 180°", "turned ≥ 180°"):
        tb = [k["take_back"][part] for k in ks]
        out.append(row(f"re-entries, {part}", [t["re_entries"] for t in tb]))
        out.append(row("  within 3 frames (%)", [t["within_3_frames_pct"] for t in tb]))
        out.append(row("  never in that spell (%)", [t["never_pct"] for t in tb]))
    out.append("")
    out.append("error runs (consecutive wrong frames of one image)")
    out.append(head)
    out.append(row("runs", [k["error_runs"] for k in ks]))
    out.append(row(f"runs <= {SHORT_RUN} frames (%)", [k["runs_le_3_pct"] for k in ks]))
    out.append(
        row(f"wrong frames in runs > {LONG_RUN} (%)", [k["wrong_in_runs_gt_20_pct"] for k in ks])
    )
    out.append(row("longest run", [k["longest_run"] for k in ks]))
    for bucket in ks[0]["run_lengths"]:
        out.append(row(f"runs of {bucket}", [k["run_lengths"][bucket] for k in ks]))
    out.append("")
    out.append("causes: share of the wrong images (%), and of those the share in runs > 20 (%)")
    out.append(head)
    names = sorted(
        {c for k in ks for c in k["causes"]},
        key=lambda c: -sum(k["causes"].get(c, {}).get("images", 0) for k in ks),
    )
    for cause in names:
        vals = []
        for k in ks:
            v = k["causes"].get(cause)
            vals.append(f"{v['share_of_wrong_pct']} / {v['in_runs_gt_20_pct']}" if v else "-")
        out.append(row(cause, vals))
    out.append(row("wrong images", [k["wrong_images"] for k in ks]))
    out.append("")
    out.append("measurements behind the errors (medians, px)")
    out.append(head)
    for key in ks[0]["outward_px_median"]:
        out.append(row(f"outward column, {key}", [k["outward_px_median"][key] for k in ks]))
    out.append(
        row(
            "disparity error, its class wrong",
            [k["disparity_error_px_median_where_wrong"] for k in ks],
        )
    )
    for kind, k in zip(kinds, ks, strict=True):
        conf = ", ".join(f"{a} {n}" for a, n in k["appearance_confusions"].items())
        out.append(f"  appearance confusions, {kind}: {conf or '-'}")
        out.append(f"  outcomes, {kind}: {k['outcomes']}")
    return "\n".join(out)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line, checked: counts >= 1, ``--first`` >= 0."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--policy", type=Path, help="policy file (default: train a small one)")
    p.add_argument("--count", type=int, default=5, help="held-out paper layouts")
    p.add_argument("--first", type=int, default=0, help="skip this many held-out layouts")
    p.add_argument(
        "--easy-starts",
        action="store_true",
        help="starts moved 1.2-1.5 m from the target, as evaluate --easy-starts",
    )
    p.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    p.add_argument("--max-steps", type=int, default=500, help="primitives per episode")
    p.add_argument("--seed", type=int, default=0, help="seeds the resets (seed + layout index)")
    p.add_argument(
        "--layout-seed",
        type=int,
        help="layouts drawn from this seed's own stream instead of the held-out set",
    )
    p.add_argument("--short-episodes", type=int, default=30)
    p.add_argument("--short-steps", type=int, default=40)
    p.add_argument("--short-seed", type=int, default=0)
    p.add_argument("--train-episodes", type=int, default=1000)
    p.add_argument("--train-memory-episodes", type=int, default=500)
    p.add_argument("--train-seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("runs/closed_loop"))
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    for name in ("count", "max_steps", "short_episodes", "short_steps"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.first < 0:
        p.error("--first must be >= 0")
    return args


def main(argv: list[str] | None = None) -> int:
    """Prints the tables; writes JSON when asked."""
    args = parse_args(argv)
    r = run(args)
    print(tables(r))
    if args.json:
        write_text_atomic(args.json, json.dumps(r, indent=1, ensure_ascii=False) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(recorded("closed_loop_accuracy", main))
