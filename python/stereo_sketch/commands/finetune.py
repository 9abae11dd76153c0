"""``stereo-sketch finetune``: go on learning a trained policy in another observation mode.

The paper learns on exact states in simulation and then acts on the states its vision reports.
Those differ from the oracle's (docs/matching.md, issue 4), so the values learned on exact
states are not quite the values of the states the vision reports. Fine-tuning continues
Q-learning from the trained table on the vision's states, with the same held actions, the same
hidden-state memory and a small constant ε, on layouts drawn from the scenario generator
(never the held-out set). The policy file it writes is the trained one with the new table and
the fine-tuning recorded in its training metadata; ``evaluate`` compares the two.

    stereo-sketch finetune --policy runs/paper/policy.npz --obs-mode vision --out runs/paper_vision

The defaults (400 episodes, α = 0.05, ε = 0.05) are the ones measured best (docs/learning.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from stereo_sketch.commands.args import finite_float, positive_float, positive_int
from stereo_sketch.commands.common import load_policy, policy_env
from stereo_sketch.experiments.curriculum import EasyStarts
from stereo_sketch.learn.policy_file import PolicyFile, write_policy
from stereo_sketch.learn.progress import ProgressLine, learning_curve_png
from stereo_sketch.learn.qlearner import EpisodeStats, QConfig, QLearner, success_rate
from stereo_sketch.paths import output_folder, write_text_atomic
from stereo_sketch.sim.env import OBS_MODES
from stereo_sketch.sim.scenarios import SCENARIOS, generate

# The defaults measured best for seed 0's policy on the 100 held-out layouts (docs/learning.md,
# "Fine-tuning in vision mode"): the policy's own α = 0.1 with ε = 0.1 lost its oracle-mode
# success within 200 episodes; half of each kept it and lifted the vision's.
EPISODES = 400
EPSILON = 0.05
ALPHA = 0.05


class SomeEasyStarts:
    """``reset_options``: drawn layouts, a ``share`` of them (drawn per episode) with the start
    moved near the target as ``evaluate --easy-starts`` moves it, the rest at their own start."""

    def __init__(self, scenario: str, share: float) -> None:
        self.easy = EasyStarts(scenario)
        self.share = share

    def __call__(self, episode: int, rng: np.random.Generator) -> dict[str, Any]:
        """Episode ``episode``'s layout, from its own generator ``rng``."""
        cur = self.easy.curriculum
        layout = generate(cur.scenario, rng, cur.scenario_config)
        if rng.random() < self.share:
            layout = self.easy.move(layout, rng)
        return {"layout": layout}


@dataclasses.dataclass(frozen=True, slots=True)
class FinetuneResult:
    """What a fine-tuning run produced."""

    policy: Path
    history: list[EpisodeStats]
    seconds: float
    cpu_seconds: float


def finetune(
    policy_path: str | Path,
    out: Path,
    obs_mode: str = "vision",
    scenario: str = "paper",
    episodes: int = EPISODES,
    epsilon: float = EPSILON,
    alpha: float | None = ALPHA,
    seed: int = 1,
    max_minutes: float | None = None,
    progress: bool = True,
    easy_starts: bool = False,
    easy_share: float = 0.0,
) -> FinetuneResult:
    """Continue learning ``policy_path`` for ``episodes`` episodes in ``obs_mode``
    (``easy_starts``: every start moved near the target, as ``evaluate --easy-starts``;
    ``easy_share``: that share of the episodes' starts moved, drawn per episode;
    ``alpha=None``: the step size the policy was trained with)."""
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon must be in [0, 1], got {epsilon}")
    if not 0.0 <= easy_share <= 1.0:
        raise ValueError(f"easy_share must be in [0, 1], got {easy_share}")
    if easy_starts and easy_share not in (0.0, 1.0):
        raise ValueError("give easy_starts or easy_share, not both")
    if alpha is not None and not 0.0 < alpha <= 1.0:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    if obs_mode not in OBS_MODES:
        raise ValueError(f"obs_mode must be one of {OBS_MODES}, got {obs_mode!r}")
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
    policy = load_policy(policy_path)
    env = policy_env(policy, scenario, obs_mode)
    trained = policy.config.get("memory_q" if policy.memory is not None else "q")
    base = QConfig.from_json(trained) if isinstance(trained, dict) else QConfig()
    q_config = dataclasses.replace(
        base,
        alpha=base.alpha if alpha is None else alpha,
        epsilon_start=epsilon,
        epsilon_end=epsilon,
        exploration="epsilon",
    )
    learner = QLearner(policy.q.shape[0], policy.n_actions, q_config, seed)
    learner.q = policy.q.copy()
    learner.visits = policy.visits.copy()
    reset_options: EasyStarts | SomeEasyStarts | None = None
    if easy_starts or easy_share == 1.0:
        reset_options = EasyStarts(scenario)
    elif easy_share > 0.0:
        reset_options = SomeEasyStarts(scenario, easy_share)
    out.mkdir(parents=True, exist_ok=True)
    bar = ProgressLine(f"finetune ({obs_mode})", episodes, stream=sys.stderr) if progress else None
    started, cpu_started = time.perf_counter(), time.process_time()

    def on_episode(stats: EpisodeStats) -> None:
        if bar is not None:
            bar(stats, learner.episodes_done)

    try:
        history = learner.fit(
            env,
            episodes=episodes,
            reset_options=reset_options,
            on_episode=on_episode,
            max_seconds=None if max_minutes is None else 60.0 * max_minutes,
        )
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - started
    cpu_seconds = time.process_time() - cpu_started
    meta: dict[str, Any] = {
        "obs_mode": obs_mode,
        "scenario": scenario,
        "episodes": len(history),
        "epsilon": epsilon,
        "easy_starts": easy_starts or easy_share == 1.0,
        "easy_share": 1.0 if easy_starts else easy_share,
        "alpha": q_config.alpha,
        "seed": seed,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "success_rate": success_rate(history, len(history)),
        "from": str(policy_path),
    }
    if "finetune" in policy.training:  # a fine-tuned policy tuned again keeps the earlier record
        meta["before"] = policy.training["finetune"]
    path = out / "policy.npz"
    write_policy(
        path,
        PolicyFile.from_learner(
            learner,
            state_space=policy.state_space,
            memory=policy.memory,
            config=policy.config,
            training={**policy.training, "finetune": meta},
            checkpoint=False,
        ),
    )
    write_text_atomic(out / "finetune.json", json.dumps(meta, indent=1) + "\n")
    (out / "curve.png").write_bytes(learning_curve_png(history))
    return FinetuneResult(policy=path, history=history, seconds=seconds, cpu_seconds=cpu_seconds)


def run(args: argparse.Namespace) -> int:
    """The ``finetune`` subcommand."""
    out = output_folder(args.out, "--out")
    assert out is not None
    result = finetune(
        args.policy,
        out,
        obs_mode=args.obs_mode,
        scenario=args.scenario,
        episodes=args.episodes,
        epsilon=args.epsilon,
        alpha=args.alpha,
        seed=args.seed,
        max_minutes=args.max_minutes,
        progress=not args.quiet,
        easy_starts=args.easy_starts,
        easy_share=args.easy_share,
    )
    rate = success_rate(result.history, len(result.history))
    print(
        f"fine-tuned {len(result.history)} episodes in {result.seconds:.1f} s "
        f"({result.cpu_seconds:.1f} CPU s; success while learning {rate:.2f}); "
        f"policy {result.policy}"
    )
    return 0


def register(subparsers: Any) -> None:
    """Add the ``finetune`` subcommand."""
    p = subparsers.add_parser(
        "finetune",
        help="continue learning a trained policy in another observation mode",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--policy", required=True, help="a policy file written by train")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--obs-mode", choices=OBS_MODES, default="vision")
    p.add_argument("--scenario", choices=SCENARIOS, default="paper")
    p.add_argument("--episodes", type=positive_int, default=EPISODES)
    p.add_argument(
        "--epsilon", type=finite_float, default=EPSILON, help="constant exploration (%(default)s)"
    )
    p.add_argument("--alpha", type=finite_float, default=ALPHA, help="step size (%(default)s)")
    p.add_argument("--seed", type=int, default=1, help="layouts and exploration")
    p.add_argument("--max-minutes", type=positive_float, default=None, help="time box")
    p.add_argument("--easy-starts", action="store_true", help="start every episode near the target")
    p.add_argument(
        "--easy-share",
        type=finite_float,
        default=0.0,
        help="start this share of the episodes near the target (drawn per episode)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.set_defaults(run=run)
