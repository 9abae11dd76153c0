"""``stereo-sketch evaluate``: a policy on the held-out layouts, with 95% intervals.

Prints success rate, collision rate, the false goal rate (vision mode: episodes that ended on
a goal only the vision saw, a failure), and mean actions and metres to the goal (over the
successful episodes) as a table, and writes the same with every episode as JSON (``--json``).
``--baseline random`` / ``privileged`` evaluates a baseline on the same layouts instead of (or
beside, with ``--policy``) the policy. ``--count`` takes more held-out layouts than the 10
packaged per level, from the same held-out seed stream (see
:func:`stereo_sketch.learn.evaluation.heldout_layouts`).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from stereo_sketch.commands.common import describe, load_policy, policy_env
from stereo_sketch.learn.baselines import PrivilegedController, RandomPolicy
from stereo_sketch.learn.evaluation import (
    EpisodeResult,
    Summary,
    easy_starts,
    evaluate,
    heldout_layouts,
    make_env,
    run_episode,
    summarise,
)
from stereo_sketch.learn.policy_file import PolicyFileError
from stereo_sketch.sim.env import StereoSketchEnv
from stereo_sketch.sim.layout import Layout
from stereo_sketch.sim.scenarios import SCENARIOS


def evaluate_policy(
    path: str | Path, layouts: list[Layout], scenario: str, obs_mode: str, seed: int = 0
) -> tuple[Summary, list[EpisodeResult], dict[str, Any]]:
    """A policy file's greedy policy on ``layouts``."""
    policy = load_policy(path)
    env = policy_env(policy, scenario, obs_mode)
    summary, results = evaluate(env, policy.greedy, layouts, seed)
    return summary, results, describe(policy)


def evaluate_random(
    layouts: list[Layout], scenario: str, obs_mode: str, seed: int = 0, max_repeats: int = 50
) -> tuple[Summary, list[EpisodeResult]]:
    """Uniform random held actions on ``layouts``."""
    env = make_env(scenario, obs_mode, max_repeats)
    return evaluate(env, RandomPolicy(int(env.action_space.n), seed), layouts, seed)  # type: ignore[attr-defined]


def evaluate_privileged(
    layouts: list[Layout], scenario: str, seed: int = 0
) -> tuple[Summary, list[EpisodeResult]]:
    """The map-and-pose controller on ``layouts`` (one primitive per step, not held)."""
    env = StereoSketchEnv(scenario=scenario)
    results = []
    for i, lay in enumerate(layouts):
        controller = PrivilegedController(
            lay, env.config.world.robot, env.config.world.control_period
        )

        def drive(_state: int, c: PrivilegedController = controller) -> int:
            return c(env.pose)

        results.append(run_episode(env, drive, lay, seed + i))
    return summarise(results, seed), results


def run(args: argparse.Namespace) -> int:
    """The ``evaluate`` subcommand."""
    layouts = heldout_layouts(args.scenario, args.count)
    if args.easy_starts:
        layouts = easy_starts(layouts)
    out: dict[str, Any] = {
        "scenario": args.scenario,
        "obs_mode": args.obs_mode,
        "layouts": len(layouts),
        "easy_starts": bool(args.easy_starts),
        "results": {},
    }
    tables = []
    try:
        runs: list[tuple[str, Summary, list[EpisodeResult], dict[str, Any]]] = []
        if args.policy:
            s, r, meta = evaluate_policy(
                args.policy, layouts, args.scenario, args.obs_mode, args.seed
            )
            runs.append((f"policy {args.policy}", s, r, meta))
        for name in args.baseline or []:
            if name == "random":
                s, r = evaluate_random(layouts, args.scenario, args.obs_mode, args.seed)
            else:
                s, r = evaluate_privileged(layouts, args.scenario, args.seed)
            runs.append((name, s, r, {}))
    except PolicyFileError as exc:
        print(f"stereo-sketch evaluate: {exc}", file=sys.stderr)
        return 2
    if not runs:
        print("stereo-sketch evaluate: give --policy and/or --baseline", file=sys.stderr)
        return 2
    for name, summary, results, meta in runs:
        where = f"{args.scenario}{', easy starts' if args.easy_starts else ''}"
        tables.append(summary.table(f"{name}, {where}, {args.obs_mode}"))
        out["results"][name] = {
            **meta,
            "summary": summary.to_json(),
            "episodes": [asdict(r) for r in results],
        }
    print("\n\n".join(tables))
    text = json.dumps(out, indent=1)
    if args.json:
        Path(args.json).write_text(text + "\n")
    else:
        print(text)
    return 0


def register(subparsers: Any) -> None:
    """Adds the ``evaluate`` subcommand."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "evaluate", help="a policy (or a baseline) on the held-out layouts, with 95% intervals"
    )
    p.add_argument("--policy", help="policy file (policy.npz)")
    p.add_argument(
        "--baseline", action="append", choices=("random", "privileged"), help="also a baseline"
    )
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument("--obs-mode", choices=("oracle", "vision"), default="oracle")
    p.add_argument("--count", type=int, default=10, help="held-out layouts (10 are packaged)")
    p.add_argument("--seed", type=int, default=0, help="seeds the resets and the bootstrap")
    p.add_argument(
        "--easy-starts",
        action="store_true",
        help="move each start 1.2-1.5 m from the target (the approach without the obstacle)",
    )
    p.add_argument("--json", metavar="FILE", help="write the JSON here instead of stdout")
    p.set_defaults(run=run)
