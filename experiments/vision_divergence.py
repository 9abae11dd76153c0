"""Where a vision-driven episode first acts otherwise than the oracle would, and why.

    .venv/bin/python experiments/vision_divergence.py --policy P --layouts paper-03 paper-15
        [--easy-starts] [--json out.json]
    .venv/bin/python experiments/vision_divergence.py --first-frames [--easy-starts]

For each held-out layout the policy is driven by the vision exactly as ``evaluate --obs-mode
vision --seed 0`` drives it (same reset seed: the layout's index). Beside it the oracle's state
is followed with its own memory context, and at every hold both greedy actions are taken: the
first hold where they differ is the *divergence*. Its cause is the image whose vision status
differs from the oracle's, sorted into one class (first match wins per image):

- ``seen-said-lost``: the target in view (``near`` noted) said lost;
- ``lost-said-seen``: a lost target said in view (an obstacle or edge taken for it);
- ``lost-side``: both lost, the side differs;
- ``plain-read-occluded``: no occlusion read CO / LO / RO;
- ``occluded-read-plain``: CO / LO / RO read NO;
- ``occlusion-side``: one occlusion kind read as another (e.g. RO→CO);
- ``position`` / ``disparity``: the appearance agrees, the third or the range class differs.

``--first-frames`` needs no policy: it compares the appearance on the first frame of each of the
100 held-out starts (both images), where most own-start divergences happen, and prints the
agreement and the confusions (oracle → vision).

The oracle's measurements of that image (centre column, disparity, visible share) are printed
with it, so the class can be checked against the picture (``stereo-sketch episode --heldout``),
and the primitives taken before the divergence, to replay the case on a plain env (e.g. in a
rendered test).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from stereo_sketch.commands.args import add_cycle_repeats
from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.evaluation import easy_starts, heldout_layouts
from stereo_sketch.learn.context import START, ContextTracker
from stereo_sketch.learn.policy_file import PolicyFile, PolicyFileError
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.oracle import OracleStatus
from stereo_sketch.states import Appearance, ImageStatus, StereoState


@dataclass(frozen=True, slots=True)
class Divergence:
    """The first hold where the vision's state changes the action."""

    layout: str
    outcome: str
    hold: int
    primitive: int
    oracle: str
    vision: str
    action_oracle: int
    action_vision: int
    causes: dict[str, str]
    measures: dict[str, dict[str, float]]
    actions: list[int]
    """The primitives taken before the divergence, each held action repeated as often as the
    env held it: to replay the case on a plain env (e.g. in a rendered test)."""


def image_cause(true: ImageStatus, seen: ImageStatus, measure: Any) -> str | None:
    """The class of one image's disagreement (None where the statuses agree)."""
    if true == seen:
        return None
    if true.lost is None and seen.lost is not None:
        near = measure is not None and measure.disparity_px >= 60.0
        return "seen-said-lost" + (" (near)" if near else "")
    if true.lost is not None and seen.lost is None:
        return "lost-said-seen"
    if true.lost is not None:
        return "lost-side"
    if true.appearance != seen.appearance:
        if true.appearance == Appearance.NO_OCCLUSION:
            return f"plain-read-occluded ({seen.appearance.short if seen.appearance else '?'})"
        if seen.appearance == Appearance.NO_OCCLUSION:
            return "occluded-read-plain"
        return "occlusion-side"
    return "position" if true.position != seen.position else "disparity"


def image_causes(info: dict[str, Any]) -> dict[str, str]:
    """Each image's class of wrong status (``image_cause``) in a vision-mode step's ``info``,
    by side; the images the vision has right are left out."""
    true: StereoState = info["state"]
    seen: StereoState = info.get("vision_state", true)
    causes = {}
    for side in ("left", "right"):
        c = image_cause(getattr(true, side), getattr(seen, side), info[side].measure)
        if c is not None:
            causes[side] = c
    return causes


def _measures(status: OracleStatus, seen: Any) -> dict[str, Any]:
    """The oracle's measurements of one image beside the vision's (``seen``: its
    :class:`~stereo_sketch.CameraOutput`, None when unknown)."""
    out: dict[str, Any] = {}
    m = status.measure
    if m is not None:
        out = {
            "centre": round(m.centre_column, 1),
            "disparity": round(m.disparity_px, 1),
            "visible": round(m.visible / max(m.projected, 1), 2),
        }
        if m.occluder_reach is not None:
            out["reach"] = [round(x, 1) for x in m.occluder_reach]
    if seen is not None:
        if seen.visible_fraction is not None:
            out["v_visible"] = round(seen.visible_fraction, 2)
        if seen.occluder_reach_px is not None:
            out["v_reach"] = [round(x, 1) for x in seen.occluder_reach_px]
    return out


def _camera(env: Any, side: str) -> Any:
    vision = env.unwrapped.last_vision
    return None if vision is None else getattr(vision, side)


def outcome_of(info: dict[str, Any], truncated: bool) -> str:
    if info.get("oracle_goal"):
        return "goal"
    if info.get("goal"):
        return "false-goal"
    if info.get("collision"):
        return f"hit-{info.get('hit')}"
    return "truncated" if truncated else "?"


def diverge(
    policy: PolicyFile, index: int, layout: Any, repeats: int | None = None
) -> Divergence | None:
    """Drive one vision episode; the first divergence (None when the actions never differ)."""
    env = policy_env(policy, "paper", "vision")
    obs, info = env.reset(seed=index, options={"layout": layout})
    oracle_ctx = ContextTracker(policy.cap_renews_context)
    oracle_ctx.reset(info["state"].id)
    memory = policy.memory

    def oracle_id(ctx: int) -> int:
        return memory.augment(oracle_ctx.state, ctx) if memory is not None else oracle_ctx.state

    o_aug = oracle_id(START)
    first: Divergence | None = None
    hold = 0
    done = truncated = False
    taken: list[int] = []
    # Each side played as evaluate plays it, with its own cycle history.
    play_v, play_o = policy.player(repeats), policy.player(repeats)
    while not done:
        a_v, a_o = play_v(int(obs)), play_o(o_aug)
        if first is None and a_v != a_o:
            vision_state: StereoState = info.get("vision_state", info["state"])
            true: StereoState = info["state"]
            causes = image_causes(info)
            first = Divergence(
                layout.name,
                "",
                hold,
                len(taken),
                true.short,
                vision_state.short,
                a_o,
                a_v,
                causes,
                {s: _measures(info[s], _camera(env, s)) for s in ("left", "right")},
                list(taken),
            )
        obs, _, term, truncated, info = env.step(a_v)
        taken.extend([a_v] * int(info.get("primitives", 1)))
        done = term or truncated
        hold += 1
        o_aug = oracle_id(oracle_ctx.enter(info["state"].id, bool(info.get("capped", False))))
    if first is None:
        return None
    return Divergence(**{**asdict(first), "outcome": outcome_of(info, truncated)})


def first_frames(layouts: list[Any]) -> tuple[int, int, Counter[str]]:
    """(agreeing, compared, confusions) of the appearance on each layout's first frame, in the
    images where both the oracle and the vision see the target (reset as ``evaluate``)."""
    agree = total = 0
    confusions: Counter[str] = Counter()
    for i, layout in enumerate(layouts):
        _, info = StereoSketchEnv(obs_mode="vision").reset(seed=i, options={"layout": layout})
        for side in ("left", "right"):
            t, s = getattr(info["state"], side), getattr(info["vision_state"], side)
            if t.appearance is None or s.appearance is None:
                continue
            total += 1
            agree += t.appearance == s.appearance
            if t.appearance != s.appearance:
                confusions[f"{t.appearance.short}->{s.appearance.short}"] += 1
    return agree, total, confusions


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--policy")
    p.add_argument("--layouts", nargs="+", help="held-out names, e.g. paper-03")
    p.add_argument("--first-frames", action="store_true", help="appearance on the first frames")
    p.add_argument("--easy-starts", action="store_true")
    p.add_argument("--json", type=Path)
    add_cycle_repeats(p)
    args = p.parse_args(argv)
    layouts = heldout_layouts("paper", 100)
    if args.easy_starts:
        layouts = easy_starts(layouts)
    if args.first_frames:
        agree, total, confusions = first_frames(layouts)
        print(f"first frames: appearance {agree} of {total} ({agree / max(total, 1):.1%})")
        print("confusions:", dict(confusions.most_common()))
        return 0
    if not args.policy or not args.layouts:
        p.error("--policy and --layouts are needed (or --first-frames)")
    index = {lay.name: i for i, lay in enumerate(layouts)}
    unknown = [n for n in args.layouts if n not in index]
    if unknown:
        p.error(f"no held-out layout named {', '.join(unknown)}")
    try:
        policy = load_policy(args.policy)
    except PolicyFileError as e:
        p.error(str(e))
    rows: list[Divergence] = []
    tally: Counter[str] = Counter()
    for name in args.layouts:
        d = diverge(policy, index[name], layouts[index[name]], args.cycle_repeats)
        if d is None:
            print(f"{name}: the actions never differ")
            continue
        rows.append(d)
        tally.update({c.split(" (")[0] for c in d.causes.values()} or {"(states equal)"})
        print(
            f"{name} {d.outcome:<14} hold {d.hold:>3} prim {d.primitive:>3}  "
            f"oracle {d.oracle:<18} vision {d.vision:<18} a {d.action_oracle}->{d.action_vision}  "
            f"{d.causes}  {d.measures}  actions {d.actions}"
        )
    print("causes:", dict(tally.most_common()))
    if args.json is not None:
        args.json.write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
