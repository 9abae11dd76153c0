"""What a policy over the paper's states can reach: hand-written policies on the held-out layouts.

    .venv/bin/python benches/state_policies.py [--count 100] [--easy-starts] [--json F]

The learner sees only the stereo state (and, for its hidden states, one memory) and holds each
action until the state changes. Before asking how well it learns, this asks how well *any*
simple policy with that view does: three hand-written policies over the oracle's states, run
with the same held actions (cap 50 primitives) on the first ``--count`` held-out paper layouts,
success and collision rates with Wilson 95 % intervals, and what the collisions hit.

- ``reactive`` (no memory): pursue a clear target (turn it towards the goal's bands, else drive
  on), spin away from a partial occluder's reach (``LO``: right, ``RO``: left; ``CO``: left),
  spin towards the side a lost target left by.
- ``blind-drive`` (one memory, what the learner's memory can hold): as ``reactive``, but with the
  target lost in both images the first hold after a seen state drives straight on (to the cap,
  1.5 m: past the obstacle, blind) and only later holds spin back.
- ``phases`` (as much memory as it needs): on a partial occlusion, pick the side to pass by the
  occluder's reach and spin that way until the target is lost in both images (whatever the
  states in between say), drive on blind for one hold, spin back until the target is seen,
  then pursue it (and go round again if it is occluded).

The learner's far-start success is measured against these (docs/learning.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stereo_sketch.actions import Wheel, action_of
from stereo_sketch.learn.evaluation import easy_starts, heldout_layouts, make_env, run_episode
from stereo_sketch.learn.stats import wilson
from stereo_sketch.states import Appearance, ImageStatus, Position, Side, StereoState

F, S, B = Wheel.FORWARD, Wheel.STOP, Wheel.BACKWARD
AHEAD = action_of(F, F)
SPIN_LEFT = action_of(B, F)
SPIN_RIGHT = action_of(F, B)
TURN_LEFT = action_of(S, F)
TURN_RIGHT = action_of(F, S)


def spin_towards(side: str) -> int:
    """The spin that turns the view towards ``side`` ("L" or "R")."""
    return SPIN_LEFT if side == "L" else SPIN_RIGHT


def pursue(left: ImageStatus, right: ImageStatus) -> int:
    """Towards the goal of Table 1 (left image: right band; right image: left band)."""
    if left.lost is not None or left.position == Position.LEFT:
        return TURN_LEFT
    if right.lost is not None or right.position == Position.RIGHT:
        return TURN_RIGHT
    if left.position == Position.CENTRE and right.position == Position.LEFT:
        return TURN_LEFT
    if left.position == Position.RIGHT and right.position == Position.CENTRE:
        return TURN_RIGHT
    return AHEAD


def pass_side(seen: list[ImageStatus]) -> str | None:
    """The side to pass a partial occluder on: away from its reach; None when undecided."""
    apps = {s.appearance for s in seen}
    if Appearance.RIGHT_OCCLUDED in apps and Appearance.LEFT_OCCLUDED not in apps:
        return "L"
    if Appearance.LEFT_OCCLUDED in apps and Appearance.RIGHT_OCCLUDED not in apps:
        return "R"
    return None


class Reactive:
    """No memory; ``blind_drive`` adds the one memory of the blind drive."""

    def __init__(self, blind_drive: bool = False) -> None:
        self.blind_drive = blind_drive
        self.driven_blind = False

    def __call__(self, state_id: int) -> int:
        st = StereoState.from_id(state_id)
        seen = [s for s in (st.left, st.right) if s.lost is None]
        if not seen:
            if self.blind_drive and not self.driven_blind:
                self.driven_blind = True
                return AHEAD
            return spin_towards("L" if st.left.lost == Side.LEFT else "R")
        self.driven_blind = False
        if any(s.appearance != Appearance.NO_OCCLUSION for s in seen):
            return spin_towards(pass_side(seen) or "L")
        return pursue(st.left, st.right)


class Phases:
    """Detour, blind drive, turn back, approach: the memory is the phase and the side."""

    def __init__(self) -> None:
        self.phase = "approach"
        self.side = "L"
        self.driven_blind = False

    def __call__(self, state_id: int) -> int:
        st = StereoState.from_id(state_id)
        seen = [s for s in (st.left, st.right) if s.lost is None]
        occluded = any(s.appearance != Appearance.NO_OCCLUSION for s in seen)
        if occluded and self.phase == "approach":
            self.side = pass_side(seen) or self.side
            self.phase = "detour"
        if self.phase == "detour":
            if seen:
                return spin_towards(self.side)
            self.phase, self.driven_blind = "blind", False
        if self.phase == "blind":
            if not seen:
                if not self.driven_blind:
                    self.driven_blind = True
                    return AHEAD
                return spin_towards("R" if self.side == "L" else "L")
            self.phase = "approach"
            if occluded:
                self.phase = "detour"
                return spin_towards(self.side)
        if not seen:
            return spin_towards("L" if st.left.lost == Side.LEFT else "R")
        return pursue(st.left, st.right)


POLICIES: dict[str, Callable[[], Callable[[int], int]]] = {
    "reactive": Reactive,
    "blind-drive": lambda: Reactive(blind_drive=True),
    "phases": Phases,
}


def run(count: int, easy: bool, names: list[str]) -> dict[str, Any]:
    """Every named policy once per layout; rates with intervals and the collisions' causes."""
    env = make_env("paper")
    layouts = heldout_layouts("paper", count)
    if easy:
        layouts = easy_starts(layouts)
    out: dict[str, Any] = {}
    for name in names:
        hits: Counter[str] = Counter()
        goals = collisions = 0
        for i, layout in enumerate(layouts):
            last: dict[str, Any] = {}

            def note(_before: int, _action: int, info: dict[str, Any], last: Any = last) -> None:
                last["hit"] = info.get("hit")

            r = run_episode(env, POLICIES[name](), layout, seed=i, on_step=note)
            goals += r.success
            collisions += r.collision
            if r.collision:
                hits[str(last["hit"])] += 1
        out[name] = {
            "success_rate": wilson(goals, len(layouts)).to_json(),
            "collision_rate": wilson(collisions, len(layouts)).to_json(),
            "collisions_with": dict(hits),
        }
    return {"layouts": len(layouts), "easy_starts": easy, "policies": out}


def main(argv: list[str] | None = None) -> int:
    """Prints a line per policy; writes JSON when asked."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--count", type=int, default=100, help="held-out paper layouts")
    p.add_argument("--easy-starts", action="store_true", help="starts 1.2-1.5 m from the target")
    p.add_argument("--policy", nargs="+", choices=sorted(POLICIES), default=list(POLICIES))
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    r = run(args.count, args.easy_starts, args.policy)
    starts = "easy starts" if args.easy_starts else "own starts"
    print(f"{r['layouts']} held-out paper layouts, {starts}, oracle states, held actions")
    for name, v in r["policies"].items():
        s, c = v["success_rate"], v["collision_rate"]
        print(
            f"  {name:<12} success {s['value']:.2f} [{s['low']:.2f}, {s['high']:.2f}]"
            f"  collisions {c['value']:.2f} [{c['low']:.2f}, {c['high']:.2f}]"
            f"  ({', '.join(f'{k} {n}' for k, n in sorted(v['collisions_with'].items()))})"
        )
    if args.json:
        args.json.write_text(json.dumps(r, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
