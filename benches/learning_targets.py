"""The learning targets of the behaviour-learning issue, measured on the held-out layouts.

    .venv/bin/python benches/learning_targets.py [--minutes 10] [--count 100] [--out runs/targets]
        [--vision-count 20] [--finetune-minutes 5] [--no-curriculum-baseline] [--evaluate-only]

It trains the default ``stereo-sketch train`` configuration time-boxed to ``--minutes`` of
wall clock on this machine (plain phase; the memory phase runs inside the same box), then
evaluates on the first ``--count`` held-out paper layouts (the 10 packaged, then the held-out
seed stream; never used in training), each with a 95% interval:

- oracle mode: success rate (target >= 85%) and collision rate (target <= 10%);
- the hidden-state memory: the plain policy against the memory policy, success and actions;
- vision mode, the same policy, on ``--vision-count`` layouts (target success >= 70%), and
  the policy fine-tuned in vision mode for ``--finetune-minutes`` (``stereo-sketch finetune``);
- baselines on the same layouts: random, and the privileged map-and-pose controller (path
  length comparison); and, unless ``--no-curriculum-baseline``, the same time box and phases
  without the curriculum (its final, memory policy).

All of it twice: on the held-out layouts as they are, and on the same layouts with the start
moved 1.2–1.5 m from the target (an easy mission, from a held-out seed stream), where the
effect of memory and curriculum shows even when the far starts are not learned.

Everything is printed and written to ``OUT/targets.json``. Timings are wall clock; on a
machine shared with other work the time box buys fewer episodes, so the figures are lower
bounds of what the configuration reaches on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from stereo_sketch.commands.evaluate import (
    evaluate_policy,
    evaluate_privileged,
    evaluate_random,
)
from stereo_sketch.commands.finetune import finetune
from stereo_sketch.commands.train import TrainConfig, train
from stereo_sketch.learn.evaluation import easy_starts, heldout_layouts


def _row(name: str, summary: Any) -> dict[str, Any]:
    print(summary.table(name), flush=True)
    return dict(summary.to_json())


def train_runs(args: argparse.Namespace, out: Path) -> dict[str, Any]:
    """The time-boxed training runs (with and, unless told otherwise, without curriculum)."""
    info: dict[str, Any] = {}
    cfg = TrainConfig(
        seed=args.seed,
        episodes=10**9,
        memory_episodes=10**9,
        max_minutes=args.minutes,
        memory_share=args.memory_share,
    )
    started = time.perf_counter()
    result = train(cfg, out / "train", progress=True)
    info["wall_seconds"] = time.perf_counter() - started
    info["seconds"] = result.seconds
    if not args.no_curriculum_baseline:
        # The same box and phases without the easy missions.
        nc = TrainConfig(
            seed=args.seed,
            episodes=10**9,
            memory_episodes=10**9,
            max_minutes=args.minutes,
            memory_share=args.memory_share,
            curriculum=False,
        )
        train(nc, out / "no_curriculum", progress=True)
    return info


def main() -> int:
    """Train (unless ``--evaluate-only``), evaluate, print and write the figures."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--minutes", type=float, default=10.0, help="training time box")
    p.add_argument(
        "--memory-share",
        type=float,
        default=TrainConfig().memory_share,
        help="of the box for memory",
    )
    p.add_argument("--count", type=int, default=100, help="held-out layouts (oracle)")
    p.add_argument("--vision-count", type=int, default=20, help="held-out layouts (vision)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="runs/targets")
    p.add_argument("--no-curriculum-baseline", action="store_true")
    p.add_argument(
        "--finetune-minutes", type=float, default=5.0, help="vision fine-tuning (0: none)"
    )
    p.add_argument(
        "--evaluate-only", action="store_true", help="reuse OUT/train, OUT/no_curriculum"
    )
    args = p.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    layouts = heldout_layouts("paper", args.count)
    easy = easy_starts(layouts)
    report: dict[str, Any] = {
        "command": " ".join([sys.executable, *sys.argv]),
        "cpus": os.cpu_count(),
        "minutes": args.minutes,
        "layouts": len(layouts),
    }
    if not args.evaluate_only:
        report["timing"] = train_runs(args, out)
        if args.finetune_minutes > 0:
            tuned = finetune(
                out / "train" / "policy.npz",
                out / "finetune_vision",
                obs_mode="vision",
                episodes=10**9,
                max_minutes=args.finetune_minutes,
                seed=args.seed + 1,
            )
            report["finetune"] = {"episodes": len(tuned.history), "seconds": tuned.seconds}
    summary = json.loads((out / "train" / "train.json").read_text())
    report["training"] = {
        "plain_episodes": summary["plain_episodes"],
        "memory_episodes": summary["episodes"] - summary["plain_episodes"],
        "seconds": summary["seconds"],
        "hidden_states": len(summary["hidden_states"]),
        "augmented_states": summary["augmented_states"],
    }
    print(json.dumps(report["training"]), flush=True)
    policy, plain = out / "train" / "policy.npz", out / "train" / "policy_plain.npz"
    res: dict[str, Any] = {}
    for set_name, lays in (("heldout", layouts), ("heldout_easy_start", easy)):
        r: dict[str, Any] = {}
        s, _, _ = evaluate_policy(policy, lays, "paper", "oracle", args.seed)
        r["oracle_memory_policy"] = _row(f"{set_name}: memory policy, oracle", s)
        s, _, _ = evaluate_policy(plain, lays, "paper", "oracle", args.seed)
        r["oracle_plain_policy"] = _row(f"{set_name}: plain policy, oracle", s)
        s, _ = evaluate_random(lays, "paper", "oracle", args.seed)
        r["random"] = _row(f"{set_name}: random, oracle", s)
        s, _ = evaluate_privileged(lays, "paper", args.seed)
        r["privileged"] = _row(f"{set_name}: privileged map-and-pose controller", s)
        nc = out / "no_curriculum" / "policy.npz"
        if nc.exists():
            s, _, _ = evaluate_policy(nc, lays, "paper", "oracle", args.seed)
            r["oracle_memory_no_curriculum"] = _row(f"{set_name}: no curriculum, oracle", s)
        vision = [("vision_memory_policy", policy), ("vision_plain_policy", plain)]
        tuned_path = out / "finetune_vision" / "policy.npz"
        if tuned_path.exists():
            vision.append(("vision_finetuned_memory_policy", tuned_path))
        for name, path in vision:
            s, _, _ = evaluate_policy(path, lays[: args.vision_count], "paper", "vision", args.seed)
            r[name] = _row(f"{set_name}: {name}", s)
        res[set_name] = r
    report["results"] = res
    (out / "targets.json").write_text(json.dumps(report, indent=1) + "\n")
    print(f"wrote {out / 'targets.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
