"""Parallel training with one learner: primitives/s of N actors against the online learner, and
learning curves, side by side in one run.

    nice -n 10 .venv/bin/python benches/parallel_train.py [--episodes 60]
        [--vision-episodes 8] [--workers 2] [--sync-every 10] [--seed 0]
    nice -n 10 .venv/bin/python benches/parallel_train.py --curves [--seeds 0 1 2]
        [--plain-episodes 2500] [--memory-episodes 4133] [--every 500] [--count 30]

By default it measures throughput: it runs the plain phase's learner (``train``'s defaults, with
the curriculum) for the same episodes once online (``--workers 1``: today's algorithm) and once
with N actors (``learn/actors.py``, the pool's start-up included), in oracle and vision mode,
and prints primitives/s by wall clock and their ratio (target on 2 cores: >= 1.7x). On a shared
machine the wall ratio says as much about the neighbours as about the code, so it also prints a
ratio from CPU time: the online run's CPU seconds against the length of the N-actor run's
schedule on N free cores, built from its measured CPU times. The N cores are shared by the
actors and the learner (it is a process too): a core that frees takes the learner's update of
the next episode once that episode and the update before it are done, else the round's next
episode in index order; the learner's other CPU in the round comes after, and each actor's
start-up CPU (the children's CPU beyond their episodes', per actor) is added. For comparison it
also prints the ratio had the learner learnt each round only at its end (all the learner's CPU
while the actors wait), from the same timings, and the load average.

``--curves`` trains ``train``'s default configuration with 1 and with N workers for each seed
and evaluates the greedy policy on the first ``--count`` held-out layouts (own starts) at every
``--every`` episodes: success against episodes, for N = 1 and N side by side.

Both print a table and write JSON (``--json PATH``) with the commit they ran on.
"""

from __future__ import annotations

import argparse
import heapq
import json
import math
import os
import resource
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from stereo_sketch.commands.train import TrainConfig, TrainEnv, trainer_for
from stereo_sketch.experiments.curriculum import Curriculum
from stereo_sketch.experiments.evaluation import evaluate, heldout_layouts, make_env
from stereo_sketch.learn.actors import RoundTimes, run_parallel
from stereo_sketch.learn.qlearner import QLearner
from stereo_sketch.learn.transitions import TransitionModel
from stereo_sketch.states import N_STATES


def commit() -> str:
    """The commit this runs on (with ``+dirty`` for uncommitted changes)."""
    try:
        head = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "-uno"], capture_output=True)
        return head + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _at_round_end(rounds: list[RoundTimes], workers: int) -> float:
    """The schedule had the learner learnt each round only once all its episodes were back
    (the learner before it learnt as they came): each round's episodes handed to the first
    free actor in index order, then all of the learner's CPU for the round."""
    total = 0.0
    for r in rounds:
        free = [0.0] * workers
        for cpu in r.episodes:
            heapq.heappush(free, heapq.heappop(free) + cpu)
        total += max(free) + r.learner
    return total


def _overlapped(r: RoundTimes, workers: int) -> float:
    """One round on ``workers`` free cores shared by the actors and the learner: a core that
    frees takes the learner's next update if its episode and the update before are done (the
    learner goes first), else the next episode in index order, else waits for the update; the
    learner's other CPU (hand-outs, hand-backs) comes after, on the critical path."""
    cores = [0.0] * workers
    done: list[float] = []
    learnt = 0.0
    n_ep, n_up = len(r.episodes), len(r.applies)
    ep = up = 0
    while ep < n_ep or up < n_up:
        c = min(range(workers), key=cores.__getitem__)
        t = cores[c]
        ready = max(done[up], learnt) if up < n_up and up < ep else math.inf
        if ep < n_ep and ready > t:
            done.append(t + r.episodes[ep])
            cores[c] = done[-1]
            ep += 1
        else:
            learnt = max(t, ready) + r.applies[up]
            cores[c] = learnt
            up += 1
    return max(cores) + max(r.learner - sum(r.applies), 0.0)


def _schedule(rounds: list[RoundTimes], workers: int) -> float:
    """The N-actor run's length on N free cores (see the module text), start-up excluded."""
    return sum(_overlapped(r, workers) for r in rounds)


def throughput_one(
    mode: str, episodes: int, workers: int, sync_every: int, seed: int
) -> dict[str, Any]:
    """One side: the plain-phase learner for ``episodes`` episodes with ``workers`` actors."""
    cfg = TrainConfig(obs_mode=mode, seed=seed, workers=workers, sync_every=sync_every)
    factory = TrainEnv(cfg.scenario, cfg.obs_mode, cfg.max_repeats)
    cpu0, wall0, children0 = time.process_time(), time.perf_counter(), _children_cpu()
    env = factory()
    learner = QLearner(N_STATES, int(env.action_space.n), cfg.q, seed)  # type: ignore[attr-defined]
    curriculum = Curriculum(cfg.scenario, cfg.curriculum_config, env.unwrapped.config)  # type: ignore[attr-defined]
    transitions = TransitionModel(N_STATES, learner.n_actions)
    rounds: list[RoundTimes] = []
    if workers == 1:
        learner.fit(
            env,
            episodes=episodes,
            reset_options=curriculum,
            transitions=transitions,
            on_episode=lambda s: curriculum.observe(s.success),
        )
    else:
        run_parallel(
            learner,
            factory,
            None,
            workers=workers,
            sync_every=sync_every,
            episodes=episodes,
            steps=None,
            reset_options=curriculum,
            transitions=transitions,
            on_episode=lambda s: curriculum.observe(s.success),
            on_round=lambda: None,
            max_seconds=None,
            timings=rounds,
        )
    wall = time.perf_counter() - wall0
    own_cpu = time.process_time() - cpu0
    children = _children_cpu() - children0
    primitives = sum(h.primitives for h in learner.history)
    out: dict[str, Any] = {
        "mode": mode,
        "workers": workers,
        "episodes": episodes,
        "primitives": primitives,
        "wall_s": wall,
        "cpu_s": own_cpu + children,
    }
    if workers == 1:
        out["free_core_s"] = own_cpu
    else:
        episode_cpu = sum(sum(r.episodes) for r in rounds)
        startup = max(children - episode_cpu, 0.0) / workers
        schedule = _schedule(rounds, workers)
        learner_cpu = sum(r.learner for r in rounds)
        out["free_core_s"] = schedule + startup
        out["steady_free_core_s"] = schedule
        out["at_round_end_free_core_s"] = _at_round_end(rounds, workers) + startup
        out["actor_episode_cpu_s"] = episode_cpu
        out["learner_cpu_s"] = learner_cpu
        out["learner_apply_cpu_s"] = sum(sum(r.applies) for r in rounds)
        # Core-seconds of the schedule in which no core works.
        out["idle_core_s"] = schedule * workers - learner_cpu - episode_cpu
        # The same work (these episodes, these updates) on one core against on N.
        out["same_work_speedup"] = (episode_cpu + learner_cpu) / schedule
        out["actor_startup_cpu_s"] = startup
    out["primitives_per_s_wall"] = primitives / wall
    out["primitives_per_s_free_cores"] = primitives / out["free_core_s"]
    return out


def workers_s(row: dict[str, Any]) -> str:
    """The schedule's length in core-seconds (for the idle share)."""
    return f"{row['steady_free_core_s'] * row['workers']:.1f}"


def throughput(args: argparse.Namespace) -> dict[str, Any]:
    """Both modes, N = 1 and N side by side."""
    rows = []
    for mode, episodes in (("oracle", args.episodes), ("vision", args.vision_episodes)):
        if episodes <= 0:
            continue
        one = throughput_one(mode, episodes, 1, args.sync_every, args.seed)
        many = throughput_one(mode, episodes, args.workers, args.sync_every, args.seed)
        rows.append(
            {
                "mode": mode,
                "one": one,
                "many": many,
                "ratio_wall": many["primitives_per_s_wall"] / one["primitives_per_s_wall"],
                "ratio_free_cores": many["primitives_per_s_free_cores"]
                / one["primitives_per_s_free_cores"],
            }
        )
        many["primitives_per_s_steady"] = many["primitives"] / many["steady_free_core_s"]
        rows[-1]["ratio_steady"] = (
            many["primitives_per_s_steady"] / one["primitives_per_s_free_cores"]
        )
        r = rows[-1]
        r["ratio_at_round_end"] = (
            one["free_core_s"]
            / many["at_round_end_free_core_s"]
            * (many["primitives"] / one["primitives"])
        )
        r["load_average"] = os.getloadavg()
        print(
            f"{mode}: {episodes} episodes; workers 1: {one['primitives']} primitives, "
            f"{one['primitives_per_s_wall']:.0f}/s wall, {one['primitives_per_s_free_cores']:.0f}"
            f"/s CPU; workers {args.workers}: {many['primitives']} primitives, "
            f"{many['primitives_per_s_wall']:.0f}/s wall, "
            f"{many['primitives_per_s_free_cores']:.0f}/s on free cores; ratio wall "
            f"{r['ratio_wall']:.2f}x, from CPU time {r['ratio_free_cores']:.2f}x "
            f"(target >= 1.7x), {r['ratio_steady']:.2f}x without the start-up; "
            f"actors' episodes {many['actor_episode_cpu_s']:.1f} CPU s, learner "
            f"{many['learner_cpu_s']:.1f} s ({many['learner_apply_cpu_s']:.1f} s learning), idle "
            f"{many['idle_core_s']:.1f} of {workers_s(many)} core-s, start-up "
            f"{many['actor_startup_cpu_s']:.1f} s; the same work on 1 core against "
            f"{args.workers}: {many['same_work_speedup']:.2f}x; learning at round ends instead "
            f"(the same timings): {r['ratio_at_round_end']:.2f}x; load average "
            + " ".join(f"{x:.1f}" for x in r["load_average"]),
            flush=True,
        )
    return {"rows": rows}


def curves(args: argparse.Namespace) -> dict[str, Any]:
    """Held-out success against episodes for 1 and N workers, per seed."""
    layouts = heldout_layouts("paper", args.count)
    env = make_env("paper")
    out: dict[str, Any] = {}
    for seed in args.seeds:
        for workers in (1, args.workers):
            cfg = TrainConfig(
                seed=seed,
                episodes=args.plain_episodes,
                memory_episodes=args.memory_episodes,
                checkpoint_every=args.every,
                workers=workers,
                sync_every=args.sync_every,
            )
            trainer = trainer_for(cfg, Path(tempfile.mkdtemp()), progress=False)
            points: list[tuple[int, float]] = []
            save = trainer.checkpoint

            def checkpoint(trainer: Any = trainer, save: Any = save, points: Any = points) -> None:
                save()
                learner, memory = trainer.learner, trainer.memory
                run_env: Any = env
                if memory is not None and trainer.phase == "memory":
                    run_env = memory.wrap(env, learner.config.cap_renews_context)
                q = learner.q.copy()
                summary, _ = evaluate(run_env, lambda state: int(np.argmax(q[state])), layouts)
                points.append((learner.episodes_done, summary.success.value))

            trainer.checkpoint = checkpoint  # type: ignore[method-assign]
            trainer.run()
            out[f"seed{seed}_workers{workers}"] = points
            print(
                f"seed {seed}, workers {workers}: " + ", ".join(f"{e}: {s:.2f}" for e, s in points),
                flush=True,
            )
    return {"count": args.count, "curves": out}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=60, help="oracle-mode episodes per side")
    p.add_argument("--vision-episodes", type=int, default=8, help="vision-mode episodes per side")
    p.add_argument("--seed", type=int, default=0, help="the throughput runs' seed")
    p.add_argument("--curves", action="store_true", help="the learning curves instead")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="the curves' seeds")
    p.add_argument("--plain-episodes", type=int, default=TrainConfig().episodes, help="curves")
    p.add_argument(
        "--memory-episodes", type=int, default=TrainConfig().memory_episodes, help="curves"
    )
    p.add_argument("--every", type=int, default=500, help="episodes between evaluations")
    p.add_argument("--count", type=int, default=30, help="held-out layouts (curves)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--sync-every", type=int, default=TrainConfig().sync_every)
    p.add_argument("--json", help="also write the results here")
    args = p.parse_args()
    result = curves(args) if args.curves else throughput(args)
    result = {"commit": commit(), "args": vars(args), **result}
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
