"""``stereo-sketch sweep``: train + evaluate for every seed and config, as Ray tasks.

Each (obs mode, seed) pair is one Ray task: it trains a policy with that seed in a folder of
its own on whichever machine runs it (:func:`train_policy`), evaluates it on the held-out
layouts and on their easy starts, and sends back its figures and the policy file's bytes.
So a cluster needs no shared disk, only this package installed on every node.

Without ``--address`` the command starts a local Ray on every core (``--cpus`` fewer); with
one it joins that cluster (``auto`` for the one this machine belongs to), after a handshake in a
child process bounded by ``--connect-timeout`` (Ray itself retries a wrong address for minutes).
Ray is an optional extra: without it the command stops with the line that installs it.

The budgets are episodes, never a time box, and every task is seeded, so the same sweep gives
the same table however its tasks are scheduled. Files in ``--out``: ``sweep.json`` and
``sweep.txt`` (the table, :mod:`stereo_sketch.experiments.sweep_table`), ``sweep.png`` (the plot)
and ``policies/<obs mode>/seed<k>.npz``.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from stereo_sketch.commands.args import non_negative_int, positive_float, positive_int
from stereo_sketch.commands.evaluate import evaluate_policy
from stereo_sketch.commands.train import TrainConfig, train
from stereo_sketch.experiments.evaluation import Summary, easy_starts, heldout_layouts
from stereo_sketch.experiments.parallel import default_workers
from stereo_sketch.experiments.sweep_table import build_table, table_json, table_png, table_text
from stereo_sketch.paths import output_folder, write_text_atomic
from stereo_sketch.sim.scenarios import SCENARIOS

#: How to get Ray, in the message of a sweep run without it.
INSTALL_HINT = "pip install 'stereo-sketch[cluster]'"
#: The files a finished sweep leaves in ``--out``; one of them there refuses a new sweep.
SWEEP_FILES = ("sweep.json", "sweep.txt", "sweep.png")
#: Episodes of training whose success rate the table reports (the end of the run).
TRAIN_TAIL = 200
#: Seconds ``--address`` has to answer, by default (a cluster's head answers in a few).
CONNECT_TIMEOUT = 30.0
# The handshake: join the cluster and leave it. In a child process, because a wrong address
# makes ``ray.init`` retry for minutes inside Ray's C++ core, where no timer can stop it.
_HANDSHAKE = (
    "import sys, ray; ray.init(address=sys.argv[1], logging_level='ERROR', "
    "log_to_driver=False, include_dashboard=False); ray.shutdown()"
)


@dataclass(frozen=True, slots=True)
class SweepTask:
    """One run of a sweep: a training configuration and the held-out layouts to evaluate on."""

    config: TrainConfig
    count: int

    @property
    def name(self) -> str:
        """The config's name in the table."""
        return self.config.obs_mode


def train_policy(cfg: TrainConfig, folder: Path) -> tuple[Path, list[bool]]:
    """Train one run into ``folder``: the final policy file and every episode's success.

    The one place a sweep calls training, so that it can follow the trainer's entry point."""
    result = train(cfg, folder, progress=False)
    return result.policy, [h.success for h in result.history]


def _figures(
    held: Summary, easy: Summary, meta: dict[str, Any], wins: list[bool]
) -> dict[str, float]:
    tail = wins[-TRAIN_TAIL:]
    return {
        "success": held.success.value,
        "collision": held.collision.value,
        "false_goal": held.false_goal.value,
        "easy_success": easy.success.value,
        "easy_collision": easy.collision.value,
        "actions_to_goal": held.actions_to_goal.value,
        "metres_to_goal": held.metres_to_goal.value,
        "train_success_last": float(np.mean(tail)) if tail else float("nan"),
        "hidden_states": float(len(meta["hidden_states"])),
    }


def run_task(task: SweepTask) -> dict[str, Any]:
    """Train and evaluate one run (in a Ray worker, or in any process): its figures, its
    training episodes, and the policy file's bytes."""
    cfg = task.config
    layouts = heldout_layouts(cfg.scenario, task.count)
    with tempfile.TemporaryDirectory(prefix=f"sweep-{cfg.obs_mode}-{cfg.seed}-") as tmp:
        policy, wins = train_policy(cfg, Path(tmp) / "run")
        held, _, meta = evaluate_policy(policy, layouts, cfg.scenario, cfg.obs_mode)
        easy, _, _ = evaluate_policy(policy, easy_starts(layouts), cfg.scenario, cfg.obs_mode)
        data = policy.read_bytes()
    return {
        "config": task.name,
        "seed": cfg.seed,
        "episodes": len(wins),
        "figures": _figures(held, easy, meta, wins),
        "policy": data,
    }


def parse_seeds(text: str) -> list[int]:
    """``0-9``, ``3`` or ``0,2,5-7`` as a list of distinct seeds >= 0, in the order given."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            lo, sep, hi = part.strip().partition("-")
            first = int(lo)
            last = int(hi) if sep else first
            if first < 0 or last < first:
                raise ValueError
            seeds += [s for s in range(first, last + 1) if s not in seeds]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected seeds such as 0-9 or 0,3,5-7 (integers >= 0), got {text!r}"
        ) from None
    return seeds


def import_ray() -> ModuleType:
    """The ``ray`` module, or a ValueError that says how to install it."""
    try:
        return importlib.import_module("ray")
    except ImportError:
        raise ValueError(f"the sweep runs on Ray, which is not installed: {INSTALL_HINT}") from None


def check_address(address: str, timeout: float) -> None:
    """A ValueError unless a Ray cluster at ``address`` lets a driver join within ``timeout``
    seconds (a child process tries; it is killed at the deadline)."""
    hint = (
        "check the address (`ray status` on the head node prints it), give more "
        "--connect-timeout, or leave --address out for a local Ray"
    )
    # A session of its own, so that the deadline ends the child and whatever it started.
    child = subprocess.Popen(
        [sys.executable, "-c", _HANDSHAKE, address],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "RAY_USAGE_STATS_ENABLED": "0"},
        start_new_session=True,
    )
    try:
        _, err = child.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.communicate(timeout=5.0)  # a grandchild of its own session may hold the pipe
        raise ValueError(
            f"--address {address}: no Ray cluster answered within {timeout:g} s; {hint}"
        ) from None
    if child.returncode != 0:
        lines = [ln.strip() for ln in err.splitlines() if ln.strip()]
        why = lines[-1] if lines else f"exit status {child.returncode}"
        raise ValueError(f"--address {address}: Ray could not join it ({why}); {hint}")


def run_on_ray(
    tasks: list[SweepTask],
    address: str | None,
    cpus: int,
    connect_timeout: float = CONNECT_TIMEOUT,
) -> list[dict[str, Any]]:
    """Every task as a Ray task of one CPU; the results in the tasks' order.

    A Ray already started in this process is used as it is (and left running); otherwise the
    sweep starts a local one with ``cpus`` CPUs, or joins the cluster at ``address`` (once
    :func:`check_address` has seen it answer within ``connect_timeout`` seconds), and shuts it
    down at the end."""
    ray = import_ray()
    started = not ray.is_initialized()
    if started:
        if address is None:
            # A throwaway local Ray reports no usage (a cluster's owner sets its own policy).
            os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
            ray.init(address="local", num_cpus=cpus, include_dashboard=False)
        else:
            check_address(address, connect_timeout)
            ray.init(address=address)
    try:
        remote = ray.remote(num_cpus=1)(run_task)
        return list(ray.get([remote.remote(t) for t in tasks]))
    finally:
        if started:
            ray.shutdown()


def make_tasks(args: argparse.Namespace) -> list[SweepTask]:
    """The sweep's runs: every obs mode (in the order given) for every seed."""
    modes = list(dict.fromkeys(args.obs_mode or ["oracle"]))
    return [
        SweepTask(
            TrainConfig(
                scenario=args.scenario,
                obs_mode=mode,
                seed=seed,
                episodes=args.episodes,
                memory_episodes=args.memory_episodes,
                checkpoint_every=max(args.episodes + args.memory_episodes, 1),
            ),
            args.count,
        )
        for mode in modes
        for seed in args.seeds
    ]


def run(args: argparse.Namespace) -> int:
    """The ``sweep`` subcommand."""
    import_ray()  # before any check of the arguments' paths: the first thing a user must fix
    out = output_folder(args.out, "--out")
    assert out is not None
    found = [name for name in SWEEP_FILES if (out / name).exists()]
    if found and not args.force:
        raise ValueError(
            f"--out {out}: already holds a sweep ({', '.join(found)}); give --force to replace "
            "it, or another --out"
        )
    tasks = make_tasks(args)
    start = time.perf_counter()
    results = run_on_ray(tasks, args.address, args.cpus, args.connect_timeout)
    wall = time.perf_counter() - start
    for r in results:
        path = out / "policies" / r["config"] / f"seed{r['seed']}.npz"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(r["policy"])
    meta = {
        "scenario": args.scenario,
        "layouts": args.count,
        "episodes": args.episodes,
        "memory_episodes": args.memory_episodes,
        "runs": [
            {"config": r["config"], "seed": r["seed"], "episodes": r["episodes"]} for r in results
        ],
    }
    table = build_table(results, meta)
    text = table_text(table)
    write_text_atomic(out / "sweep.json", table_json(table))
    write_text_atomic(out / "sweep.txt", text)
    (out / "sweep.png").write_bytes(table_png(table))
    print(text, end="")
    print(
        f"{len(tasks)} runs in {wall:.1f} s wall; table, plot and policies in {out}",
        file=sys.stderr,
    )
    return 0


def register(subparsers: Any) -> None:
    """Adds the ``sweep`` subcommand."""
    defaults = TrainConfig()
    p: argparse.ArgumentParser = subparsers.add_parser(
        "sweep", help="train + evaluate every seed and config as Ray tasks; a table across seeds"
    )
    p.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-9"), help="e.g. 0-9")
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument(
        "--obs-mode",
        action="append",
        choices=("oracle", "vision"),
        help="a config to sweep (repeat for both; default oracle)",
    )
    p.add_argument("--address", help="an existing Ray cluster (default: a local Ray)")
    p.add_argument(
        "--connect-timeout",
        type=positive_float,
        default=CONNECT_TIMEOUT,
        metavar="SECONDS",
        help=f"with --address: how long the cluster has to answer (default {CONNECT_TIMEOUT:g})",
    )
    p.add_argument(
        "--cpus", type=positive_int, default=default_workers(), help="the local Ray's CPUs"
    )
    p.add_argument("--episodes", type=positive_int, default=defaults.episodes)
    p.add_argument("--memory-episodes", type=non_negative_int, default=defaults.memory_episodes)
    p.add_argument("--count", type=positive_int, default=10, help="held-out layouts")
    p.add_argument("--out", default="runs/sweep", help="output directory")
    p.add_argument("--force", action="store_true", help="replace a sweep already in --out")
    p.set_defaults(run=run)
