"""``stereo-sketch evaluate``: a policy on the held-out layouts, with 95% intervals.

Prints success rate, collision rate, the false goal rate (vision mode: episodes that ended on
a goal only the vision saw, a failure), and mean actions and metres to the goal (over the
successful episodes) as a table, and writes the same with every episode as JSON (``--json``).
``--baseline random`` / ``privileged`` evaluates a baseline on the same layouts instead of (or
beside, with ``--policy``) the policy. ``--count`` takes more held-out layouts than the 10
packaged per level, from the same held-out seed stream (see
:func:`stereo_sketch.experiments.evaluation.heldout_layouts`). ``--workers N`` (default: every core)
runs the episodes in N processes; every episode, the table and the JSON are the same for any N
(:mod:`stereo_sketch.experiments.parallel`).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

from stereo_sketch.actions import HOLD_CAP
from stereo_sketch.commands.args import add_cycle_repeats, positive_int
from stereo_sketch.commands.common import describe, load_policy
from stereo_sketch.commands.eval_sources import PolicySource, PrivilegedSource, RandomSource
from stereo_sketch.experiments.evaluation import (
    EpisodeResult,
    Summary,
    easy_starts,
    heldout_layouts,
    summarise,
)
from stereo_sketch.experiments.parallel import default_workers, parse_workers, run_episodes
from stereo_sketch.paths import output_file, write_text_atomic
from stereo_sketch.sim.layout import Layout
from stereo_sketch.sim.scenarios import SCENARIOS


def evaluate_policy(
    path: str | Path,
    layouts: list[Layout],
    scenario: str,
    obs_mode: str,
    seed: int = 0,
    workers: int = 1,
    cycle_repeats: int | None = None,
) -> tuple[Summary, list[EpisodeResult], dict[str, Any]]:
    """A policy file's greedy policy on ``layouts`` (``workers`` processes), played with
    ``cycle_repeats`` (None: the file's own, ``PolicyFile.cycle_repeats``)."""
    policy = load_policy(path)  # here first, so that a bad file is reported before any worker
    source = PolicySource(str(path), scenario, obs_mode, cycle_repeats)
    results = run_episodes(source, layouts, seed, workers)
    played = {"cycle_repeats": policy.player(cycle_repeats).repeats}
    return summarise(results, seed), results, {**describe(policy), **played}


def evaluate_random(
    layouts: list[Layout],
    scenario: str,
    obs_mode: str,
    seed: int = 0,
    max_repeats: int = HOLD_CAP,
    workers: int = 1,
) -> tuple[Summary, list[EpisodeResult]]:
    """Uniform random held actions on ``layouts``; episode ``i``'s generator is seeded by
    ``seed + i``."""
    results = run_episodes(
        RandomSource(scenario, obs_mode, seed, max_repeats), layouts, seed, workers
    )
    return summarise(results, seed), results


def evaluate_privileged(
    layouts: list[Layout], scenario: str, seed: int = 0, workers: int = 1
) -> tuple[Summary, list[EpisodeResult]]:
    """The map-and-pose controller on ``layouts`` (one primitive per step, not held)."""
    results = run_episodes(PrivilegedSource(scenario), layouts, seed, workers)
    return summarise(results, seed), results


def run(args: argparse.Namespace) -> int:
    """The ``evaluate`` subcommand."""
    json_path = output_file(args.json, "--json")  # before the work, not after it
    if not args.policy and not args.baseline:
        raise ValueError("give --policy and/or --baseline")
    if args.policy:
        load_policy(args.policy)  # a bad file stops here, before any layout is built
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
    runs: list[tuple[str, Summary, list[EpisodeResult], dict[str, Any]]] = []
    if args.policy:
        s, r, meta = evaluate_policy(
            args.policy,
            layouts,
            args.scenario,
            args.obs_mode,
            args.seed,
            args.workers,
            args.cycle_repeats,
        )
        runs.append((f"policy {args.policy}", s, r, meta))
    for name in args.baseline or []:
        if name == "random":
            s, r = evaluate_random(
                layouts, args.scenario, args.obs_mode, args.seed, workers=args.workers
            )
        else:
            s, r = evaluate_privileged(layouts, args.scenario, args.seed, args.workers)
        runs.append((name, s, r, {}))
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
    if json_path is not None:
        write_text_atomic(json_path, text + "\n")
    else:
        print(text)
    return 0


def register(subparsers: Any) -> None:
    """Adds the ``evaluate`` subcommand."""
    p: argparse.ArgumentParser = subparsers.add_parser(
        "evaluate", help="a policy (or a baseline) on the held-out layouts, with 95%% intervals"
    )
    p.add_argument("--policy", help="policy file (policy.npz)")
    p.add_argument(
        "--baseline", action="append", choices=("random", "privileged"), help="also a baseline"
    )
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument("--obs-mode", choices=("oracle", "vision"), default="oracle")
    p.add_argument(
        "--count", type=positive_int, default=10, help="held-out layouts (10 are packaged)"
    )
    p.add_argument("--seed", type=int, default=0, help="seeds the resets and the bootstrap")
    p.add_argument(
        "--easy-starts",
        action="store_true",
        help="move each start 1.2-1.5 m from the target (the approach without the obstacle)",
    )
    p.add_argument("--json", metavar="FILE", help="write the JSON here instead of stdout")
    add_cycle_repeats(p)
    p.add_argument(
        "--workers",
        type=parse_workers,
        default=default_workers(),
        help="processes running episodes (default: every core); the results do not depend on it",
    )
    p.set_defaults(run=run)
