"""The greedy policy of each saved table: its validation score and its held-out success.

    .venv/bin/python experiments/checkpoint_scores.py FILE [FILE ...] [--count 100 (0: none)]
        [--validation 40] [--json F]

Each FILE is a policy or a checkpoint (``train``'s ``checkpoint.npz``, copied as the run goes,
or ``policy*.npz``). For each: its memory-phase episode (checkpoints; ``-`` otherwise), the
score ``train --select-every`` gives it (``--validation`` layouts of the run seed's validation
stream, own and easy starts: ``experiments/selection.py``), and the held-out figures
``evaluate --count N`` and ``evaluate --count N --easy-starts`` give it (oracle mode, the file's
scenario, cap and band). Two questions in one table: how far the greedy policy moves between
checkpoints of one run (the oscillation that checkpoint selection counters), and whether the
validation score picks the better held-out ones.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from stereo_sketch.commands.common import policy_env
from stereo_sketch.commands.train import TrainEnv
from stereo_sketch.experiments.evaluation import easy_starts, evaluate, heldout_layouts
from stereo_sketch.experiments.selection import ValidationSet
from stereo_sketch.learn.policy_file import read_policy
from stereo_sketch.results import recorded
from stereo_sketch.status_config import POSITION_BAND


def scores(path: Path, count: int, validation: int) -> dict[str, Any]:
    """One file's row."""
    policy = read_policy(path)
    cfg = policy.config
    scenario = str(cfg.get("scenario", "paper"))
    episode = None
    if policy.learner_state is not None and policy.memory is not None:
        state = policy.learner_state
        episode = int(state["episodes_done"]) - int(state["schedule_start"])
    factory = TrainEnv(
        scenario,
        "oracle",
        policy.max_repeats,
        None,
        float(cfg.get("position_band", POSITION_BAND)),
    )
    check = ValidationSet(
        scenario, int(cfg.get("seed", 0)), validation, factory, cycle_repeats=policy.cycle_repeats
    )
    row: dict[str, Any] = {
        "file": str(path),
        "memory_episode": episode,
        "validation": check.score(policy.q, policy.memory, policy.cap_renews_context),
    }
    if count == 0:
        return row
    env = policy_env(policy, scenario, "oracle")
    layouts = heldout_layouts(scenario, count)
    for kind, lays in (("own", layouts), ("easy", easy_starts(layouts))):
        summary, _ = evaluate(env, policy.player(), lays)  # reset per episode
        row[kind] = summary.to_json()
    return row


def _rate(summary: dict[str, Any] | None) -> str:
    if summary is None:
        return "-"
    return f"{summary['success_rate']['value']:.2f} / {summary['collision_rate']['value']:.2f}"


def main(argv: list[str] | None = None) -> int:
    """Print the table (and write ``--json``)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="+", type=Path, help="policy or checkpoint files")
    p.add_argument("--count", type=int, default=100, help="held-out layouts (default 100; 0: none)")
    p.add_argument(
        "--validation", type=int, default=40, help="validation layouts of each kind (default 40)"
    )
    p.add_argument("--json", type=Path, help="write the rows here")
    args = p.parse_args(argv)
    if args.count < 0 or args.validation < 1:
        p.error("--count must be >= 0 and --validation >= 1")
    rows = []
    print(
        "| file | memory episode | validation own / easy / collisions "
        "| held-out own: success / collisions | easy: success / collisions |"
    )
    print("|---|---|---|---|---|")
    for path in args.files:
        row = scores(path, args.count, args.validation)
        rows.append(row)
        v = row["validation"]
        ep = "-" if row["memory_episode"] is None else row["memory_episode"]
        print(
            f"| {path.name} | {ep} | {v['own']} / {v['easy']} / {v['collisions']} of "
            f"{v['layouts']} each | {_rate(row.get('own'))} | {_rate(row.get('easy'))} |",
            flush=True,
        )
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(recorded("checkpoint_scores", main))
