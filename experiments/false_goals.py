"""Where the vision's false goals come from: the true against the seen measurements at the frame
the vision called the goal, and at the frames before it.

    .venv/bin/python experiments/false_goals.py --policy runs/seed0/policy.npz --count 20 \
        [--easy-starts] [--frames 3]

Runs the policy in vision mode on the held-out layouts (the same episodes as ``stereo-sketch
evaluate --obs-mode vision``, seeds ``seed + index``), records each primitive's true status and
measurements (``sim/oracle.py``: centre column, mean disparity, visible fraction) beside the
vision's (``PipelineOutput``: position fraction × width, disparity, visible fraction), and for
every episode that ended on a goal only the vision saw prints the last ``--frames`` primitives
and which attribute of the goal was wrong in which image. Then the same counts over all the
frames where the vision said goal, true goals included, and the offsets (seen − true) of the
column and the disparity at those frames.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.results import recorded
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.oracle import OracleStatus
from stereo_sketch.states import GOAL_STATE, ImageStatus, StereoState

SIDES = ("left", "right")


@dataclass(frozen=True, slots=True)
class Seen:
    """One image's measurements: the oracle's (true) and the vision's (seen); None when lost."""

    column: float | None
    disparity: float | None
    visible: float | None


@dataclass(frozen=True, slots=True)
class Frame:
    """One primitive's true and seen states and measurements."""

    step: int
    true: StereoState
    seen: StereoState
    true_m: tuple[Seen, Seen]
    seen_m: tuple[Seen, Seen]


def _true(o: OracleStatus) -> Seen:
    m = o.measure
    if m is None:
        return Seen(None, None, None)
    return Seen(m.centre_column, m.disparity_px, m.visible_fraction)


def _seen(vision: Any, side: str, width: int) -> Seen:
    cam = getattr(vision, side)
    f = cam.position_fraction
    return Seen(None if f is None else f * width, cam.disparity_px, cam.visible_fraction)


def frame_of(info: dict[str, Any], vision: Any, width: int) -> Frame:
    """One primitive's record from the env's ``info`` and the pipeline's last output."""
    return Frame(
        info["steps"],
        info["state"],
        info["vision_state"],
        (_true(info["left"]), _true(info["right"])),
        (_seen(vision, "left", width), _seen(vision, "right", width)),
    )


def wrong_attributes(true: StereoState, seen: StereoState) -> list[str]:
    """Names ``side.attribute`` of the goal's attributes that the seen state has right and the
    true state wrong (what made the vision call a goal that was not)."""
    out = []
    for side in SIDES:
        t: ImageStatus = getattr(true, side)
        s: ImageStatus = getattr(seen, side)
        g: ImageStatus = getattr(GOAL_STATE, side)
        if t.lost is not None:
            out.append(f"{side}.lost")
            continue
        for attr in ("appearance", "position", "disparity"):
            if getattr(s, attr) == getattr(g, attr) and getattr(t, attr) != getattr(g, attr):
                out.append(f"{side}.{attr}")
    return out


def _fmt(v: float | None, spec: str) -> str:
    return "    -" if v is None else format(v, spec)


def _line(f: Frame) -> str:
    parts = [f"  {f.step:3d} true {f.true.short:>14} seen {f.seen.short:>14}"]
    for k, side in enumerate(SIDES):
        t, s = f.true_m[k], f.seen_m[k]
        parts.append(
            f"{side[0]}: col {_fmt(t.column, '6.1f')}/{_fmt(s.column, '6.1f')} "
            f"d {_fmt(t.disparity, '5.1f')}/{_fmt(s.disparity, '5.1f')} "
            f"vis {_fmt(t.visible, '4.2f')}/{_fmt(s.visible, '4.2f')}"
        )
    return " | ".join(parts)


def run(policy_path: str, count: int, easy: bool, seed: int, frames: int) -> int:
    """Run the episodes and print the tables (see the module text)."""
    policy = load_policy(policy_path)
    env = policy_env(policy, "paper", "vision")
    base = env.unwrapped
    assert isinstance(base, StereoSketchEnv)
    width = base.config.camera.width
    layouts = heldout_layouts("paper", count)
    if easy:
        layouts = easy_starts(layouts)
    record: list[Frame] = []
    inner_step = base.step

    def step(action: int) -> Any:
        out = inner_step(action)
        info = out[4]
        vision = base.last_vision
        assert vision is not None
        record.append(frame_of(info, vision, width))
        return out

    base.step = step  # type: ignore[method-assign]
    causes: Counter[str] = Counter()
    at_goal: list[Frame] = []
    every: list[Frame] = []
    outcomes: Counter[str] = Counter()
    for i, lay in enumerate(layouts):
        record.clear()
        obs, info = env.reset(seed=seed + i, options={"layout": lay})
        terminated = truncated = False
        player = policy.player()  # as evaluate plays it
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(player(int(obs)))
        at_goal.extend(f for f in record if f.seen.id == GOAL_STATE.id)
        every.extend(record)
        false_goal = bool(info.get("goal")) and not bool(info.get("oracle_goal"))
        kind = (
            "false goal"
            if false_goal
            else "goal"
            if info.get("oracle_goal")
            else "collision"
            if info.get("collision")
            else "truncated"
        )
        outcomes[kind] += 1
        print(f"{lay.name}: {kind} after {len(record)} primitives")
        if false_goal:
            last = record[-1]
            wrong = wrong_attributes(last.true, last.seen)
            causes.update(wrong)
            print(f"  wrong at the false goal: {', '.join(wrong)}")
            for f in record[-frames:]:
                print(_line(f))
    print("\noutcomes:", dict(outcomes))
    print("false goals by wrong attribute:", dict(causes))
    print(f"frames the vision said goal: {len(at_goal)}")
    true_goal = sum(f.true.id == GOAL_STATE.id for f in at_goal)
    print(f"  of which the true state was the goal: {true_goal}")
    wrong_all: Counter[str] = Counter()
    for f in at_goal:
        wrong_all.update(wrong_attributes(f.true, f.seen))
    print("  wrong attributes over them:", dict(wrong_all))
    cuts = (base.config.status.right_min * width, base.config.status.left_max * width)
    print("  goal margins, px past the cut, seen / true (left - right cut, left cut - right):")
    for f in at_goal:
        sl, sr = f.seen_m[0].column, f.seen_m[1].column
        tl, tr = f.true_m[0].column, f.true_m[1].column
        if None in (sl, sr, tl, tr):
            continue
        ok = "goal" if f.true.id == GOAL_STATE.id else "FALSE"
        print(
            f"    {ok:5} {sl - cuts[0]:+5.1f} / {tl - cuts[0]:+5.1f}   "  # type: ignore[operator]
            f"{cuts[1] - sr:+5.1f} / {cuts[1] - tr:+5.1f}"  # type: ignore[operator]
        )
    for k, side in enumerate(SIDES):
        dc = [
            f.seen_m[k].column - f.true_m[k].column  # type: ignore[operator]
            for f in at_goal
            if f.seen_m[k].column is not None and f.true_m[k].column is not None
        ]
        dd = [
            f.seen_m[k].disparity - f.true_m[k].disparity  # type: ignore[operator]
            for f in at_goal
            if f.seen_m[k].disparity is not None and f.true_m[k].disparity is not None
        ]
        if dc:
            q = np.percentile(dc, [10, 50, 90])
            r = np.percentile(dd, [10, 50, 90])
            print(
                f"  {side}: column seen - true p10/50/90 {q[0]:+.1f} / {q[1]:+.1f} / {q[2]:+.1f}"
                f" px, disparity {r[0]:+.1f} / {r[1]:+.1f} / {r[2]:+.1f} px"
            )
    column_table(every, width)
    return 0


BINS = (20.0, 40.0, 55.0, 65.0, 80.0, 200.0)


def column_table(frames: list[Frame], width: int) -> None:
    """The column's error (seen - true; outward: away from the image centre) per disparity bin
    over the images where the target is seen unoccluded, truly and by the vision."""
    print("\ncolumn error by true disparity, unoccluded images (px): n, median, p10/p90, outward")
    rows: dict[int, list[tuple[float, float]]] = {}
    for f in frames:
        for k, side in enumerate(SIDES):
            t, s = f.true_m[k], f.seen_m[k]
            ts: ImageStatus = getattr(f.true, side)
            ss: ImageStatus = getattr(f.seen, side)
            if t.column is None or s.column is None or t.disparity is None:
                continue
            if ts.appearance != 0 or ss.appearance != 0:
                continue
            b = int(np.searchsorted(BINS, t.disparity))
            sign = 1.0 if t.column >= 0.5 * width else -1.0
            rows.setdefault(b, []).append((s.column - t.column, sign * (s.column - t.column)))
    for b in sorted(rows):
        e = np.array(rows[b])
        lo = 0.0 if b == 0 else BINS[b - 1]
        hi = BINS[b] if b < len(BINS) else float("inf")
        q = np.percentile(e[:, 0], [10, 50, 90])
        print(
            f"  d {lo:5.0f}-{hi:<5.0f} n {len(e):5d}  median {q[1]:+5.1f}  "
            f"p10/p90 {q[0]:+5.1f}/{q[2]:+5.1f}  |err| median {np.median(np.abs(e[:, 0])):4.1f}"
            f"  outward median {np.median(e[:, 1]):+5.1f}"
        )


def main() -> int:
    """Parse the arguments and run."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--policy", required=True)
    p.add_argument("--count", type=int, default=20)
    p.add_argument("--easy-starts", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--frames", type=int, default=3, help="primitives shown before a false goal")
    args = p.parse_args()
    return run(args.policy, args.count, args.easy_starts, args.seed, args.frames)


if __name__ == "__main__":
    sys.exit(recorded("false_goals", main))
