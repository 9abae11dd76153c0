"""Why a vision-driven episode ends touching the target: the last primitives before the touch,
the true against the seen state and measurements, and one cause per episode.

    .venv/bin/python experiments/target_hits.py --policy P [--easy-starts] [--count 100]
        [--layouts paper-05 paper-15] [--frames 10]

Runs the policy in vision mode on the held-out layouts exactly as ``stereo-sketch evaluate
--obs-mode vision`` does (reset seed: the layout's index), records each primitive's true and
seen states and measurements (as ``experiments/false_goals.py``), and for every episode that
ended touching the target prints the last ``--frames`` primitives and its cause:

- ``missed goal: <attrs>``: the true state was the goal at a primitive and the vision did not
  say so; ``attrs`` are the goal's attributes the vision had wrong there (``left.position``...),
  at the last such primitive;
- ``no true goal``: the true state was never the goal in the episode's last ``--frames``
  primitives (the robot came at the target from outside the goal window); the first attribute
  where the seen state differed from the true one in those primitives is named.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from typing import Any

from false_goals import SIDES, Frame, _line, frame_of
from stereo_sketch.commands.args import add_cycle_repeats
from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.learn.context import START, ContextTracker
from stereo_sketch.results import recorded
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.states import GOAL_STATE, ImageStatus, StereoState
from vision_divergence import image_cause


def goal_misses(true: StereoState, seen: StereoState) -> list[str]:
    """The goal's attributes (``side.attribute``) that the seen state has wrong while the true
    state is the goal."""
    out = []
    for side in SIDES:
        s: ImageStatus = getattr(seen, side)
        g: ImageStatus = getattr(GOAL_STATE, side)
        if s.lost is not None:
            out.append(f"{side}.lost")
            continue
        for attr in ("appearance", "position", "disparity"):
            if getattr(s, attr) != getattr(g, attr):
                out.append(f"{side}.{attr}={getattr(s, attr).short}")
    return out


def differs(true: StereoState, seen: StereoState) -> list[str]:
    """Every attribute (``side.attribute``) where the seen state differs from the true one."""
    out = []
    for side in SIDES:
        t: ImageStatus = getattr(true, side)
        s: ImageStatus = getattr(seen, side)
        if (t.lost is None) != (s.lost is None):
            out.append(f"{side}.lost")
            continue
        for attr in ("appearance", "position", "disparity"):
            tv, sv = getattr(t, attr), getattr(s, attr)
            if tv != sv:
                out.append(f"{side}.{attr} {tv.short}->{sv.short}")
    return out


def cause(record: list[Frame], frames: int) -> str:
    """One episode's cause (see the module text)."""
    last = record[-frames:]
    missed = [f for f in last if f.true.id == GOAL_STATE.id and f.seen.id != GOAL_STATE.id]
    if missed:
        return "missed goal: " + ", ".join(goal_misses(missed[-1].true, missed[-1].seen))
    for f in last:
        d = differs(f.true, f.seen)
        if d:
            return "no true goal; first difference " + ", ".join(d)
    return "no true goal; states agree"


def divergence(
    record: list[Frame], actions: list[tuple[int, int]], measures: list[Any], frames: int
) -> str:
    """The first primitive of the last ``frames`` where the vision's greedy action differs from
    the oracle state's, and the images' causes there (``vision_divergence.image_cause``)."""
    n = len(record)
    for k in range(max(0, n - frames), n):
        a, ao = actions[k]
        if a == ao:
            continue
        f = record[k - 1] if k > 0 else record[k]
        m = measures[k - 1] if k > 0 else measures[k]
        parts = []
        for j, side in enumerate(SIDES):
            c = image_cause(getattr(f.true, side), getattr(f.seen, side), m[j])
            if c is not None:
                parts.append(f"{side} {c}")
        return f"{n - k} before the touch: " + (", ".join(parts) or "states equal (memory)")
    return "none"


def run(args: argparse.Namespace) -> int:
    policy = load_policy(args.policy)
    env = policy_env(policy, "paper", "vision")
    base = env.unwrapped
    assert isinstance(base, StereoSketchEnv)
    width = base.config.camera.width
    layouts = heldout_layouts("paper", args.count)
    if args.easy_starts:
        layouts = easy_starts(layouts)
    record: list[Frame] = []
    actions: list[tuple[int, int]] = []
    held = [0, 0]
    measures: list[tuple[Any, Any]] = []
    inner_step = base.step

    def step(action: int) -> Any:
        out = inner_step(action)
        info = out[4]
        vision = base.last_vision
        assert vision is not None
        actions.append((held[0], held[1]))
        measures.append((info["left"].measure, info["right"].measure))
        record.append(frame_of(info, vision, width))
        return out

    base.step = step  # type: ignore[method-assign]
    wanted = set(args.layouts or [])
    causes: Counter[str] = Counter()
    divergences: Counter[str] = Counter()
    classes: Counter[str] = Counter()
    for i, lay in enumerate(layouts):
        if wanted and lay.name not in wanted:
            continue
        record.clear()
        actions.clear()
        measures.clear()
        obs, info = env.reset(seed=i, options={"layout": lay})
        ctx = ContextTracker(policy.cap_renews_context)
        ctx.reset(info["state"].id)
        memory = policy.memory
        o_aug = memory.augment(ctx.state, START) if memory is not None else ctx.state
        terminated = truncated = False
        # As evaluate plays it, per side (--cycle-repeats as evaluate's; default the file's).
        play_v, play_o = policy.player(args.cycle_repeats), policy.player(args.cycle_repeats)
        while not (terminated or truncated):
            held[0], held[1] = play_v(int(obs)), play_o(o_aug)
            obs, _, terminated, truncated, info = env.step(held[0])
            context = ctx.enter(info["state"].id, bool(info.get("capped", False)))
            o_aug = memory.augment(ctx.state, context) if memory is not None else ctx.state
        if info.get("hit") != "target":
            continue
        c = cause(record, args.frames)
        causes[c] += 1
        classes[c.split(":")[0].split(";")[0]] += 1
        d = divergence(record, actions, measures, args.frames)
        divergences[d] += 1
        print(
            f"{lay.name}: hit the target after {len(record)} primitives; {c}; "
            f"first action divergence in the window: {d}"
        )
        window = zip(record[-args.frames :], actions[-args.frames :], strict=True)
        for f, (a, ao) in window:
            print(f"  a{a}/{ao}" + _line(f))
    print("\nclasses:", dict(classes.most_common()))
    print("divergences:")
    for what, n in divergences.most_common():
        print(f"  {n:3d}  {what}")
    print("causes:")
    for what, n in causes.most_common():
        print(f"  {n:3d}  {what}")
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--policy", required=True)
    p.add_argument("--count", type=int, default=100)
    p.add_argument("--easy-starts", action="store_true")
    p.add_argument("--layouts", nargs="+")
    p.add_argument("--frames", type=int, default=10, help="primitives shown before the touch")
    add_cycle_repeats(p)
    return run(p.parse_args())


if __name__ == "__main__":
    sys.exit(recorded("target_hits", main))
