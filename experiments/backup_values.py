"""Where a learned table stands against the `back-up` ceiling: the backing up it does not do.

    .venv/bin/python experiments/backup_values.py POLICY.npz ... [--count 100] [--json F]

The hand-written `back-up` policy (experiments/state_policies.py) first backs up (``BB``) while
the target is occluded at a middle distance; the learner mostly does not. For each policy file
this asks why, on the first ``--count`` held-out paper layouts, own starts, oracle mode:

- **The learner's own episodes**, by outcome (success, collision, truncation) and by whether
  `back-up`, fed the learner's states, would back up at the first one, and whether the learner
  does: are its failures the starts where the ceiling backs up?
- **`back-up`'s own first backing-up holds**, played in the policy's env (its memory and cap):
  in each such state the learner's greedy action, the visits of ``BB`` and of the whole row,
  ``Q[BB]`` over the row's best, and the hold's one-step target under the same table
  (``γ^k max Q(next)``, 1 at a goal, 0 at a collision) over the row's best. A target near or
  above the best with a ``Q[BB]`` far below it, on few visits, says the table undervalues a
  rarely tried action (its Q still near the initial 0) rather than that backing up costs more
  than it gains under the learner's discount.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.evaluation import heldout_layouts
from stereo_sketch.results import recorded

sys.path.insert(0, str(Path(__file__).resolve().parent))
from state_policies import BACK, BackUp


def _outcome(info: dict[str, Any], truncated: bool) -> str:
    if info.get("oracle_goal", info.get("goal", False)):
        return "success"
    if info.get("collision"):
        return "collision"
    return "truncation" if truncated else "other"


def analyse(path: Path, count: int) -> dict[str, Any]:
    """Both parts of the module text for one policy file."""
    policy = load_policy(path)
    env = policy_env(policy, "paper", "oracle")
    q = np.asarray(policy.q)
    visits = np.asarray(policy.visits)
    memory = policy.memory
    learner = policy.config.get("memory_q") or policy.config.get("q") or {}
    gamma = float(learner.get("gamma", 0.98))
    per_primitive = bool(learner.get("discount_per_primitive", True))

    def base(obs: int) -> int:
        return int(memory.base(obs)) if memory is not None else obs

    layouts = heldout_layouts("paper", count)
    episodes: Counter[str] = Counter()
    for i, layout in enumerate(layouts):
        obs, info = env.reset(seed=i, options={"layout": layout})
        first = int(obs)
        ceiling_backs = BackUp()(base(first)) == BACK
        learner_backs = int(np.argmax(q[first])) == BACK
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(int(np.argmax(q[int(obs)])))
        key = f"{_outcome(info, truncated)}, back-up backs first: {ceiling_backs}"
        episodes[f"{key}, learner backs first: {learner_backs}"] += 1

    holds = []
    for i, layout in enumerate(layouts):
        obs, info = env.reset(seed=i, options={"layout": layout})
        ceiling = BackUp()
        terminated = truncated = False
        while not (terminated or truncated):
            before = int(obs)
            action = ceiling(base(before))
            if action != BACK:
                break
            obs, _, terminated, truncated, info = env.step(action)
            k = int(info.get("primitives", 1)) if per_primitive else 1
            if info.get("goal"):
                target = 1.0
            elif terminated:
                target = 0.0
            else:
                target = gamma**k * float(q[int(obs)].max())
            best = max(float(q[before].max()), 1e-12)
            holds.append(
                {
                    "greedy_is_back": int(np.argmax(q[before])) == BACK,
                    "back_visits": int(visits[before, BACK]),
                    "row_visits": int(visits[before].sum()),
                    "q_back_over_best": float(q[before, BACK]) / best,
                    "target_over_best": target / best,
                    "primitives": int(info.get("primitives", 1)),
                }
            )
    med = {
        key: float(np.median([h[key] for h in holds])) if holds else float("nan")
        for key in ("back_visits", "row_visits", "q_back_over_best", "target_over_best")
    }
    return {
        "policy": str(path),
        "layouts": count,
        "episodes": dict(sorted(episodes.items())),
        "back_up_holds": len(holds),
        "greedy_is_back": sum(h["greedy_is_back"] for h in holds),
        "target_above_best": sum(h["target_over_best"] > 1.0 for h in holds),
        "medians": med,
    }


def main(argv: list[str] | None = None) -> int:
    """Prints each policy's two parts; writes JSON when asked."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("policies", nargs="+", type=Path, metavar="POLICY")
    p.add_argument("--count", type=int, default=100, help="held-out paper layouts (own starts)")
    p.add_argument("--json", type=Path)
    args = p.parse_args(argv)
    if args.count < 1:
        p.error("--count must be >= 1")
    out = [analyse(path, args.count) for path in args.policies]
    for r in out:
        print(f"{r['policy']}: {r['layouts']} held-out paper layouts, own starts, oracle mode")
        for key, n in r["episodes"].items():
            print(f"  {n:3d}  {key}")
        m = r["medians"]
        print(
            f"  back-up's first BB holds: {r['back_up_holds']}; the learner's greedy is BB in "
            f"{r['greedy_is_back']}; its one-step target is above the row's best in "
            f"{r['target_above_best']}; medians: BB visits {m['back_visits']:.0f} of "
            f"{m['row_visits']:.0f}, Q[BB] / best {m['q_back_over_best']:.2f}, "
            f"target / best {m['target_over_best']:.2f}"
        )
    if args.json:
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(recorded("backup_values", main))
