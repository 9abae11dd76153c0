"""Why a vision-driven episode fails where the oracle-driven one succeeds: its end, the first
wrong state that changed the action, and which class of wrong state, replaced by the true one,
turns the failure into a goal.

    .venv/bin/python experiments/own_failures.py --policy P --vision-json V.json \
        --oracle-json O.json [--easy-starts] [--fix seen-said-lost plain-read-occluded ...]
    .venv/bin/python experiments/own_failures.py --policy P --layouts paper-03 paper-15

``V.json`` and ``O.json`` are ``stereo-sketch evaluate --json`` outputs of the same policy and
layouts in vision and oracle mode; the layouts taken are those the oracle succeeds on and the
vision fails. Each is driven by the vision exactly as ``evaluate --obs-mode vision`` drives it
(reset seed: the layout's index), the oracle's state followed beside it with its own memory
context (as ``experiments/vision_divergence.py``). For each episode:

- its **end**: ``hit-obstacle``, ``hit-wall``, ``hit-target`` (touched before the goal),
  ``truncated`` (a loop) or ``false-goal``;
- its **first divergence**: the first hold where the vision's greedy action differs from the
  oracle state's, with each image's class (``vision_divergence.image_cause``);
- the **divergent holds** by class over the episode, and the class of the last divergence;
- with ``--fix C ...``: the same episode with every image whose status falls in one of the
  classes ``C`` replaced by the true status (the pipeline runs on unchanged), and its end: a
  counterfactual of a perfect fix of those classes.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stereo_sketch.commands.args import add_cycle_repeats
from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.learn.context import START, ContextTracker
from stereo_sketch.learn.policy_file import PolicyFile
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.states import StereoState
from vision_divergence import image_cause, image_causes, outcome_of

SIDES = ("left", "right")


def cls(cause: str | None) -> str | None:
    """A cause without its note (``seen-said-lost (near)`` → ``seen-said-lost``)."""
    return None if cause is None else cause.split(" (")[0]


@dataclass
class Episode:
    layout: str
    outcome: str = ""
    primitives: int = 0
    first: str = "none"
    last: str = "none"
    holds: Counter[str] = field(default_factory=Counter)


def drive(
    policy: PolicyFile, index: int, layout: Any, fix: set[str], repeats: int | None = None
) -> Episode:
    """One vision episode (see the module text)."""
    env = policy_env(policy, "paper", "vision")
    base = env.unwrapped
    assert isinstance(base, StereoSketchEnv)
    if fix:
        inner = base._see

        def see(pose: Any, info: dict[str, Any]) -> StereoState:
            seen = inner(pose, info)
            assert base._last is not None
            true, lm, rm = base._last
            parts = []
            for side, o in zip(SIDES, (lm, rm), strict=True):
                t, s = getattr(true, side), getattr(seen, side)
                parts.append(t if cls(image_cause(t, s, o.measure)) in fix else s)
            out = StereoState(*parts)
            info["vision_state"] = out
            return out

        base._see = see  # type: ignore[method-assign]
    obs, info = env.reset(seed=index, options={"layout": layout})
    ctx = ContextTracker(policy.cap_renews_context)
    ctx.reset(info["state"].id)
    memory = policy.memory
    o_aug = memory.augment(ctx.state, START) if memory is not None else ctx.state
    ep = Episode(layout.name)
    hold = 0
    done = truncated = False
    # Each side played as evaluate plays it, with its own cycle history.
    play_v, play_o = policy.player(repeats), policy.player(repeats)
    while not done:
        a_v, a_o = play_v(int(obs)), play_o(o_aug)
        if a_v != a_o:
            true: StereoState = info["state"]
            seen: StereoState = info.get("vision_state", true)
            causes = [f"{side[0]} {c}" for side, c in image_causes(info).items()]
            what = ", ".join(causes) or "states equal (memory)"
            text = f"hold {hold} prim {ep.primitives} {true.short} seen {seen.short}: {what}"
            if ep.first == "none":
                ep.first = text
            ep.last = text
            ep.holds.update({cls(c.split(" ", 1)[1]) or "" for c in causes} or {"memory"})
        obs, _, term, truncated, info = env.step(a_v)
        ep.primitives += int(info.get("primitives", 1))
        done = term or truncated
        hold += 1
        context = ctx.enter(info["state"].id, bool(info.get("capped", False)))
        o_aug = memory.augment(ctx.state, context) if memory is not None else ctx.state
    ep.outcome = outcome_of(info, truncated)
    return ep


def failing(vision_json: Path, oracle_json: Path) -> list[str]:
    """The layouts the oracle succeeds on and the vision fails."""

    def episodes(path: Path) -> dict[str, bool]:
        d = json.loads(path.read_text())
        (res,) = d["results"].values()
        return {e["layout"]: bool(e["success"]) for e in res["episodes"]}

    v, o = episodes(vision_json), episodes(oracle_json)
    return [name for name, ok in o.items() if ok and not v.get(name, True)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--policy", required=True)
    p.add_argument("--layouts", nargs="+")
    p.add_argument("--vision-json", type=Path)
    p.add_argument("--oracle-json", type=Path)
    p.add_argument("--easy-starts", action="store_true")
    p.add_argument("--fix", nargs="*", default=[], help="classes replaced by the true status")
    add_cycle_repeats(p)
    args = p.parse_args(argv)
    layouts = heldout_layouts("paper", 100)
    if args.easy_starts:
        layouts = easy_starts(layouts)
    index = {lay.name: i for i, lay in enumerate(layouts)}
    names = list(args.layouts or [])
    if args.vision_json and args.oracle_json:
        names += failing(args.vision_json, args.oracle_json)
    if not names:
        p.error("--layouts or --vision-json with --oracle-json are needed")
    policy = load_policy(args.policy)
    fix = set(args.fix)
    ends: Counter[str] = Counter()
    firsts: Counter[str] = Counter()
    for name in names:
        ep = drive(policy, index[name], layouts[index[name]], fix, args.cycle_repeats)
        ends[ep.outcome] += 1
        firsts[ep.first.split(": ", 1)[-1] if ep.first != "none" else "none"] += 1
        print(
            f"{name} {ep.outcome:<13} {ep.primitives:>3} prim | first: {ep.first} | "
            f"last: {ep.last} | holds {dict(ep.holds.most_common())}",
            flush=True,
        )
    print(f"\n{len(names)} episodes, fix {sorted(fix) or 'none'}; ends: {dict(ends.most_common())}")
    print("first divergences:")
    for what, n in firsts.most_common():
        print(f"  {n:3d}  {what}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
